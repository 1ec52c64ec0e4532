"""Runs of a forest: scenarios and patterns by name, ids, the station_off fault in a run, and bad input.

Every agent runs the forest firmware (agent/forest_firmware.py); these tests check the world and run side of it.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import pytest

from agent import forest_firmware
from agent.forest import Forest
from deploy import cli
from deploy.config.energy_budget import EnergyBudget
from deploy.config.faults import StationOff
from deploy.config.patterns import BUILTIN_FORESTS, resolve_forest
from deploy.config.scenario import (
    agent_ids,
    apply_overrides,
    default_scenario,
    fault_plan,
    load_scenario,
    scenario_model,
    scenario_stations,
)
from deploy.processes.run import run_inproc


@pytest.fixture(autouse=True)
def _fresh_forest_memo() -> Iterator[None]:
    """The forest firmware's memo of what a payload means is per process and keyed by the payload alone, while the
    meaning depends on the forest's stations: runs of other forests in this process must not leak into these."""
    forest_firmware._INFO.clear()
    yield
    forest_firmware._INFO.clear()


FOREST_SCENARIOS = {  # name: (robots, stations)
    "forest25": (25, 7),
    "forest50": (50, 10),
    "forest75": (75, 15),
    "forest100": (100, 20),
    "forest100s12": (100, 12),
    "forest50-off": (50, 10),
}


@pytest.mark.parametrize(("name", "size"), FOREST_SCENARIOS.items())
def test_every_forest_scenario_loads_by_name_with_its_stations_first(name: str, size: tuple[int, int]) -> None:
    scenario = load_scenario(name)
    robots, stations = size
    assert (scenario.robots, scenario_stations(scenario)) == (robots, stations)
    assert agent_ids(scenario) == range(robots + stations)
    model = scenario_model(scenario)
    assert isinstance(model, Forest) and model.n_positions == robots
    assert scenario.steps == 20000 and scenario.world.battery_curve


@pytest.mark.parametrize("name", BUILTIN_FORESTS)
def test_every_built_in_forest_is_a_compact_grid_within_its_chargers_budgets(name: str) -> None:
    forest = resolve_forest(name)
    budget = EnergyBudget.of_world(load_scenario("forest25").world).robots
    assert budget is not None
    for k in range(forest.n_stations):
        labels = forest.labels(k)
        assert len(labels) - 1 <= budget - 1, (name, k)  # a robot to spare on every tree
    points = list(forest.stations_cm) + [
        forest.position_cm(label) for label in range(2 * forest.n_stations, forest.n_labels + 1)
    ]
    for i, (x, y) in enumerate(points):  # the paper's spacing: every point has a neighbour 100 cm away, none closer
        nearest = min(math.hypot(x - u, y - v) for j, (u, v) in enumerate(points) if j != i)
        assert nearest == pytest.approx(100.0), (name, i)


def test_the_station_off_scenario_switches_off_one_of_ten_from_step_5000() -> None:
    scenario = load_scenario("forest50-off")
    assert fault_plan(scenario).faults == (StationOff(4, 5000),)


def test_one_station_patterns_keep_their_ids() -> None:
    scenario = default_scenario("c")
    assert scenario_stations(scenario) == 1 and agent_ids(scenario) == range(10)


def test_a_forest_run_in_process_switches_a_station_off_and_on(tmp_path: Path) -> None:
    scenario = apply_overrides(load_scenario("forest25"), steps=60, faults=("station_off=2@20-40",))
    summary = run_inproc(scenario, tmp_path / "run", progress=False)
    again = run_inproc(scenario, None, progress=False)
    assert summary["trajectory_sha256"] == again["trajectory_sha256"]  # seeded
    faults = summary["faults"]
    assert faults["robots"]["station_off"] == {"2": [20]} and faults["robots"]["station_on"] == {"2": [40]}
    assert faults["counts"]["station_off"] == 1 and faults["faults"][0]["station"] == 2
    events = (tmp_path / "run" / "events.csv").read_text(encoding="utf-8")
    assert "20,fault,2,WARN,station 2 off: its charger stops" in events
    assert "40,fault,2,INFO,station 2 on: its charger powers again" in events
    trace = (tmp_path / "run" / "trace.csv").read_text(encoding="utf-8").splitlines()
    assert {int(row.split(",")[1]) for row in trace[1:]} == set(range(7, 32))  # robots 7..31, no station
    scene = json.loads((tmp_path / "run" / "scene.json").read_text(encoding="utf-8"))
    assert scene["robot_ids"] == list(range(7, 32)) and scene["pattern_labels"] == 25


