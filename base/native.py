"""The compiled build: the firmware (``agent``), the world's hot modules (``worldsim``), the envelope codec
(``protocol``) and the HAL's input records (``base``) built with mypyc, used only while they are exactly today's source.

``make install`` compiles every module of ``agent`` but its loader (:mod:`agent.native`) and the package itself,
:data:`WORLD_COMPILED` of ``worldsim``, :data:`PROTOCOL_COMPILED` of ``protocol`` and :data:`BASE_COMPILED` of
``base``, with mypyc (:mod:`deploy.tools.build_native`) into ``build/native/`` at the repository root, in one build.
The compiled modules of a package are never mixed with pure-Python copies of them; the other modules of ``worldsim``
(the parameters, the walls, the faults), of ``protocol`` (the radio frames, keys, the contract, telemetry) and of
``base`` (the errors, the output records, this loader) stay pure Python and are called as such, and so is pymunk (a C
library) from the compiled physics.

Theory of operation. The build has a manifest naming the interpreter it is for, the modules, and a copy of every
source it read (:data:`SOURCE_PACKAGES`). When ``agent``, ``worldsim``, ``protocol`` or ``base`` is imported, before
any of its modules, :func:`use_compiled` puts the package's compiled modules first on its search path. It does so only
if the build is complete, for this interpreter, and built from exactly the files in the tree now, byte for byte, none
added or removed. Otherwise it warns and the pure-Python modules run: they are the reference (tests/agent/test_native.py
compares both trajectories) and the fallback. A tree that was never built runs pure Python without a word, and so
does a process with ``SWARMFW_PURE_PYTHON`` set (non-empty).
"""

from __future__ import annotations

import json
import os
import sys
import warnings
from collections.abc import MutableSequence
from importlib.machinery import EXTENSION_SUFFIXES
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
NATIVE_DIR = REPO / "build" / "native"
MANIFEST = "manifest.json"
SOURCES = "sources"  # the copies of the sources a build read, under the native directory
SOURCE_PACKAGES = ("agent", "base", "protocol", "worldsim")  # what compiled code may have taken in (types, constants)
NOT_COMPILED = frozenset({"__init__", "native"})  # of agent
WORLD_COMPILED = ("battery", "links", "physics", "radio", "world")  # of worldsim: what runs for every robot or frame
PROTOCOL_COMPILED = ("envelope",)  # of protocol: the envelope codec every tick goes through
BASE_COMPILED = ("sensing",)  # of base: the input records, built and read for every robot and frame
PARTLY_COMPILED = {"worldsim": WORLD_COMPILED, "protocol": PROTOCOL_COMPILED, "base": BASE_COMPILED}
MANIFEST_KEYS = {  # where the manifest lists each package's modules
    "agent": "modules",
    "worldsim": "world_modules",
    "protocol": "protocol_modules",
    "base": "base_modules",
}
PURE_ENV = "SWARMFW_PURE_PYTHON"


def compiled_modules(package: str, repo: Path = REPO) -> list[str]:
    """The modules of ``package`` (``agent``, ``worldsim``, ``protocol`` or ``base``) a build compiles (names
    without the package), sorted."""
    if package == "agent":
        return sorted(path.stem for path in (repo / "agent").glob("*.py") if path.stem not in NOT_COMPILED)
    return sorted(module for module in PARTLY_COMPILED[package] if (repo / package / f"{module}.py").exists())


def source_files(repo: Path = REPO) -> list[str]:
    """Every source a build reads, as paths relative to ``repo``, sorted."""
    return sorted(str(path.relative_to(repo)) for package in SOURCE_PACKAGES for path in (repo / package).glob("*.py"))


def use_compiled(
    package: str, package_path: MutableSequence[str], native_dir: Path = NATIVE_DIR, repo: Path = REPO
) -> bool:
    """Put the compiled modules of ``package`` first on ``package_path`` (the package's ``__path__``) when they may be
    used; True if they were. Warns when a build is there but cannot be used."""
    if os.environ.get(PURE_ENV) or not (native_dir / MANIFEST).exists():
        return False
    problem = why_not(native_dir, repo)
    if problem is not None:
        warnings.warn(
            f"compiled {package} in {native_dir} not used ({problem}): running pure Python; `make install` rebuilds it",
            RuntimeWarning,
            stacklevel=2,
        )
        return False
    if str(native_dir) not in sys.path:
        sys.path.append(str(native_dir))  # the modules' shared library is a top-level module there
    package_path.insert(0, str(native_dir / package))
    return True


def why_not(native_dir: Path, repo: Path = REPO) -> str | None:
    """Why the build in ``native_dir`` may not be used for the tree at ``repo``; None when it may."""
    try:
        manifest = json.loads((native_dir / MANIFEST).read_text(encoding="utf-8"))
        suffix, cache_tag = str(manifest["suffix"]), str(manifest["cache_tag"])
        built = {package: list(manifest.get(key, [])) for package, key in MANIFEST_KEYS.items()}
        sources = list(manifest["sources"])
    except (OSError, ValueError, KeyError, TypeError) as err:
        return f"unreadable {MANIFEST}: {err}"
    if cache_tag != sys.implementation.cache_tag or suffix != EXTENSION_SUFFIXES[0]:
        return f"built for {cache_tag} ({suffix}), this is {sys.implementation.cache_tag} ({EXTENSION_SUFFIXES[0]})"
    for package, modules in built.items():
        if modules != compiled_modules(package, repo):
            return f"the modules of {package}/ changed since the build"
    if sources != source_files(repo):
        return f"the sources under {', '.join(SOURCE_PACKAGES)} changed since the build (files added or removed)"
    for package, modules in built.items():
        for module in modules:
            if not (native_dir / package / f"{module}{suffix}").exists():
                return f"{package}.{module} is missing from the build"
    for source in sources:
        try:
            copy = (native_dir / SOURCES / source).read_bytes()
        except OSError:
            return f"the build has no copy of {source}"
        if copy != (repo / source).read_bytes():
            return f"{source} was edited since the build"
    return None
