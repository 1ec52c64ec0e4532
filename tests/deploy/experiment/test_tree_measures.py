"""The per-tree measures of a forest (issue 19, point 5) on hand-made forests and hand-made step records: which robot
serves which tree, labels covered, all occupied, at position, min SoC, depleted and exchanges per tree, and a forest
of one tree measuring what the one-tree metrics measure."""

from __future__ import annotations

import dataclasses
import json
import random
import sys
from array import array
from pathlib import Path

import pytest

from agent.forest import Forest
from agent.fsm import NO_LABEL, State
from agent.tree import Tree, Vertex
from deploy.config.patterns import resolve_forest
from deploy.config.scenario import apply_overrides, default_scenario
from deploy.experiment.metrics import SETTLED_FROM_STEP, Metrics, healed_since, pattern_labels
from deploy.experiment.records import SceneForest, read_scene, scene_of, write_scene
from deploy.processes.run import run_inproc
from worldsim.params import WorldParams
from worldsim.world import RobotColumns

FREE, ASKING, JOINED = int(State.FREE), int(State.ASKING), int(State.JOINED)
GO_UP, GO_DOWN = int(State.GO_UP), int(State.GO_DOWN)


def two_trees() -> Forest:
    """Station 0 at the origin, station 1 at (300, 0). Tree 0: labels 2 (its charging spot), 4 at (0, 100), 6 at
    (0, 200); tree 1: labels 3 (its charging spot), 5 at (300, 100)."""
    return Forest(
        [(0.0, 0.0), (300.0, 0.0)],
        [
            Vertex(0, -1, -1.0, -1.0),
            Vertex(1, -1, -1.0, -1.0),
            Vertex(2, 0, 0.0, 0.0),
            Vertex(3, 1, 0.0, 0.0),
            Vertex(4, 2, 100.0, 90.0),
            Vertex(5, 3, 100.0, 90.0),
            Vertex(6, 4, 100.0, 90.0),
        ],
    )


Robot = tuple[float, float, int, int, float, bool]  # x_cm, y_cm, state, label, soc, alive


class Records:
    """Step records made by hand, fed to the metrics one step at a time (robot ids from 2: the stations are 0, 1)."""

    def __init__(self, model: Forest | Tree, robots: int, first_id: int = 2) -> None:
        self.metrics = Metrics(model, WorldParams(), robots)
        self.ids = tuple(range(first_id, first_id + robots))
        self.step = 0

    def record(self, robots: list[Robot], removed: frozenset[int] = frozenset()) -> Metrics:
        columns = RobotColumns(
            self.ids,
            tuple(r[0] for r in robots),
            tuple(r[1] for r in robots),
            (0.0,) * len(robots),
            tuple(r[2] for r in robots),
            tuple(r[3] for r in robots),
            tuple(r[4] for r in robots),
            tuple(r[5] for r in robots),
        )
        self.metrics.record(self.step, columns, removed)
        self.step += 1
        return self.metrics


def last(metrics: Metrics, tree: int) -> tuple[int, int, int, int]:
    """A tree's counts at the last step: labels covered, occupied, held in place, robots serving."""
    trees = metrics.trees
    return trees.covered[tree][-1], trees.occupied[tree][-1], trees.in_place[tree][-1], trees.serving[tree][-1]


def test_a_forest_pattern_is_its_positions_nearest_first() -> None:
    forest = two_trees()
    assert pattern_labels(forest, 5) == range(2, 7)
    assert pattern_labels(forest, 9) == range(2, 7)  # more robots than positions
    assert pattern_labels(forest, 3) == range(2, 5)
    metrics = Metrics(forest, WorldParams(), 3)
    assert metrics.trees.labels == ((2, 4), (3,))


