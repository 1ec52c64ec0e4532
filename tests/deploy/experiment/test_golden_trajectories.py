"""Golden trajectories: short in-process runs whose ``trajectory_sha256``, radio counters and step-by-step
trajectories are pinned.

The world's step is tuned for speed (poses read back only when a body may have moved, links between robots at
rest reused, ...); none of that may move a robot by a bit. Each case (:mod:`tests.golden.cases`) is a short run of a
path the speed work touches: the paper's c-9 (formation, contacts, the reference battery), a robot killed (its body
pushable or static), 300 robots spread out (the radio's grid), a channel capacity (collisions drawn at random) and
every radio fault at once. The digests were taken with the world as it was before that work (commit 3147288) and
must not change; a run that leaves its reference (tests/golden/data) fails naming the first step and robot that
moved. A change that moves robots on purpose updates the digests and the references (``python -m
tests.golden.make``) and says why.
"""

from __future__ import annotations

import pytest

from tests.golden.cases import SHORT, case, reference, run_recorded
from tests.golden.trajectory import first_difference, trajectory_sha256

GOLDEN: dict[str, tuple[str, int]] = {  # name -> (trajectory_sha256, frames delivered)
    "c9": ("5128ff7423be232622a0ced628edf4b8770085c6083b91621def365a6fff58ea", 64879),
    "kill": ("e038ef18946948de2d41c6999d2dbacc9c74de12a54fe1a834f6f6f4311f1c20", 25020),
    "kill_static": ("441ce1fd29c02d24a83788486fc5110a77ece9fe063ce330fd9c7b6742f6472e", 24832),
    "spread": ("942ea9ac24bdc4dd20c7738e0d20b990c64f5486fce076b09d378874e9759cad", 41782),
    "capacity": ("9a86bc6bfab8823a41df2c465cf5a58ec65cac8f4eff7eab1b8d3a08c671eb6f", 24000),
    "faulty": ("5722cd8122cbb2926b36b9b4c9150246cbbb2422cd0624a10b7401eab37f8b88", 27734),
}


def test_every_short_case_is_pinned() -> None:
    assert sorted(GOLDEN) == sorted(SHORT)


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_the_trajectory_is_the_golden_one(name: str) -> None:
    summary, trajectory = run_recorded(case(name))
    moved = first_difference(reference(name), trajectory)
    assert moved is None, f"{name}: {moved}"
    assert trajectory_sha256(trajectory) == summary["trajectory_sha256"]  # the reference pins what the digest does
    assert (summary["trajectory_sha256"], summary["radio"]["delivered"]) == GOLDEN[name]
