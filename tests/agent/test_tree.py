"""The tree model: validation, queries and prefixes, on hand-written vertices and the built-in patterns."""

from __future__ import annotations

import math

import pytest

from agent.tree import STATION, Tree, TreeError, Vertex
from deploy.config.patterns import BUILTIN_PATTERNS, resolve_pattern

# --- built-in patterns --------------------------------------------------------------------------------------

EXPECTED_POSITIONS_CM: dict[str, list[tuple[float, float]]] = {
    "a": [(0, 0), (100, 0), (100, -100), (200, -100), (200, 0), (300, 0), (300, -100), (400, -100), (400, 0)],
    "b": [
        (0, 0),
        (0, -100),
        (-100, -100),
        (100, -100),
        (-170.710678, -170.710678),
        (-50, -186.602540),
        (29.289322, -170.710678),
        (150, -186.602540),
    ],
    "c": [
        (0, 0),
        (100, 0),
        (-100, 0),
        (100, -100),
        (-100, -100),
        (200, -100),
        (-200, -100),
        (200, 0),
        (-200, 0),
    ],
    "d": [
        (0, 0),
        (100, 0),
        (0, 100),
        (-100, 0),
        (0, -100),
        (100, 100),
        (-100, 100),
        (-100, -100),
        (100, -100),
    ],
    "fig2": [
        (0, 0),
        (100, 0),
        (0, -100),
        (-100, 0),
        (0, 100),
        (100, 100),
        (100, -100),
        (-100, -100),
        (-100, 100),
    ],
}
EXPECTED_DEPTH = {"a": 8, "b": 3, "c": 4, "d": 2, "fig2": 2}


@pytest.mark.parametrize("name", BUILTIN_PATTERNS)
def test_builtin_pattern_geometry(name: str) -> None:
    tree = resolve_pattern(name)
    positions = [tree.position_cm(label) for label in range(1, tree.n_labels + 1)]
    assert positions == [pytest.approx(p, abs=1e-6) for p in EXPECTED_POSITIONS_CM[name]]
    assert tree.position_cm(0) == (0.0, 0.0)
    assert max(tree.depth(label) for label in range(tree.n_labels + 1)) == EXPECTED_DEPTH[name]
    assert tree.children(0) == (1,)
    for label in range(2, tree.n_labels + 1):
        assert tree.vertices[label].dist_cm == pytest.approx(100.0)


def test_pattern_d_is_a_3x3_grid_with_100_cm_spacing() -> None:
    tree = resolve_pattern("d")
    cells = {(round(x), round(y)) for x, y in (tree.position_cm(label) for label in range(1, 10))}
    assert cells == {(x, y) for x in (-100, 0, 100) for y in (-100, 0, 100)}
    assert tree.children(1) == (2, 3, 4, 5)
    assert [tree.depth(label) for label in range(10)] == [0, 0, 1, 1, 1, 1, 2, 2, 2, 2]


def test_pattern_c_has_two_root_branches() -> None:
    tree = resolve_pattern("c")
    assert tree.children(1) == (2, 3)
    assert [tree.children(label) for label in range(2, 10)] == [(4,), (5,), (6,), (7,), (8,), (9,), (), ()]


# --- Tree validation ----------------------------------------------------------------------------------------


def _vertices(*rows: tuple[int, int, float, float]) -> list[Vertex]:
    return [STATION, Vertex(1, 0, 0.0, 0.0)] + [Vertex(*row) for row in rows]


@pytest.mark.parametrize(
    ("vertices", "message"),
    [
        ([STATION], "needs label 0"),
        ([Vertex(0, 0, -1.0, -1.0), Vertex(1, 0, 0.0, 0.0)], "label 0 is the charging station"),
        ([STATION, Vertex(1, 0, 5.0, 0.0)], "label 1 sits on the charging station"),
        ([STATION, Vertex(2, 0, 0.0, 0.0)], "labels must run 0..N in order"),
        (_vertices((2, 0, 100.0, 0.0)), "only label 1 may hang on label 0"),
        (_vertices((2, 7, 100.0, 0.0)), "unknown predecessor 7"),
        (_vertices((2, -1, 100.0, 0.0)), "unknown predecessor -1"),
        (_vertices((2, 3, 100.0, 0.0), (3, 2, 100.0, 0.0)), "cycle"),
        (_vertices((2, 2, 100.0, 0.0)), "cycle"),
        (_vertices((2, 1, -5.0, 0.0)), "dist_cm must be"),
        (_vertices((2, 1, math.nan, 0.0)), "dist_cm must be"),
        (_vertices((2, 1, 100.0, math.inf)), "bearing_deg must be finite"),
    ],
)
def test_invalid_trees_are_rejected(vertices: list[Vertex], message: str) -> None:
    with pytest.raises(TreeError, match=message):
        Tree(vertices)


def test_tree_queries() -> None:
    tree = Tree(_vertices((2, 1, 100.0, 90.0), (3, 2, 50.0, 180.0), (4, 1, 10.0, 0.0)))
    assert tree.n_labels == 4
    assert [tree.pred(label) for label in range(5)] == [-1, 0, 1, 2, 1]
    assert [tree.children(label) for label in range(5)] == [(1,), (2, 4), (3,), (), ()]
    assert tree.offset_cm(3) == pytest.approx((-50.0, 0.0))
    assert tree.bearing_rad(2) == pytest.approx(math.pi / 2)
    assert tree.position_cm(3) == pytest.approx((-50.0, 100.0))
    assert [tree.depth(label) for label in range(5)] == [0, 0, 1, 2, 1]
    assert tree == Tree(tree.vertices) and hash(tree) == hash(Tree(tree.vertices))
    with pytest.raises(IndexError):
        tree.pred(-1)
    with pytest.raises(IndexError):
        tree.position_cm(5)


def test_prefix_is_the_pattern_of_fewer_robots() -> None:
    tree = resolve_pattern("b")
    seven = tree.prefix(7)
    assert seven.n_labels == 7
    assert seven.vertices == tree.vertices[:8]
    assert tree.prefix(8) is tree and tree.prefix(20) is tree
    assert seven.children(4) == (7,)  # label 8 is gone


def test_prefix_of_a_table_whose_first_labels_hang_on_later_ones_is_an_error() -> None:
    tree = Tree(_vertices((2, 3, 100.0, 0.0), (3, 1, 100.0, 90.0)))
    with pytest.raises(TreeError, match="label 2 hangs on label 3"):
        tree.prefix(2)