def test_each_robot_serves_the_tree_of_its_label_and_a_free_robot_none() -> None:
    records = Records(two_trees(), robots=5)
    metrics = records.record(
        [
            (0.0, 0.0, JOINED, 2, 0.9, True),  # on its charging spot: tree 0
            (0.0, 105.0, JOINED, 4, 0.8, True),  # 5 cm from label 4: in place
            (0.0, 225.0, ASKING, 6, 0.7, True),  # asking for label 6, 25 cm from it: serves tree 0, covers label 6
            (300.0, 0.0, JOINED, 3, 0.6, True),  # tree 1's charging spot
            (300.0, 100.0, FREE, NO_LABEL, 0.5, True),  # on label 5, Free: occupies it, serves no tree
        ]
    )
    assert last(metrics, 0) == (3, 2, 2, 3)
    assert last(metrics, 1) == (2, 2, 1, 1)
    assert metrics.trees.min_soc == [0.7, 0.6]  # the Free robot belongs to no tree yet
    assert metrics.min_soc == 0.5
    assert metrics.labels_covered[-1] == 1.0  # the forest: every position has a robot within 30 cm
    assert metrics.all_labels_occupied[-1] == 0  # label 6 has nobody within 10 cm
    assert metrics.robots_at_position[-1] == pytest.approx(3 / 5)
    trees = metrics.summary()["trees"]
    assert [(t["station"], t["station_x_cm"], t["positions"], t["labels"], t["robots_serving"]) for t in trees] == [
        (0, 0.0, 3, [2, 4, 6], 3),
        (1, 300.0, 2, [3, 5], 1),
    ]


def test_a_robot_near_another_trees_position_covers_it() -> None:
    """Coverage is of positions: a robot holding a label of tree 0 that stands on a spot of tree 1 covers it."""
    records = Records(two_trees(), robots=2)
    metrics = records.record([(300.0, 0.0, JOINED, 2, 0.9, True), (0.0, 0.0, JOINED, 3, 0.9, True)])
    assert last(metrics, 0) == (1, 1, 0, 1)
    assert last(metrics, 1) == (1, 1, 0, 1)
    assert metrics.formed_step is None


def test_each_tree_forms_on_its_own() -> None:
    records = Records(two_trees(), robots=3)  # the pattern: labels 2, 3, 4
    records.record([(0.0, 0.0, JOINED, 2, 0.9, True), (300.0, 0.0, JOINED, 3, 0.9, True), (0, 50, FREE, -1, 1, True)])
    metrics = records.record(
        [(0.0, 0.0, JOINED, 2, 0.9, True), (300.0, 0.0, JOINED, 3, 0.9, True), (0.0, 98.0, JOINED, 4, 1.0, True)]
    )
    assert metrics.trees.formed_step == [1, 0]
    assert metrics.formed_step == 1


def test_depleted_and_min_soc_are_blamed_on_the_tree_a_robot_served_last() -> None:
    records = Records(two_trees(), robots=4)
    serving: list[Robot] = [
        (0.0, 0.0, JOINED, 2, 0.9, True),
        (0.0, 100.0, JOINED, 4, 0.8, True),
        (300.0, 0.0, JOINED, 3, 0.7, True),
        (150.0, 150.0, FREE, NO_LABEL, 0.6, True),  # never served a tree
    ]
    records.record(serving)
    metrics = records.record(
        [
            serving[0],
            (0.0, 100.0, JOINED, 4, 0.8, True),
            (200.0, 0.0, FREE, NO_LABEL, 0.2, True),  # left label 3, going Free: still tree 1's robot
            (150.0, 150.0, FREE, NO_LABEL, 0.1, True),
        ]
    )
    metrics = records.record(
        [
            serving[0],
            (0.0, 100.0, -1, 4, 0.0, False),  # emptied by a fault (robot 3): not depleted
            (200.0, 0.0, FREE, NO_LABEL, 0.0, False),  # ran empty on its way
            (150.0, 150.0, FREE, NO_LABEL, 0.0, False),  # ran empty, serving no tree
        ],
        removed=frozenset({3}),
    )
    assert metrics.depleted == 2
    assert metrics.trees.depleted == [0, 1]
    assert metrics.trees.min_soc == [0.8, 0.0]  # tree 1's robot ran empty; robot 3's emptying is left aside
    assert last(metrics, 1)[3] == 0
    summary = metrics.summary()
    assert [(t["depleted"], t["min_soc"]) for t in summary["trees"]] == [(0, 0.8), (1, 0.0)]


