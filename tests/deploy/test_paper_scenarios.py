"""The paper's stability results, as full-length scenario runs with the real firmware (in-process).

Pattern c holds 9 robots with SoC never under 50 %; a holds 6, b 7 and d 9 without a robot running empty
(Section V-C). Each run is the scenario file `make run` and the README use, 8000 steps of 0.1 s, with the reference
battery (the voltage curve, currents jittered per robot) and the default exchange policy ("need"), which also keeps
the pattern up: most labels covered, every label occupied at once for half the time after formation. The paper's
rule (8) as written ("paper") is run too: at once on any lead, the two robots at the top swap back and forth, and
robots run empty.

Each of the four runs is pinned too: its ``trajectory_sha256`` (:data:`PAPER_SHA256`) and its trajectory step by
step (tests/golden/data, written by ``python -m tests.golden.make``), so that a run that moves names the first step
and robot that did.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from agent.exchange import POLICIES
from deploy.config.scenario import load_scenario
from deploy.processes.run import run_inproc
from tests.golden.cases import PAPER, case, reference, run_recorded
from tests.golden.trajectory import first_difference, trajectory_sha256

SCENARIOS = Path(__file__).resolve().parents[2] / "deploy" / "config" / "scenarios"

PAPER_SHA256 = {
    "a6": "5cd776323303307f9053a8cfca9bce4833ca3980ec74ac3f17228c9d735e8eac",
    "b7": "910b0641704a957644d7616fe3b2066f58a86667e37cc22bb4f157fd30df1600",
    "c9": "ec16a8a05cd1153362a5561bf2d087ac7fff433dc292a545d4dae00c31e25839",
    "d9": "94a1a0894ca15505497edc3530c119d19908a0905b0f82fa108442ac6fbdd777",
}


@pytest.mark.slow
@pytest.mark.parametrize("name", PAPER)
def test_paper_pattern_is_stable_and_kept_for_8000_steps(name: str) -> None:
    scenario = case(f"paper_{name}")
    assert scenario.steps == 8000 and scenario.firmware.exchange_policy == "need"
    summary, trajectory = run_recorded(scenario)
    assert summary["depleted"] == 0
    assert summary["min_soc"] is not None and summary["min_soc"] >= 0.5
    assert summary["formed_step"] is not None
    assert summary["exchanges"] > 0  # robots really went to recharge
    assert summary["radio_oversize"] == 0 and summary["radio_max_frame_bytes"] <= 10
    late, formed = summary["after_step_2000"], summary["after_formation"]
    assert late is not None and formed is not None
    assert late["labels_covered"]["mean"] >= 0.9
    assert late["joined"]["mean"] >= 0.8
    assert formed["all_labels_occupied"] >= 0.5
    moved = first_difference(reference(f"paper_{name}"), trajectory)
    assert moved is None, f"{name}: {moved}"
    assert trajectory_sha256(trajectory) == summary["trajectory_sha256"] == PAPER_SHA256[name]


@pytest.mark.slow
def test_the_papers_rule_as_written_runs_robots_empty_on_pattern_a() -> None:
    scenario = load_scenario(SCENARIOS / "a6.toml")
    scenario = dataclasses.replace(scenario, firmware=dataclasses.replace(scenario.firmware, exchange_policy="paper"))
    summary = run_inproc(scenario, None, progress=False)
    late = summary["after_step_2000"]
    assert summary["exchange_policy"] == "paper"
    assert summary["depleted"] > 0
    assert late is not None and late["joined"]["mean"] < 0.5


@pytest.mark.parametrize("policy", POLICIES)
def test_every_exchange_policy_runs_and_is_named_in_the_summary(policy: str) -> None:
    base = load_scenario(SCENARIOS / "c9.toml")
    firmware = dataclasses.replace(base.firmware, exchange_policy=policy)
    summary = run_inproc(dataclasses.replace(base, steps=200, firmware=firmware), None, progress=False)
    assert summary["exchange_policy"] == policy
    assert summary["depleted"] == 0


def test_same_seed_same_trajectory_other_seed_other_trajectory() -> None:
    base = dataclasses.replace(load_scenario(SCENARIOS / "c9.toml"), steps=300)
    first = run_inproc(base, None, progress=False)["trajectory_sha256"]
    again = run_inproc(base, None, progress=False)["trajectory_sha256"]
    other = run_inproc(dataclasses.replace(base, seed=2), None, progress=False)["trajectory_sha256"]
    assert first == again
    assert first != other
