"""The measures of any firmware (the summary's ``swarm``): distance, energy, frames, agents lost; and the pattern
measures null where the paper's firmware does not run."""

from __future__ import annotations

from pathlib import Path

import pytest

from deploy.config.scenario import apply_overrides, default_scenario, load_scenario
from deploy.processes.run import run_inproc

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"


def test_a_still_swarm_uses_its_idle_current_only(tmp_path: Path) -> None:
    scenario = apply_overrides(load_scenario(EXAMPLES / "gradient" / "gradient.toml"), steps=100, faults=("kill=3@40",))
    summary = run_inproc(scenario, tmp_path / "out", progress=False)
    swarm = summary["swarm"]
    robot_seconds = (30 - 1) * 100 * 0.1 + 40 * 0.1  # robot 3 draws nothing once killed
    assert swarm["distance_m"] == 0.0 and swarm["agents_lost"] == 1 and swarm["depleted"] == 0
    assert swarm["energy_used_mah"] == pytest.approx(robot_seconds * 0.2 / 3.6, abs=1e-3)  # idle: 0.2 A
    assert (
        swarm["frames_sent"] == summary["radio"]["sent"] > 0 and swarm["frames_heard"] == summary["radio"]["delivered"]
    )
    assert summary["pattern_firmware"] is False and summary["formed_step"] is None
    assert summary["after_step_2000"] is None and summary["firmware"] == "gradient:make"


def test_dispersing_robots_drive_and_the_papers_run_keeps_its_pattern_measures(tmp_path: Path) -> None:
    moving = run_inproc(
        apply_overrides(load_scenario(EXAMPLES / "dispersion" / "dispersion.toml"), steps=200), None, progress=False
    )
    assert 10.0 < moving["swarm"]["distance_m"] < 12 * 200 * 0.1 * 0.25  # at most 25 cm/s for 20 s each
    paper = run_inproc(apply_overrides(default_scenario("c"), robots=4, steps=200), None, progress=False)
    assert paper["pattern_firmware"] is True and paper["firmware"] == "paper" and paper["groups"] == {}
    assert paper["after_step_2000"] is not None and paper["swarm"]["min_soc"] == paper["min_soc"]
