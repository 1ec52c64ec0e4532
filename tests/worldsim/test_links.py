"""The radio's links (worldsim/links.py), through the grid and over all pairs, against a plain sender-by-sender scan:
on random layouts all three give the same links in the same order, bit for bit (range and bearing compared as floats,
not approximately); and the links reused from the step before are those computed from scratch."""

from __future__ import annotations

import math
import random

from hypothesis import given, settings
from hypothesis import strategies as st

from tests.helpers.examples import examples
from worldsim.links import GRID_MIN_AGENTS, Pose, Poses

coordinate = st.floats(min_value=-2000.0, max_value=2000.0, allow_nan=False)
heading = st.floats(min_value=-math.pi, max_value=math.pi, allow_nan=False)
layouts = st.dictionaries(
    st.integers(min_value=0, max_value=500), st.tuples(coordinate, coordinate, heading), min_size=1, max_size=60
)


Heard = tuple[int, int, float, float]  # sender, receiver, range, bearing


def found(poses: dict[int, Pose], grid: bool, range_cm: float) -> list[Heard]:
    """Every sender's links, senders in id order."""
    indexed = Poses(poses, grid=grid)
    return [
        (sender, receiver, dist_cm, bearing)
        for sender in sorted(poses)
        for receiver, dist_cm, bearing in indexed.links(sender, range_cm)
    ]


def scanned(poses: dict[int, Pose], range_cm: float) -> list[Heard]:
    """The reference: for each sender, every other agent in id order, range and bearing computed from scratch."""
    heard = []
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
            heard.append((sender, receiver, math.sqrt(dist2), bearing))
    return heard


@settings(max_examples=examples(150), deadline=None)
@given(layouts, st.sampled_from([300.0, 120.0, 37.5, 1.0]))
def test_grid_and_all_pairs_find_what_a_plain_scan_finds(poses: dict[int, Pose], range_cm: float) -> None:
    expected = scanned(poses, range_cm)
    assert found(poses, True, range_cm) == expected
    assert found(poses, False, range_cm) == expected


@settings(max_examples=examples(60), deadline=None)
@given(st.integers(min_value=0, max_value=10_000), st.integers(min_value=1, max_value=4))
def test_neighbours_on_cell_borders_are_found(seed: int, cells: int) -> None:
    """Agents on lattice points exactly one range apart (the cell borders, and pairs exactly at the range)."""
    rng = random.Random(seed)
    range_cm = 300.0
    poses: dict[int, Pose] = {}
    for agent_id in range(12):
        x, y = rng.randint(-cells, cells) * range_cm, rng.randint(-cells, cells) * range_cm
        poses[agent_id] = (x + rng.choice((0.0, 1e-9, -1e-9)), y, rng.uniform(-math.pi, math.pi))
    assert found(poses, True, range_cm) == found(poses, False, range_cm) == scanned(poses, range_cm)


def test_large_swarms_use_the_grid_and_small_ones_the_scan() -> None:
    """The default picks the grid from GRID_MIN_AGENTS agents on; what it finds does not depend on the choice."""
    rng = random.Random(3)
    many = {i: (rng.uniform(-600, 600), rng.uniform(-600, 600), 0.0) for i in range(GRID_MIN_AGENTS)}
    few = dict(list(many.items())[: GRID_MIN_AGENTS - 1])
    assert Poses(many)._use_grid and not Poses(few)._use_grid
    heard = [receiver for receiver, _, _ in Poses(many).links(0, 300.0)]
    assert heard == sorted(heard) and heard  # some receivers, ascending id
    assert Poses(many).links(0, 300.0) == Poses(many, grid=False).links(0, 300.0)


def every_link(poses: Poses, ids: list[int], range_cm: float) -> list[tuple[int, list[tuple[int, float, float]]]]:
    return [(sender, poses.links(sender, range_cm)) for sender in ids]


