"""The pinned runs: six short ones of the paths the world's speed work touches, and the paper's four 8000-step
scenarios; how one is run with its trajectory recorded, and where its reference lives."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from deploy.config.scenario import Scenario, apply_overrides, default_scenario, load_scenario
from deploy.experiment.summary import InProcessSummary
from deploy.processes.run import InProcessRun
from tests.golden.trajectory import Trajectory, decode, quantise

SCENARIOS = Path(__file__).resolve().parents[2] / "deploy" / "config" / "scenarios"
DATA = Path(__file__).resolve().parent / "data"

SHORT = ("c9", "kill", "kill_static", "spread", "capacity", "faulty")
PAPER = ("a6", "b7", "c9", "d9")
"""The paper's scenario files, run whole (each is a case named ``paper_<name>``)."""
CASES = (*SHORT, *(f"paper_{name}" for name in PAPER))


def _radio(scenario: Scenario, **changes: Any) -> Scenario:
    world = scenario.world
    return dataclasses.replace(
        scenario, world=dataclasses.replace(world, radio=dataclasses.replace(world.radio, **changes))
    )


def case(name: str) -> Scenario:
    """The scenario of the pinned run ``name`` (one of :data:`CASES`)."""
    if name.startswith("paper_"):
        return load_scenario(SCENARIOS / f"{name.removeprefix('paper_')}.toml")
    c9 = load_scenario(SCENARIOS / "c9.toml")
    if name == "c9":
        return dataclasses.replace(c9, steps=1500)
    if name in ("kill", "kill_static"):  # during formation, so that robots drive into the dead bodies
        faults = ("kill=2@40", "kill=5@80", "dead=4@120", "restart=2@300")
        killed = apply_overrides(default_scenario("c"), robots=9, seed=5, steps=600, faults=faults)
        if name == "kill":
            return killed
        return dataclasses.replace(killed, world=dataclasses.replace(killed.world, dead_body="static"))
    if name == "spread":
        return dataclasses.replace(c9, robots=300, steps=20, world=dataclasses.replace(c9.world, start="spread"))
    if name == "capacity":
        return _radio(dataclasses.replace(c9, robots=14, steps=400), channel_capacity=4)
    if name == "faulty":
        return _radio(
            dataclasses.replace(c9, steps=400),
            loss_probability=0.1,
            duplicate_probability=0.05,
            corrupt_probability=0.02,
            delay_probability=0.1,
            delay_ticks=1,
            delay_jitter_ticks=2,
            burst_probability=0.05,
            range_noise_cm=1.0,
            bearing_noise_rad=0.01,
        )
    raise KeyError(name)


def run_recorded(scenario: Scenario) -> tuple[InProcessSummary, Trajectory]:
    """Run ``scenario`` in process, as ``run_inproc`` does, one step at a time; its summary and trajectory."""
    run = InProcessRun(scenario, None)
    rows = []
    try:
        for step in range(1, scenario.steps + 1):
            run.run_to(step)
            rows.append(quantise(run.exp.world.columns()))
    finally:
        run.close()
    return run.finish(), np.array(rows, dtype=np.int32).reshape(len(rows), scenario.robots, -1)


def reference_path(name: str) -> Path:
    return DATA / f"{name}.traj.zlib"


def reference(name: str) -> Trajectory:
    """The committed trajectory of the pinned run ``name`` (``python -m tests.golden.make NAME`` writes it)."""
    return decode(reference_path(name).read_bytes())
