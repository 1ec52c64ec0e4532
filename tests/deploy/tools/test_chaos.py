"""``swarmfw chaos``: the schedules it draws are valid and seeded, its checks catch what breaks, a small batch runs,
resumes, and every violation's command reproduces the run; bad options are one line with exit status 2."""

from __future__ import annotations

import json
import random
import shlex
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deploy import cli
from deploy.config.faults import FaultPlan, Partition, RobotEvent, StationOff, parse_faults
from deploy.experiment.summary import ExperimentSummary
from deploy.tools.chaos import RESULTS_FILE, Limits, Nemesis, check, draw_schedule, quiet_step, removed_for_good

SMALL = """
[run]
pattern = "c"
robots = 3
steps = 1200
"""


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 12), st.integers(0, 2))
def test_every_drawn_schedule_is_valid_inside_its_window_and_removes_at_most_the_limit(
    seed: int, robots: int, removed: int
) -> None:
    nemesis = Nemesis(faults=(2, 5), window=(1500, 5000), removed=min(removed, robots - 1))
    plan = draw_schedule(random.Random(seed), robots, 8000, nemesis)
    assert parse_faults(plan.to_specs(), robots, 8000) == plan  # valid, and the grammar spells it
    assert 1 <= len(plan.faults) <= 5
    for fault in plan.faults:
        assert fault.start >= 1500 and (fault.end is None or fault.end <= 5000)
    assert len(removed_for_good(plan.faults)) <= nemesis.removed
    assert draw_schedule(random.Random(seed), robots, 8000, nemesis) == plan  # seeded


def test_the_kinds_asked_for_are_the_kinds_drawn() -> None:
    nemesis = Nemesis(kinds=("pause", "partition"))
    for seed in range(20):
        plan = draw_schedule(random.Random(seed), 9, 8000, nemesis)
        assert {fault.name for fault in plan.faults} <= {"pause", "partition"}


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000))
def test_in_a_forest_robot_faults_hit_robots_and_chargers_go_off_for_a_while(seed: int) -> None:
    """7 stations (agents 0..6), 25 robots (7..31): robot events hit the robots, partitions any agent, and a station's
    charger goes off and comes back inside the window."""
    nemesis = Nemesis(faults=(3, 5), window=(1500, 5000))
    plan = draw_schedule(random.Random(seed), 25, 8000, nemesis, stations=7)
    assert parse_faults(plan.to_specs(), 25, 8000, stations=7) == plan
    for fault in plan.faults:
        if isinstance(fault, RobotEvent):
            assert 7 <= fault.robot <= 31
        elif isinstance(fault, Partition):
            assert fault.robots <= set(range(32))
        elif isinstance(fault, StationOff):
            assert 0 <= fault.station < 7 and fault.end is not None and fault.end <= 5000


def test_only_a_forest_switches_a_charger_off() -> None:
    kinds = Nemesis(kinds=("station_off", "pause"))
    forest = [draw_schedule(random.Random(seed), 25, 8000, kinds, stations=7) for seed in range(10)]
    assert any(isinstance(fault, StationOff) for plan in forest for fault in plan.faults)
    one = [draw_schedule(random.Random(seed), 9, 8000, kinds) for seed in range(10)]
    assert all(fault.name == "pause" for plan in one for fault in plan.faults)


def test_a_forest_run_must_bring_back_its_robots_not_its_stations() -> None:
    forest = SUMMARY | {"robots": 2, "trees": [{}, {}, {}], "faults": {"robots": {}}}
    assert check(forest, WATCH | {"first_joined": {"3": 600, "4": 610}}, None, Limits()) == []
    assert check(forest, WATCH | {"first_joined": {"1": 600, "2": 610, "3": 620}}, None, Limits()) == [
        "Joined again: robot(s) 4 never after step 500"
    ]


def test_removed_for_good_and_the_quiet_step() -> None:
    kill, restart, dead = RobotEvent("kill", 3, 100), RobotEvent("restart", 3, 200), RobotEvent("dead", 4, 300)
    assert removed_for_good([kill]) == {3}
    assert removed_for_good([kill, restart, dead]) == {4}
    assert quiet_step(parse_faults(["kill=3@100,pause=2@50-400"], 9, 1000)) == 400
    assert quiet_step(FaultPlan()) == 0


SUMMARY: dict[str, Any] = json.loads(
    json.dumps(
        {
            **dict.fromkeys(sorted(ExperimentSummary.__required_keys__)),  # every key a summary must have
            "robots": 3,
            "depleted": 0,
            "min_soc": 0.5,
            "trajectory_sha256": "ab",
            "faults": {"robots": {"killed": {"3": [500]}, "restarted": {}, "dead": {}}},
        }
    )
)
WATCH: dict[str, Any] = {"quiet_step": 500, "healed_step": 700, "first_joined": {"1": 600, "2": 610}}


def test_a_run_that_holds_everything_breaks_nothing() -> None:
    assert check(SUMMARY, WATCH, None, Limits()) == []  # robot 3 was killed for good: it need not come back


