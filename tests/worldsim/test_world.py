"""The world's step: determinism, inputs, telemetry, bodies removed by faults (the metrics are tested in deploy)."""

from __future__ import annotations

import hashlib
import struct
from collections.abc import Mapping

import pytest

from agent.fsm import NO_LABEL, State
from base.errors import SwarmfwError
from base.hal import Telemetry, TickInputs, TickOutputs
from deploy.experiment.metrics import Metrics
from deploy.experiment.stepper import InProcessAgents, StepDriver
from tests.helpers.stand_ins import Circler, LineTree
from worldsim.params import RadioParams, WorldParams
from worldsim.world import World

JOINED, GO_UP, FREE = int(State.JOINED), int(State.GO_UP), int(State.FREE)


class Digest:
    """A world whose every step is digested (the experiment's trajectory hash, without the experiment)."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.metrics = Metrics(LineTree(n_labels=5), world.params, len(world.robot_ids))

    def sense(self) -> dict[int, TickInputs]:
        return self.world.sense()

    def advance(self, outputs: Mapping[int, TickOutputs]) -> None:
        step = self.world.step
        self.world.advance(outputs)
        self.metrics.record(step, self.world.columns())


def circle_run(seed: int, steps: int = 300, params: WorldParams | None = None) -> str:
    world = World(params or WorldParams(), robots=5, seed=seed)
    digest = Digest(world)
    StepDriver(digest, InProcessAgents({i: Circler(i) for i in world.ids})).run(steps)
    return digest.metrics.trajectory_sha256


def test_same_seed_same_trajectory_different_seed_different() -> None:
    first = circle_run(7)
    assert circle_run(7) == first
    assert circle_run(8) != first


def test_the_trajectory_depends_on_the_radio() -> None:
    quiet = WorldParams(radio=RadioParams(range_cm=1.0))
    assert circle_run(7, params=quiet) != circle_run(7)


def test_radio_noise_does_not_move_the_starting_cluster() -> None:
    noisy = WorldParams(radio=RadioParams(bearing_noise_rad=0.1))
    plain = World(WorldParams(), robots=4, seed=3)
    assert [World(noisy, robots=4, seed=3).pose(i) for i in range(5)] == [plain.pose(i) for i in range(5)]


def test_trajectory_digest_is_quantised_poses_in_id_order() -> None:
    digest = Digest(World(WorldParams(), robots=2, seed=1))
    digest.world.place(1, 10.04, -3.0, 0.5)
    digest.world.place(2, -7.5, 2.25, -1.0)
    digest.advance({})
    expected = hashlib.sha256(struct.pack("<6i", 100, -30, 500, -75, 22, -1000)).hexdigest()
    assert digest.metrics.trajectory_sha256 == expected


def test_sense_covers_every_live_agent_with_the_tick_and_gauge() -> None:
    world = World(WorldParams(), robots=3, seed=1)
    assert world.ids == (0, 1, 2, 3)
    inputs = world.sense()
    assert sorted(inputs) == [0, 1, 2, 3]
    assert all(i.tick == 0 and i.battery_soc == 1.0 and i.frames == () for i in inputs.values())
    world.advance({})
    world.advance({})
    assert world.step == 2
    assert {i.tick for i in world.sense().values()} == {2}
    assert world.pose(0) == (0.0, 0.0, 0.0)
    assert world.soc(0) == 1.0 and world.alive(0)


def test_starting_cluster_is_around_the_station_and_robots_start_free() -> None:
    world = World(WorldParams(), robots=9, seed=5)
    for robot_id in world.robot_ids:
        x, y, _ = world.pose(robot_id)
        assert 30.0 <= (x * x + y * y) ** 0.5 <= 120.0
        assert world.telemetry(robot_id) == Telemetry(FREE, NO_LABEL)


def test_telemetry_is_the_last_reported_one() -> None:
    world = World(WorldParams(), robots=2, seed=1)
    joined = Telemetry(JOINED, 2)
    world.advance({1: TickOutputs(0.0, 0.0, (), True, joined), 0: TickOutputs(0.0, 0.0, (), False, Telemetry(3, 0))})
    world.advance({})  # nobody answers: the last report stands
    assert world.telemetry(1) == joined
    assert world.telemetry(0) == Telemetry(3, 0)
    assert world.telemetry(2) == Telemetry(FREE, NO_LABEL)
    with pytest.raises(KeyError):
        world.telemetry(3)


def test_a_world_needs_a_robot() -> None:
    with pytest.raises(SwarmfwError, match="at least 1 robot"):
        World(WorldParams(), robots=0, seed=1)


def test_a_killed_robot_stops_falls_silent_and_stays_as_an_obstacle() -> None:
    world = World(WorldParams(), robots=2, seed=1)
    world.place(1, 0.0, 100.0, 0.0)
    world.place(2, 0.0, -100.0, 0.0)
    world.advance({1: TickOutputs(10.0, 10.0, (b"hi",), False, Telemetry(JOINED, 1))})
    assert [f.sender for f in world.sense()[2].frames] == [1]
    pose = world.pose(1)
    world.kill(1)
    assert not world.alive(1) and world.columns().alive == (False, True)
    assert 1 not in world.sense()
    world.advance({1: TickOutputs(25.0, 25.0, (b"ghost",), True, Telemetry(JOINED, 1))})
    assert world.pose(1) == pose  # it neither moves nor talks
    assert all(f.sender != 1 for f in world.sense()[2].frames)
    assert world.soc(1) > 0.9  # killed, not emptied


def test_a_revived_robot_moves_again() -> None:
    world = World(WorldParams(), robots=2, seed=1)
    world.place(1, 0.0, 100.0, 0.0)
    world.place(2, 0.0, -100.0, 0.0)
    world.kill(1)
    assert world.revive(1) and world.alive(1)
    world.advance({1: TickOutputs(25.0, 25.0, (), False, Telemetry(FREE, NO_LABEL))})
    assert world.pose(1)[0] == pytest.approx(2.5)  # a tenth of a second at 25 cm/s along its heading


def test_an_emptied_battery_kills_at_once() -> None:
    world = World(WorldParams(), robots=2, seed=1)
    world.empty_battery(2)
    assert not world.alive(2) and world.alive(1)
    assert world.soc(2) == 0.0


def test_reset_telemetry_forgets_the_last_report() -> None:
    world = World(WorldParams(), robots=1, seed=1)
    world.advance({1: TickOutputs(0.0, 0.0, (), True, Telemetry(JOINED, 1))})
    world.reset_telemetry(1)
    assert world.telemetry(1) == Telemetry(FREE, NO_LABEL)


@pytest.mark.parametrize(("dead_body", "pushed"), [("pushable", True), ("static", False)])
def test_a_dead_body_is_pushed_off_only_when_pushable(dead_body: str, pushed: bool) -> None:
    world = World(WorldParams(dead_body=dead_body), robots=2, seed=1)
    world.place(1, 0.0, 0.0, 0.0)  # dies on the charger's pad
    world.place(2, -40.0, 0.0, 0.0)  # drives into it along +x
    world.kill(1)
    drive = {2: TickOutputs(20.0, 20.0, (), False, Telemetry(FREE, NO_LABEL))}
    for _ in range(40):
        world.advance(drive)
    assert (world.pose(1)[0] > 5.0) is pushed
    assert not world.alive(1)