def test_exchanges_count_on_the_tree_of_the_label_gone_up_to() -> None:
    records = Records(two_trees(), robots=2)
    records.record([(300.0, 0.0, GO_DOWN, 5, 0.9, True), (300.0, 90.0, GO_UP, 3, 0.5, True)])
    metrics = records.record([(300.0, 100.0, JOINED, 5, 0.9, True), (300.0, 0.0, JOINED, 3, 0.5, True)])
    assert metrics.exchanges == 1
    assert [len(steps) for steps in metrics.trees.exchange_steps] == [0, 1]
    assert [t["exchanges"] for t in metrics.summary()["trees"]] == [0, 1]


def test_a_tree_window_spans_the_summary_window() -> None:
    records = Records(two_trees(), robots=5)
    formed: list[Robot] = [
        (0.0, 0.0, JOINED, 2, 0.9, True),
        (0.0, 100.0, JOINED, 4, 0.9, True),
        (0.0, 200.0, JOINED, 6, 0.9, True),
        (300.0, 0.0, JOINED, 3, 0.9, True),
        (300.0, 100.0, JOINED, 5, 0.9, True),
    ]
    half = [*formed[:4], (300.0, 170.0, JOINED, 5, 0.9, True)]  # label 5's robot 70 cm off: not covered
    for _ in range(3):
        records.record(half)
    metrics = records.record(formed)
    window = metrics.summary()["trees"][1]["window"]
    assert window is not None
    assert window["from_step"] == 0 and window["steps"] == 4  # a run that ends by step 2000: the whole run
    assert window["labels_covered"]["mean"] == pytest.approx((3 * 0.5 + 1.0) / 4)
    assert window["at_position"]["mean"] == pytest.approx((3 * 0.5 + 1.0) / 4)
    assert window["all_labels_occupied"] == 0.25
    assert window["robots_serving"]["median"] == 2.0
    assert metrics.summary()["trees"][0]["window"] == {
        "from_step": 0,
        "steps": 4,
        "at_position": {"mean": 1.0, "p10": 1.0, "median": 1.0, "p90": 1.0},
        "labels_covered": {"mean": 1.0, "p10": 1.0, "median": 1.0, "p90": 1.0},
        "all_labels_occupied": 1.0,
        "robots_serving": {"mean": 3.0, "p10": 3.0, "median": 3.0, "p90": 3.0},
        "exchanges_per_1000_steps": 0.0,
    }


def test_a_tree_without_a_pattern_label_has_no_window() -> None:
    forest = Forest(
        [(0.0, 0.0), (300.0, 0.0)], [Vertex(0, -1, -1.0, -1.0), Vertex(1, -1, -1.0, -1.0), *two_trees().vertices[2:4]]
    )
    records = Records(forest, robots=1)  # one robot: only label 2, tree 0's charging spot, is the pattern
    metrics = records.record([(0.0, 0.0, JOINED, 2, 0.9, True)])
    trees = metrics.summary()["trees"]
    assert [t["positions"] for t in trees] == [1, 0]
    assert trees[1]["window"] is None and trees[1]["formed_step"] is None


def line_tree(labels: int) -> Tree:
    """Label 1 on the station, labels 2..N every 100 cm along +x."""
    rows = [Vertex(0, -1, -1.0, -1.0), Vertex(1, 0, 0.0, 0.0)]
    rows += [Vertex(label, label - 1, 100.0, 0.0) for label in range(2, labels + 1)]
    return Tree(rows)