@pytest.mark.parametrize(
    ("summary", "watch", "broken"),
    [
        ({"depleted": 1}, {}, "0 depleted: 1"),
        ({"min_soc": 0.1}, {}, "min SoC >= 0.25: 0.1"),
        ({"faults": {"robots": {}}}, {}, "Joined again: robot(s) 3 never after step 500"),
        ({}, {"healed_step": 2500}, "healed within 1500 steps: after 2000 steps"),
        ({}, {"healed_step": None}, "healed within 1500 steps: never"),
        ({}, {"twin_trajectory_sha256": "cd"}, "same trajectory in process: differs"),
    ],
)
def test_each_invariant_is_checked(summary: dict[str, Any], watch: dict[str, Any], broken: str) -> None:
    assert check(SUMMARY | summary, WATCH | watch, None, Limits()) == [broken]


def test_a_missing_summary_key_or_a_failed_run_breaks_the_run() -> None:
    incomplete = {k: v for k, v in SUMMARY.items() if k != "trajectory_sha256"}
    assert check(incomplete, WATCH, None, Limits()) == ["summary complete: no trajectory_sha256"]
    assert check(None, None, "ValueError: boom", Limits()) == ["ran: ValueError: boom"]


def chaos(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = cli.main(["chaos", "--no-progress", *argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_a_small_batch_passes_resumes_and_every_violation_reproduces(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario = tmp_path / "small.toml"
    scenario.write_text(SMALL, encoding="utf-8")
    out = tmp_path / "chaos"
    batch = [
        "--scenario",
        str(scenario),
        "--schedules",
        "3",
        "--window",
        "300-700",
        "--heal-within",
        "500",
        "--removed",
        "1",
    ]
    code, stdout, _ = chaos([*batch, "--jobs", "1", "--out", str(out)], capsys)
    assert code == 0, stdout
    assert "3 runs, 0 finished before, 3 to run" in stdout and "3 runs, 0 broke an invariant" in stdout
    results = json.loads((out / RESULTS_FILE).read_text(encoding="utf-8"))
    assert [r["broken"] for r in results] == [[], [], []]
    assert all(r["faults"] != "none" for r in results)

    code, stdout, _ = chaos([*batch, "--jobs", "1", "--out", str(out), "--min-soc", "0.99"], capsys)
    assert code == 1
    assert "3 runs, 3 finished before, 0 to run" in stdout  # resumed: nothing ran again
    assert "| min SoC >= 0.99 | 3 |" in stdout
    first = json.loads((out / RESULTS_FILE).read_text(encoding="utf-8"))[0]
    assert first["command"] in stdout
    words = shlex.split(first["command"])
    assert words[:2] == ["swarmfw", "run"]
    assert cli.main([*words[1:], "--out", str(tmp_path / "again"), "--no-progress"]) == 0
    again = json.loads((tmp_path / "again" / "summary.json").read_text(encoding="utf-8"))
    ran = json.loads((Path(first["run_dir"]) / "summary.json").read_text(encoding="utf-8"))
    assert again["trajectory_sha256"] == ran["trajectory_sha256"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--kinds", "kill,meteor"], "--kinds 'kill,meteor': expected some of"),
        (["--window", "500-400"], "--window '500-400': expected 0 <= MIN <= MAX"),
        (["--window", "100-9000"], "--window 100-9000: needs 200 steps or more within the 8000"),
        (["--window", "1500-7000"], "--window 1500-7000: a run of 8000 steps leaves 1000 after the last fault"),
        (["--faults", "two"], "--faults 'two': expected MIN-MAX"),
        (["--schedules", "0"], "--schedules 0: must be at least 1"),
        (["--removed", "9"], "--removed 9: between 0 and 8 robots"),
        (["--scenario", "nowhere.toml"], "nowhere.toml"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = chaos([*argv, "--out", str(tmp_path)], capsys)
    assert code == 2
    assert err.count("\n") == 1 and message in err and "Traceback" not in err


@pytest.mark.slow
def test_a_forest_batch_hits_robots_switches_chargers_off_and_heals(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "chaos"
    batch = ["--scenario", "forest25", "--schedules", "3", "--steps", "3000", "--window", "800-1800"]
    batch += ["--heal-within", "1000", "--kinds", "station_off,kill,pause,partition", "--jobs", "1"]
    code, stdout, _ = chaos([*batch, "--out", str(out)], capsys)
    assert code == 0, stdout
    results = json.loads((out / RESULTS_FILE).read_text(encoding="utf-8"))
    assert [r["broken"] for r in results] == [[], [], []]
    plans = [parse_faults([r["faults"]], 25, 3000, stations=7).faults for r in results]
    assert any(isinstance(fault, StationOff) for plan in plans for fault in plan)
    assert all(7 <= fault.robot <= 31 for plan in plans for fault in plan if isinstance(fault, RobotEvent))
    assert all(r["healed_after"] is not None and r["healed_after"] <= 1000 for r in results)