@settings(max_examples=examples(80), deadline=None)
@given(
    st.integers(min_value=0, max_value=10_000),
    st.integers(min_value=2, max_value=60),
    st.floats(min_value=0.0, max_value=1.0),
    st.booleans(),
    st.sampled_from([0.05, 0.0]),
)
def test_links_reused_from_the_step_before_are_the_links_from_scratch(
    seed: int, agents: int, moving_share: float, grid: bool, churn: float
) -> None:
    """Step after step some agents move, a few die or come back (``churn``, each step; none at 0: the same agents
    throughout, whose links and grid are carried over mover by mover), the rest stand still: the poses built from
    the step before (``previous``) give, bit for bit, the links of poses built from scratch."""
    rng = random.Random(seed)
    range_cm = rng.choice((300.0, 120.0))
    poses: dict[int, Pose] = {
        agent_id: (rng.uniform(-700, 700), rng.uniform(-700, 700), rng.uniform(-math.pi, math.pi))
        for agent_id in range(agents)
    }
    alive = set(poses)
    previous: Poses | None = None
    previous_live: dict[int, Pose] = {}
    for _ in range(12):
        for agent_id in poses:
            if rng.random() < moving_share:
                x, y, heading = poses[agent_id]
                poses[agent_id] = (x + rng.uniform(-30, 30), y + rng.uniform(-30, 30), heading + rng.uniform(-1, 1))
            if rng.random() < churn:
                alive ^= {agent_id}  # dies, or comes back
        live = {agent_id: poses[agent_id] for agent_id in sorted(alive)}
        current = Poses(live, grid=grid, previous=previous)
        if rng.random() < 0.2:  # rebuilt between two steps (a fault), its links never asked for
            current = Poses(live, grid=grid, previous=current)
        ids = sorted(live)
        assert every_link(current, ids, range_cm) == every_link(Poses(live, grid=grid), ids, range_cm)
        if previous is not None:
            moved = {i for i in ids if previous_live.get(i) != live[i]}
            assert_unchanged_lists_are_kept(previous, current, ids, moved, range_cm)
        previous, previous_live = current, live


def assert_unchanged_lists_are_kept(
    previous: Poses, current: Poses, ids: list[int], moved: set[int], range_cm: float
) -> None:
    """A sender that stood still, with the same links as the step before to agents that stood still too, keeps the
    very list of the step before (the radio reuses its frames); a list that changed is a new one."""
    for sender in ids:
        now = current.links(sender, range_cm)
        if sender not in previous:
            continue
        before = previous.links(sender, range_cm)
        unchanged = sender not in moved and now == before and not moved.intersection(link[0] for link in now)
        assert (now is before) == unchanged, (sender, now, before)


@settings(max_examples=examples(10), deadline=None)
@given(st.integers(min_value=0, max_value=10_000))
def test_a_swarm_of_few_movers_keeps_its_grid_and_links_step_after_step(seed: int) -> None:
    """Hundreds of agents, a handful moving each step, none coming or going (a spread swarm): the grid carried over
    from the step before, mover by mover, is the grid made from scratch, cell by cell and in order, and so are the
    links."""
    rng = random.Random(seed)
    range_cm = 120.0
    poses: dict[int, Pose] = {
        agent_id: (rng.uniform(-1500, 1500), rng.uniform(-1500, 1500), rng.uniform(-math.pi, math.pi))
        for agent_id in range(300)
    }
    previous: Poses | None = None
    for _ in range(20):
        for agent_id in rng.sample(sorted(poses), rng.randint(1, 8)):
            x, y, heading = poses[agent_id]
            poses[agent_id] = (x + rng.uniform(-130, 130), y + rng.uniform(-130, 130), heading + rng.uniform(-1, 1))
        current = Poses(dict(poses), previous=previous)
        scratch = Poses(dict(poses))
        ids = sorted(poses)
        assert every_link(current, ids, range_cm) == every_link(scratch, ids, range_cm)
        assert current._grids[range_cm] == scratch._grids[range_cm]
        previous = current
