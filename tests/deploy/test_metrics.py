"""The experiment's metrics on hand-made scenes: in place, covered, network, exchanges, means and their window."""

from __future__ import annotations

import pytest

from agent.fsm import State
from base.hal import Telemetry
from deploy.metrics import Metrics, pattern_labels
from deploy.stepper import InProcessAgents, StepDriver
from tests.helpers.stand_ins import LineTree, Scripted
from worldsim.params import WorldParams
from worldsim.world import World

JOINED, GO_UP, FREE = int(State.JOINED), int(State.GO_UP), int(State.FREE)


def test_pattern_labels_are_the_first_k() -> None:
    assert pattern_labels(LineTree(n_labels=9), 9) == range(1, 10)
    assert pattern_labels(LineTree(n_labels=9), 6) == range(1, 7)
    assert pattern_labels(LineTree(n_labels=3), 5) == range(1, 4)


class Scene:
    """A hand-made scene: robots placed and reporting fixed telemetry, stepped through a world and measured."""

    def __init__(self, robots: int, labels: int = 3) -> None:
        self.world = World(WorldParams(), robots=robots, seed=1)
        self.metrics = Metrics(LineTree(n_labels=labels), WorldParams(), robots)
        self.robots = {i: Scripted() for i in self.world.ids}
        self._driver = StepDriver(self.world, InProcessAgents(dict(self.robots)))
        self.removed: frozenset[int] = frozenset()

    def put(self, robot_id: int, x: float, y: float, state: int, label: int) -> None:
        self.world.place(robot_id, x, y, 0.0)
        self.robots[robot_id].telemetry = Telemetry(state, label)

    def step(self) -> Metrics:
        step = self.world.step
        self._driver.run(step + 1)
        self.metrics.record(step, self.world.columns(), self.removed)
        return self.metrics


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


def test_never_formed_means_cover_the_whole_run_and_min_soc_counts_robots_only() -> None:
    scene = Scene(robots=2)
    scene.put(1, 0.0, 0.0, JOINED, 1)  # label 1 in place, label 2 never: the pattern never forms
    for _ in range(10):
        metrics = scene.step()
    summary = metrics.summary()
    assert summary["formed_step"] is None
    assert summary["metrics_from_step"] == 0
    assert summary["joined_fraction_mean"] == pytest.approx(0.5)
    assert summary["in_place_fraction_mean"] == pytest.approx(0.5)
    assert summary["network_available_fraction"] == 0.0
    assert summary["min_soc"] == pytest.approx(1.0 - 10 * 0.2 * 0.1 / 720.0, abs=1e-4)
    assert summary["depleted"] == 0
    assert len(metrics.soc) == 2 and all(len(series) == 10 for series in metrics.soc)


def test_a_robot_removed_by_a_fault_is_not_depleted_nor_the_minimum() -> None:
    scene = Scene(robots=2)
    scene.step()
    scene.world.empty_battery(2)
    scene.removed = frozenset({2})
    summary = scene.step().summary()
    assert summary["depleted"] == 0
    assert summary["min_soc"] == pytest.approx(1.0, abs=1e-3)
    scene.world.empty_battery(1)  # not on purpose, as far as the metrics know
    assert scene.step().summary()["depleted"] == 1


def test_healed_is_the_first_step_the_survivors_hold_the_prefix_again() -> None:
    scene = Scene(robots=3)
    scene.put(1, 0.0, 0.0, JOINED, 1)
    scene.put(2, 100.0, 0.0, JOINED, 2)
    scene.put(3, 200.0, 0.0, JOINED, 3)
    scene.step()
    assert scene.metrics.healed_step is None  # nothing broke
    scene.world.kill(2)  # label 2's holder is gone: 2 live robots must hold labels 1 and 2
    scene.removed = frozenset({2})
    scene.metrics.disrupted(scene.world.step)
    scene.step()
    assert scene.metrics.healed_step is None
    assert scene.metrics.joined_live_fraction[-1] == 1.0  # both survivors Joined, one of them on label 3
    scene.put(3, 120.0, 0.0, JOINING, 2)  # moving up into the hole
    scene.step()
    assert scene.metrics.joined_live_fraction[-1] == 0.5
    scene.put(3, 125.0, 0.0, JOINED, 2)  # 25 cm off: within the 30 cm coverage tolerance
    scene.step()
    assert scene.metrics.healed_step == 3
    assert scene.metrics.summary()["healed_step"] == 3
    assert scene.metrics.joined_live_mean(2) == 0.75
