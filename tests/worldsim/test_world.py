"""The world's step loop and metrics: determinism, inputs, telemetry, in-place/network/exchange bookkeeping."""

from __future__ import annotations

import hashlib
import struct

import pytest

from agent.fsm import NO_LABEL, State
from base.errors import SwarmfwError
from base.hal import Telemetry, TickOutputs
from tests.helpers.stand_ins import Circler, LineTree, Scripted
from worldsim.metrics import Metrics, pattern_labels
from worldsim.params import RadioParams, WorldParams
from worldsim.world import World

JOINED, GO_UP, FREE = int(State.JOINED), int(State.GO_UP), int(State.FREE)


def circle_run(seed: int, steps: int = 300, params: WorldParams | None = None) -> World:
    world = World(LineTree(n_labels=5), params or WorldParams(), robots=5, seed=seed)
    controllers = {i: Circler(i) for i in world.ids}
    for _ in range(steps):
        inputs = world.sense()
        world.advance({i: controllers[i].tick(inputs[i]) for i in inputs})
    return world


def test_same_seed_same_trajectory_different_seed_different() -> None:
    first = circle_run(7).metrics.trajectory_sha256
    assert circle_run(7).metrics.trajectory_sha256 == first
    assert circle_run(8).metrics.trajectory_sha256 != first


def test_the_trajectory_depends_on_the_radio() -> None:
    quiet = WorldParams(radio=RadioParams(range_cm=1.0))
    assert circle_run(7, params=quiet).metrics.trajectory_sha256 != circle_run(7).metrics.trajectory_sha256


def test_radio_noise_does_not_move_the_starting_cluster() -> None:
    noisy = WorldParams(radio=RadioParams(bearing_noise_rad=0.1))
    plain = World(LineTree(), WorldParams(), robots=4, seed=3)
    assert [World(LineTree(), noisy, robots=4, seed=3).pose(i) for i in range(5)] == [plain.pose(i) for i in range(5)]


def test_trajectory_digest_is_quantised_poses_in_id_order() -> None:
    world = World(LineTree(), WorldParams(), robots=2, seed=1)
    world.place(1, 10.04, -3.0, 0.5)
    world.place(2, -7.5, 2.25, -1.0)
    world.advance({})
    expected = hashlib.sha256(struct.pack("<6i", 100, -30, 500, -75, 22, -1000)).hexdigest()
    assert world.metrics.trajectory_sha256 == expected


def test_sense_covers_every_live_agent_with_the_tick_and_gauge() -> None:
    world = World(LineTree(), WorldParams(), robots=3, seed=1)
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
    world = World(LineTree(), WorldParams(), robots=9, seed=5)
    for robot_id in world.robot_ids:
        x, y, _ = world.pose(robot_id)
        assert 30.0 <= (x * x + y * y) ** 0.5 <= 120.0
        assert world.telemetry(robot_id) == Telemetry(FREE, NO_LABEL)


def test_telemetry_is_the_last_reported_one() -> None:
    world = World(LineTree(), WorldParams(), robots=2, seed=1)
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
        World(LineTree(), WorldParams(), robots=0, seed=1)


def test_pattern_labels_are_the_first_k() -> None:
    assert pattern_labels(LineTree(n_labels=9), 9) == range(1, 10)
    assert pattern_labels(LineTree(n_labels=9), 6) == range(1, 7)
    assert pattern_labels(LineTree(n_labels=3), 5) == range(1, 4)


class Scene:
    """A hand-made scene: robots placed and reporting fixed telemetry, stepped through the world."""

    def __init__(self, robots: int, labels: int = 3) -> None:
        self.world = World(LineTree(n_labels=labels), WorldParams(), robots=robots, seed=1)
        self.robots = {i: Scripted() for i in self.world.ids}

    def put(self, robot_id: int, x: float, y: float, state: int, label: int) -> None:
        self.world.place(robot_id, x, y, 0.0)
        self.robots[robot_id].telemetry = Telemetry(state, label)

    def step(self) -> Metrics:
        inputs = self.world.sense()
        self.world.advance({i: self.robots[i].tick(inputs[i]) for i in inputs})
        return self.world.metrics


