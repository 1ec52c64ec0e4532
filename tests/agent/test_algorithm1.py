"""Algorithm 1: bad clouds, the tolerances, and its properties (Theorems 2 and 3) on random clouds."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from agent.algorithm1 import build_tree
from agent.tree import TreeError
from tests.agent.exact_geometry import IntPoint, dist2, sees

# --- bad clouds and the tolerances --------------------------------------------------------------------------


def test_build_tree_rejects_empty_and_duplicate_clouds() -> None:
    with pytest.raises(TreeError, match="at least one point"):
        build_tree([])
    with pytest.raises(TreeError, match="points 1 and 3 coincide"):
        build_tree([(0, 0), (1, 2), (5, 5), (1, 2)])
    with pytest.raises(TreeError, match="not finite"):
        build_tree([(0, 0), (math.nan, 1)])
    assert build_tree([(7, 7)]).to_rows() == ((0, -1, -1.0, -1.0), (1, 0, 0.0, 0.0))


@pytest.mark.parametrize(("offset_cm", "pred"), [(0.9e-6, 1), (1.1e-6, 2)])
def test_a_point_within_tolerance_of_a_segment_hides_its_far_end(offset_cm: float, pred: int) -> None:
    # Labels 2 and 3 sit on a 0.002 cm chord 1 cm from the station; the fourth point lies off the chord's
    # middle, just outside the circle, so it is labelled last. Within POINT_TOLERANCE_CM it blocks the chord
    # and label 3 falls back to label 1; just beyond it, label 3 hangs on label 2.
    tree = build_tree([(0.0, 0.0), (1.0, -0.001), (1.0, 0.001), (1.0 + offset_cm, 0.0)])
    assert tree.position_cm(4) == pytest.approx((1.0 + offset_cm, 0.0), abs=1e-12)
    assert tree.pred(3) == pred


# --- Algorithm 1 properties (exact integer geometry in the checks) ------------------------------------------


def _check_algorithm_1(cloud: list[IntPoint]) -> None:
    tree = build_tree(cloud)
    station = cloud[0]
    n = tree.n_labels
    assert n == len(cloud)
    # Label -> cloud point, through the tree's own positions (offsets summed from the station).
    at: list[IntPoint] = [station]
    for label in range(1, n + 1):
        x, y = tree.position_cm(label)
        point = (station[0] + round(x), station[1] + round(y))
        assert math.dist((x, y), (point[0] - station[0], point[1] - station[1])) < 1e-6
        at.append(point)
    assert sorted(at[1:]) == sorted(cloud), "Theorem 2: every point of G gets exactly one label"
    assert at[1] == station and tree.pred(1) == 0 and tree.pred(0) == -1
    for label in range(1, n + 1):
        node, steps = label, 0
        while node != 0:
            node, steps = tree.pred(node), steps + 1
            assert steps <= n, "Theorem 3: every label reaches the root"
    assert tree.children(0) == (1,), "only label 1 hangs on the station"
    distances = [dist2(at[label], station) for label in range(1, n + 1)]
    assert distances == sorted(distances), "labels are given in order of distance to v0"
    for label in range(2, n + 1):
        pred = tree.pred(label)
        assert 1 <= pred < label
        assert sees(at[pred], at[label], cloud), f"label {label} cannot see its predecessor {pred}"
        visible = [p for p in range(1, label) if sees(at[p], at[label], cloud)]
        best = min(dist2(at[p], at[label]) for p in visible)
        assert pred == min(p for p in visible if dist2(at[p], at[label]) == best), "nearest, lowest label"


coordinates = st.integers(min_value=-6, max_value=6)
small_points = st.tuples(coordinates, coordinates)


@given(st.lists(small_points, min_size=1, max_size=14, unique=True))
def test_random_clouds(cloud: list[IntPoint]) -> None:
    _check_algorithm_1(cloud)


@given(
    st.integers(min_value=1, max_value=5),
    st.integers(min_value=1, max_value=5),
    st.integers(min_value=1, max_value=100),
    st.data(),
)
def test_grids(columns: int, rows: int, spacing: int, data: st.DataObject) -> None:
    grid = [(spacing * i, spacing * j) for j in range(rows) for i in range(columns)]
    station = data.draw(st.sampled_from(grid))
    _check_algorithm_1([station, *(p for p in grid if p != station)])


directions = st.tuples(st.integers(-3, 3), st.integers(-3, 3)).filter(lambda d: d != (0, 0))


@given(
    small_points,
    st.lists(
        st.tuples(directions, st.lists(st.integers(-4, 4).filter(bool), min_size=1, max_size=5)),
        min_size=1,
        max_size=4,
    ),
)
def test_lines_through_the_station(station: IntPoint, lines: list[tuple[IntPoint, list[int]]]) -> None:
    cloud = [station]
    for (dx, dy), steps in lines:
        for k in steps:
            point = (station[0] + k * dx, station[1] + k * dy)
            if point not in cloud:
                cloud.append(point)
    _check_algorithm_1(cloud)


@given(small_points, st.lists(st.integers(-20, 20), min_size=1, max_size=12, unique=True))
def test_points_on_one_line(direction: IntPoint, steps: list[int]) -> None:
    dx, dy = direction if direction != (0, 0) else (1, 0)
    cloud = [(k * dx, k * dy) for k in steps]  # the station may sit in the middle, at an end, or off zero
    _check_algorithm_1(cloud)
