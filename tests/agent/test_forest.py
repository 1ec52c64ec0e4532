"""The forest model: Algorithm 1 grown from several stations on hand-made and random clouds (ownership, one label
space, Theorems 2 and 3 per tree), one station giving today's tree, validation and prefixes."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from agent.algorithm1 import build_forest, build_tree
from agent.forest import Forest
from agent.tree import TreeError, Vertex
from deploy.config.patterns import BUILTIN_PATTERNS, resolve_pattern
from tests.agent.exact_geometry import IntPoint, dist2, sees

# --- hand-made clouds ---------------------------------------------------------------------------------------


def test_two_clusters_each_belong_to_their_own_station() -> None:
    # Station 0 is the cloud's third point, station 1 its first: stations are numbered as `stations` lists them.
    cloud = [(1000, 0), (900, 0), (0, 0), (100, 0), (0, 100), (1000, -100)]
    forest = build_forest(cloud, (2, 0))
    assert forest.n_stations == 2
    assert forest.stations_cm == ((0.0, 0.0), (1000.0, 0.0))
    # Labels: stations 0, 1; charging spots 2 (on station 0), 3 (on station 1); then by distance to the nearest
    # station, ties in cloud order: (900, 0), (100, 0), (0, 100), (1000, -100), 100 cm each.
    assert forest.to_rows() == (
        (0, -1, -1.0, -1.0),
        (1, -1, -1.0, -1.0),
        (2, 0, 0.0, 0.0),
        (3, 1, 0.0, 0.0),
        (4, 3, 100.0, 180.0),
        (5, 2, 100.0, 0.0),
        (6, 2, 100.0, 90.0),
        (7, 3, 100.0, 270.0),
    )
    assert forest.labels(0) == (0, 2, 5, 6)
    assert forest.labels(1) == (1, 3, 4, 7)
    assert [forest.tree_of(label) for label in range(8)] == [0, 1, 0, 1, 1, 0, 0, 1]
    assert [forest.local_label(label) for label in range(8)] == [0, 0, 1, 1, 2, 2, 3, 3]
    assert forest.position_cm(4) == pytest.approx((900.0, 0.0))
    assert forest.position_cm(7) == pytest.approx((1000.0, -100.0))
    # Each tree is a tree of today's model, in its own labels: station 0, charging spot 1.
    assert forest.tree(1).to_rows() == (
        (0, -1, -1.0, -1.0),
        (1, 0, 0.0, 0.0),
        (2, 1, 100.0, 180.0),
        (3, 1, 100.0, 270.0),
    )
    assert forest.charging_label(1) == 3
    assert forest.n_positions == 6


def test_a_position_reachable_only_through_another_tree_joins_that_tree() -> None:
    # Station 0 at (0, 0), station 1 at (300, -200). (200, 200) is nearer to station 0 (283 cm) than to station 1
    # (412 cm) but nearer still to (300, 0) of station 1's tree (224 cm): it hangs there. (300, 300), nearer to
    # station 0 as well, sees no point of station 0's tree at all: (200, 200) hides both the station and
    # (-100, -100), so it can only hang on (200, 200), in station 1's tree.
    cloud = [(0, 0), (300, -200), (-100, -100), (300, 0), (200, 200), (300, 300)]
    forest = build_forest(cloud, (0, 1))
    assert [forest.pred(label) for label in range(4, 8)] == [2, 3, 5, 6]
    assert [forest.tree_of(label) for label in range(4, 8)] == [0, 1, 1, 1]
    assert forest.labels(0) == (0, 2, 4)
    assert forest.labels(1) == (1, 3, 5, 6, 7)
    assert forest.tree(1).depth(4) == 3  # three exchanges from (300, 300) to station 1's charging spot
    assert forest.position_cm(7) == pytest.approx((300.0, 300.0))


def test_a_tie_between_a_charging_spot_and_another_trees_point_goes_to_the_spot() -> None:
    # (100, 0) is 100 cm from station 0's charging spot and from (200, 0) of station 1's tree; the spot's label
    # is lower, so it wins.
    forest = build_forest([(0, 0), (300, 0), (200, 0), (100, 0)], (0, 1))
    assert forest.labels(1) == (1, 3, 4)
    assert (forest.pred(5), forest.tree_of(5)) == (2, 0)


def test_build_forest_rejects_bad_station_lists() -> None:
    with pytest.raises(TreeError, match="at least one charging station"):
        build_forest([(0, 0), (1, 0)], ())
    with pytest.raises(TreeError, match="station index 2 is not a point"):
        build_forest([(0, 0), (1, 0)], (2,))
    with pytest.raises(TreeError, match="name a point twice"):
        build_forest([(0, 0), (1, 0)], (1, 1))
    with pytest.raises(TreeError, match="points 0 and 2 coincide"):
        build_forest([(0, 0), (1, 0), (0, 0)], (0, 2))


# --- one station is today's tree ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", BUILTIN_PATTERNS)
def test_a_forest_of_one_tree_keeps_its_labels_and_positions(name: str) -> None:
    tree = resolve_pattern(name)
    forest = Forest.of_tree(tree)
    assert forest.tree(0) == tree
    assert forest.to_rows() == tree.to_rows()
    assert forest.labels(0) == tuple(range(tree.n_labels + 1))
    for label in range(tree.n_labels + 1):
        assert forest.position_cm(label) == tree.position_cm(label)
        assert (forest.tree_of(label), forest.local_label(label)) == (0, label)


coordinates = st.integers(min_value=-6, max_value=6)
small_points = st.tuples(coordinates, coordinates)


@given(st.lists(small_points, min_size=1, max_size=14, unique=True))
def test_one_station_builds_exactly_the_tree_of_algorithm_1(cloud: list[IntPoint]) -> None:
    forest = build_forest(cloud, (0,))
    tree = build_tree(cloud)
    assert forest.tree(0) == tree
    assert forest.to_rows() == tree.to_rows()
    assert all(forest.position_cm(label) == tree.position_cm(label) for label in range(tree.n_labels + 1))


# --- Algorithm 1 grown from every station, on random clouds (exact integer geometry in the checks) -----------


def _check_forest(cloud: list[IntPoint], stations: list[int]) -> None:
    forest = build_forest(cloud, stations)
    n_stations = len(stations)
    roots = [cloud[index] for index in stations]
    n = forest.n_labels
    assert n + 1 == len(cloud) + n_stations, "every point one label, every station a charging spot besides"
    x0, y0 = roots[0]
    at: list[IntPoint] = []
    for label in range(n + 1):
        x, y = forest.position_cm(label)
        point = (x0 + round(x), y0 + round(y))
        assert math.dist((x, y), (point[0] - x0, point[1] - y0)) < 1e-6
        at.append(point)
    assert at[:n_stations] == roots and at[n_stations : 2 * n_stations] == roots
    assert sorted(at[n_stations:]) == sorted(cloud), "Theorem 2: every point of G gets exactly one label"
    owners = sorted(label for k in range(n_stations) for label in forest.labels(k))
    assert owners == list(range(n + 1)), "labels are unique across the forest, each in one tree"
    for k in range(n_stations):
        labels = forest.labels(k)
        assert labels[:2] == (k, n_stations + k)
        tree = forest.tree(k)
        assert tree.n_labels == len(labels) - 1
        for local, label in enumerate(labels):
            assert forest.tree_of(label) == k and forest.local_label(label) == local
            assert tree.position_cm(local) == pytest.approx((at[label][0] - roots[k][0], at[label][1] - roots[k][1]))
    nearest = [min(dist2(at[label], root) for root in roots) for label in range(2 * n_stations, n + 1)]
    assert nearest == sorted(nearest), "labels are given in order of distance to the nearest station"
    for label in range(2 * n_stations, n + 1):
        pred = forest.pred(label)
        assert n_stations <= pred < label
        assert forest.tree_of(pred) == forest.tree_of(label), "a position joins its predecessor's tree"
        visible = [p for p in range(n_stations, label) if sees(at[p], at[label], cloud)]
        best = min(dist2(at[p], at[label]) for p in visible)
        assert pred == min(p for p in visible if dist2(at[p], at[label]) == best), "nearest of any tree, lowest label"


@given(st.lists(small_points, min_size=1, max_size=14, unique=True), st.data())
def test_random_clouds_with_random_stations(cloud: list[IntPoint], data: st.DataObject) -> None:
    stations = data.draw(st.lists(st.integers(0, len(cloud) - 1), min_size=1, max_size=4, unique=True))
    _check_forest(cloud, stations)


@given(st.integers(1, 6), st.integers(1, 6), st.data())
def test_grids_with_random_stations(columns: int, rows: int, data: st.DataObject) -> None:
    grid = [(100 * i, 100 * j) for j in range(rows) for i in range(columns)]
    stations = data.draw(st.lists(st.integers(0, len(grid) - 1), min_size=1, max_size=5, unique=True))
    _check_forest(grid, stations)


# --- validation and prefixes --------------------------------------------------------------------------------

TWO = [(0.0, 0.0), (500.0, 0.0)]
HEAD = [Vertex(0, -1, -1.0, -1.0), Vertex(1, -1, -1.0, -1.0), Vertex(2, 0, 0.0, 0.0), Vertex(3, 1, 0.0, 0.0)]


@pytest.mark.parametrize(
    ("stations", "vertices", "message"),
    [
        ([], HEAD, "at least one charging station"),
        ([(0.0, math.inf), (1.0, 0.0)], HEAD, "station 0 at .* is not finite"),
        (TWO, HEAD[:3], "2 stations need labels 0..3"),
        (TWO, [HEAD[1], HEAD[0], *HEAD[2:]], "labels must run 0..N in order"),
        (TWO, [HEAD[0], Vertex(1, 0, 0.0, 0.0), *HEAD[2:]], "label 1 is station 1"),
        (TWO, [*HEAD[:3], Vertex(3, 0, 0.0, 0.0)], "label 3 sits on station 1: its row must read 3,1,0,0"),
        (TWO, [*HEAD, Vertex(4, 1, 100.0, 0.0)], "only a charging spot may hang on a station"),
        (TWO, [*HEAD, Vertex(4, 9, 100.0, 0.0)], "unknown predecessor 9"),
        (TWO, [*HEAD, Vertex(4, 2, 0.0, 0.0)], "dist_cm must be a finite distance > 0"),
        (TWO, [*HEAD, Vertex(4, 2, 100.0, math.nan)], "bearing_deg must be finite"),
        (TWO, [*HEAD, Vertex(4, 5, 100.0, 0.0), Vertex(5, 4, 100.0, 0.0)], "cycle that never reaches a station"),
    ],
)
def test_bad_forests_are_refused(stations: list[tuple[float, float]], vertices: list[Vertex], message: str) -> None:
    with pytest.raises(TreeError, match=message):
        Forest(stations, vertices)


def test_prefix_keeps_every_station_and_the_nearest_positions() -> None:
    forest = build_forest([(0, 0), (1000, 0), (100, 0), (900, 0), (200, 0), (800, 0), (300, 0)], (0, 1))
    assert forest.n_positions == 7
    three = forest.prefix(3)  # two charging spots and the nearest position, (100, 0)
    assert three.n_labels == 4 and three.n_positions == 3
    assert three.to_rows() == forest.to_rows()[:5]
    assert (three.labels(0), three.labels(1)) == ((0, 2, 4), (1, 3))
    assert forest.prefix(7) is forest and forest.prefix(99) is forest
    with pytest.raises(TreeError, match="needs a robot on each"):
        forest.prefix(1)


def test_a_forest_whose_labels_hang_on_later_ones_has_no_prefix() -> None:
    forest = Forest(TWO, [*HEAD, Vertex(4, 5, 100.0, 0.0), Vertex(5, 2, 100.0, 90.0)])
    assert forest.tree_of(4) == 0
    with pytest.raises(TreeError, match="label 4 hangs on label 5"):
        forest.prefix(3)


def test_queries_outside_the_forest_raise_index_error() -> None:
    forest = Forest(TWO, HEAD)
    with pytest.raises(IndexError, match="no label 4"):
        forest.tree_of(4)
    with pytest.raises(IndexError, match="no station 2"):
        forest.charging_label(2)
    assert forest == Forest(TWO, HEAD) and hash(forest) == hash(Forest(TWO, HEAD))
    assert forest != Forest([(0.0, 0.0), (400.0, 0.0)], HEAD)
