"""``python -m deploy.tools.build_native``: compile the firmware, the world's hot modules, the envelope codec and the
HAL's input records with mypyc into ``build/native/``.

``make install`` runs it. The firmware is ``mypy --strict`` clean, so mypyc can compile it to C extension modules, about
1.5 times as fast as the same code interpreted; so is the world, of which the modules that run for every robot or
frame of a step (:data:`base.native.WORLD_COMPILED`: the world's step, the battery, the links, the radio medium) are
compiled too, and so are the envelope codec every tick of an agent process goes through
(:data:`base.native.PROTOCOL_COMPILED`) and the radio frame and tick inputs every robot reads
(:data:`base.native.BASE_COMPILED`). The sources (``agent/``, ``base/``, ``protocol/``, ``worldsim/``) are copied to
a temporary directory, and mypyc compiles every module of ``agent`` there but the package and its loader, and those
of ``worldsim``, ``protocol`` and ``base``, in one build (gcc, about a minute). The extension modules land in
``build/native/`` with ``manifest.json`` (the interpreter they are for, the modules) and a copy of every source the
build read. So :mod:`base.native` can tell, byte for byte, whether they are still today's code, and uses them only
then. The old build is removed first: a build that fails leaves none, and everything then runs pure Python. The
command says why in one line and exits with status 1, and ``make install`` goes on: pure Python is always a working
firmware and world.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from importlib.machinery import EXTENSION_SUFFIXES
from pathlib import Path

os.environ["SWARMFW_PURE_PYTHON"] = "1"  # importing agent must not load (nor warn about) the build being replaced

from base.native import (
    MANIFEST,
    MANIFEST_KEYS,
    NATIVE_DIR,
    REPO,
    SOURCE_PACKAGES,
    SOURCES,
    compiled_modules,
    source_files,
)


def build(repo: Path = REPO, native_dir: Path = NATIVE_DIR) -> None:
    """Compile ``repo``'s firmware into ``native_dir``; raise RuntimeError (one line) when mypyc fails."""
    shutil.rmtree(native_dir, ignore_errors=True)
    modules = {package: compiled_modules(package, repo) for package in MANIFEST_KEYS}
    sources = source_files(repo)
    suffix = EXTENSION_SUFFIXES[0]
    with tempfile.TemporaryDirectory(prefix="swarmfw-native-") as tmp:
        work = Path(tmp)
        for package in SOURCE_PACKAGES:
            shutil.copytree(repo / package, work / package, ignore=shutil.ignore_patterns("__pycache__", "*.so"))
        targets = [f"{package}/{module}.py" for package, names in modules.items() for module in names]
        command = [sys.executable, "-m", "mypyc", *targets]
        done = subprocess.run(command, cwd=work, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            lines = (done.stdout + done.stderr).strip().splitlines()
            raise RuntimeError(f"mypyc failed: {lines[-1] if lines else f'exit status {done.returncode}'}")
        staging = native_dir.with_name(native_dir.name + ".partial")
        shutil.rmtree(staging, ignore_errors=True)
        for package, names in modules.items():
            (staging / package).mkdir(parents=True)
            for module in names:
                shutil.copy2(work / package / f"{module}{suffix}", staging / package)
        for shared in work.glob(f"*__mypyc{suffix}"):  # the runtime and code the modules share
            shutil.copy2(shared, staging)
        for source in sources:
            copy = staging / SOURCES / source
            copy.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(work / source, copy)
        manifest: dict[str, object] = {"cache_tag": sys.implementation.cache_tag, "suffix": suffix, "sources": sources}
        manifest.update({key: modules[package] for package, key in MANIFEST_KEYS.items()})
        (staging / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
        staging.rename(native_dir)  # complete or absent, never half there


def main() -> int:
    try:
        build()
    except (RuntimeError, OSError) as err:
        print(f"swarmfw build-native: {err}; the firmware runs pure Python", file=sys.stderr)
        return 1
    counts = ", ".join(f"{len(compiled_modules(package))} of {package}" for package in MANIFEST_KEYS)
    print(
        "compiled the firmware, the world's hot modules, the envelope codec and the input records "
        f"in {NATIVE_DIR} ({counts})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
