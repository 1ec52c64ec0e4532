"""The import claims of the modules' docstrings and comments, each checked here (the layers: tests/test_layers.py).

A docstring says "imports X, never Y" only where a test checks it. The static checks read every import with
``ast``, also those under ``TYPE_CHECKING`` and inside functions. The loading checks import a module in a fresh
interpreter and look at what it loaded.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers.imports import FIRST_PARTY, imported_modules

REPO = Path(__file__).resolve().parents[1]

TICK_PHASES = (
    "agent.sense",
    "agent.estimate",
    "agent.decide",
    "agent.entry",
    "agent.act",
    "agent.firmware",
    "agent.forest_firmware",
)
"""The tick's phases in pipeline order, then the firmware shell (agent/firmware.py) and the forest's shell around it
(agent/forest_firmware.py)."""

NEVER: dict[str, tuple[str, ...]] = {
    "deploy.bus.radio_batcher": ("zenoh",),  # the publishers are handed in
    "deploy.bus.bus_auth": ("zenoh",),  # the launcher creates the credentials without loading Zenoh
}
"""What a module says it never imports (a module, or a package and everything in it)."""

ONLY: dict[str, tuple[str, ...]] = {
    "deploy.experiment.stats": ("deploy.experiment.summary", "base"),  # a percentile loads no world
    "worldsim.radio": ("base", "worldsim.params", "worldsim.links", "worldsim.radio_faults"),  # no bodies, no pymunk
}
"""What a module says it imports besides the standard library (modules, or packages and everything in them)."""


def path_of(module: str) -> Path:
    return (REPO / Path(*module.split("."))).with_suffix(".py")


def imports_of(module: str) -> list[str]:
    return [name for _, name in imported_modules(path_of(module).read_text(encoding="utf-8"))]


def matching(imported: list[str], forbidden: tuple[str, ...]) -> list[str]:
    """The names in ``imported`` that are, or lie inside, one of ``forbidden``."""
    return [name for name in imported if any(name == f or name.startswith(f"{f}.") for f in forbidden)]


def phase_violations(module: str, imported: list[str]) -> list[str]:
    """The tick phases ``module`` must not import: any phase for a module outside them, a later one for a phase."""
    later = TICK_PHASES[TICK_PHASES.index(module) + 1 :] if module in TICK_PHASES else TICK_PHASES
    return matching(imported, later)


def _agent_modules() -> list[str]:
    names = [f"agent.{path.stem}" for path in sorted((REPO / "agent").glob("*.py"))]
    return [name for name in names if name not in ("agent.__init__", "agent.native")]  # the loader picks the build


@pytest.mark.parametrize("module", _agent_modules())
def test_no_phase_of_the_tick_imports_a_later_one_and_no_rule_imports_a_phase(module: str) -> None:
    assert phase_violations(module, imports_of(module)) == []


@pytest.mark.parametrize(
    ("module", "imported", "expected"),
    [
        ("agent.sense", ["agent.fsm", "agent.decide"], ["agent.decide"]),
        ("agent.decide", ["agent.sense", "agent.estimate", "agent.healing"], []),
        ("agent.act", ["agent.firmware"], ["agent.firmware"]),
        ("agent.healing", ["agent.state", "agent.entry"], ["agent.entry"]),
    ],
)
def test_the_phase_checker_finds_a_later_phase(module: str, imported: list[str], expected: list[str]) -> None:
    assert phase_violations(module, imported) == expected


@pytest.mark.parametrize(("module", "forbidden"), sorted(NEVER.items()))
def test_a_module_never_imports_what_its_docstring_rules_out(module: str, forbidden: tuple[str, ...]) -> None:
    assert matching(imports_of(module), forbidden) == []


def test_the_never_checker_finds_a_package_and_its_modules() -> None:
    assert matching(["zenoh", "zenohx", "zenoh.ext", "math"], ("zenoh",)) == ["zenoh", "zenoh.ext"]


def beyond(imported: list[str], allowed: tuple[str, ...]) -> list[str]:
    """The names in ``imported`` outside the standard library and outside ``allowed``."""
    outside = [name for name in imported if name.partition(".")[0] not in sys.stdlib_module_names]
    return [name for name in outside if not matching([name], allowed)]


@pytest.mark.parametrize(("module", "allowed"), sorted(ONLY.items()))
def test_a_module_imports_only_what_its_docstring_says(module: str, allowed: tuple[str, ...]) -> None:
    assert beyond(imports_of(module), allowed) == []


def test_the_only_checker_finds_an_import_beyond_the_list() -> None:
    imported = ["math", "base.hal", "worldsim.params", "worldsim.physics", "pymunk"]
    assert beyond(imported, ("base", "worldsim.params")) == ["worldsim.physics", "pymunk"]


def _first_party_modules() -> list[str]:
    found = []
    for package in FIRST_PARTY:
        for path in sorted((REPO / package).rglob("*.py")):
            found.append(".".join(path.relative_to(REPO).with_suffix("").parts))
    return found


def test_only_the_drawing_code_imports_rerun_and_numpy_besides_the_real_time_proxy_s_arrays() -> None:
    # deploy/views/viz.py: the one drawing code; the monitor and the replay draw through it. deploy/bus/radio_log.py:
    # the real-time proxy's frames of a crowded radio, as arrays
    modules = _first_party_modules()
    assert [module for module in modules if matching(imports_of(module), ("rerun",))] == ["deploy.views.viz"]
    numpy = [module for module in modules if matching(imports_of(module), ("numpy",))]
    assert numpy == ["deploy.bus.radio_log", "deploy.views.viz"]


def test_no_test_module_imports_another() -> None:
    # tests/helpers/__init__.py: test modules import from the helpers or a conftest, never from a test module
    bad = []
    for path in sorted((REPO / "tests").rglob("*.py")):
        for line, name in imported_modules(path.read_text(encoding="utf-8")):
            if name.startswith("tests.") and name.rpartition(".")[2].startswith("test_"):
                bad.append(f"{path.relative_to(REPO)}:{line}: {name}")
    assert bad == [], bad


def codec_calls(source: str) -> list[str]:
    """Every use of the radio codec's own ``encode`` or ``crc8`` in ``source``, by name or attribute."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Attribute) and node.attr in ("encode", "crc8"):
            found.append(f"line {node.lineno}: .{node.attr}")
        elif isinstance(node, ast.Name) and node.id in ("encode", "crc8"):
            found.append(f"line {node.lineno}: {node.id}")
        elif isinstance(node, ast.ImportFrom) and any(alias.name in ("encode", "crc8") for alias in node.names):
            found.append(f"line {node.lineno}: import")
    return found


