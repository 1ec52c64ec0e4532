"""Heterogeneous swarms: [[robots]] groups with their own firmware and body, checked, dumped, and applied."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from deploy import cli
from deploy.config.groups import parse_ids
from deploy.config.plugin import CheckedFirmware
from deploy.config.scenario import dump_scenario, firmware_for, load_scenario
from deploy.processes.run import run_inproc

DRIVER = """
from base.hal import TickOutputs, Telemetry

class Driver:
    def __init__(self, speed):
        self.speed = speed

    def tick(self, inputs):
        return TickOutputs(self.speed, self.speed, (b"hi",), False, Telemetry(0, -1))

def make(robot_id, station, params):
    return Driver(0.0 if station else float(params.get("speed", 20.0)))
"""


def scenario_file(tmp_path: Path, groups: str, module: str = "group_driver", speed: float = 20.0) -> Path:
    (tmp_path / f"{module}.py").write_text(textwrap.dedent(DRIVER), encoding="utf-8")
    path = tmp_path / f"{module}.toml"
    head = f'[run]\nrobots = 6\nsteps = 50\n[firmware]\nentry = "{module}:make"\nspeed = {speed}\n'
    path.write_text(head + textwrap.dedent(groups), encoding="utf-8")
    return path


GROUPS = """
[[robots]]
name = "fast"
ids = "1-2"
[robots.body]
max_wheel_speed_cm_s = 40.0
capacity_mah = 50.0
range_cm = 30.0

[[robots]]
name = "paper"
ids = "5,6"
[robots.firmware]
upper_threshold_soc = 0.9
"""


def test_ids_are_ranges_and_lists() -> None:
    assert parse_ids("1-3,7", "g") == (1, 2, 3, 7) and parse_ids("4", "g") == (4,)


def test_groups_load_dump_and_build_their_firmware(tmp_path: Path) -> None:
    scenario = load_scenario(scenario_file(tmp_path, GROUPS))
    assert [(g.name, g.ids) for g in scenario.groups] == [("fast", (1, 2)), ("paper", (5, 6))]
    (tmp_path / "copy.toml").write_text(dump_scenario(scenario), encoding="utf-8")
    assert load_scenario(tmp_path / "copy.toml") == scenario
    from agent.firmware import Firmware

    fast, plain, paper = firmware_for(scenario, 1), firmware_for(scenario, 3), firmware_for(scenario, 5)
    assert isinstance(fast, CheckedFirmware) and fast.max_speed_cm_s == 40.0
    assert isinstance(plain, CheckedFirmware) and plain.max_speed_cm_s == 25.0
    assert isinstance(paper, Firmware)


def test_each_group_has_its_body(tmp_path: Path) -> None:
    summary = run_inproc(load_scenario(scenario_file(tmp_path, GROUPS, speed=40.0)), tmp_path / "out", progress=False)
    assert summary["groups"] == {"fast": [1, 2], "paper": [5, 6]}
    assert summary["firmware"] == "group_driver:make" and summary["pattern_firmware"] is False
    # 40 cm/s is within the fast group's top speed, not the others' (25 cm/s): robots 3 and 4 idle every tick
    assert summary["firmware_rejected"] == {"too_fast": 2 * 50}
    rows = (tmp_path / "out" / "trace.csv").read_text().splitlines()[1:]
    last = {int(r.split(",")[1]): r.split(",") for r in rows if r.startswith("49,")}
    first = {int(r.split(",")[1]): r.split(",") for r in rows if r.startswith("0,")}

    def moved(robot: int) -> float:
        return float(last[robot][2]) - float(first[robot][2]) + float(last[robot][3]) - float(first[robot][3])

    soc = {robot: float(last[robot][7]) for robot in last}
    assert soc[1] < soc[3] and soc[2] < soc[4]  # a quarter of the capacity: it drains four times as fast
    assert abs(moved(1)) > 100 and moved(3) == 0
    assert summary["radio"]["delivered"] < 50 * 7 * 6  # robots 1 and 2 reach only 30 cm


def test_a_group_radio_range_is_how_far_its_frames_go(tmp_path: Path) -> None:
    near = scenario_file(tmp_path, '[[robots]]\nids = "1-6"\n[robots.body]\nrange_cm = 1.0\n', "group_near")
    far = run_inproc(load_scenario(scenario_file(tmp_path, "", "group_far")), tmp_path / "far", progress=False)
    summary = run_inproc(load_scenario(near), tmp_path / "near", progress=False)
    assert summary["groups"] == {"group1": [1, 2, 3, 4, 5, 6]}
    assert summary["swarm"]["frames_heard"] < far["swarm"]["frames_heard"] / 4  # only the station's frames reach
    assert summary["swarm"]["frames_sent"] == far["swarm"]["frames_sent"]


@pytest.mark.parametrize(
    ("groups", "message"),
    [
        ('[[robots]]\nids = "1-3"\n[[robots]]\nids = "3-4"\n', "robot 3 is in group 'group1' too"),
        ('[[robots]]\nids = "5-9"\n', "robot 7 is not in the run"),
        ('[[robots]]\nids = "0"\n', "robot 0 is not in the run"),
        ('[[robots]]\nids = "4-2"\n', "ends before it starts"),
        ('[[robots]]\nids = "a"\n', "expected ids and ranges"),
        ('[[robots]]\nname = "x"\n', "needs ids"),
        ('[[robots]]\nids = "1"\ncolour = "red"\n', "unknown key 'colour'"),
        ('[[robots]]\nids = "1"\n[robots.body]\nwheel_base_cm = 3.0\n', "unknown key 'wheel_base_cm'"),
        ('[[robots]]\nids = "1"\n[robots.body]\ncapacity_mah = -1.0\n', "capacity_mah = -1.0"),
        ('[[robots]]\nids = "1"\n[robots.firmware]\nentry = "nope_xyz:make"\n', "no module 'nope_xyz'"),
        ('[[robots]]\nname = "a"\nids = "1"\n[[robots]]\nname = "a"\nids = "2"\n', "two groups have this name"),
    ],
)
def test_bad_groups_are_one_line(groups: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = scenario_file(tmp_path, groups)
    code = cli.main(["run", "--no-progress", "--scenario", str(path), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and message in err, err
