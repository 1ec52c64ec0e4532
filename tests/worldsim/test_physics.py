"""Physics: differential drive kinematics, clamping, collisions, dead obstacles and the starting cluster."""

from __future__ import annotations

import math
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.helpers.examples import examples
from worldsim.params import WorldParams
from worldsim.physics import Physics, spawn_cluster, wrap_pi

PARAMS = WorldParams()
DIAMETER_CM = 2 * PARAMS.robot_radius_cm


def drive(physics: Physics, wheels: list[tuple[float, float]], steps: int) -> list[list[tuple[float, float]]]:
    """Step ``steps`` times; every robot's (x, y) after each step."""
    track = []
    for _ in range(steps):
        physics.step([(physics.clamp(left), physics.clamp(right)) for left, right in wheels])
        track.append(list(zip(physics.x_cm, physics.y_cm, strict=True)))
    return track


@pytest.mark.parametrize("heading", [0.0, 0.7, -2.0, math.pi - 1e-9])
def test_straight_at_full_speed_for_ten_steps_moves_25_cm_along_the_heading(heading: float) -> None:
    physics = Physics(PARAMS, [(10.0, -20.0, heading)])
    drive(physics, [(25.0, 25.0)], 10)
    assert physics.x_cm[0] == pytest.approx(10.0 + 25.0 * math.cos(heading), abs=1e-9)
    assert physics.y_cm[0] == pytest.approx(-20.0 + 25.0 * math.sin(heading), abs=1e-9)
    assert physics.heading_rad[0] == pytest.approx(wrap_pi(heading), abs=1e-12)


def test_wheel_speeds_are_clamped() -> None:
    physics = Physics(PARAMS, [(0.0, 0.0, 0.0), (0.0, 100.0, 0.0)])
    assert physics.clamp(100.0) == 25.0
    assert physics.clamp(-100.0) == -25.0
    assert physics.clamp(3.0) == 3.0
    drive(physics, [(100.0, 100.0), (25.0, 25.0)], 10)
    assert physics.x_cm[0] == pytest.approx(physics.x_cm[1])


def test_turning_in_place() -> None:
    physics = Physics(PARAMS, [(5.0, 5.0, 0.0)])
    drive(physics, [(-7.0, 7.0)], 10)  # w = 14 / 14 = 1 rad/s
    assert (physics.x_cm[0], physics.y_cm[0]) == pytest.approx((5.0, 5.0), abs=1e-9)
    assert physics.heading_rad[0] == pytest.approx(1.0, abs=1e-9)
    drive(physics, [(7.0, -7.0)], 30)
    assert physics.heading_rad[0] == pytest.approx(-2.0, abs=1e-9)


@given(st.floats(-25.0, 25.0), st.floats(-25.0, 25.0), st.floats(-math.pi, math.pi))
def test_free_robot_follows_the_unicycle_arc_exactly(left: float, right: float, heading: float) -> None:
    physics = Physics(PARAMS, [(0.0, 0.0, heading)])
    steps = 20
    drive(physics, [(left, right)], steps)
    v, w, t = (left + right) / 2, (right - left) / PARAMS.wheel_base_cm, steps * PARAMS.step_s
    if abs(w) < 1e-9:
        x, y = v * t * math.cos(heading), v * t * math.sin(heading)
    else:
        x = v / w * (math.sin(heading + w * t) - math.sin(heading))
        y = -v / w * (math.cos(heading + w * t) - math.cos(heading))
    assert physics.x_cm[0] == pytest.approx(x, abs=1e-6)
    assert physics.y_cm[0] == pytest.approx(y, abs=1e-6)
    assert (
        physics.heading_rad[0] == pytest.approx(wrap_pi(heading + w * t), abs=1e-6)
        or abs(abs(physics.heading_rad[0] - wrap_pi(heading + w * t)) - 2 * math.pi) < 1e-6
    )


OVERLAP_TOLERANCE_CM = 0.5  # pymunk's contact slop and the corrector's geometry on glancing contacts


@pytest.mark.parametrize("substeps", [1, 4])
def test_two_robots_driven_head_on_stop_without_overlapping(substeps: int) -> None:
    params = WorldParams(physics_substeps=substeps)
    physics = Physics(params, [(-40.0, 0.0, 0.0), (40.0, 0.0, math.pi)])
    track = drive(physics, [(25.0, 25.0), (25.0, 25.0)], 60)
    gaps = [math.dist(a, b) for a, b in track]
    assert min(gaps) >= DIAMETER_CM - OVERLAP_TOLERANCE_CM
    # they do meet: stopped within about one step of closing speed (50 cm/s * 0.1 s / substeps) of touching
    assert gaps[-1] <= DIAMETER_CM + 5.0 / substeps


