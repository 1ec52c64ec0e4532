"""The radio's links, through the grid and over all pairs, against a plain sender-by-sender scan: on random layouts
all three give the same deliveries in the same order, bit for bit (range and bearing compared as floats, not
approximately)."""

from __future__ import annotations

import math
import random

from hypothesis import given, settings
from hypothesis import strategies as st

from worldsim.params import RadioParams
from worldsim.radio import GRID_MIN_AGENTS, Pose, Poses, RadioMedium

coordinate = st.floats(min_value=-2000.0, max_value=2000.0, allow_nan=False)
heading = st.floats(min_value=-math.pi, max_value=math.pi, allow_nan=False)
layouts = st.dictionaries(
    st.integers(min_value=0, max_value=500), st.tuples(coordinate, coordinate, heading), min_size=1, max_size=60
)


Frame = tuple[int, int, float, float, bytes]  # sender, receiver, range, bearing, payload


def deliveries(poses: dict[int, Pose], grid: bool, range_cm: float) -> list[Frame]:
    """Every agent broadcasts once, in id order: every frame delivered."""
    medium = RadioMedium(RadioParams(range_cm=range_cm), random.Random(1))
    indexed = Poses(poses, grid=grid)
    return [
        (sender, receiver, frame.range_cm, frame.bearing_rad, frame.payload)
        for sender in sorted(poses)
        for receiver, frame in medium.deliver(sender, bytes([sender % 256]), indexed)
    ]


def scanned(poses: dict[int, Pose], range_cm: float) -> list[Frame]:
    """The reference: for each sender, every other agent in id order, range and bearing computed from scratch."""
    frames = []
    for sender in sorted(poses):
        sx, sy, _ = poses[sender]
        for receiver in sorted(poses):
            x, y, heading = poses[receiver]
            dx, dy = sx - x, sy - y
            dist2 = dx * dx + dy * dy
            if receiver == sender or dist2 > range_cm * range_cm:
                continue
            c, s = math.cos(heading), math.sin(heading)
            bearing = math.atan2(c * dy - s * dx, c * dx + s * dy)
            if bearing >= math.pi:
                bearing -= 2.0 * math.pi
            frames.append((sender, receiver, math.sqrt(dist2), bearing, bytes([sender % 256])))
    return frames


@settings(max_examples=150, deadline=None)
@given(layouts, st.sampled_from([300.0, 120.0, 37.5, 1.0]))
def test_grid_and_all_pairs_deliver_what_a_plain_scan_delivers(poses: dict[int, Pose], range_cm: float) -> None:
    expected = scanned(poses, range_cm)
    assert deliveries(poses, True, range_cm) == expected
    assert deliveries(poses, False, range_cm) == expected


@settings(max_examples=60, deadline=None)
@given(st.integers(min_value=0, max_value=10_000), st.integers(min_value=1, max_value=4))
def test_neighbours_on_cell_borders_are_found(seed: int, cells: int) -> None:
    """Agents on lattice points exactly one range apart (the cell borders, and pairs exactly at the range)."""
    rng = random.Random(seed)
    range_cm = 300.0
    poses: dict[int, Pose] = {}
    for agent_id in range(12):
        x, y = rng.randint(-cells, cells) * range_cm, rng.randint(-cells, cells) * range_cm
        poses[agent_id] = (x + rng.choice((0.0, 1e-9, -1e-9)), y, rng.uniform(-math.pi, math.pi))
    assert deliveries(poses, True, range_cm) == deliveries(poses, False, range_cm) == scanned(poses, range_cm)


def test_large_swarms_use_the_grid_and_small_ones_the_scan() -> None:
    """The default picks the grid from GRID_MIN_AGENTS agents on; what it finds does not depend on the choice."""
    rng = random.Random(3)
    many = {i: (rng.uniform(-600, 600), rng.uniform(-600, 600), 0.0) for i in range(GRID_MIN_AGENTS)}
    few = dict(list(many.items())[: GRID_MIN_AGENTS - 1])
    assert Poses(many)._use_grid and not Poses(few)._use_grid
    heard = [receiver for receiver, _, _ in Poses(many).links(0, 300.0)]
    assert heard == sorted(heard) and heard  # some receivers, ascending id
    assert Poses(many).links(0, 300.0) == Poses(many, grid=False).links(0, 300.0)
