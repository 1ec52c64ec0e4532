"""Whole runs over Zenoh on loopback: one world process and one process per agent, started by the launcher."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from deploy.config.scenario import apply_overrides, default_scenario
from deploy.processes.launcher import run_zenoh
from deploy.processes.run import run_inproc
from tests.helpers.processes import pid_running

pytestmark = pytest.mark.system


def test_lockstep_over_zenoh_reproduces_the_inproc_run_exactly(tmp_path: Path, reaper: list[int]) -> None:
    scenario = apply_overrides(default_scenario("c"), robots=4, steps=250, seed=3)
    inproc = run_inproc(scenario, tmp_path / "inproc", progress=False)
    zenoh = run_zenoh(
        dataclasses.replace(scenario, transport="zenoh"), tmp_path / "zenoh", progress=False, on_start=reaper.extend
    )
    assert zenoh["trajectory_sha256"] == inproc["trajectory_sha256"]
    assert (tmp_path / "zenoh" / "trace.csv").read_bytes() == (tmp_path / "inproc" / "trace.csv").read_bytes()
    assert zenoh["transport"] == "zenoh" and zenoh["clock"] == "lockstep"
    assert zenoh["steps"] == 250 and zenoh["lagging_ticks"] == 0 and zenoh["agents_lost"] == 0
    assert zenoh["agent_reports"] == 5 and zenoh["agent_ticks"] == 5 * 250
    for name in ("summary.json", "soc.png", "availability.png", "scenario.toml"):
        assert (tmp_path / "zenoh" / name).is_file()


@pytest.mark.slow
@pytest.mark.parametrize("by_age", [False, True], ids=["by-tick", "by-age"])
def test_realtime_run_forms_the_pattern(tmp_path: Path, tiny_pattern: Path, reaper: list[int], by_age: bool) -> None:
    scenario = apply_overrides(
        default_scenario("c"), pattern=str(tiny_pattern), robots=3, steps=320, seed=1, transport="zenoh"
    )
    summary = run_zenoh(
        scenario,
        tmp_path / "rt",
        progress=False,
        clock="realtime",
        on_start=reaper.extend,
        world_extra=["--radio-by-age"] if by_age else [],
    )
    assert summary["clock"] == "realtime"
    assert summary["formed_step"] is not None
    assert summary["steps"] == 320
    assert summary["agent_reports"] == 4 and summary["agent_ticks"] > 0
    assert summary["radio_rx_sent"] > 0  # the radio went through the proxy
    assert 0 < summary["radio_rx_batches"] <= summary["radio_rx_sent"]  # before the agents' ticks are known: batches
    if by_age:
        assert summary["radio_rx_by_tick"] == 0
    else:  # then one sensor envelope before each tick of each agent, with its frames
        assert summary["radio_rx_by_tick"] > summary["agent_ticks"] / 2


def test_run_zenoh_leaves_no_process_behind(tmp_path: Path, reaper: list[int]) -> None:
    started: list[int] = []

    def on_start(pids: Sequence[int]) -> None:
        started.extend(pids)
        reaper.extend(pids)

    scenario = apply_overrides(default_scenario("c"), robots=3, steps=40, transport="zenoh")
    run_zenoh(scenario, tmp_path / "out", progress=False, on_start=on_start)
    assert len(started) == 1 + 1 + 3  # world, station, robots
    assert [pid for pid in started if pid_running(pid)] == []


def test_two_runs_at_once_do_not_hear_each_other(tmp_path: Path, reaper: list[int]) -> None:
    scenarios = [apply_overrides(default_scenario("c"), robots=3, steps=120, seed=seed) for seed in (5, 6)]
    expected = [run_inproc(scenario, None, progress=False)["trajectory_sha256"] for scenario in scenarios]

    def run(index: int) -> object:
        scenario = dataclasses.replace(scenarios[index], transport="zenoh")
        return run_zenoh(scenario, tmp_path / f"run{index}", progress=False, on_start=reaper.extend)[
            "trajectory_sha256"
        ]

    with ThreadPoolExecutor(max_workers=2) as pool:
        got = list(pool.map(run, range(2)))
    assert got == expected and expected[0] != expected[1]
