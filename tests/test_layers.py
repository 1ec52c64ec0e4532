"""The packages' import rules: arrows point down only, and importing the launcher loads no Zenoh.

The layers, bottom up: ``base`` (errors, HAL records) <- ``protocol`` (codecs, keys) <- ``agent`` (firmware) and
``worldsim`` (the world) <- ``deploy`` (the shell: step driver, experiment, processes). Each package may import
only what :data:`ALLOWED` lists for it (first-party packages, or single modules of them, and third-party
packages); the standard library is always allowed (``agent`` has its own, stricter check in
tests/agent/test_stdlib_only.py). Every import counts, also those under ``TYPE_CHECKING`` and inside functions.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
FIRST_PARTY = ("base", "protocol", "agent", "worldsim", "deploy")

ALLOWED: dict[str, frozenset[str]] = {
    "base": frozenset(),
    "protocol": frozenset({"base", "msgpack"}),
    "agent": frozenset({"base", "protocol.radio"}),
    "worldsim": frozenset({"base", "protocol.radio", "pymunk"}),
    "deploy": frozenset(
        {"base", "protocol", "agent", "worldsim", "zenoh", "rerun", "numpy", "matplotlib", "msgpack", "pytest"}
    ),
}
"""What each package may import besides the standard library and itself."""


def imported_modules(source: str) -> list[tuple[int, str]]:
    """(line, module) of every absolute import in ``source``; ``from p import m`` yields ``p.m`` for packages."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module is not None:
            if node.module in FIRST_PARTY:  # from protocol import radio -> protocol.radio
                found += [(node.lineno, f"{node.module}.{alias.name}") for alias in node.names]
            else:
                found.append((node.lineno, node.module))
    return found


def violations(package: str, source: str) -> list[str]:
    """The imports in a module of ``package`` that its layer does not allow."""
    allowed = ALLOWED[package]
    bad = []
    for line, module in imported_modules(source):
        top = module.partition(".")[0]
        if top == package or (top in sys.stdlib_module_names and top not in FIRST_PARTY):
            continue
        if top in allowed or module in allowed or any(module.startswith(f"{a}.") for a in allowed):
            continue
        bad.append(f"line {line}: {module}")
    return bad


def _modules() -> list[object]:
    return [
        pytest.param(package, path, id=path.relative_to(REPO).as_posix())
        for package in FIRST_PARTY
        for path in sorted((REPO / package).rglob("*.py"))
    ]


@pytest.mark.parametrize(("package", "path"), _modules())
def test_every_module_imports_only_what_its_layer_allows(package: str, path: Path) -> None:
    assert violations(package, path.read_text(encoding="utf-8")) == []


@pytest.mark.parametrize(
    ("package", "source", "expected"),
    [
        ("protocol", "from agent.hal import RadioFrame\n", ["line 1: agent.hal"]),
        ("protocol", "import msgpack\nfrom base.hal import RadioFrame\n", []),
        ("worldsim", "from agent.fsm import State\n", ["line 1: agent.fsm"]),
        ("worldsim", "from deploy import metrics\n", ["line 1: deploy.metrics"]),
        ("worldsim", "from protocol import radio\nfrom protocol import envelope\n", ["line 2: protocol.envelope"]),
        ("agent", "import zenoh\nfrom protocol.keys import ROOT\n", ["line 1: zenoh", "line 2: protocol.keys"]),
        ("base", "from protocol.radio import MTU_BYTES\n", ["line 1: protocol.radio"]),
        ("deploy", "import zenoh\nfrom worldsim.world import World\n", []),
    ],
)
def test_the_checker_finds_an_arrow_that_points_up(package: str, source: str, expected: list[str]) -> None:
    assert violations(package, source) == expected


@pytest.mark.parametrize(
    "module", ["deploy.launcher", "deploy.run", "deploy.experiment", "deploy.stepper", "deploy.cli", "deploy.bench"]
)
def test_importing_the_shell_loads_no_zenoh(module: str) -> None:
    code = f"import sys, importlib; importlib.import_module({module!r}); print('zenoh' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "False"
