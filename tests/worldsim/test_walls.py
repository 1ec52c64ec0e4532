"""Walls (worldsim/walls.py): segments and boxes in physics, the spawn and the radio's line of sight.

Hand-placed scenes: a frame crosses no wall, a robot between two others blocks them under "walls+bodies", a robot
drives into a wall and stops at it; and a Hypothesis property: the grid gives the verdicts of a scan of every wall
and body."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from base.errors import SwarmfwError
from base.geometry import crosses
from base.hal import Telemetry, TickOutputs
from tests.helpers.examples import examples
from worldsim.params import RadioParams, WorldParams
from worldsim.walls import Sight, Wall, wall_segments
from worldsim.world import World

WALL = Wall("segment", (100.0, -50.0), (100.0, 50.0))  # across the line from the station to (150, 0)


def world_with(occlusion: str, walls: tuple[Wall, ...], robots: int) -> World:
    return World(WorldParams(walls=walls, radio=RadioParams(occlusion=occlusion)), robots=robots, seed=1)


def heard_by(world: World, sender: int) -> list[int]:
    """Who hears one broadcast of ``sender`` in the next step (every agent stands still)."""
    world.advance({sender: TickOutputs(0.0, 0.0, (b"hi",), False, Telemetry(0, 0))})
    return sorted(agent for agent, inputs in world.sense().items() if any(f.sender == sender for f in inputs.frames))


def test_closed_segments_cross_at_a_point_an_end_or_along_a_line() -> None:
    assert crosses((0.0, 0.0, 2.0, 2.0), (0.0, 2.0, 2.0, 0.0))
    assert crosses((0.0, 0.0, 1.0, 0.0), (1.0, -1.0, 1.0, 1.0))  # an end on the other
    assert crosses((0.0, 0.0, 2.0, 0.0), (1.0, 0.0, 3.0, 0.0))  # collinear, overlapping
    assert not crosses((0.0, 0.0, 1.0, 0.0), (2.0, 0.0, 3.0, 0.0))  # collinear, apart
    assert not crosses((0.0, 0.0, 1.0, 1.0), (0.0, 1.0, 0.4, 0.7))


def test_a_box_is_its_four_sides_and_holds_its_inside() -> None:
    box = Wall("box", (0.0, 0.0), (2.0, 1.0))
    assert box.segments() == ((0, 0, 2, 0), (2, 0, 2, 1), (2, 1, 0, 1), (0, 1, 0, 0))
    assert box.inside(1.0, 0.5) and not box.inside(2.0, 0.5) and not WALL.inside(100.0, 0.0)


@pytest.mark.parametrize(
    ("kind", "a", "b", "message"),
    [
        ("segment", (1.0, 1.0), (1.0, 1.0), "length > 0"),
        ("box", (0.0, 0.0), (1.0, 0.0), "min must be below max"),
        ("segment", (0.0, math.inf), (1.0, 1.0), "finite"),
        ("circle", (0.0, 0.0), (1.0, 1.0), "must be one of segment, box"),
    ],
)
def test_a_bad_wall_is_refused(kind: str, a: tuple[float, float], b: tuple[float, float], message: str) -> None:
    with pytest.raises(SwarmfwError, match=message):
        Wall(kind, a, b)


@pytest.mark.parametrize("occlusion", ["walls", "walls+bodies"])
def test_a_frame_crosses_no_wall(occlusion: str) -> None:
    world = world_with(occlusion, (WALL,), robots=2)
    world.place(1, 150.0, 0.0, 0.0)  # behind the wall, seen from the station
    world.place(2, 0.0, 200.0, 0.0)  # in the open
    assert heard_by(world, 1) == [2]
    assert heard_by(world, 0) == [2]


def test_without_occlusion_the_wall_blocks_no_frame() -> None:
    world = world_with("none", (WALL,), robots=2)
    world.place(1, 150.0, 0.0, 0.0)
    world.place(2, 0.0, 200.0, 0.0)
    assert heard_by(world, 1) == [0, 2]


def test_a_robot_between_two_others_blocks_them_only_with_bodies() -> None:
    for occlusion, expected in (("walls", [0, 1, 2]), ("walls+bodies", [0, 2])):
        world = world_with(occlusion, (), robots=3)
        world.place(1, -100.0, 200.0, 0.0)
        world.place(2, 0.0, 200.0, 1.0)  # on the line from robot 1 to robot 3
        world.place(3, 100.0, 200.0, 2.0)
        assert heard_by(world, 3) == expected, occlusion


def test_the_station_has_no_body_that_blocks() -> None:
    world = world_with("walls+bodies", (), robots=2)
    world.place(1, -100.0, 0.0, 0.0)
    world.place(2, 100.0, 0.0, 0.0)
    assert heard_by(world, 1) == [0, 2]


def test_a_robot_driving_into_a_wall_stops_at_it() -> None:
    world = world_with("none", (Wall("box", (100.0, -100.0), (150.0, 100.0)),), robots=1)
    world.place(1, 50.0, 0.0, 0.0)  # heading at the box's left side
    for _ in range(60):  # 6 s at 25 cm/s: 150 cm of driving, 100 cm past the side
        world.advance({1: TickOutputs(25.0, 25.0, (), False, Telemetry(0, 0))})
    x, y, _ = world.pose(1)
    # it stops up to (speed x step) = 2.5 cm short of touching, as it would at a robot (worldsim/physics.py)
    assert 100.0 - 8.5 - 2.6 < x <= 100.0 - 8.5 + 0.5
    assert abs(y) < 1e-6


def test_no_robot_starts_in_a_box_or_on_a_wall() -> None:
    box = Wall("box", (-120.0, -120.0), (0.0, 0.0))
    params = WorldParams(walls=(box, WALL), start="cluster")
    world = World(params, robots=30, seed=4)
    for robot_id in world.robot_ids:
        x, y, _ = world.pose(robot_id)
        assert not box.inside(x, y)
        assert all(_gap(x, y, side) >= 8.5 + 2.0 for side in wall_segments((box, WALL)))


def _gap(x: float, y: float, side: tuple[float, float, float, float]) -> float:
    from worldsim.walls import distance2_to_segment

    return math.sqrt(distance2_to_segment(x, y, side))


def test_occlusion_without_walls_or_bodies_in_the_way_moves_nothing() -> None:
    """A ring of robots around the station: no wall, so "walls" gives the trajectory of "none", bit for bit."""
    runs = []
    for occlusion in ("none", "walls"):
        world = world_with(occlusion, (), robots=6)
        trace = []
        for step in range(40):
            world.advance({i: TickOutputs(5.0, 6.0, (bytes([step]),), False, Telemetry(0, 0)) for i in world.ids})
            trace.append((world.sense(), [world.pose(i) for i in world.robot_ids]))
        runs.append(trace)
    assert runs[0] == runs[1]


coordinate = st.floats(min_value=-400.0, max_value=400.0, allow_nan=False)
point = st.tuples(coordinate, coordinate)
segment = st.tuples(coordinate, coordinate, coordinate, coordinate).filter(lambda s: s[:2] != s[2:])
axis = st.sampled_from([0.0, 50.0, -50.0, 100.0, 125.0])  # cell borders and ends exactly on them


@settings(max_examples=examples(200), deadline=None)
@given(
    st.lists(segment | st.tuples(axis, coordinate, axis, coordinate).filter(lambda s: s[:2] != s[2:]), max_size=12),
    st.lists(point | st.tuples(axis, axis), max_size=25),
    st.lists(st.tuples(point | st.tuples(axis, axis), point | st.tuples(axis, axis)), min_size=1, max_size=20),
)
def test_the_grid_gives_the_verdicts_of_a_scan(
    walls: list[tuple[float, float, float, float]],
    bodies: list[tuple[float, float]],
    links: list[tuple[tuple[float, float], tuple[float, float]]],
) -> None:
    sight = Sight(walls, True, 8.5)
    filed = sight.file_bodies((k, x, y) for k, (x, y) in enumerate(bodies))
    for (xi, yi), (xj, yj) in links:
        for i, j in ((-1, -2), (0, 1)):  # ends that are no body, and ends that are bodies 0 and 1
            assert sight.blocked(i, xi, yi, j, xj, yj, filed) == sight.blocked_brute(i, xi, yi, j, xj, yj, filed)
