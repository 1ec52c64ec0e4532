"""The tree model of the paper's Section III: the shared map every robot uses to find its target position.

A pattern is a tree of labelled vertices (:class:`Tree`). Label 0 is the charging station (the root), label 1 the robot
sitting on the station, and every other label hangs on a predecessor at a distance and bearing given in one shared
reference frame (0 deg = +x, counter-clockwise). A robot holding a label needs only its predecessor's label and this
offset; positions relative to the station follow from the offsets. This module owns the model only: :class:`Vertex` (one
row of Table I), :class:`Tree` (validated on construction, immutable) and the tree rules (:func:`first_problem`).
Algorithm 1 (:mod:`agent.algorithm1`) makes a tree from a point cloud, and :mod:`deploy.config.pattern_files` reads and
writes pattern files.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from base.errors import SwarmfwError

Point = tuple[float, float]
Row = tuple[int, int, float, float]


class TreeError(SwarmfwError):
    """A tree table or point cloud that does not describe a valid tree model."""


@dataclass(frozen=True, slots=True)
class Vertex:
    """One row of the tree table: a label, its predecessor and its offset from the predecessor."""

    label: int
    pred: int  # -1 for the charging station (label 0)
    dist_cm: float  # -1 for the charging station
    bearing_deg: float  # at the predecessor toward this vertex, in the shared frame; -1 for the station


STATION = Vertex(0, -1, -1.0, -1.0)


class Tree:
    """An immutable, validated tree model: ``vertices[i].label == i`` for labels 0..N."""

    __slots__ = ("_children", "_depths", "_positions", "_vertices")

    def __init__(self, vertices: Iterable[Vertex]) -> None:
        self._vertices = tuple(vertices)
        problem = first_problem(self._vertices)
        if problem is not None:
            label, message = problem
            raise TreeError(f"tree label {label}: {message}")
        children: list[list[int]] = [[] for _ in self._vertices]
        for vertex in self._vertices[1:]:
            children[vertex.pred].append(vertex.label)
        self._children = tuple(tuple(kids) for kids in children)
        positions: list[Point] = [(0.0, 0.0)] * len(self._vertices)
        depths = [0] * len(self._vertices)
        order = [0]
        for label in order:  # breadth first from the root: a predecessor always comes before its successors
            order.extend(self._children[label])
            if label > 0:
                pred = self._vertices[label].pred
                dx, dy = self.offset_cm(label)
                positions[label] = (positions[pred][0] + dx, positions[pred][1] + dy)
                depths[label] = depths[pred] + 1 if label > 1 else 0
        self._positions = tuple(positions)
        self._depths = tuple(depths)

    @property
    def vertices(self) -> tuple[Vertex, ...]:
        return self._vertices

    @property
    def n_labels(self) -> int:
        """The highest label N (labels run 0..N)."""
        return len(self._vertices) - 1

    def pred(self, label: int) -> int:
        return self._vertex(label).pred

    def children(self, label: int) -> tuple[int, ...]:
        """The successors of ``label``, in ascending order."""
        self._vertex(label)
        return self._children[label]

    def bearing_rad(self, label: int) -> float:
        """Bearing of ``label`` seen from its predecessor, shared frame; 0 for the root."""
        vertex = self._vertex(label)
        return 0.0 if label == 0 else math.radians(vertex.bearing_deg)

    def offset_cm(self, label: int) -> Point:
        """(dx, dy) of ``label`` from its predecessor in the shared frame; (0, 0) for the root."""
        vertex = self._vertex(label)
        if label == 0:
            return (0.0, 0.0)
        bearing = math.radians(vertex.bearing_deg)
        return (vertex.dist_cm * math.cos(bearing), vertex.dist_cm * math.sin(bearing))

    def position_cm(self, label: int) -> Point:
        """(x, y) of ``label`` relative to the charging station (label 0 is at the origin)."""
        self._vertex(label)
        return self._positions[label]

    def depth(self, label: int) -> int:
        """Position exchanges a robot at ``label`` needs to reach the station: 0 for labels 0 and 1."""
        self._vertex(label)
        return self._depths[label]

    def prefix(self, n_labels: int) -> Tree:
        """The tree of labels 0..n_labels: the pattern a swarm of ``n_labels`` robots forms.

        Algorithm 1 numbers labels by distance from the station, so every prefix of its table is a tree; a
        hand-written table whose first labels hang on later ones has no such prefix (TreeError).
        """
        if n_labels >= self.n_labels:
            return self
        if n_labels < 1:
            raise TreeError(f"a pattern needs at least label 1, not {n_labels} labels")
        kept = self.vertices[: n_labels + 1]
        for v in kept[1:]:
            if v.pred > n_labels:
                raise TreeError(f"labels 1..{n_labels} are not a tree: label {v.label} hangs on label {v.pred}")
        return Tree(kept)

    def to_rows(self) -> tuple[Row, ...]:
        """The table of the paper's Table I: (label, pred, dist_cm, bearing_deg) per vertex."""
        return tuple((v.label, v.pred, v.dist_cm, v.bearing_deg) for v in self._vertices)

    def _vertex(self, label: int) -> Vertex:
        if not 0 <= label < len(self._vertices):
            raise IndexError(f"no label {label} in a tree with labels 0..{self.n_labels}")
        return self._vertices[label]

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Tree) and self._vertices == other._vertices

    def __hash__(self) -> int:
        return hash(self._vertices)

    def __repr__(self) -> str:
        return f"Tree(labels 0..{self.n_labels})"


def first_problem(vertices: Sequence[Vertex]) -> tuple[int, str] | None:
    """The first label that breaks the tree rules and why, or None for a valid tree."""
    if len(vertices) < 2:
        return 0, "a tree needs label 0 (the charging station) and label 1 (the robot on it)"
    n_labels = len(vertices) - 1
    for index, vertex in enumerate(vertices):
        label = vertex.label
        if label != index:
            return index, f"labels must run 0..N in order, found label {label} in place {index}"
        if label == 0:
            if (vertex.pred, vertex.dist_cm, vertex.bearing_deg) != (-1, -1.0, -1.0):
                return label, "label 0 is the charging station: its row must read 0,-1,-1,-1"
        elif label == 1:
            if (vertex.pred, vertex.dist_cm, vertex.bearing_deg) != (0, 0.0, 0.0):
                return label, "label 1 sits on the charging station: its row must read 1,0,0,0"
        elif vertex.pred == 0:
            return label, "only label 1 may hang on label 0 (the charging station)"
        elif not 1 <= vertex.pred <= n_labels:
            return label, f"unknown predecessor {vertex.pred} (labels run 0..{n_labels})"
        elif not (math.isfinite(vertex.dist_cm) and vertex.dist_cm > 0.0):
            return label, f"dist_cm must be a finite distance > 0, got {vertex.dist_cm}"
        elif not math.isfinite(vertex.bearing_deg):
            return label, f"bearing_deg must be finite, got {vertex.bearing_deg}"
    for vertex in vertices[2:]:
        node, steps = vertex.label, 0
        while node != 0:
            node, steps = vertices[node].pred, steps + 1
            if steps > n_labels:
                return vertex.label, "its predecessors form a cycle that never reaches label 0"
    return None
