"""The paper's stability results, as full-length scenario runs with the real firmware (in-process).

Pattern c holds 9 robots with SoC never under 50 %; a holds 6, b 7 and d 9 without a robot running empty
(Section V-C). Each run is the scenario file `make run` and the README use, 8000 steps of 0.1 s.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from deploy.run import run_inproc
from deploy.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "deploy" / "scenarios"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["c9", "a6", "b7", "d9"])
def test_paper_pattern_is_stable_for_8000_steps(name: str) -> None:
    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    assert scenario.steps == 8000
    summary = run_inproc(scenario, None, progress=False)
    assert summary["depleted"] == 0
    assert summary["formed_step"] is not None
    assert int(str(summary["exchanges"])) > 0  # robots really went to recharge
    assert summary["radio_oversize"] == 0 and int(str(summary["radio_max_frame_bytes"])) <= 10
    if name == "c9":
        assert float(str(summary["min_soc"])) >= 0.5


def test_same_seed_same_trajectory_other_seed_other_trajectory() -> None:
    base = dataclasses.replace(load_scenario(SCENARIOS / "c9.toml"), steps=300)
    first = run_inproc(base, None, progress=False)["trajectory_sha256"]
    again = run_inproc(base, None, progress=False)["trajectory_sha256"]
    other = run_inproc(dataclasses.replace(base, seed=2), None, progress=False)["trajectory_sha256"]
    assert first == again
    assert first != other
