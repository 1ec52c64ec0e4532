"""A plug-in's own state names (its module's STATE_NAMES): in events.csv, scene.json and the Rerun view."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from base.errors import SwarmfwError
from deploy.config.scenario import apply_overrides, load_scenario, state_names
from deploy.experiment.records import read_scene
from deploy.processes import run
from tests.helpers.recordings import read_rrd, read_trace

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
GRADIENT = EXAMPLES / "gradient" / "gradient.toml"
NAMES = {0: "unreached", 1: "reached"}


def test_the_events_the_scene_and_the_view_say_the_plugins_names(tmp_path: Path) -> None:
    rrd, out, steps = tmp_path / "run.rrd", tmp_path / "out", 30
    argv = ["--scenario", str(GRADIENT), "--robots", "8", "--steps", str(steps), "--out", str(out), "--no-progress"]
    assert run.main([*argv, "--rerun", f"save:{rrd}"]) == 0

    with (out / "events.csv").open(encoding="utf-8") as file:
        transitions = [row["text"] for row in csv.DictReader(file) if row["kind"] == "transition"]
    assert transitions and all(" unreached -> reached, L" in text for text in transitions), transitions
    assert not any("Free" in text or "Asking" in text for text in transitions)
    assert {(robot, state, name) for robot, state, name in read_scene(out / "scene.json").state_names} == {
        (robot, state, name) for robot in range(1, 9) for state, name in NAMES.items()
    }

    static, temporal = read_rrd(rrd)
    legend = [
        entry["class_description"]["info"]["label"] for entry in static["/swarm"]["AnnotationContext:context"][0][0]
    ]
    assert legend[:2] == ["unreached", "reached"] and legend[3] == "Joined"  # a state it does not name keeps its own
    trace = read_trace(out / "trace.csv")
    last = temporal["/swarm/robots"]["Points2D:labels"][steps - 1]
    for index, robot in enumerate(range(1, 9)):
        state, label = trace[robot][steps - 1][4], trace[robot][steps - 1][5]
        assert last[index].startswith(f"R{robot} {NAMES[state]}" + ("" if label < 0 else f" L{label}"))
    logged = [text for texts in temporal["/events"]["TextLog:text"] for text in texts]
    assert all("Free" not in text for text in logged)


def test_a_group_of_the_papers_firmware_keeps_the_papers_names(tmp_path: Path) -> None:
    scenario = tmp_path / "mixed.toml"
    scenario.write_text(
        f'[run]\nrobots = 4\nsteps = 5\n[firmware]\nentry = "gradient:make"\npath = "{GRADIENT.parent}"\n'
        'forget_ticks = 10\nmax_hops = 12\n[[robots]]\nids = "3-4"\n[robots.firmware]\nlower_threshold_soc = 0.3\n',
        encoding="utf-8",
    )
    assert state_names(load_scenario(scenario)) == {1: NAMES, 2: NAMES}
    assert state_names(apply_overrides(load_scenario("c9"), steps=5)) == {}


@pytest.mark.parametrize(
    ("names", "message"),
    [
        ("['a', 'b']", "is a list, not a mapping of state to name"),
        ("{7: 'x'}", "state 7 is not an int in 0..6"),
        ("{0: ''}", "the name of state 0 must be 1..40 printable characters"),
        ("{0: 'two\\nlines'}", "the name of state 0 must be 1..40 printable characters"),
    ],
)
def test_bad_state_names_are_one_line(names: str, message: str, tmp_path: Path) -> None:
    module = f"named_{abs(hash(names))}"
    (tmp_path / f"{module}.py").write_text(
        "from base.hal import IDLE_OUTPUTS, TickInputs, TickOutputs\n"
        f"STATE_NAMES = {names}\n"
        "class Still:\n    def tick(self, inputs: TickInputs) -> TickOutputs:\n        return IDLE_OUTPUTS\n"
        "def make(robot_id, station, params):\n    return Still()\n",
        encoding="utf-8",
    )
    (tmp_path / "s.toml").write_text(f'[run]\nrobots = 2\nsteps = 3\n[firmware]\nentry = "{module}:make"\n', "utf-8")
    with pytest.raises(SwarmfwError, match=message) as failed:
        state_names(load_scenario(tmp_path / "s.toml"))
    assert "\n" not in str(failed.value)
