"""The firmware runs on the standard library alone (plus base and protocol.radio, themselves standard-library only).

Two checks: every module of ``agent`` (found with pkgutil, so new modules are covered) and ``protocol.radio``
import in a fresh interpreter where zenoh, pymunk, numpy, msgpack and rerun cannot be imported; and, statically,
no module under agent/ imports anything outside the standard library, nor the clock, threads or sockets.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import agent
import base

REPO = Path(__file__).resolve().parents[2]
BLOCKED = ("zenoh", "pymunk", "numpy", "msgpack", "rerun")
FORBIDDEN_STDLIB = frozenset(
    {"time", "threading", "_thread", "socket", "asyncio", "multiprocessing", "subprocess", "concurrent", "selectors"}
)

_BLOCKER = f"""
import importlib.abc, sys
BLOCKED = {BLOCKED!r}
class Blocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in BLOCKED:
            raise ImportError(f"{{name}} is blocked: the firmware must run on the standard library only")
        return None
sys.meta_path.insert(0, Blocker())
preloaded = sorted(m for m in sys.modules if m.partition(".")[0] in BLOCKED)
assert not preloaded, f"imported before the blocker: {{preloaded}}"
"""

_IMPORT_FIRMWARE = """
import importlib, pkgutil
import agent, base
def fail(name):
    raise ImportError(f"cannot import {name}")
names = []
for package in (agent, base):
    prefix = package.__name__ + "."
    names += [package.__name__] + [m.name for m in pkgutil.walk_packages(package.__path__, prefix, onerror=fail)]
for name in [*names, "protocol.radio"]:
    importlib.import_module(name)
leaked = sorted(m for m in sys.modules if m.partition(".")[0] in BLOCKED)
assert not leaked, leaked
print(" ".join(names))
"""


def _run_blocked(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", _BLOCKER + code], cwd=REPO, capture_output=True, text=True, timeout=120, check=False
    )


def test_every_firmware_module_imports_without_third_party_packages() -> None:
    result = _run_blocked(_IMPORT_FIRMWARE)
    assert result.returncode == 0, result.stderr
    imported = result.stdout.split()
    assert {"agent", "base.hal", "agent.fsm", "agent.params", "base.errors"} <= set(imported)


@pytest.mark.parametrize("package", BLOCKED)
def test_the_blocker_blocks(package: str) -> None:
    result = _run_blocked(f"import {package}")
    assert result.returncode != 0
    assert "is blocked" in result.stderr


def foreign_imports(source: str, *, allowed_first_party: bool = True) -> list[str]:
    """Every import in ``source`` outside the standard library (or of a forbidden stdlib module).

    With ``allowed_first_party`` the firmware's own package and ``protocol.radio`` are allowed too.
    """
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            modules = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module is not None:
            names = {alias.name for alias in node.names}
            modules = ["protocol.radio"] if node.module == "protocol" and names == {"radio"} else [node.module]
        else:
            continue  # relative imports stay inside the package
        for module in modules:
            top = module.partition(".")[0]
            if top in sys.stdlib_module_names and top not in FORBIDDEN_STDLIB:
                continue
            if allowed_first_party and (top in ("agent", "base") or module == "protocol.radio"):
                continue
            found.append(f"line {node.lineno}: {module}")
    return found


def test_the_static_check_finds_foreign_imports() -> None:
    source = "import math\nimport numpy.linalg\nfrom time import sleep\nfrom protocol import envelope\n"
    source += "from protocol import radio\nfrom base.hal import RadioFrame\nimport threading, struct\n"
    assert foreign_imports(source) == [
        "line 2: numpy.linalg",
        "line 3: time",
        "line 4: protocol",
        "line 7: threading",
    ]


@pytest.mark.parametrize(
    "path",
    sorted([*Path(agent.__path__[0]).rglob("*.py"), *Path(base.__path__[0]).rglob("*.py")]),
    ids=lambda p: p.relative_to(REPO).as_posix(),
)
def test_firmware_modules_import_only_the_standard_library(path: Path) -> None:
    assert foreign_imports(path.read_text(encoding="utf-8")) == []


def test_radio_codec_imports_only_the_standard_library() -> None:
    assert (
        foreign_imports((REPO / "protocol" / "radio.py").read_text(encoding="utf-8"), allowed_first_party=False) == []
    )
