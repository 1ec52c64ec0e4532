"""The experiment's metrics on hand-made scenes: robots at their position (Fig. 6), labels covered and all labels
occupied (Fig. 7's text and caption), exchanges, the two windows and their spreads."""

from __future__ import annotations

import pytest

from agent.fsm import State
from base.hal import Telemetry
from deploy.experiment.metrics import Metrics, pattern_labels
from deploy.experiment.stats import percentile, spread
from deploy.experiment.stepper import InProcessAgents, StepDriver
from tests.helpers.stand_ins import LineTree, Scripted
from worldsim.params import WorldParams
from worldsim.world import World

JOINED, GO_UP, FREE = int(State.JOINED), int(State.GO_UP), int(State.FREE)
JOINING, GO_DOWN = int(State.JOINING), int(State.GO_DOWN)


def test_pattern_labels_are_the_first_k() -> None:
    assert pattern_labels(LineTree(n_labels=9), 9) == range(1, 10)
    assert pattern_labels(LineTree(n_labels=9), 6) == range(1, 7)
    assert pattern_labels(LineTree(n_labels=3), 5) == range(1, 4)


class Scene:
    """A hand-made scene: robots placed and reporting fixed telemetry, stepped through a world and measured.

    LineTree puts label k at (100 * (k - 1), 0) cm."""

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


def test_at_position_needs_joined_the_label_and_the_tolerance() -> None:
    scene = Scene(robots=3)
    scene.put(1, 0.0, 0.0, JOINED, 1)  # on the station: label 1
    scene.put(2, 105.0, 8.0, JOINED, 2)  # 9.4 cm from label 2's spot
    scene.put(3, 200.0, 11.0, JOINED, 3)  # 11 cm from label 3's spot: out of tolerance
    metrics = scene.step()
    assert metrics.robots_at_position[-1] == pytest.approx(2 / 3)
    assert metrics.formed_step is None
    assert metrics.labels_covered[-1] == 1.0  # every spot has a robot within 30 cm
    assert metrics.all_labels_occupied[-1] == 0  # but spot 3 has nobody within 10 cm
    scene.put(3, 200.0, 5.0, JOINING, 3)  # near, but not Joined
    metrics = scene.step()
    assert metrics.robots_at_position[-1] == pytest.approx(2 / 3)
    assert metrics.all_labels_occupied[-1] == 1  # a robot on the spot occupies it, whatever its state
    scene.put(3, 200.0, 5.0, JOINED, 2)  # Joined, near label 3, but holding label 2
    metrics = scene.step()
    assert metrics.robots_at_position[-1] == pytest.approx(2 / 3)
    scene.put(3, 200.0, 5.0, JOINED, 3)
    metrics = scene.step()
    assert metrics.robots_at_position[-1] == 1.0
    assert metrics.formed_step == 3
    assert metrics.summary()["after_formation"] == {
        "from_step": 3,
        "steps": 1,
        "robots_at_position": {"mean": 1.0, "p10": 1.0, "median": 1.0, "p90": 1.0},
        "labels_covered": {"mean": 1.0, "p10": 1.0, "median": 1.0, "p90": 1.0},
        "all_labels_occupied": 1.0,
        "joined": {"mean": 1.0, "p10": 1.0, "median": 1.0, "p90": 1.0},
        "exchanges_per_1000_steps": 0.0,
    }


def test_at_position_is_a_share_of_robots_and_each_label_counts_once() -> None:
    scene = Scene(robots=4, labels=2)  # two labels, two robots more
    scene.put(1, 0.0, 0.0, JOINED, 1)
    scene.put(2, 100.0, 8.6, JOINED, 2)
    scene.put(3, 100.0, -8.6, JOINED, 2)  # a second claimant of label 2, within 10 cm too
    scene.put(4, -300.0, 0.0, FREE, 0)
    metrics = scene.step()
    assert metrics.robots_at_position[-1] == 0.5  # 2 labels in place, 4 robots
    assert metrics.joined[-1] == 0.75
    assert metrics.labels_covered[-1] == 1.0 and metrics.all_labels_occupied[-1] == 1