@pytest.mark.parametrize("robots", [3, 4])
def test_a_forest_of_one_tree_measures_what_the_tree_metrics_measure(robots: int) -> None:
    """The same hand-made steps, measured with the tree and with the forest of that tree: the same summary but for
    ``trees``, and the one tree's figures equal the forest's (``at_position`` equals ``robots_at_position`` while
    there are no more robots than labels)."""
    tree = line_tree(3)
    steps: list[list[Robot]] = [
        [(50.0, 50.0, FREE, NO_LABEL, 0.95, True)] * robots,
        [(0.0, 0.0, JOINED, 1, 0.9, True), (100.0, 4.0, JOINED, 2, 0.8, True), (190.0, 20.0, GO_UP, 3, 0.7, True)],
        [(0.0, 0.0, JOINED, 1, 0.9, True), (100.0, 4.0, JOINED, 2, 0.8, True), (200.0, 2.0, JOINED, 3, 0.6, True)],
        [(0.0, 0.0, JOINED, 1, 0.9, True), (100.0, 4.0, JOINED, 2, 0.8, True), (260.0, 0.0, FREE, -1, 0.0, False)],
    ]
    if robots == 4:
        steps[1:] = [[*step, (150.0, 60.0, FREE, NO_LABEL, 0.4, True)] for step in steps[1:]]  # a Free one, lowest
    by_tree, by_forest = Records(tree, robots, first_id=1), Records(Forest.of_tree(tree), robots, first_id=1)
    for step in steps:
        by_tree.record(step)
        by_forest.record(step)
    forest_summary = by_forest.metrics.summary()
    tree_summary = by_tree.metrics.summary()
    assert forest_summary == tree_summary  # the forest of one tree and the tree itself: the same figures
    (one,) = forest_summary["trees"]
    window, whole = one["window"], forest_summary["after_step_2000"]
    assert window is not None and whole is not None and whole["from_step"] == 0 < SETTLED_FROM_STEP
    assert (one["min_soc"], one["depleted"], one["exchanges"]) == (0.0, 1, 1)
    assert one["min_soc"] == forest_summary["min_soc"]
    assert one["depleted"] == forest_summary["depleted"] and one["exchanges"] == forest_summary["exchanges"]
    assert one["formed_step"] == forest_summary["formed_step"] == 2
    assert window["labels_covered"] == whole["labels_covered"]
    assert window["all_labels_occupied"] == whole["all_labels_occupied"]
    assert window["exchanges_per_1000_steps"] == whole["exchanges_per_1000_steps"]
    if robots == 3:
        assert window["at_position"] == whole["robots_at_position"]
    else:
        assert window["at_position"]["mean"] > whole["robots_at_position"]["mean"]


def test_a_scene_keeps_the_forest_a_replay_measures_again(tmp_path: Path) -> None:
    forest = two_trees()
    scenario = dataclasses.replace(default_scenario("c"), robots=4)
    scene = scene_of(scenario, forest)
    assert scene.stations == ((0.0, 0.0), (300.0, 0.0))
    assert [t.label for t in scene.targets] == [2, 3, 4, 5, 6]
    assert scene.robot_ids == (2, 3, 4, 5) and scene.pattern_labels == 4
    write_scene(tmp_path / "scene.json", scene)
    again = read_scene(tmp_path / "scene.json")
    assert again == scene
    model = SceneForest(again)
    assert (model.n_stations, model.n_labels) == (2, 6)
    for label in range(7):
        assert model.tree_of(label) == forest.tree_of(label)
        assert model.position_cm(label) == pytest.approx(forest.position_cm(label))
    assert Metrics(model, WorldParams(), 4).trees.labels == Metrics(forest, WorldParams(), 4).trees.labels


def test_a_scene_from_before_forests_has_one_station(tmp_path: Path) -> None:
    scene = scene_of(dataclasses.replace(default_scenario("c"), robots=3))
    write_scene(tmp_path / "scene.json", scene)
    fields = json.loads((tmp_path / "scene.json").read_text(encoding="utf-8"))
    assert fields.pop("stations") == [[0.0, 0.0]]
    (tmp_path / "old.json").write_text(json.dumps(fields), encoding="utf-8")
    assert read_scene(tmp_path / "old.json") == scene
    assert SceneForest(scene).tree_of(3) == 0


def test_a_large_swarm_is_measured_through_a_grid_with_the_same_answer() -> None:
    """The grid search of a large swarm (many labels x robots) gives every label the flags the plain search does:
    robots scattered within and beyond both tolerances of forest120's positions, some dead."""
    forest = resolve_forest("forest120")
    rng = random.Random(7)
    robots = 110
    labels = list(pattern_labels(forest, robots))
    steps = []
    for _ in range(20):
        robots_now: list[Robot] = []
        for label in labels:
            x, y = forest.position_cm(label)
            dx, dy = rng.uniform(-45.0, 45.0), rng.uniform(-45.0, 45.0)
            robots_now.append((x + dx, y + dy, JOINED, label, rng.random(), rng.random() > 0.1))
        steps.append(robots_now)
    by_grid, plain = Records(forest, robots), Records(forest, robots)
    plain.metrics.grid_from_pairs = sys.maxsize
    assert len(labels) * robots > by_grid.metrics.grid_from_pairs
    for robots_now in steps:
        gridded, searched = by_grid.record(robots_now), plain.record(robots_now)
        assert gridded._near_flags == searched._near_flags
    assert by_grid.metrics.summary() == plain.metrics.summary()
    assert 0.0 < by_grid.metrics.labels_covered[-1] < 1.0 and 0.0 < by_grid.metrics.robots_at_position[-1] < 1.0


