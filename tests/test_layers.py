"""The packages' import rules: arrows point down only, and importing the launcher loads no Zenoh.

The layers, bottom up: ``base`` (errors, HAL records) <- ``protocol`` (codecs, keys) <- ``agent`` (firmware) and
``worldsim`` (the world) <- ``deploy`` (the shell: step driver, experiment, processes). Each package may import
only what :data:`ALLOWED` lists for it (first-party packages, or single modules of them, and third-party
packages); the standard library is always allowed (``agent`` has its own, stricter check in
tests/agent/test_stdlib_only.py). Every import counts, also those under ``TYPE_CHECKING`` and inside functions.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers.imports import FIRST_PARTY, imported_modules

REPO = Path(__file__).resolve().parents[1]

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
    "module",
    [
        "deploy.processes.launcher",
        "deploy.processes.run",
        "deploy.experiment.experiment",
        "deploy.experiment.stepper",
        "deploy.cli",
        "deploy.tools.bench",
    ],
)
def test_importing_the_shell_loads_no_zenoh(module: str) -> None:
    code = f"import sys, importlib; importlib.import_module({module!r}); print('zenoh' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "False"


ROOMS: dict[str, int] = {
    "config": 0,
    "experiment": 1,
    "bus": 2,
    "views": 3,
    "processes": 4,
    "testing": 5,
    "tools": 6,
    "cli": 7,
}
"""deploy's rooms, bottom up: a module may import its own room and those below it, never one above.
``deploy.testing`` (the pytest plugin and Swarm API) stands on the processes; the tools stand on everything and
only ``deploy.cli`` reaches them (by name, at run time)."""


def room_of(module: str) -> str | None:
    """The room of a ``deploy`` module (``deploy.bus.barrier`` -> ``bus``), None outside deploy."""
    parts = module.split(".")
    if parts[0] != "deploy" or len(parts) < 2:
        return None
    return parts[1]


def room_violations(module: str, source: str) -> list[str]:
    """The imports in deploy module ``module`` that point to a room above its own."""
    own = room_of(module)
    assert own in ROOMS, f"{module} is in no room of ROOMS"
    bad = []
    for line, imported in imported_modules(source):
        room = room_of(imported)
        if imported == "deploy" or (room is None and imported.startswith("deploy")):
            bad.append(f"line {line}: {imported}")
        elif room is None:
            continue
        elif room not in ROOMS:
            bad.append(f"line {line}: {imported} (no such room)")
        elif ROOMS[room] > ROOMS[own]:
            bad.append(f"line {line}: {imported}")
    return bad


def _deploy_modules() -> list[tuple[str, Path]]:
    root = REPO / "deploy"
    found = []
    for path in sorted(root.rglob("*.py")):
        if path.name == "__init__.py":
            continue
        found.append((".".join(path.relative_to(REPO).with_suffix("").parts), path))
    return found


@pytest.mark.parametrize(("module", "path"), _deploy_modules(), ids=[m for m, _ in _deploy_modules()])
def test_every_deploy_module_imports_only_its_room_and_those_below(module: str, path: Path) -> None:
    assert room_violations(module, path.read_text(encoding="utf-8")) == []


@pytest.mark.parametrize(
    ("module", "source", "expected"),
    [
        ("deploy.config.scenario", "from deploy.experiment import metrics\n", ["line 1: deploy.experiment"]),
        ("deploy.experiment.records", "from deploy.views.viz import Viz\n", ["line 1: deploy.views.viz"]),
        ("deploy.bus.world_shell", "from deploy.experiment.stepper import StepDriver\n", []),
        ("deploy.views.replay", "import deploy.processes.launcher\n", ["line 1: deploy.processes.launcher"]),
        ("deploy.processes.run", "from deploy.tools import sweep\n", ["line 1: deploy.tools"]),
        ("deploy.tools.reliability", "from deploy.testing import Swarm\n", []),
        ("deploy.testing", "from deploy.processes.run import run_inproc\n", []),
        ("deploy.bus.barrier", "from deploy.misc import x\n", ["line 1: deploy.misc (no such room)"]),
    ],
)
def test_the_room_checker_finds_an_arrow_that_points_up(module: str, source: str, expected: list[str]) -> None:
    assert room_violations(module, source) == expected


def _first_party_imports(module: str) -> list[str]:
    """The deploy modules ``module`` imports (every import counts, also under TYPE_CHECKING)."""
    path = (REPO / Path(*module.split("."))).with_suffix(".py")
    names = []
    for _, imported in imported_modules(path.read_text(encoding="utf-8")):
        if (REPO / Path(*imported.split("."))).with_suffix(".py").is_file() and imported.startswith("deploy."):
            names.append(imported)
        elif imported.startswith("deploy.") and (REPO / Path(*imported.split(".")[:-1])).with_suffix(".py").is_file():
            names.append(imported.rpartition(".")[0])  # from deploy.x.y import Name
    return names


def import_circles(graph: dict[str, list[str]]) -> list[list[str]]:
    """Every circle of the import graph, each once (as a path that starts at its smallest module)."""
    circles: list[list[str]] = []

    def walk(start: str, node: str, path: list[str]) -> None:
        for nxt in graph.get(node, []):
            if nxt == start:
                circles.append([*path, start])
            elif nxt > start and nxt not in path:
                walk(start, nxt, [*path, nxt])

    for start in sorted(graph):
        walk(start, start, [start])
    return circles


def test_the_circle_finder_finds_a_circle() -> None:
    assert import_circles({"a": ["b"], "b": ["c"], "c": ["a"], "d": ["a"]}) == [["a", "b", "c", "a"]]
    assert import_circles({"a": ["b"], "b": []}) == []


def test_no_deploy_modules_import_each_other_in_a_circle() -> None:
    graph = {module: _first_party_imports(module) for module, _ in _deploy_modules()}
    assert import_circles(graph) == []