def test_in_place_needs_joined_the_label_and_the_tolerance() -> None:
    scene = Scene(robots=3)
    scene.put(1, 0.0, 0.0, JOINED, 1)  # on the station: label 1
    scene.put(2, 105.0, 8.0, JOINED, 2)  # 9.4 cm from label 2's spot
    scene.put(3, 200.0, 11.0, JOINED, 3)  # 11 cm from label 3's spot: out of tolerance
    metrics = scene.step()
    assert metrics.in_place_fraction[-1] == pytest.approx(2 / 3)
    assert metrics.formed_step is None
    assert metrics.covered_fraction[-1] == 1.0  # every spot has a robot within 30 cm
    assert metrics.network_available[-1] == 1
    scene.put(3, 200.0, 5.0, JOINING, 3)  # near, but not Joined
    metrics = scene.step()
    assert metrics.in_place_fraction[-1] == pytest.approx(2 / 3)
    scene.put(3, 200.0, 5.0, JOINED, 2)  # Joined, near label 3, but holding label 2
    metrics = scene.step()
    assert metrics.in_place_fraction[-1] == pytest.approx(2 / 3)
    scene.put(3, 200.0, 5.0, JOINED, 3)
    metrics = scene.step()
    assert metrics.in_place_fraction[-1] == 1.0
    assert metrics.formed_step == 3
    summary = metrics.summary()
    assert summary["formed_step"] == 3
    assert summary["in_place_fraction_mean"] == 1.0
    assert summary["joined_fraction_mean"] == 1.0
    assert summary["network_available_fraction"] == 1.0


JOINING = int(State.JOINING)


def test_network_needs_every_spot_covered_and_means_start_at_formation() -> None:
    scene = Scene(robots=3)
    scene.put(1, 0.0, 0.0, JOINED, 1)
    scene.put(2, 100.0, 0.0, JOINED, 2)
    scene.put(3, 200.0, 0.0, JOINED, 3)
    scene.step()  # formed at step 0
    scene.put(3, 240.0, 0.0, int(State.GO_DOWN), 3)  # 40 cm away: spot 3 uncovered
    metrics = scene.step()
    assert metrics.network_available[-1] == 0
    assert metrics.covered_fraction[-1] == pytest.approx(2 / 3)
    summary = metrics.summary()
    assert summary["formed_step"] == 0
    assert summary["network_available_fraction"] == 0.5
    assert summary["in_place_fraction_mean"] == pytest.approx((1.0 + 2 / 3) / 2)
    assert summary["joined_fraction_mean"] == pytest.approx((1.0 + 2 / 3) / 2)


def test_exchanges_count_go_up_to_joined() -> None:
    scene = Scene(robots=2)
    scene.put(1, 0.0, 0.0, JOINED, 1)
    scene.put(2, 100.0, 0.0, JOINED, 2)
    scene.step()
    for state in (int(State.UP_ASKING), GO_UP, GO_UP, JOINED, JOINED, GO_UP, JOINED):
        scene.robots[2].telemetry = Telemetry(state, 2)
        scene.step()
    scene.robots[1].telemetry = Telemetry(int(State.GO_DOWN), 1)
    scene.step()
    scene.robots[1].telemetry = Telemetry(JOINED, 1)  # GoDown -> Joined is not an exchange
    metrics = scene.step()
    assert metrics.exchanges == 2


def test_never_formed_means_are_none_and_min_soc_counts_robots_only() -> None:
    scene = Scene(robots=2)
    for _ in range(10):
        metrics = scene.step()
    summary = metrics.summary()
    assert summary["formed_step"] is None
    assert summary["joined_fraction_mean"] is None
    assert summary["network_available_fraction"] is None
    assert summary["min_soc"] == pytest.approx(1.0 - 0.2 * 1.0 / 720.0, abs=1e-6)
    assert summary["depleted"] == 0
    assert len(metrics.soc) == 2 and all(len(series) == 10 for series in metrics.soc)
