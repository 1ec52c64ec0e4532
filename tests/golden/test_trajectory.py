"""The trajectory differ names the first step and robot that moved; a reference reads back exactly."""

from __future__ import annotations

import hashlib
import struct
import zlib

import numpy as np
import pytest

from agent.fsm import State
from tests.golden.cases import CASES, reference, reference_path
from tests.golden.make import main as make
from tests.golden.trajectory import FIELDS, Trajectory, decode, encode, first_difference, trajectory_sha256


def walk(steps: int = 50, robots: int = 4) -> Trajectory:
    """A seeded random walk of quantised rows (poses that wrap, states that change, a robot that dies)."""
    rng = np.random.default_rng(7)
    trajectory = np.zeros((steps, robots, len(FIELDS)), dtype=np.int32)
    trajectory[:, :, :3] = np.cumsum(rng.integers(-40, 41, size=(steps, robots, 3)), axis=0, dtype=np.int32)
    trajectory[:, :, 3] = int(State.FREE)
    trajectory[steps // 2 :, :, 3] = int(State.JOINED)
    trajectory[:, :, 4] = np.arange(1, robots + 1)
    trajectory[:, :, 5] = 1
    trajectory[-5:, -1, 5] = 0
    return trajectory


def test_the_same_trajectory_has_no_difference() -> None:
    assert first_difference(walk(), walk()) is None


def test_one_changed_value_is_named_by_step_robot_field_and_both_values() -> None:
    reference, run = walk(), walk()
    run[30, 2, 0] = reference[30, 2, 0] + 1  # robot 3's x one mm off at step 30, and every step after
    run[31:, 2, 0] += 1
    expected_x = f"x_cm {run[30, 2, 0] / 10:.1f} != {reference[30, 2, 0] / 10:.1f}"
    assert first_difference(reference, run) == f"step 30, robot 3: {expected_x} (run != reference)"


def test_every_field_that_differs_is_named_in_its_unit_and_other_robots_are_listed() -> None:
    reference, run = walk(), walk()
    run[12, 0, 2] += 7
    run[12, 0, 3] = int(State.GO_UP)
    run[12, 3, 5] = 0
    heading = f"heading_rad {run[12, 0, 2] / 1000:.3f} != {reference[12, 0, 2] / 1000:.3f}"
    assert first_difference(reference, run) == (
        f"step 12, robot 1: {heading}, state GO_UP != FREE (run != reference); robots 1, 4 differ at that step"
    )


def test_a_run_of_another_length_or_size_is_named() -> None:
    reference = walk()
    assert first_difference(reference, reference[:40]) == "the run has 40 steps, the reference 50 (the first 40 agree)"
    assert first_difference(reference, walk(robots=5)) == "the run has 5 robots, the reference 4"


def test_a_reference_reads_back_exactly() -> None:
    trajectory = walk()
    assert np.array_equal(decode(encode(trajectory)), trajectory)
    with pytest.raises(ValueError, match="not a trajectory reference"):
        decode(zlib.compress(b"JUNK" + bytes(7)))


def test_the_digest_is_the_quantised_poses_packed_step_by_step() -> None:
    trajectory = walk(steps=3, robots=2)
    packed = b"".join(struct.pack("<6i", *trajectory[step, :, :3].ravel().tolist()) for step in range(3))
    assert trajectory_sha256(trajectory) == hashlib.sha256(packed).hexdigest()


@pytest.mark.parametrize("name", CASES)
def test_every_pinned_run_has_its_reference(name: str) -> None:
    assert reference(name).shape[2] == len(FIELDS)


def test_the_generator_names_an_unknown_run_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert make(["c10"]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert not reference_path("c10").exists()
