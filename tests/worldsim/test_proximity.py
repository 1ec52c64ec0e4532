"""The proximity sensor (worldsim/proximity.py): hand-placed robots and walls, the rays in the robot's own frame,
the envelope that carries them, and nothing at all when it is off."""

from __future__ import annotations

import math

import pytest

from base.errors import SwarmfwError
from base.hal import TickInputs
from protocol import checks
from protocol.envelope import EnvelopeError, decode_sensor, encode_sensor
from worldsim.params import WorldParams
from worldsim.proximity import Proximity
from worldsim.walls import Wall
from worldsim.world import World

RADIUS = 8.5
WALL_AT_X_50 = Wall("segment", (50.0, -500.0), (50.0, 500.0))


def proximity_world(rays: int, walls: tuple[Wall, ...] = (), robots: int = 2) -> World:
    return World(WorldParams(walls=walls, proximity_rays=rays, proximity_range_cm=100.0), robots=robots, seed=1)


def test_four_rays_read_a_wall_ahead_a_robot_to_the_left_and_range_elsewhere() -> None:
    world = proximity_world(4, (WALL_AT_X_50,))
    world.place(1, 0.0, 300.0, 0.0)  # facing +x, the wall 50 cm ahead of its centre
    world.place(2, 0.0, 340.0, 0.0)  # 40 cm to its left (+y): 40 - 2 radii between the rims
    inputs = world.sense()
    assert inputs[1].proximity_cm == pytest.approx((50.0 - RADIUS, 40.0 - 2 * RADIUS, 100.0, 100.0))
    assert inputs[0].proximity_cm == ()  # the station has no sensor


def test_the_rays_turn_with_the_robot() -> None:
    world = proximity_world(4, (WALL_AT_X_50,))
    world.place(1, 0.0, 300.0, math.pi / 2)  # facing +y: the wall is now to its right (ray 3)
    world.place(2, 0.0, -300.0, 0.0)
    assert world.sense()[1].proximity_cm == pytest.approx((100.0, 100.0, 100.0, 50.0 - RADIUS))


def test_a_dead_body_is_still_an_obstacle() -> None:
    world = proximity_world(1)
    world.place(1, 0.0, 300.0, 0.0)
    world.place(2, 60.0, 300.0, 0.0)
    world.kill(2)
    assert world.sense()[1].proximity_cm == pytest.approx((60.0 - 2 * RADIUS,))


def test_a_ray_misses_what_is_beside_it_and_beyond_its_range() -> None:
    sensor = Proximity([(200.0, -10.0, 200.0, 10.0)], 1, 100.0, RADIUS)
    readings = sensor.read([(1, 0.0, 0.0, 0.0), (2, 50.0, 2 * RADIUS + 0.1, 0.0)])
    assert readings[1] == (100.0,)  # the wall is 191.5 cm from the rim; robot 2 passes just beside the ray
    assert sensor.read([(1, 0.0, 0.0, 0.0), (2, 10.0, 0.0, 0.0)])[1] == (0.0,)  # overlapping bodies touch


def test_off_by_default_no_reading_and_the_envelope_of_before() -> None:
    world = World(WorldParams(walls=(WALL_AT_X_50,)), robots=2, seed=1)
    assert all(inputs.proximity_cm == () for inputs in world.sense().values())
    plain = TickInputs(3, (), 0.5)
    assert len(encode_sensor(7, plain)) == len(encode_sensor(7, TickInputs(3, (), 0.5, ()))) and decode_sensor(
        encode_sensor(7, plain)
    ) == (7, plain)


def test_the_sensor_envelope_carries_the_readings_exactly_and_refuses_bad_ones() -> None:
    inputs = TickInputs(3, (), 0.5, (41.5, 100.0, 0.0, 1 / 3))
    assert decode_sensor(encode_sensor(7, inputs)) == (7, inputs)
    import msgpack

    fields = list(msgpack.unpackb(encode_sensor(7, inputs)))
    for bad, reason in (
        ([1.0, -1.0], checks.OUT_OF_RANGE),
        ([1.0, math.inf], checks.OUT_OF_RANGE),
        ([1], checks.BAD_TYPE),
        ([1.0] * 33, checks.BAD_LENGTH),
    ):
        with pytest.raises(EnvelopeError) as failed:
            decode_sensor(msgpack.packb([*fields[:4], bad]))
        assert failed.value.reason == reason


@pytest.mark.parametrize(
    ("key", "value"), [("proximity_rays", 33), ("proximity_rays", -1), ("proximity_range_cm", 0.0)]
)
def test_bad_sensor_parameters_are_refused(key: str, value: float) -> None:
    with pytest.raises(SwarmfwError, match=key):
        WorldParams(**{key: value})  # type: ignore[arg-type]