def test_a_station_reads_its_chargers_supply_in_a_run(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: dict[int, list[float]] = {}
    built: dict[int, bool] = {}  # agent id -> built as a station
    real = forest_firmware.make_forest_firmware

    class Recording:
        def __init__(self, robot_id: int, inner: object) -> None:
            self.robot_id, self.inner = robot_id, inner

        def tick(self, inputs):  # type: ignore[no-untyped-def]
            seen.setdefault(self.robot_id, []).append(inputs.battery_soc)
            return self.inner.tick(inputs)  # type: ignore[attr-defined]

    def recording(robot_id, forest, params, station=False, decode_memo=None):  # type: ignore[no-untyped-def]
        built[robot_id] = station
        return Recording(robot_id, real(robot_id, forest, params, station, decode_memo))

    monkeypatch.setattr(forest_firmware, "make_forest_firmware", recording)
    scenario = apply_overrides(load_scenario("forest25"), steps=12, faults=("station_off=3@4-8",))
    run_inproc(scenario, None, progress=False)
    assert seen[3] == [1.0] * 4 + [0.0] * 4 + [1.0] * 4
    assert seen[2] == [1.0] * 12
    assert built == {agent_id: agent_id < 7 for agent_id in range(32)}  # stations 0..6 run the station firmware


def run_cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = cli.main(["run", "--no-progress", *argv])
    return code, capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--pattern", "forest25", "--faults", "station_off=7@10"], "7 is not a station of the run (stations 0..6)"),
        (["--pattern", "forest25", "--faults", "kill=3@10"], "station 3 can only be partitioned or switched off"),
        (["--pattern", "forest25", "--faults", "dead=32@10"], "robot 32 is not in the run (ids 7..31"),
        (["--pattern", "forest25", "--robots", "5"], "a forest of 7 stations needs a robot on each, not 5 robots"),
        (["--pattern", "c", "--faults", "station_off=1@10"], "1 is not a station of the run (the station is 0)"),
        (
            ["--scenario", "forest50-off", "--steps", "7000", "--faults", "station_off=4@6000"],
            "overlaps 'station_off=4@5000'",
        ),
    ],
)
def test_bad_forest_input_is_one_line_and_exit_2(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, err = run_cli(["--steps", "20", *argv, "--out", str(tmp_path / "out")], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and message in err, err
    assert not (tmp_path / "out").exists()


def test_more_robots_than_positions_are_spares_dealt_to_the_trees(tmp_path: Path) -> None:
    scenario = apply_overrides(load_scenario("forest25"), robots=30, steps=5)
    summary = run_inproc(scenario, tmp_path / "run", progress=False)
    assert summary["robots"] == 30
    scene = json.loads((tmp_path / "run" / "scene.json").read_text(encoding="utf-8"))
    assert scene["robot_ids"] == list(range(7, 37)) and scene["pattern_labels"] == 25  # the whole forest, no more


@pytest.mark.slow
def test_a_forest_of_100_forms_with_no_robot_left_looking_and_keeps_its_floor(tmp_path: Path) -> None:
    """forest100, seed 1: every robot finds a place. Robots drawn to a vacancy by notices once drove to and fro
    between relays for thousands of steps, and robots inside the forest sat still in its cancelled orbit field
    (formed never, min SoC 0.0 by step 12,000); now the pattern forms before step 1500, nobody is Free at the end,
    and the floor holds above the forest scenarios' lower threshold."""
    scenario = apply_overrides(load_scenario("forest100"), steps=1500)
    summary = run_inproc(scenario, tmp_path / "run", progress=False)
    assert summary["formed_step"] is not None and summary["depleted"] == 0
    min_soc = summary["min_soc"]
    assert min_soc is not None and min_soc > 0.6
    free: Counter[str] = Counter()  # robot -> steps Free (state 0) from step 500 on
    for row in (tmp_path / "run" / "trace.csv").read_text(encoding="utf-8").splitlines()[1:]:
        step, robot, _, _, _, state = row.split(",")[:6]
        if int(step) >= 500 and state == "0":
            free[robot] += 1
    assert max(free.values(), default=0) < 300  # nobody left looking for a label (a straggler was Free for 4,000)


def test_a_robot_that_took_a_far_tree_before_its_own_station_was_heard_takes_its_own() -> None:
    """Over Zenoh in real time each agent powers on at a phase of its own: the 7 robots around station 16 of
    forest100 took other trees before station 16's first beacon reached them, and tree 16 stayed empty for 3,000
    steps. Station 16 unheard for the first 3 steps does the same in process: now a robot that hears, in its first
    ticks, a station it did not hear when it took a tree, nearer than that tree, takes the station's tree."""
    scenario = apply_overrides(load_scenario("forest100"), steps=1000)
    late = dataclasses.replace(scenario, faults=(*scenario.faults, "partition=0-3:16"))
    summary = run_inproc(late, None, progress=False)
    tree16 = next(tree for tree in summary["trees"] if tree["station"] == 16)
    assert tree16["robots_serving"] == tree16["positions"] == 7 and tree16["formed_step"] is not None
    assert summary["formed_step"] is not None


@pytest.mark.slow
def test_a_tree_whose_station_came_back_fills_its_charging_spot_again(tmp_path: Path) -> None:
    """Chaos, forest25 #44 (seed 86417): station 0 off for 136 steps. Its charging spot's robot went to another
    tree and did not come back; the spot's successor, serving tree 0 again, never heard the spot held, so it saw no
    vacancy and no predecessor to exchange with, and ran down to SoC 0.10. Lost in place (agent/healing.py) frees it
    after ``predecessor_gone_timeout`` and, Free, it takes the empty spot."""
    faults = "burst=0.12:8@2385-2965,pause=22@3521-3749,station_off=0@3444-3580"
    scenario = dataclasses.replace(load_scenario("forest25"), seed=86417, steps=5000, faults=(faults,))
    summary = run_inproc(scenario, tmp_path, progress=False)
    min_soc = summary["min_soc"]
    assert summary["depleted"] == 0 and min_soc is not None and min_soc >= 0.5
    spot = str(resolve_forest("forest25").charging_label(0))
    held = [
        int(row["step"])
        for row in csv.DictReader((tmp_path / "trace.csv").open(encoding="utf-8"))
        if row["label"] == spot and row["state"] == "3" and int(row["step"]) > 3580
    ]
    assert held and held[0] <= 3580 + scenario.firmware.predecessor_gone_timeout + 300
