"""The spread start layout, and the separation pass through the grid against a scan of all pairs (same pushes,
same order, bit for bit)."""

from __future__ import annotations

import math
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from base.errors import SwarmfwError
from tests.helpers.examples import examples
from worldsim.params import WorldParams
from worldsim.physics import SEPARATION_PASSES, Physics, spawn, spawn_cluster, spawn_spread
from worldsim.world import World

PARAMS = WorldParams()
GAP_CM = 2 * PARAMS.robot_radius_cm + PARAMS.spawn_clearance_cm


@given(st.integers(0, 10_000), st.integers(1, 300), st.sampled_from([0.05, 0.25, 2.0]))
@settings(max_examples=examples(40), deadline=None)
def test_spread_is_seeded_non_overlapping_and_at_its_density(seed: int, count: int, density: float) -> None:
    params = WorldParams(start="spread", spread_density_per_m2=density)
    poses = spawn_spread(params, count, random.Random(seed))
    assert poses == spawn(params, count, random.Random(seed))
    assert len(poses) == count
    half_cm = 0.5 * math.sqrt(count / density) * 100.0
    points = sorted((x, y) for x, y, _ in poses)
    for i, (x, y) in enumerate(points):
        assert math.hypot(x, y) >= params.spawn_min_cm
        assert abs(x) <= half_cm and abs(y) <= half_cm
        for px, py in points[i + 1 :]:
            if px - x >= GAP_CM:
                break
            assert math.dist((x, y), (px, py)) >= GAP_CM


def test_a_large_spread_swarm_is_not_within_one_radio_range() -> None:
    world = World(WorldParams(start="spread"), 400, seed=1)
    xs = [world.pose(robot)[0] for robot in world.robot_ids]
    assert max(xs) - min(xs) > 10 * PARAMS.radio.range_cm / 2  # 40 m wide at 0.25 robots a square metre
    assert World(WorldParams(), 400, seed=1).pose(1) != world.pose(1)


def test_the_cluster_stays_the_default_and_unchanged() -> None:
    assert PARAMS.start == "cluster"
    assert spawn(PARAMS, 9, random.Random(4)) == spawn_cluster(PARAMS, 9, random.Random(4))


@pytest.mark.parametrize(
    ("field", "value"), [("start", "ring"), ("spread_density_per_m2", 0.0), ("spread_density_per_m2", 11.0)]
)
def test_bad_start_values_are_one_line_errors(field: str, value: object) -> None:
    with pytest.raises(SwarmfwError, match=field) as err:
        WorldParams(**{field: value})  # type: ignore[arg-type]
    assert "\n" not in str(err.value)


def separate_all_pairs(
    positions: list[tuple[float, float]], moving: list[bool], min_cm: float
) -> list[tuple[float, float]]:
    """The separation pass as a plain scan of every pair: the reference the grid must equal."""
    positions = list(positions)
    for _ in range(SEPARATION_PASSES):
        overlapping = False
        for i in range(len(positions)):
            xi, yi = positions[i]
            for j in range(i + 1, len(positions)):
                xj, yj = positions[j]
                dx, dy = xj - xi, yj - yi
                dist2 = dx * dx + dy * dy
                if dist2 >= min_cm * min_cm or not (moving[i] or moving[j]):
                    continue
                dist = math.sqrt(dist2)
                if dist == 0.0:
                    dx, dy, dist = 1.0, 0.0, 1.0
                push = (min_cm - dist) / dist
                share_i = 0.0 if not moving[i] else (0.5 if moving[j] else 1.0)
                share_j = 0.0 if not moving[j] else 1.0 - share_i
                xi, yi = xi - dx * push * share_i, yi - dy * push * share_i
                positions[i] = (xi, yi)
                positions[j] = (xj + dx * push * share_j, yj + dy * push * share_j)
                overlapping = True
        if not overlapping:
            break
    return positions


crowd = st.lists(st.tuples(st.floats(-60.0, 60.0), st.floats(-60.0, 60.0), st.booleans()), min_size=2, max_size=40).map(
    lambda robots: [(round(x, 1), round(y, 1), alive) for x, y, alive in robots]
)  # rounded: some coincide


@settings(max_examples=examples(150), deadline=None)
@given(crowd)
def test_the_separation_grid_pushes_as_the_scan_of_all_pairs(robots: list[tuple[float, float, bool]]) -> None:
    physics = Physics(PARAMS, [(x, y, 0.0) for x, y, _ in robots])
    for index, (_, _, alive) in enumerate(robots):
        if not alive:
            physics.stop(index)
    before = [(x, y) for x, y, _ in robots]
    expected = separate_all_pairs(before, [alive for _, _, alive in robots], 2 * PARAMS.robot_radius_cm)
    physics._separate()
    assert [(body.position.x, body.position.y) for body in physics._bodies] == expected
