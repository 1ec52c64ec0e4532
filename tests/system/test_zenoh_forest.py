"""A forest over Zenoh: every station and robot its own process; lockstep equals the in-process run bit for bit."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from pathlib import Path

import pytest

from agent import forest_firmware
from deploy.config.scenario import apply_overrides, default_scenario
from deploy.processes.launcher import run_zenoh
from deploy.processes.run import run_inproc

pytestmark = [pytest.mark.system, pytest.mark.slow]


@pytest.fixture(autouse=True)
def _fresh_forest_memo() -> Iterator[None]:
    """The forest firmware's memo of what a payload means is per process and keyed by the payload alone, while the
    meaning depends on the forest's stations: runs of other forests in this process must not leak into these."""
    forest_firmware._INFO.clear()
    yield
    forest_firmware._INFO.clear()


THREE_TREES = (
    "x_cm,y_cm,station\n"
    "0,0,1\n400,0,1\n0,400,1\n"
    "100,0,0\n-100,0,0\n0,-100,0\n"
    "500,0,0\n400,-100,0\n400,100,0\n"
    "0,500,0\n-100,400,0\n100,400,0\n"
)
"""3 stations, 12 positions (their charging spots and 3 more each, 100 cm away)."""


def test_a_forest_over_zenoh_lockstep_equals_the_inproc_run(tmp_path: Path, reaper: list[int]) -> None:
    pattern = tmp_path / "three.points.csv"
    pattern.write_text(THREE_TREES, encoding="utf-8")
    scenario = apply_overrides(
        default_scenario("c"), pattern=str(pattern), steps=300, seed=2, faults=("station_off=1@100-200",)
    )
    assert scenario.robots == 12
    inproc = run_inproc(scenario, tmp_path / "inproc", progress=False)
    zenoh = run_zenoh(
        dataclasses.replace(scenario, transport="zenoh"), tmp_path / "zenoh", progress=False, on_start=reaper.extend
    )
    assert zenoh["trajectory_sha256"] == inproc["trajectory_sha256"]
    assert (tmp_path / "zenoh" / "trace.csv").read_bytes() == (tmp_path / "inproc" / "trace.csv").read_bytes()
    assert zenoh["agent_reports"] == 15 and zenoh["agent_ticks"] == 15 * 300  # 3 stations and 12 robots
    assert zenoh["faults"]["robots"]["station_off"] == inproc["faults"]["robots"]["station_off"] == {"1": [100]}
    assert zenoh["faults"]["applied"] == inproc["faults"]["applied"]


def test_a_forest_in_real_time_switches_its_station_off_as_scheduled(tmp_path: Path, reaper: list[int]) -> None:
    pattern = tmp_path / "three.points.csv"
    pattern.write_text(THREE_TREES, encoding="utf-8")
    scenario = apply_overrides(
        default_scenario("c"), pattern=str(pattern), steps=120, transport="zenoh", faults=("station_off=2@40-80",)
    )
    summary = run_zenoh(scenario, tmp_path / "rt", progress=False, clock="realtime", on_start=reaper.extend)
    assert summary["clock"] == "realtime" and summary["steps"] == 120
    assert summary["agent_reports"] == 15  # every station and robot its own process
    assert summary["faults"]["robots"]["station_off"] == {"2": [40]}
    assert summary["faults"]["robots"]["station_on"] == {"2": [80]}
    events = (tmp_path / "rt" / "events.csv").read_text(encoding="utf-8")
    assert "40,fault,2,WARN,station 2 off: its charger stops" in events