def test_a_one_station_run_has_one_tree_with_the_runs_own_figures() -> None:
    """A real run in process (pattern d, 4 robots, 2500 steps, so that the late window starts at step 2000): its
    summary's one tree repeats the run's figures, and serves every robot once the pattern formed."""
    scenario = apply_overrides(default_scenario("d"), robots=4, steps=2500, seed=2)
    summary = run_inproc(scenario, None, progress=False)
    (tree,) = summary["trees"]
    window, late = tree["window"], summary["after_step_2000"]
    assert window is not None and late is not None and window["from_step"] == late["from_step"] == 2000
    assert (tree["station"], tree["positions"], tree["labels"]) == (0, 4, [1, 2, 3, 4])
    assert summary["formed_step"] is not None and tree["formed_step"] == summary["formed_step"]
    assert (tree["min_soc"], tree["depleted"]) == (summary["min_soc"], summary["depleted"])
    assert tree["exchanges"] == summary["exchanges"] > 0
    assert window["labels_covered"] == late["labels_covered"]
    assert window["at_position"] == late["robots_at_position"]
    assert window["all_labels_occupied"] == late["all_labels_occupied"]
    assert window["exchanges_per_1000_steps"] == late["exchanges_per_1000_steps"]
    assert window["robots_serving"]["median"] == 4.0


def test_a_forest_holds_its_prefix_when_each_tree_holds_its_first_labels() -> None:
    """Robots may serve either tree, and in a large forest some exchange is always under way somewhere: a tree holds
    its prefix when its first K labels are held by Joined robots, K the robots serving it (tree 0: 2, 4, 6; tree 1:
    3, 5), and the forest heals by the step by which every tree has. Five robots, one of them dead."""
    records = Records(two_trees(), robots=5)
    spot = {2: (0.0, 0.0), 3: (300.0, 0.0), 4: (0.0, 100.0), 5: (300.0, 100.0), 6: (0.0, 200.0)}
    dead: Robot = (500.0, 500.0, FREE, NO_LABEL, 0.0, False)

    def held(*labels: int, free: int = 0, going_up: int = NO_LABEL) -> list[int]:
        robots: list[Robot] = [(*spot[label], JOINED, label, 0.9, True) for label in labels]
        robots += [(500.0, 500.0, FREE, NO_LABEL, 0.9, True)] * free
        if going_up != NO_LABEL:
            robots.append((*spot[going_up], GO_UP, going_up, 0.9, True))
        metrics = records.record([*robots, dead][:5])
        return [flags[-1] for flags in metrics.tree_prefix_held]

    assert held(2, 4, 6, 3) == [1, 1]  # tree 0 whole, tree 1 its charging spot: not labels 2..5, a prefix of each
    assert held(2, 3, 4, 5) == [1, 1]  # labels 2..5
    assert held(2, 4, 6, 5) == [1, 0]  # tree 1's label 5 without its charging spot 3: a hole
    assert held(2, 6, 3, 5) == [0, 1]  # label 6 without label 4
    assert held(2, 3, 4, free=1) == [1, 1]  # a Free robot serves no tree (swarmfw chaos asks it to join again)
    assert held(2, 3, 4, going_up=5) == [1, 0]  # tree 1 serves two robots, one of them not in place yet


def test_a_forest_heals_by_the_step_its_last_tree_holds_its_prefix() -> None:
    assert healed_since([array("b", [0, 1, 0, 0]), array("b", [0, 0, 0, 1])], 0) == 3  # not at once
    assert healed_since([array("b", [1, 0, 1, 0]), array("b", [1, 0, 0, 1])], 1) == 3
    assert healed_since([array("b", [1, 1]), array("b", [1, 0])], 1) is None
