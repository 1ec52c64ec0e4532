"""Battery: Table III currents, the charger on the station spot, depletion, the voltage curve and jitter."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from agent.fsm import State
from base.errors import SwarmfwError
from base.hal import Telemetry, TickOutputs
from tests.helpers.stand_ins import Scripted
from worldsim.battery import CHARGE_KNOTS, DISCHARGE_KNOTS, EMPTY_DEPTH, Battery, _clamp, gauge_soc, interpolate
from worldsim.params import WorldParams
from worldsim.world import World

CAPACITY_AS = 200.0 * 3.6  # 200 mAh
JOINED = Telemetry(int(State.JOINED), 2)


def run(world: World, controllers: dict[int, Scripted], steps: int) -> None:
    for _ in range(steps):
        inputs = world.sense()
        world.advance({i: controllers[i].tick(inputs[i]) for i in inputs if i in controllers})


def test_table_iii_currents() -> None:
    battery = Battery(WorldParams())
    assert battery.draw_a(driving=False, processing=False) == pytest.approx(0.2)
    assert battery.draw_a(driving=True, processing=False) == pytest.approx(1.0)
    assert battery.draw_a(driving=False, processing=True) == pytest.approx(1.2)
    assert battery.draw_a(driving=True, processing=True) == pytest.approx(2.0)


@pytest.mark.parametrize(
    ("robot", "expected_a"),
    [
        (Scripted(), 0.2),  # idle electronics only
        (Scripted(20.0, 20.0), 1.0),  # driving
        (Scripted(-10.0, 10.0), 1.0),  # turning in place drives the wheels too
        (Scripted(processing_load=True, telemetry=JOINED), 1.2),  # Joined at rest
    ],
)
def test_soc_drop_over_steps_matches_the_current(robot: Scripted, expected_a: float) -> None:
    world = World(WorldParams(), robots=1, seed=3)
    steps = 200
    run(world, {0: Scripted(), 1: robot}, steps)
    assert world.soc(1) == pytest.approx(1.0 - expected_a * 0.1 * steps / CAPACITY_AS, abs=1e-9)
    assert world.soc(0) == 1.0


def test_a_missing_output_counts_as_idle() -> None:
    world = World(WorldParams(), robots=2, seed=3)
    run(world, {0: Scripted(), 1: Scripted(25.0, 25.0)}, 100)  # robot 2 never answers
    assert world.soc(2) == pytest.approx(1.0 - 0.2 * 10.0 / CAPACITY_AS)
    assert world.soc(1) == pytest.approx(1.0 - 1.0 * 10.0 / CAPACITY_AS)


def test_the_charger_raises_only_the_robot_on_the_pad() -> None:
    params = WorldParams(initial_soc=0.5)
    world = World(params, robots=3, seed=3)
    world.place(1, 3.0, -2.0, 0.5)  # within 8 cm of the station
    world.place(2, 0.0, 17.5, 0.0)  # touching robot 1, but its centre is off the spot
    world.place(3, 100.0, 0.0, 0.0)
    loaded = Scripted(processing_load=True, telemetry=JOINED)
    run(world, {0: Scripted(), 1: loaded, 2: loaded, 3: loaded}, 50)
    assert world.soc(1) == pytest.approx(0.5 + (15.0 - 1.2) * 5.0 / CAPACITY_AS)
    assert world.soc(2) == pytest.approx(0.5 - 1.2 * 5.0 / CAPACITY_AS)
    assert world.soc(3) == world.soc(2)


def test_only_the_nearest_robot_charges_and_never_above_full() -> None:
    params = WorldParams(charger_radius_cm=30.0)
    world = World(params, robots=2, seed=3)
    world.place(1, -15.0, 0.0, 0.0)
    world.place(2, 5.0, 0.0, 0.0)  # nearer
    run(world, {0: Scripted(), 1: Scripted(), 2: Scripted()}, 30)
    assert world.soc(2) == 1.0
    assert world.soc(1) == pytest.approx(1.0 - 0.2 * 3.0 / CAPACITY_AS)


def test_depletion_makes_a_robot_dead_silent_and_deaf() -> None:
    params = WorldParams(initial_soc=0.01)  # 7.2 A·s
    world = World(params, robots=2, seed=3)
    world.place(1, 50.0, 0.0, 0.0)
    world.place(2, 100.0, 0.0, 0.0)
    hungry = Scripted(processing_load=True, broadcasts=(b"one",), telemetry=JOINED)  # 1.2 A: empty after 60 steps
    frugal = Scripted(broadcasts=(b"two",))  # 0.2 A
    controllers = {0: Scripted(), 1: hungry, 2: frugal}
    run(world, controllers, 58)
    assert world.alive(1)
    run(world, controllers, 4)
    assert not world.alive(1)
    assert world.alive(2)
    assert world.columns().alive == (False, True)
    assert world.soc(1) == 0.0
    pose = world.pose(1)
    heard_by_1 = len(hungry.heard)
    sent_before = world.medium.stats.dead
    run(world, controllers, 10)
    assert 1 not in world.sense()
    assert len(hungry.heard) == heard_by_1  # no more inputs
    assert world.pose(1) == pose  # stopped where it died
    assert world.medium.stats.dead == sent_before  # a dead robot is not even asked to tick
    assert all(frame.sender != 1 for inputs in frugal.heard[-5:] for frame in inputs.frames)
    assert world.telemetry(1) == JOINED  # its last report
    # outputs handed in for a dead robot are dropped and counted, never delivered
    world.advance({1: TickOutputs(25.0, 25.0, (b"ghost",), True, JOINED)})
    assert world.medium.stats.dead == sent_before + 1
    assert world.pose(1) == pose
    assert all(frame.sender != 1 for frames in world.sense().values() for frame in frames.frames)


def test_reference_knots() -> None:
    assert DISCHARGE_KNOTS == ((0.0, 4.2), (0.25, 3.7), (0.75, 3.2), (1.0, 2.2))
    assert CHARGE_KNOTS == ((0.0, 4.2), (0.1, 4.15), (0.4, 3.8), (1.0, 2.2))


def test_voltage_curve_gauge_at_the_knots() -> None:
    assert pytest.approx(0.875) == EMPTY_DEPTH
    params = WorldParams(battery_curve=True)
    battery = Battery(params)
    assert battery.soc == 1.0
    capacity = battery.capacity_as
    battery.step(-0.25 * capacity, 1.0)  # 25 % consumed: 3.7 V on the discharge curve
    assert battery.soc == pytest.approx((3.7 - 2.7) / 1.5)
    battery.step(1e-9, 1.0)  # charging: 25 % consumed reads 3.975 V on the charge curve
    assert battery.soc == pytest.approx((3.975 - 2.7) / 1.5, abs=1e-6)
    battery.step(-0.25 * capacity, 1.0)  # 50 %: 3.45 V
    assert battery.soc == pytest.approx(0.5, abs=1e-6)
    assert not battery.empty
    battery.step(-0.375 * capacity + 1e-6, 1.0)  # just short of 87.5 %: 2.7 V
    assert not battery.empty
    battery.step(-1e-5, 1.0)
    assert battery.empty
    assert battery.soc == 0.0


@given(st.floats(0.0, 1.0), st.booleans())
def test_curve_gauge_is_within_0_1_and_monotone_in_charge(depth: float, charging: bool) -> None:
    knots = CHARGE_KNOTS if charging else DISCHARGE_KNOTS
    volts = interpolate(knots, depth)
    assert 2.2 <= volts <= 4.2
    assert gauge_soc(volts) >= gauge_soc(interpolate(knots, min(1.0, depth + 0.01)))
    assert 0.0 <= gauge_soc(volts) <= 1.0


def test_current_jitter_scales_each_robot_once_and_is_seeded() -> None:
    params = WorldParams(current_jitter=(0.8, 1.2))
    world = World(params, robots=5, seed=11)
    scales = world.current_scale
    assert all(0.8 <= s <= 1.2 for s in scales)
    assert len(set(scales)) == 5
    assert World(params, robots=5, seed=11).current_scale == scales
    assert World(params, robots=5, seed=12).current_scale != scales
    run(world, {i: Scripted() for i in range(6)}, 100)
    for robot_id, scale in zip(world.robot_ids, scales, strict=True):
        assert world.soc(robot_id) == pytest.approx(1.0 - 0.2 * scale * 10.0 / CAPACITY_AS)
    assert World(WorldParams(), robots=2, seed=11).current_scale == (1.0, 1.0)


@pytest.mark.parametrize(
    "change",
    [
        {"capacity_mah": 0.0},
        {"initial_soc": 1.5},
        {"current_jitter": (1.2, 0.8)},
        {"idle_current_a": -0.1},
        {"charger_radius_cm": float("nan")},
    ],
)
def test_bad_battery_parameters_are_user_errors(change: dict[str, Any]) -> None:
    with pytest.raises(SwarmfwError, match=next(iter(change))):
        dataclasses.replace(WorldParams(), **change)


@given(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1.0, 720.0]))
def test_the_clamp_is_min_of_max_to_the_sign_of_zero(value: float, high: float) -> None:
    assert repr(_clamp(value, high)) == repr(min(high, max(0.0, value)))