def test_a_go_down_robot_beside_its_spot_covers_it_but_does_not_occupy_it() -> None:
    scene = Scene(robots=3)
    scene.put(1, 0.0, 0.0, JOINED, 1)
    scene.put(2, 100.0, 0.0, JOINED, 2)
    scene.put(3, 200.0, 0.0, JOINED, 3)
    scene.step()  # formed at step 0
    scene.put(2, 100.0, 25.0, GO_DOWN, 3)  # stepped 25 cm aside for its successor: still a base station
    scene.put(3, 160.0, 0.0, GO_UP, 2)  # on its way up: 40 cm from spot 3, 60 cm from spot 2
    metrics = scene.step()
    assert metrics.labels_covered[-1] == pytest.approx(2 / 3)  # spot 2 covered by the GoDown robot, 3 by nobody
    assert metrics.all_labels_occupied[-1] == 0
    assert metrics.robots_at_position[-1] == pytest.approx(1 / 3)
    scene.put(3, 200.0, 0.0, GO_UP, 2)  # back on spot 3: every spot covered, spot 2 still only beside
    metrics = scene.step()
    assert metrics.labels_covered[-1] == 1.0
    assert metrics.all_labels_occupied[-1] == 0  # the GoDown robot 25 cm beside spot 2 does not occupy it
    window = metrics.summary()["after_formation"]
    assert isinstance(window, dict)
    assert window["from_step"] == 0 and window["steps"] == 3
    assert window["all_labels_occupied"] == pytest.approx(1 / 3)
    assert window["labels_covered"] == {
        "mean": pytest.approx(8 / 9, abs=1e-6),
        "p10": pytest.approx(2 / 3 + 0.2 * (1 / 3), abs=1e-6),
        "median": 1.0,
        "p90": 1.0,
    }
    assert window["robots_at_position"]["median"] == pytest.approx(1 / 3, abs=1e-6)


def test_percentiles_interpolate_between_order_statistics() -> None:
    assert percentile([0.0, 10.0], 0.1) == pytest.approx(1.0)
    assert percentile([5.0], 0.9) == 5.0
    values = [float(v) for v in (7, 3, 0, 10, 1, 9, 2, 8, 4, 6, 5)]  # 0..10 shuffled
    assert spread(values) == {"mean": 5.0, "p10": 1.0, "median": 5.0, "p90": 9.0}
    assert spread([0.0, 0.0, 0.0, 1.0]) == {"mean": 0.25, "p10": 0.0, "median": 0.0, "p90": pytest.approx(0.7)}
    with pytest.raises(ValueError):
        percentile([], 0.5)


def test_the_windows_start_at_formation_and_after_the_settling_steps() -> None:
    scene = Scene(robots=2, labels=2)
    scene.put(1, 0.0, 0.0, JOINED, 1)
    scene.put(2, 100.0, 0.0, JOINING, 2)
    scene.step()
    scene.step()
    scene.put(2, 100.0, 0.0, JOINED, 2)  # formed at step 2
    for _ in range(4):
        scene.step()
    scene.robots[2].telemetry = Telemetry(GO_UP, 2)
    scene.step()
    scene.robots[2].telemetry = Telemetry(JOINED, 2)  # an exchange completes at step 7
    metrics = scene.step()
    summary = metrics.summary()
    assert summary["formed_step"] == 2
    assert summary["exchanges"] == 1 and summary["exchanges_per_1000_steps"] == 125.0
    formed, settled = summary["after_formation"], metrics.window(4)  # the steps from 4 on
    assert formed is not None and settled is not None
    assert summary["after_step_2000"] == metrics.window(0)  # a run of 8 steps: the late window is the whole run
    assert (formed["from_step"], formed["steps"], settled["from_step"], settled["steps"]) == (2, 6, 4, 4)
    assert formed["joined"] == {"mean": pytest.approx(11 / 12), "p10": 0.75, "median": 1.0, "p90": 1.0}
    assert settled["exchanges_per_1000_steps"] == 250.0
    assert settled["robots_at_position"]["mean"] == pytest.approx(7 / 8)


def test_a_run_that_never_forms_has_every_metric_over_the_whole_run() -> None:
    scene = Scene(robots=2)
    scene.put(1, 0.0, 0.0, JOINED, 1)  # label 1 in place, label 2 never: the pattern never forms
    for _ in range(10):
        metrics = scene.step()
    summary = metrics.summary()
    assert summary["formed_step"] is None
    whole_run = {
        "from_step": 0,
        "steps": 10,
        "robots_at_position": {"mean": 0.5, "p10": 0.5, "median": 0.5, "p90": 0.5},
        "labels_covered": {"mean": 0.5, "p10": 0.5, "median": 0.5, "p90": 0.5},
        "all_labels_occupied": 0.0,
        "joined": {"mean": 0.5, "p10": 0.5, "median": 0.5, "p90": 0.5},
        "exchanges_per_1000_steps": 0.0,
    }
    assert summary["after_formation"] == whole_run  # both windows are empty, so both are the whole run
    assert summary["after_step_2000"] == whole_run
    assert metrics.window(20) == whole_run
    assert summary["exchanges_per_1000_steps"] == 0.0
    assert summary["min_soc"] == pytest.approx(1.0 - 10 * 0.2 * 0.1 / 720.0, abs=1e-4)
    assert summary["depleted"] == 0
    assert len(metrics.soc) == 2 and all(len(series) == 10 for series in metrics.soc)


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
