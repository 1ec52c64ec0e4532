"""Algorithm 1 around walls: a position never hangs on one it cannot see, and walls cut sight as the radio's do."""

from __future__ import annotations

import pytest

from agent.algorithm1 import build_forest, build_tree, hidden_edge
from agent.forest import Forest
from agent.tree import TreeError

# v0 at the origin, label 2 at (100, 0); the third point is 94 cm from label 2 and 170 cm from the station, so without
# walls it hangs on label 2. The wall at y = 40 stands between it and label 2, not between it and the station.
CLOUD = [(0.0, 0.0), (100.0, 0.0), (150.0, 80.0)]
WALL = (100.0, 40.0, 200.0, 40.0)


def test_a_wall_between_a_point_and_its_nearest_labelled_point_hangs_it_elsewhere() -> None:
    assert build_tree(CLOUD).pred(3) == 2
    walled = build_tree(CLOUD, [WALL])
    assert walled.pred(3) == 1  # the station's spot, which it sees past the wall's end
    assert walled.position_cm(3) == pytest.approx((150.0, 80.0))
    assert walled.pred(2) == 1 and walled.position_cm(2) == pytest.approx((100.0, 0.0))


def test_walls_are_in_the_world_frame_where_station_0_is_the_origin() -> None:
    # the same cloud moved by (1000, -500): the wall, given in the world frame, still stands between the two
    moved = [(x + 1000.0, y - 500.0) for x, y in CLOUD]
    assert build_tree(moved, [WALL]).pred(3) == 1
    assert build_tree(moved, [(1100.0, -460.0, 1200.0, -460.0)]).pred(3) == 2  # the wall in the cloud's own frame


def test_a_wall_away_from_every_line_changes_no_tree() -> None:
    assert build_tree(CLOUD, [(1000.0, 1000.0, 1100.0, 1000.0)]) == build_tree(CLOUD)


def test_a_point_walled_in_sees_no_labelled_point() -> None:
    box = [(250.0, -50.0, 350.0, -50.0), (350.0, -50.0, 350.0, 50.0), (350.0, 50.0, 250.0, 50.0)]
    box.append((250.0, 50.0, 250.0, -50.0))
    with pytest.raises(TreeError, match=r"^point \(300, 0\) sees no labelled point: a wall stands between it"):
        build_tree([(0.0, 0.0), (100.0, 0.0), (300.0, 0.0)], box)


def test_a_forest_hangs_around_walls_too() -> None:
    # two stations; the point nearest station 1's spot is cut off from it and joins tree 0 instead
    points = [(0.0, 0.0), (400.0, 0.0), (100.0, 0.0), (300.0, 20.0)]
    open_forest = build_forest(points, (0, 1))
    walled = build_forest(points, (0, 1), [(350.0, -100.0, 350.0, 100.0)])
    assert open_forest.tree_of(5) == 1 and walled.tree_of(5) == 0  # label 5: (300, 20)


def test_hidden_edge_names_the_first_edge_a_wall_cuts() -> None:
    forest = Forest.of_tree(build_tree(CLOUD))
    assert hidden_edge(forest, [WALL]) == (3, 2)
    assert hidden_edge(forest, [(1000.0, 0.0, 1000.0, 10.0)]) is None
    # a station and its charging spot are one place: a wall through the station cuts no edge of theirs
    assert hidden_edge(Forest.of_tree(build_tree([(0.0, 0.0)])), [(-10.0, 0.0, 10.0, 0.0)]) is None