@pytest.mark.parametrize("offset_cm", [0.5, 1.0, 4.0, 10.0, 16.0])
def test_two_robots_driven_into_each_other_off_centre_glance_off_without_overlapping(offset_cm: float) -> None:
    physics = Physics(PARAMS, [(-40.0, 0.0, 0.0), (40.0, offset_cm, math.pi)])
    track = drive(physics, [(25.0, 25.0), (25.0, 25.0)], 80)
    assert min(math.dist(a, b) for a, b in track) >= DIAMETER_CM - OVERLAP_TOLERANCE_CM
    assert physics.x_cm[0] > physics.x_cm[1]  # frictionless: they slide past each other


@given(st.integers(0, 1000), st.sampled_from([3, 9]), st.booleans())
@settings(max_examples=examples(25))
def test_a_crowd_driving_into_itself_never_overlaps(seed: int, count: int, one_dead: bool) -> None:
    rng = random.Random(seed)
    starts = [(x, y, math.atan2(-y, -x) + rng.uniform(-0.3, 0.3)) for x, y, _ in spawn_cluster(PARAMS, count, rng)]
    physics = Physics(PARAMS, starts)
    if one_dead:
        physics.stop(0)
    for _ in range(120):
        physics.step([(25.0, 25.0 - rng.uniform(0.0, 3.0)) for _ in range(count)])
        points = list(zip(physics.x_cm, physics.y_cm, strict=True))
        for i, a in enumerate(points):
            assert all(math.dist(a, b) >= DIAMETER_CM - OVERLAP_TOLERANCE_CM for b in points[i + 1 :])


def test_a_robot_pushes_a_robot_at_rest() -> None:
    physics = Physics(PARAMS, [(0.0, 0.0, 0.0), (30.0, 0.0, 1.0)])
    track = drive(physics, [(25.0, 25.0), (0.0, 0.0)], 40)
    assert physics.x_cm[1] > 40.0  # pushed along +x
    assert all(math.dist(a, b) >= DIAMETER_CM - OVERLAP_TOLERANCE_CM for a, b in track)
    assert physics.heading_rad[1] == pytest.approx(1.0)  # frictionless contacts never spin a robot


def test_a_dead_robot_is_an_obstacle_that_never_moves() -> None:
    physics = Physics(PARAMS, [(0.0, 0.0, 0.0), (30.0, 0.0, 1.0)])
    physics.stop(1)
    track = drive(physics, [(25.0, 25.0), (25.0, 25.0)], 40)
    assert (physics.x_cm[1], physics.y_cm[1], physics.heading_rad[1]) == (30.0, 0.0, 1.0)
    assert all(math.dist(a, b) >= DIAMETER_CM - OVERLAP_TOLERANCE_CM for a, b in track)
    assert physics.x_cm[0] >= 30.0 - DIAMETER_CM - 3.0  # it got there and stopped


def test_a_robot_brought_back_moves_again_from_where_it_stood() -> None:
    physics = Physics(PARAMS, [(0.0, 0.0, 0.0), (30.0, 0.0, 1.0)])
    physics.stop(1)
    drive(physics, [(0.0, 0.0), (25.0, 25.0)], 5)
    assert (physics.x_cm[1], physics.y_cm[1]) == (30.0, 0.0)
    physics.start(1)
    drive(physics, [(0.0, 0.0), (25.0, 25.0)], 10)  # 25 cm along its heading of 1 rad, as any robot
    assert physics.x_cm[1] == pytest.approx(30.0 + 25.0 * math.cos(1.0), abs=0.01)
    assert physics.y_cm[1] == pytest.approx(25.0 * math.sin(1.0), abs=0.01)
    drive(physics, [(25.0, 25.0), (0.0, 0.0)], 40)
    assert physics.x_cm[0] > 90.0  # nothing is left standing where robot 1 was stopped


@given(st.integers(0, 10_000), st.integers(1, 40))
def test_spawn_cluster_is_seeded_in_the_ring_and_non_overlapping(seed: int, count: int) -> None:
    poses = spawn_cluster(PARAMS, count, random.Random(seed))
    assert poses == spawn_cluster(PARAMS, count, random.Random(seed))
    assert len(poses) == count
    for i, (x, y, heading) in enumerate(poses):
        assert math.hypot(x, y) >= PARAMS.spawn_min_cm
        assert -math.pi <= heading < math.pi
        for px, py, _ in poses[:i]:
            assert math.dist((x, y), (px, py)) >= DIAMETER_CM + PARAMS.spawn_clearance_cm
    if count <= 12:  # they fit in the default ring easily
        assert all(math.hypot(x, y) <= PARAMS.spawn_max_cm for x, y, _ in poses)


def test_the_ring_widens_when_robots_do_not_fit() -> None:
    params = WorldParams(spawn_min_cm=30.0, spawn_max_cm=40.0)
    poses = spawn_cluster(params, 30, random.Random(1))
    assert len(poses) == 30
    assert max(math.hypot(x, y) for x, y, _ in poses) > 40.0
