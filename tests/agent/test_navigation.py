"""Range-and-bearing navigation: the error-angle chain on synthetic geometry with unknown headings."""

from __future__ import annotations

import math
import random

from hypothesis import given
from hypothesis import strategies as st

from agent import navigation as nav
from agent.tree import Tree
from deploy.config.patterns import resolve_pattern


def local_bearing(from_xy: tuple[float, float], heading: float, to_xy: tuple[float, float]) -> float:
    """What a radio stamps: the bearing of ``to`` in the frame of a robot at ``from`` with ``heading``."""
    return nav.wrap_pi(math.atan2(to_xy[1] - from_xy[1], to_xy[0] - from_xy[0]) - heading)


def chain_errors(tree: Tree, positions: dict[int, tuple[float, float]], headings: dict[int, float]) -> dict[int, float]:
    """Propagate error angles from the root (station heading 0) down the tree, one guidance hop at a time."""
    errors = {0: 0.0}
    for label in range(1, tree.n_labels + 1):
        pred = tree.pred(label)
        me, there = positions[label], positions[pred]
        if math.dist(me, there) < 1e-9:  # on top of the predecessor (label 1 on the station): bearings undefined
            me = (me[0] + 5.0, me[1] - 3.0)
            positions[label] = me
        b_from_pred = local_bearing(there, headings[pred], me)
        b_to_pred = local_bearing(me, headings[label], there)
        errors[label] = nav.error_angle(b_to_pred, b_from_pred, errors[pred])
    return errors


@given(seed=st.integers(0, 10_000), pattern=st.sampled_from(["a", "b", "c", "d", "fig2"]))
def test_error_angle_chain_gives_every_robot_its_target(seed: int, pattern: str) -> None:
    rng = random.Random(seed)
    tree = resolve_pattern(pattern)
    # robots near (not at) their targets, with random unknown headings; the station's heading defines 0
    positions = {0: (0.0, 0.0)}
    headings = {0: 0.0}
    for label in range(1, tree.n_labels + 1):
        x, y = tree.position_cm(label)
        positions[label] = (x + rng.uniform(-20, 20), y + rng.uniform(-20, 20))
        headings[label] = rng.uniform(-math.pi, math.pi)
    positions[1] = (5.0, -3.0)
    errors = chain_errors(tree, positions, headings)
    for label in range(1, tree.n_labels + 1):
        assert abs(nav.wrap_pi(errors[label] + headings[label])) < 1e-9  # e = -heading, found without headings
        pred = tree.pred(label)
        me, there = positions[label], positions[pred]
        shared = nav.target_vector_shared(
            math.dist(me, there),
            local_bearing(me, headings[label], there),
            errors[label],
            tree.offset_cm(label),
        )
        dx, dy = tree.offset_cm(label)  # the target hangs on where the predecessor really is
        truth = (there[0] + dx - me[0], there[1] + dy - me[1])
        assert math.dist(shared, truth) < 1.0
        # and the same vector in the robot's own frame points where the robot must drive
        local = nav.shared_to_local(shared, errors[label])
        truth_local = nav.shared_to_local(truth, -headings[label])
        assert math.dist(local, truth_local) < 1.0


def test_wheel_speeds_turn_toward_and_respect_the_limit() -> None:
    left, right = nav.wheel_speeds((0.0, 50.0), 25.0, 14.0, 2.0, 1.0)  # target to the left: turn left in place
    assert right > 0 > left
    left, right = nav.wheel_speeds((100.0, 0.0), 25.0, 14.0, 2.0, 1.0)  # dead ahead: full speed straight
    assert left == right == 25.0
    for angle in [k * math.pi / 8 for k in range(16)]:
        left, right = nav.wheel_speeds(nav.polar(80.0, angle), 25.0, 14.0, 2.0, 1.0)
        assert max(abs(left), abs(right)) <= 25.0 + 1e-9


def test_orbit_force_is_radial_plus_tangential() -> None:
    # one pattern robot straight ahead, farther than d_o: pulled forward and pushed left (counter-clockwise orbit)
    fx, fy = nav.orbit_force([(300.0, 0.0)], 200.0, 0.5)
    assert fx == 100.0 and fy == 100.0
    # at exactly d_o only the tangential term remains
    fx, fy = nav.orbit_force([(200.0, math.pi / 2)], 200.0, 0.5)
    assert abs(fx + 100.0) < 1e-9 and abs(fy) < 1e-9
    assert nav.orbit_force([], 200.0, 0.5) == (0.0, 0.0)
