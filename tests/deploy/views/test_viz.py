"""The Rerun view of a run: sink specs, and recordings read back (saved to .rrd, or streamed to a receiver)."""

from __future__ import annotations

import dataclasses
import math
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from agent.fsm import NO_LABEL, STATE_NAMES, State
from base.errors import SwarmfwError
from base.hal import Controller, Telemetry, TickInputs, TickOutputs
from deploy import cli
from deploy.config.scenario import Scenario, default_scenario, scenario_tree
from deploy.experiment.experiment import Experiment
from deploy.processes import run
from deploy.views.viz import (
    DEPLETED_CLASS,
    HEADING_LENGTH,
    OFF_CLASS,
    PAUSED_CLASS,
    SILENT_CLASS,
    Viz,
    VizSpec,
    event_line,
    parse_spec,
    robot_class,
    target_trees,
    tree_color,
)
from protocol.telemetry import SceneRecord, StepRecord, Target
from tests.helpers.recordings import read_rrd, read_trace
from tests.helpers.stand_ins import Circler


def mono(column: list[Any]) -> list[Any]:
    """The values of a one-instance component, row by row (every cell is a batch of one)."""
    assert all(len(cell) == 1 for cell in column)
    return [cell[0] for cell in column]


def small(steps: int, robots: int = 3) -> Scenario:
    return dataclasses.replace(default_scenario("d"), steps=steps, robots=robots)


def circlers(robot_id: int, station: bool) -> Controller:
    return Circler(robot_id)


class Script:
    """Reports the telemetry of a schedule: ``{tick: (state, label)}``, holding each until the next."""

    def __init__(self, schedule: dict[int, tuple[State, int]]) -> None:
        self.schedule = schedule
        self.telemetry = Telemetry(int(State.FREE), NO_LABEL)

    def tick(self, inputs: TickInputs) -> TickOutputs:
        if inputs.tick in self.schedule:
            state, label = self.schedule[inputs.tick]
            self.telemetry = Telemetry(int(state), label)
        return TickOutputs(0.0, 0.0, (), False, self.telemetry)


# --- specs ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ("save:run.rrd", VizSpec("save", "run.rrd")),
        ("save:out/c9/run.rrd", VizSpec("save", "out/c9/run.rrd")),
        ("spawn", VizSpec("spawn")),
        ("connect", VizSpec("connect", "rerun+http://127.0.0.1:9876/proxy")),
        ("connect:9877", VizSpec("connect", "rerun+http://127.0.0.1:9877/proxy")),
        ("connect:10.0.0.7:9000", VizSpec("connect", "rerun+http://10.0.0.7:9000/proxy")),
        ("connect:rerun+http://viewer:9876/proxy", VizSpec("connect", "rerun+http://viewer:9876/proxy")),
    ],
)
def test_good_specs(spec: str, expected: VizSpec) -> None:
    assert parse_spec(spec) == expected


@pytest.mark.parametrize(
    "spec",
    [
        "",
        "show",
        "save",
        "save:",
        "save:.rrd",
        "save:run.txt",
        "spawn:9876",
        "connect:host:port",
        "connect:70000",
        "connect:http://viewer:9876/proxy",
        "connect:rerun+http://viewer:9876",
        "rerun+http://viewer:9876/proxy",
    ],
)
def test_a_bad_spec_is_one_line_and_runs_nothing(spec: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    code = cli.main(["run", "--pattern", "d", "--steps", "5", "--out", str(out), "--no-progress", "--rerun", spec])
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("swarmfw run: error: --rerun") and err.count("\n") == 1
    assert not out.exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["--rerun", "save:x.rrd", "--rerun-every", "0"],
        ["--rerun", "save:x.rrd", "--rerun-every", "-3", "--transport", "zenoh"],
    ],
)
def test_other_bad_rerun_flags_are_user_errors(argv: list[str], tmp_path: Path) -> None:
    with pytest.raises(SwarmfwError) as caught:
        run.main(["--steps", "5", "--out", str(tmp_path / "out"), "--no-progress", *argv])
    assert "\n" not in str(caught.value)
    assert not (tmp_path / "x.rrd").exists()