def test_the_golden_frames_are_built_without_the_codec_under_test() -> None:
    # tests/protocol/golden.py: the table is written by hand, its CRCs by an independent reference
    assert codec_calls((REPO / "tests" / "protocol" / "golden.py").read_text(encoding="utf-8")) == []


def test_the_codec_checker_finds_a_call() -> None:
    source = "from protocol import radio\nfrom protocol.radio import crc8\nframe = radio.encode(m)\ncrc8(frame)\n"
    assert sorted(codec_calls(source)) == ["line 2: import", "line 3: .encode", "line 4: crc8"]


def _loaded(code: str, watched: tuple[str, ...]) -> list[str]:
    """Which of ``watched`` a fresh interpreter has loaded after running ``code``."""
    probe = f"import sys\n{code}\nprint(__import__('json').dumps([m for m in {watched!r} if m in sys.modules]))\n"
    result = subprocess.run([sys.executable, "-c", probe], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    loaded: list[str] = json.loads(result.stdout.splitlines()[-1])
    return loaded


def test_an_agent_process_loads_no_physics_no_world_and_no_radio_medium(tmp_path: Path) -> None:
    # deploy/processes/agent.py: no physics in a robot; deploy/config/faults.py: the medium is imported where used;
    # deploy/bus/bus_auth.py: reading a credentials file needs no secrets; cProfile only with --profile
    login = tmp_path / "robot-1.credentials.json"
    login.write_text(json.dumps({"run": "r", "user": "robot-1", "password": "p"}))
    login.chmod(0o600)
    code = (
        "from deploy.processes import agent\n"
        "from deploy.bus import bus_auth\n"
        "from deploy.config.scenario import fault_plan, firmware_for, scenario_from_document\n"
        "doc = {'run': {'pattern': 'c', 'steps': 100}, 'faults': {'schedule': ['loss=0.2@10-20', 'kill=3@50']}}\n"
        "scenario = scenario_from_document(doc, 'probe')\n"
        "fault_plan(scenario)\n"
        "firmware_for(scenario, 0, station=True).tick\n"
        "firmware_for(scenario, 1).tick\n"
        f"bus_auth.read_credentials(__import__('pathlib').Path({str(login)!r}), 'r')\n"
    )
    watched = ("pymunk", "numpy", "worldsim.world", "worldsim.physics", "worldsim.radio", "secrets", "cProfile")
    assert _loaded(code, watched) == []


def test_the_probe_sees_what_a_module_loads() -> None:
    assert _loaded("import deploy.experiment.experiment", ("pymunk", "worldsim.world")) == ["pymunk", "worldsim.world"]


@pytest.mark.parametrize("module", ["deploy.experiment.experiment", "deploy.views.viz"])
def test_matplotlib_rerun_and_numpy_load_only_when_used(module: str) -> None:
    # deploy/experiment/outputs.py: matplotlib only when plotting; deploy/views/viz.py: rerun and numpy only when a
    # sink opens
    assert _loaded(f"import {module}", ("matplotlib", "rerun", "numpy")) == []
