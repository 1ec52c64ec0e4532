"""A firmware plug-in over Zenoh: every agent process finds it beside the scenario, lockstep equals in process."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from deploy.config.scenario import apply_overrides, load_scenario
from deploy.processes.launcher import run_zenoh
from deploy.processes.run import run_inproc

pytestmark = pytest.mark.system

GRADIENT = Path(__file__).resolve().parents[2] / "examples" / "gradient" / "gradient.toml"


def test_a_plug_in_over_zenoh_lockstep_equals_in_process(tmp_path: Path, reaper: list[int]) -> None:
    scenario = apply_overrides(load_scenario(GRADIENT), robots=6, steps=120, faults=("kill=2@60", "loss=0.1"))
    inproc = run_inproc(scenario, tmp_path / "inproc", progress=False)
    zenoh = run_zenoh(
        dataclasses.replace(scenario, transport="zenoh"), tmp_path / "zenoh", progress=False, on_start=reaper.extend
    )
    assert zenoh["trajectory_sha256"] == inproc["trajectory_sha256"]
    assert (tmp_path / "zenoh" / "trace.csv").read_bytes() == (tmp_path / "inproc" / "trace.csv").read_bytes()
    assert zenoh["agent_reports"] == 6  # the killed agent reports nothing
    assert zenoh["firmware_rejected"] == {} and zenoh["radio_frames"] > 0


def test_a_plug_in_runs_in_real_time(tmp_path: Path, reaper: list[int]) -> None:
    scenario = apply_overrides(load_scenario(GRADIENT), robots=4, steps=60, transport="zenoh", clock="realtime")
    summary = run_zenoh(scenario, tmp_path / "rt", progress=False, on_start=reaper.extend)
    assert summary["steps"] == 60 and summary["agent_ticks"] > 4 * 30 and summary["radio_rx_sent"] > 0
    assert summary["firmware_rejected"] == {}


def test_groups_over_zenoh_lockstep_equal_in_process(tmp_path: Path, reaper: list[int]) -> None:
    dispersion = GRADIENT.parents[1] / "dispersion"
    groups = f"""
[[robots]]
name = "loud"
ids = "1-2"
[robots.body]
range_cm = 300.0
capacity_mah = 20.0

[[robots]]
name = "movers"
ids = "3,5"
[robots.firmware]
entry = "dispersion:make"
path = "{dispersion}"
"""
    path = tmp_path / "mixed.toml"
    base = GRADIENT.read_text(encoding="utf-8").replace(
        'entry = "gradient:make"', f'entry = "gradient:make"\npath = "{GRADIENT.parent}"'
    )
    path.write_text(base + groups, encoding="utf-8")
    scenario = apply_overrides(load_scenario(path), robots=6, steps=150)
    inproc = run_inproc(scenario, tmp_path / "inproc", progress=False)
    zenoh = run_zenoh(
        dataclasses.replace(scenario, transport="zenoh"), tmp_path / "zenoh", progress=False, on_start=reaper.extend
    )
    assert zenoh["trajectory_sha256"] == inproc["trajectory_sha256"]
    assert zenoh["groups"] == {"loud": [1, 2], "movers": [3, 5]}
    assert zenoh["swarm"] == inproc["swarm"] and inproc["swarm"]["distance_m"] > 0  # the movers moved