def test_a_recording_that_cannot_be_written_is_a_user_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    argv = ["run", "--pattern", "d", "--steps", "5", "--out", str(tmp_path / "out"), "--no-progress"]
    assert cli.main([*argv, "--rerun", f"save:{blocker}/run.rrd"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("swarmfw run: error: rerun save") and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_without_rerun_a_run_never_imports_it() -> None:
    probe = (
        "import dataclasses, sys\n"
        "from deploy.processes import run\n"
        "from deploy.config.scenario import default_scenario\n"
        "run.run_inproc(dataclasses.replace(default_scenario('d'), steps=3, robots=2), None, False)\n"
        "print(sorted(name for name in sys.modules if name.split('.')[0] == 'rerun'))\n"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=120)
    assert done.stdout.strip() == "[]"


# --- a saved run, read back -----------------------------------------------------------------------------------


def test_a_saved_run_holds_the_scene_every_step_and_every_transition(tmp_path: Path) -> None:
    rrd, out, steps = tmp_path / "run.rrd", tmp_path / "out", 60
    argv = ["--pattern", "d", "--robots", "3", "--steps", str(steps), "--out", str(out), "--no-progress"]
    assert run.main([*argv, "--rerun", f"save:{rrd}"]) == 0
    static, temporal = read_rrd(rrd)
    trace = read_trace(out / "trace.csv")
    tree = scenario_tree(small(steps))

    # the static scene: colours per state, the y-flip, the station, every target and every tree edge
    context = static["/swarm"]["AnnotationContext:context"][0][0]
    assert [entry["class_id"] for entry in context] == [
        *range(len(State)),
        DEPLETED_CLASS,
        OFF_CLASS,
        PAUSED_CLASS,
        SILENT_CLASS,
    ]
    assert [entry["class_description"]["info"]["label"] for entry in context][:7] == list(STATE_NAMES.values())
    assert static["/swarm"]["Transform3D:scale"] == [[[1.0, -1.0, 1.0]]]
    assert static["/swarm/station"]["Points2D:positions"] == [[[0.0, 0.0]]]
    labels = range(1, tree.n_labels + 1)
    assert static["/swarm/target_labels"]["Points2D:labels"] == [[f"L{label}" for label in labels]]
    for got, label in zip(static["/swarm/targets"]["Points2D:positions"][0], labels, strict=True):
        assert got == pytest.approx(tree.position_cm(label), abs=1e-3)
    for strip, label in zip(static["/swarm/tree"]["LineStrips2D:strips"][0], labels, strict=True):
        start, end = strip
        assert start == pytest.approx(tree.position_cm(tree.pred(label)), abs=1e-3)
        assert end == pytest.approx(tree.position_cm(label), abs=1e-3)

    # the robots: one row a step on both timelines, three robots a row, as in the trace
    robots = temporal["/swarm/robots"]
    assert robots["step"] == list(range(steps))
    assert [t.total_seconds() for t in robots["sim_time"]] == pytest.approx([0.1 * k for k in range(steps)])
    for k in range(steps):
        assert len(robots["Points2D:positions"][k]) == 3
        for index, robot_id in enumerate((1, 2, 3)):
            step, x_cm, y_cm, heading_rad, state, label, soc = trace[robot_id][k]
            assert step == k
            assert robots["Points2D:positions"][k][index] == pytest.approx([x_cm, y_cm], abs=0.06)
            assert robots["Points2D:class_ids"][k][index] == state
            held = "" if label == NO_LABEL else f" L{label}"
            assert robots["Points2D:labels"][k][index] == f"R{robot_id} {STATE_NAMES[State(state)]}{held} {soc:.0%}"
            start = temporal["/swarm/headings"]["Arrows2D:origins"][k][index]
            vector = temporal["/swarm/headings"]["Arrows2D:vectors"][k][index]
            assert start == pytest.approx([x_cm, y_cm], abs=0.06)
            assert math.hypot(*vector) == pytest.approx(HEADING_LENGTH * 8.5, abs=1e-3)
            drawn_rad = math.atan2(vector[1], vector[0])
            assert math.remainder(drawn_rad - heading_rad, math.tau) == pytest.approx(0.0, abs=2e-3)
    assert temporal["/swarm/headings"]["step"] == list(range(steps))

    # the scalars: every robot's gauge (one series each) and the two pattern metrics, every step
    gauges = temporal["/soc"]
    assert gauges["step"] == list(range(steps))
    assert static["/soc"]["SeriesLines:names"] == [["R1", "R2", "R3"]]
    for index, robot_id in enumerate((1, 2, 3)):
        values = [row[index] for row in gauges["Scalars:scalars"]]
        assert all(0.0 <= value <= 1.0 for value in values)
        assert values == pytest.approx([row[6] for row in trace[robot_id]], abs=1e-5)
    assert temporal["/metrics"]["step"] == list(range(steps))
    in_place, network = zip(*temporal["/metrics"]["Scalars:scalars"], strict=True)
    assert static["/metrics"]["SeriesLines:names"] == [["robots at their position", "all labels occupied"]]
    assert all(0.0 <= value <= 1.0 for value in in_place) and set(network) <= {0.0, 1.0}

    # the events: exactly the transitions the trace shows, at their steps (every robot starts Free)
    expected = []
    for robot_id, rows in sorted(trace.items()):
        previous = int(State.FREE)
        for step, _, _, _, state, label, _ in rows:
            if state != previous:
                where = "no label" if label == NO_LABEL else f"L{label}"
                text = f"R{robot_id} {STATE_NAMES[State(previous)]} -> {STATE_NAMES[State(state)]}, {where}"
                expected.append((step, event_line(step, text)))
                previous = state
    events = temporal["/events"]
    got = sorted(zip(events["step"], mono(events["TextLog:text"]), strict=True))
    assert got == sorted(expected)
    assert any(" Free -> Asking" in text for _, text in got)  # the robots leave Free within 60 steps
    assert set(mono(events["TextLog:level"])) == {"INFO"}


def test_every_nth_step_is_drawn_but_no_event_is_lost(tmp_path: Path) -> None:
    rrd = tmp_path / "sparse.rrd"
    scripts = {1: Script({3: (State.ASKING, 4), 5: (State.JOINING, 4)}), 2: Script({11: (State.ASKING, 2)})}

    def controllers(robot_id: int, station: bool) -> Controller:
        return scripts.get(robot_id) or Script({})

    run.run_inproc(small(30, robots=2), None, False, controllers, rerun=f"save:{rrd}", rerun_every=7)
    _, temporal = read_rrd(rrd)
    drawn = [0, 7, 14, 21, 28]
    assert temporal["/swarm/robots"]["step"] == drawn
    assert temporal["/soc"]["step"] == drawn
    assert temporal["/swarm/robots"]["Points2D:class_ids"][1:3] == [[int(State.JOINING), 0], [int(State.JOINING), 1]]
    assert temporal["/swarm/robots"]["Points2D:labels"][2][1].startswith("R2 Asking L2 ")
    assert list(zip(temporal["/events"]["step"], mono(temporal["/events"]["TextLog:text"]), strict=True)) == [
        (3, event_line(3, "R1 Free -> Asking, L4")),
        (5, event_line(5, "R1 Asking -> Joining, L4")),
        (11, event_line(11, "R2 Free -> Asking, L2")),
    ]


def test_a_robot_that_runs_empty_is_drawn_depleted_and_logged(tmp_path: Path) -> None:
    scenario = small(8, robots=2)
    scenario = dataclasses.replace(scenario, world=dataclasses.replace(scenario.world, capacity_mah=0.02))
    rrd = tmp_path / "empty.rrd"
    viz = Viz(f"save:{rrd}")
    exp = Experiment(scenario, None, viz)
    for _ in range(scenario.steps):
        exp.sense()
        exp.advance({})
    assert exp.metrics.depleted == 2
    exp.finish(1.0)
    _, temporal = read_rrd(rrd)
    classes = temporal["/swarm/robots"]["Points2D:class_ids"]
    assert classes[0] == [int(State.FREE)] * 2 and classes[-1] == [DEPLETED_CLASS] * 2
    assert temporal["/swarm/robots"]["Points2D:labels"][-1] == ["R1 Depleted 0%", "R2 Depleted 0%"]
    events = temporal["/events"]
    assert sorted(text.split(maxsplit=1)[1] for text in mono(events["TextLog:text"])) == [
        "R1 depleted: its battery ran empty",
        "R2 depleted: its battery ran empty",
    ]
    assert set(mono(events["TextLog:level"])) == {"WARN"}
    assert viz.steps_logged == scenario.steps


def test_the_pattern_forming_is_an_event(tmp_path: Path) -> None:
    rrd = tmp_path / "formed.rrd"
    exp = Experiment(small(3, robots=1), None, Viz(f"save:{rrd}"))
    exp.world.place(1, 0.0, 0.0, 0.0)  # label 1 sits on the station
    joined = Script({0: (State.JOINED, 1)})
    for _ in range(3):
        exp.advance({1: joined.tick(exp.sense()[1])})
    assert exp.metrics.formed_step == 0
    exp.finish(1.0)
    events = read_rrd(rrd)[1]["/events"]
    assert list(zip(events["step"], mono(events["TextLog:text"]), strict=True)) == [
        (0, event_line(0, "R1 Free -> Joined, L1")),
        (0, event_line(0, "pattern formed: every pattern label is in place")),
    ]
    assert [in_place for in_place, _ in read_rrd(rrd)[1]["/metrics"]["Scalars:scalars"]] == [1.0, 1.0, 1.0]


# --- a run streamed to a viewer -------------------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
        return port


def test_connect_streams_the_run_to_a_listening_viewer(tmp_path: Path) -> None:
    """The bundled rerun binary as a headless viewer that saves what it gets; the run connects to it."""
    import importlib.util

    found = importlib.util.find_spec("rerun_cli")
    binary = None if found is None or found.origin is None else Path(found.origin).with_name("rerun")
    if binary is None or not binary.exists():
        pytest.skip("no bundled rerun binary")
    received, port, steps = tmp_path / "received.rrd", _free_port(), 25
    viewer = subprocess.Popen(
        [str(binary), "--bind", "127.0.0.1", "--port", str(port), "--save", str(received)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        run.run_inproc(small(steps), None, False, circlers, rerun=f"connect:127.0.0.1:{port}")
        deadline = time.monotonic() + 60.0
        rows: list[Any] = []
        while time.monotonic() < deadline:
            try:
                rows = read_rrd(received)[1]["/swarm/robots"]["step"] if received.exists() else []
            except Exception:  # the viewer is still writing the file
                rows = []
            if len(rows) == steps:
                break
            time.sleep(0.2)
    finally:
        viewer.terminate()
        try:
            viewer.wait(timeout=10)
        except subprocess.TimeoutExpired:
            viewer.kill()
            viewer.wait()
    assert rows == list(range(steps))


# --- faults and exchanges, drawn from records ------------------------------------------------------------------


def test_an_exchange_in_flight_is_a_line_between_the_two_partners_and_ends_with_it(tmp_path: Path) -> None:
    """Label 2 hangs on label 1: R1 (GoDown, announcing label 2, the one it gave up) and R2 (GoUp, holding label
    1, its predecessor) are one exchange; R3 going up to label 3, which no GoDown robot gave up, gets no line."""
    scene = SceneRecord(
        "exchange", 3, 0.1, 8.5, 8.0, 10.0, 30.0, 3, (1, 2, 3),
        (Target(1, 0, 0.0, 0.0), Target(2, 1, 50.0, 0.0), Target(3, 1, -50.0, 0.0)),
    )  # fmt: skip

    def record(step: int, states: tuple[int, int, int], labels: tuple[int, int, int]) -> StepRecord:
        xs, ys = (10.0, 40.0, -60.0), (5.0, 0.0, 0.0)
        return StepRecord(step, (1, 2, 3), xs, ys, (0.0,) * 3, states, labels, (0.9,) * 3, (True,) * 3, (), (), 0.0,
                          False, ())  # fmt: skip

    rrd = tmp_path / "exchange.rrd"
    viz = Viz(f"save:{rrd}")
    viz.start(scene)
    going = (int(State.GO_DOWN), int(State.GO_UP), int(State.GO_UP))
    viz.log(record(0, going, (2, 1, 3)))
    viz.log(record(1, (int(State.JOINING), int(State.JOINED), int(State.GO_UP)), (2, 1, 3)))
    viz.close()
    exchanges = read_rrd(rrd)[1]["/swarm/exchanges"]
    assert exchanges["step"] == [0, 1]
    assert exchanges["LineStrips2D:strips"][0] == [[[10.0, 5.0], [40.0, 0.0]]]
    assert exchanges["LineStrips2D:strips"][1] == []  # done: the line goes


def test_walls_are_one_static_line_strip_each_side_and_absent_without_walls(tmp_path: Path) -> None:
    sides = ((100.0, -50.0, 100.0, 50.0), (-20.0, 0.0, -20.0, 30.0))
    scene = SceneRecord("walls", 1, 0.1, 8.5, 8.0, 10.0, 30.0, 1, (1,), (Target(1, 0, 0.0, 0.0),), walls=sides)
    for name, drawn in (("walled", scene), ("open", scene._replace(walls=()))):
        rrd = tmp_path / f"{name}.rrd"
        viz = Viz(f"save:{rrd}")
        viz.start(drawn)
        viz.close()
        static = read_rrd(rrd)[0]
        if drawn.walls:
            strips = [[[100.0, -50.0], [100.0, 50.0]], [[-20.0, 0.0], [-20.0, 30.0]]]
            assert static["/swarm/walls"]["LineStrips2D:strips"] == [strips]  # one row, logged once
        else:
            assert "/swarm/walls" not in static


@pytest.mark.parametrize(
    ("state", "alive", "paused", "silent", "drawn"),
    [
        (int(State.JOINED), True, False, False, int(State.JOINED)),
        (int(State.JOINED), True, True, False, PAUSED_CLASS),
        (int(State.JOINED), True, True, True, SILENT_CLASS),  # paused past its lease: the world hears nothing
        (int(State.FREE), True, False, True, SILENT_CLASS),
        (-1, False, False, False, OFF_CLASS),  # gone, killed
        (int(State.JOINED), False, False, False, DEPLETED_CLASS),
    ],
)
def test_each_robot_state_has_its_own_class(state: int, alive: bool, paused: bool, silent: bool, drawn: int) -> None:
    assert robot_class(state, alive, paused, silent) == drawn


# --- a forest ---------------------------------------------------------------------------------------------------


def test_a_forest_draws_every_station_and_each_tree_and_its_robots_in_the_trees_colour(tmp_path: Path) -> None:
    """Two stations: 0 at the origin, 1 at (300, 0). Tree 0 is labels 2 (its charging spot) and 4; tree 1 is labels
    3 and 5 (three robots: the pattern is labels 2..4, label 5 is spare). R2 serves tree 0 (label 4), R3 tree 1
    (label 3), R4 is Free and serves none; a dead robot gets no ring."""
    scene = SceneRecord(
        "forest", 2, 0.1, 8.5, 8.0, 10.0, 30.0, 3, (2, 3, 4),
        (Target(2, 0, 0.0, 0.0), Target(3, 1, 300.0, 0.0), Target(4, 2, 0.0, 100.0), Target(5, 3, 300.0, 100.0)),
        stations=((0.0, 0.0), (300.0, 0.0)),
    )  # fmt: skip
    joined, free = int(State.JOINED), int(State.FREE)

    def record(step: int, alive: tuple[bool, bool, bool]) -> StepRecord:
        xs, ys = (0.0, 300.0, 150.0), (100.0, 0.0, 50.0)
        return StepRecord(step, (2, 3, 4), xs, ys, (0.0,) * 3, (joined, joined, free), (4, 3, NO_LABEL), (0.9,) * 3,
                          alive, (), (), 0.0, False, ())  # fmt: skip

    rrd = tmp_path / "forest.rrd"
    viz = Viz(f"save:{rrd}")
    viz.start(scene)
    viz.log(record(0, (True, True, True)))
    viz.log(record(1, (True, False, True)))
    viz.close()
    static, temporal = read_rrd(rrd)
    assert target_trees(scene) == {2: 0, 3: 1, 4: 0, 5: 1}
    green, blue = tree_color(0), tree_color(1)
    assert green != blue
    assert static["/swarm/station"]["Points2D:positions"] == [[[0.0, 0.0], [300.0, 0.0]]]
    assert static["/swarm/station_label"]["Points2D:labels"] == [["station 0", "station 1"]]
    assert static["/swarm/station_label"]["Points2D:colors"] == [[rgba(green), rgba(blue)]]
    assert static["/swarm/target_labels"]["Points2D:colors"] == [[rgba(green), rgba(blue), rgba(green), 0x969696FF]]
    spare = 0x96969632  # label 5 is beyond the three robots: drawn grey
    assert static["/swarm/targets"]["Points2D:colors"] == [[rgba(green, 90), rgba(blue, 90), rgba(green, 90), spare]]
    assert static["/swarm/target_rings"]["LineStrips2D:colors"] == [[rgba(green), rgba(blue), rgba(green)]]
    strips = static["/swarm/tree"]["LineStrips2D:strips"][0]
    assert strips == [[[0.0, 0.0], [0.0, 0.0]], [[300.0, 0.0], [300.0, 0.0]], [[0.0, 0.0], [0.0, 100.0]],
                      [[300.0, 0.0], [300.0, 100.0]]]  # fmt: skip
    assert static["/swarm/tree"]["LineStrips2D:colors"] == [[rgba(green), rgba(blue), rgba(green), rgba(blue)]]
    serving = temporal["/swarm/serving"]
    assert serving["step"] == [0, 1]
    assert serving["LineStrips2D:colors"] == [[rgba(green), rgba(blue)], [rgba(green)]]
    rings = serving["LineStrips2D:strips"]  # a closed ring's points but the last, averaged: its centre's x
    centres = [[sum(point[0] for point in ring[:-1]) / (len(ring) - 1) for ring in row] for row in rings]
    assert centres == [pytest.approx([0.0, 300.0], abs=1e-3), pytest.approx([0.0], abs=1e-3)]


def test_a_pattern_of_one_station_has_no_serving_rings(tmp_path: Path) -> None:
    scene = SceneRecord("one", 1, 0.1, 8.5, 8.0, 10.0, 30.0, 1, (1,), (Target(1, 0, 0.0, 0.0),))
    rrd = tmp_path / "one.rrd"
    viz = Viz(f"save:{rrd}")
    viz.start(scene)
    viz.log(StepRecord(0, (1,), (0.0,), (0.0,), (0.0,), (int(State.JOINED),), (1,), (0.9,), (True,), (), (), 1.0,
                       True, ()))  # fmt: skip
    viz.close()
    static, temporal = read_rrd(rrd)
    assert "/swarm/serving" not in static and "/swarm/serving" not in temporal
    assert static["/swarm/station_label"]["Points2D:labels"] == [["station"]]


def rgba(color: tuple[int, int, int], alpha: int = 255) -> int:
    """A colour as Rerun stores it: 0xRRGGBBAA."""
    red, green, blue = color
    return (red << 24) | (green << 16) | (blue << 8) | alpha
