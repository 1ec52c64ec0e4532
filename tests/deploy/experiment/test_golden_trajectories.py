"""Golden trajectories: short in-process runs whose ``trajectory_sha256`` and radio counters are pinned.

The world's step is tuned for speed (poses read back only when a body may have moved, links between robots at
rest reused, ...); none of that may move a robot by a bit. Each case is a short run of a path the speed work
touches: the paper's c-9 (formation, contacts, the reference battery), a robot killed (its body pushable or static),
300 robots spread out (the radio's grid), a channel capacity (collisions drawn at random) and every radio fault at
once. The digests were taken with the world as it was before that work (commit 3147288) and must not change; a
change that moves robots on purpose updates them and says why.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest

from deploy.config.scenario import Scenario, apply_overrides, default_scenario, load_scenario
from deploy.processes.run import run_inproc

C9 = Path(__file__).resolve().parents[3] / "deploy" / "config" / "scenarios" / "c9.toml"


def _radio(scenario: Scenario, **changes: Any) -> Scenario:
    world = scenario.world
    return dataclasses.replace(
        scenario, world=dataclasses.replace(world, radio=dataclasses.replace(world.radio, **changes))
    )


def case(name: str) -> Scenario:
    c9 = load_scenario(C9)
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


GOLDEN: dict[str, tuple[str, int]] = {  # name -> (trajectory_sha256, frames delivered)
    "c9": ("5128ff7423be232622a0ced628edf4b8770085c6083b91621def365a6fff58ea", 64879),
    "kill": ("e038ef18946948de2d41c6999d2dbacc9c74de12a54fe1a834f6f6f4311f1c20", 24616),
    "kill_static": ("441ce1fd29c02d24a83788486fc5110a77ece9fe063ce330fd9c7b6742f6472e", 24383),
    "spread": ("942ea9ac24bdc4dd20c7738e0d20b990c64f5486fce076b09d378874e9759cad", 41782),
    "capacity": ("9a86bc6bfab8823a41df2c465cf5a58ec65cac8f4eff7eab1b8d3a08c671eb6f", 24000),
    "faulty": ("5722cd8122cbb2926b36b9b4c9150246cbbb2422cd0624a10b7401eab37f8b88", 27734),
}


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_the_trajectory_is_the_golden_one(name: str) -> None:
    summary = run_inproc(case(name), None, progress=False)
    assert (summary["trajectory_sha256"], summary["radio"]["delivered"]) == GOLDEN[name]
