"""A world of several charging stations: ids, the chargers, the station_off switch and the start around the stations."""

from __future__ import annotations

import math
import random

import pytest

from base.errors import SwarmfwError
from tests.helpers.stand_ins import Scripted
from worldsim.params import WorldParams
from worldsim.physics import deal, spawn_forest
from worldsim.world import World

STATIONS = ((0.0, 0.0), (400.0, 0.0), (0.0, 400.0))


def forest_world(robots: int = 6, seed: int = 1, **params: object) -> World:
    homes = deal([2, 2, 2], robots)
    return World(WorldParams(**params), robots, seed, stations=STATIONS, homes=homes)  # type: ignore[arg-type]


def test_stations_are_agents_0_to_s_minus_1_and_robots_follow() -> None:
    world = forest_world()
    assert world.n_stations == 3 and world.station_ids == (0, 1, 2)
    assert world.ids == tuple(range(9)) and world.robot_ids == (3, 4, 5, 6, 7, 8)
    assert [world.pose(k) for k in range(3)] == [(0.0, 0.0, 0.0), (400.0, 0.0, 0.0), (0.0, 400.0, 0.0)]
    assert world.columns().robot_id == (3, 4, 5, 6, 7, 8)
    inputs = world.sense()
    assert sorted(inputs) == list(range(9))
    assert all(inputs[k].battery_soc == 1.0 for k in range(3))
    with pytest.raises(KeyError, match=r"no robot 2 in a world of robots 3\.\.8"):
        world.place(2, 0.0, 0.0, 0.0)
    with pytest.raises(KeyError, match="no station 3"):
        world.set_charger(3, False)


def test_station_0_is_the_origin_and_homes_name_stations() -> None:
    with pytest.raises(SwarmfwError, match="station 0 is the origin"):
        World(WorldParams(), 2, 1, stations=((5.0, 0.0), (100.0, 0.0)))
    with pytest.raises(SwarmfwError, match="homes"):
        World(WorldParams(), 2, 1, stations=STATIONS, homes=[0, 3])


def test_every_powered_pad_charges_its_nearest_robot() -> None:
    world = forest_world(robots=4, initial_soc=0.5)
    world.place(3, 400.0, 2.0, 0.0)  # on station 1's pad
    world.place(4, 1.0, 399.0, 0.0)  # on station 2's pad
    world.place(5, 0.0, 404.0, 0.0)  # on station 2's pad too, farther: not charged
    world.place(6, 200.0, 200.0, 0.0)  # on no pad
    before = list(world.columns().soc)
    for _ in range(20):
        world.advance({})
    after = world.columns().soc
    assert after[0] > before[0] and after[1] > before[1]
    assert after[2] < before[2] and after[3] < before[3]


def test_a_station_off_charges_nobody_and_reads_0_until_it_is_on_again() -> None:
    world = forest_world(robots=2, initial_soc=0.5)
    world.place(3, 400.0, 0.0, 0.0)
    world.set_charger(1, False)
    assert not world.charger_on(1) and world.charger_on(0)
    inputs = world.sense()
    assert inputs[1].battery_soc == 0.0 and inputs[0].battery_soc == 1.0 and world.soc(1) == 0.0
    start = world.columns().soc[0]
    for _ in range(10):
        world.advance({})
    assert world.columns().soc[0] < start  # it draws, and the pad pushes nothing
    world.set_charger(1, True)
    assert world.sense()[1].battery_soc == 1.0
    low = world.columns().soc[0]
    world.advance({})
    assert world.columns().soc[0] > low


def test_one_station_world_switched_off_charges_nobody() -> None:
    world = World(WorldParams(initial_soc=0.5), 1, 1)
    world.place(1, 0.0, 0.0, 0.0)
    world.set_charger(0, False)
    assert world.sense()[0].battery_soc == 0.0
    start = world.columns().soc[0]
    world.advance({})
    assert world.columns().soc[0] < start


def test_stations_hear_and_are_heard() -> None:
    world = forest_world(robots=2)
    world.place(3, 450.0, 0.0, 0.0)
    world.advance({1: Scripted(broadcasts=(b"st1",)).tick(world.sense()[1])})
    heard = world.sense()
    assert [frame.payload for frame in heard[3].frames] == [b"st1"]
    assert heard[2].frames == ()  # 566 cm from station 1: out of range


def test_deal_is_proportional_with_the_largest_remainders() -> None:
    assert deal([5, 5, 5], 15) == [0] * 5 + [1] * 5 + [2] * 5
    assert deal([4, 3, 3], 10) == [0] * 4 + [1] * 3 + [2] * 3
    assert deal([1, 1, 2], 5) == [0, 1, 2, 2, 2]  # shares 1.25, 1.25, 2.5: the largest remainder is station 2's
    assert len(deal([7, 2], 3)) == 3 and deal([7, 2], 3).count(0) == 2


@pytest.mark.parametrize("start", ["cluster", "spread"])
def test_the_forest_start_is_seeded_clear_of_every_station_and_spaced(start: str) -> None:
    params = WorldParams(start=start)
    homes = deal([4, 4, 4], 12)
    poses = spawn_forest(params, STATIONS, homes, random.Random("3/spawn"))
    assert poses == spawn_forest(params, STATIONS, homes, random.Random("3/spawn"))
    assert poses != spawn_forest(params, STATIONS, homes, random.Random("4/spawn"))
    gap = 2 * params.robot_radius_cm + params.spawn_clearance_cm
    for i, (x, y, _) in enumerate(poses):
        assert all(math.hypot(x - sx, y - sy) >= params.spawn_min_cm for sx, sy in STATIONS)
        assert all(math.hypot(x - ox, y - oy) >= gap for ox, oy, _ in poses[i + 1 :])
        if start == "cluster":  # around its own station
            sx, sy = STATIONS[homes[i]]
            assert math.hypot(x - sx, y - sy) <= params.spawn_max_cm + 1e-9


def test_the_world_starts_robots_around_their_homes() -> None:
    world = forest_world(robots=6, seed=2)
    columns = world.columns()
    for home, x, y in zip(deal([2, 2, 2], 6), columns.x_cm, columns.y_cm, strict=True):
        sx, sy = STATIONS[home]
        assert math.hypot(x - sx, y - sy) <= world.params.spawn_max_cm
