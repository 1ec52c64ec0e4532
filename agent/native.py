"""The compiled firmware: this package's modules built with mypyc, used only while they are exactly today's source.

``make install`` compiles every module of ``agent`` but this one and the package itself with mypyc
(:mod:`deploy.tools.build_native`) into ``build/native/`` at the repository root, with the world's hot modules.
:mod:`base.native` decides, when ``agent`` is imported, whether the build is exactly the tree's source and may be used
(and warns when it is not); this module names the firmware's part of it and tells whether it runs.
"""

from __future__ import annotations

from collections.abc import MutableSequence
from pathlib import Path

from base import native as _build
from base.native import MANIFEST, NATIVE_DIR, NOT_COMPILED, PURE_ENV, REPO, SOURCE_PACKAGES, SOURCES, why_not

__all__ = [
    "MANIFEST",
    "NATIVE_DIR",
    "NOT_COMPILED",
    "PURE_ENV",
    "REPO",
    "SOURCES",
    "SOURCE_PACKAGES",
    "compiled_modules",
    "running_compiled",
    "source_files",
    "use_compiled",
    "why_not",
]

source_files = _build.source_files


def compiled_modules(repo: Path = REPO) -> list[str]:
    """The modules of ``agent`` a build compiles (names without the package), sorted."""
    return _build.compiled_modules("agent", repo)


def use_compiled(package_path: MutableSequence[str], native_dir: Path = NATIVE_DIR, repo: Path = REPO) -> bool:
    """Put the compiled firmware first on ``package_path`` (``agent.__path__``) when it may be used; True if it was.
    Warns when a build is there but cannot be used."""
    return _build.use_compiled("agent", package_path, native_dir, repo)


def running_compiled() -> bool:
    """True when this process runs the compiled firmware."""
    from agent import firmware

    return not str(firmware.__file__).endswith(".py")
