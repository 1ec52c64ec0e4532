"""The forest model of issue 19: several charging stations, one tree of Section III each, one label space.

Theory of operation: a :class:`Forest` of S stations numbers all its vertices with one set of labels, so a label
names one position of the whole forest and a radio frame still carries one label: labels 0..S-1 are the
stations (in the order the pattern file lists them), label S + k is the charging spot on station k (the robot
there charges), and the labels from 2S on are the other positions, in the order Algorithm 1 labels them
(:func:`agent.algorithm1.build_forest`). Every label belongs to the tree of one station (:meth:`Forest.tree_of`),
and each tree is also a :class:`agent.tree.Tree` with its own labels 0..N_k (:meth:`Forest.tree`,
:meth:`Forest.labels`, :meth:`Forest.local_label`): its station is its label 0, its charging spot its label 1.
A forest of one station has the labels of that tree, row for row. Positions share one frame, whose origin is
station 0; offsets keep the trees' shared bearing reference (0 deg = +x, counter-clockwise).

Standard library only (and ``base.errors`` through ``agent.tree``); like the tree model it never reads files.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

from agent.tree import Point, Row, Tree, TreeError, Vertex


class Forest:
    """An immutable, validated forest model: ``vertices[i].label == i``; labels 0..S-1 are the stations."""

    __slots__ = ("_labels", "_local", "_stations_cm", "_tree_of", "_trees", "_vertices")

    def __init__(self, stations_cm: Iterable[Point], vertices: Iterable[Vertex]) -> None:
        self._stations_cm = tuple((float(x), float(y)) for x, y in stations_cm)
        self._vertices = tuple(vertices)
        problem = forest_problem(self._stations_cm, self._vertices)
        if problem is not None:
            label, message = problem
            raise TreeError(f"forest label {label}: {message}")
        n_stations = len(self._stations_cm)
        tree_of = [_root(self._vertices, label) for label in range(len(self._vertices))]
        labels: list[list[int]] = [[k, n_stations + k] for k in range(n_stations)]
        for label in range(2 * n_stations, len(self._vertices)):
            labels[tree_of[label]].append(label)
        local = [0] * len(self._vertices)
        for members in labels:
            for index, label in enumerate(members):
                local[label] = index
        self._tree_of = tuple(tree_of)
        self._labels = tuple(tuple(members) for members in labels)
        self._local = tuple(local)
        self._trees = tuple(self._local_tree(members) for members in self._labels)

    @classmethod
    def of_tree(cls, tree: Tree) -> Forest:
        """The forest of one station whose only tree is ``tree`` (same labels)."""
        return cls([(0.0, 0.0)], tree.vertices)

    def _local_tree(self, members: Sequence[int]) -> Tree:
        rows = [self._vertices[label] for label in members]
        return Tree(
            Vertex(index, self._local[v.pred] if v.pred >= 0 else -1, v.dist_cm, v.bearing_deg)
            for index, v in enumerate(rows)
        )

    @property
    def vertices(self) -> tuple[Vertex, ...]:
        return self._vertices

    @property
    def n_stations(self) -> int:
        return len(self._stations_cm)

    @property
    def n_labels(self) -> int:
        """The highest label N (labels run 0..N)."""
        return len(self._vertices) - 1

    @property
    def n_positions(self) -> int:
        """Positions robots fill (charging spots included): the robots a full forest takes."""
        return len(self._vertices) - self.n_stations

    @property
    def stations_cm(self) -> tuple[Point, ...]:
        """(x, y) of every station, relative to station 0."""
        return self._stations_cm

    @property
    def trees(self) -> tuple[Tree, ...]:
        """The tree of each station, in its own labels 0..N_k."""
        return self._trees

    def tree(self, station: int) -> Tree:
        return self._trees[station]

    def labels(self, station: int) -> tuple[int, ...]:
        """The forest labels of the tree of ``station``: ``labels(k)[j]`` is its local label j."""
        return self._labels[station]

    def tree_of(self, label: int) -> int:
        """The station whose tree ``label`` belongs to (a station belongs to its own)."""
        self._vertex(label)
        return self._tree_of[label]

    def local_label(self, label: int) -> int:
        """``label`` in the labels of its own tree (0: the station, 1: its charging spot)."""
        self._vertex(label)
        return self._local[label]

    def charging_label(self, station: int) -> int:
        """The label of the charging spot on ``station``."""
        if not 0 <= station < self.n_stations:
            raise IndexError(f"no station {station} in a forest of stations 0..{self.n_stations - 1}")
        return self.n_stations + station

    def pred(self, label: int) -> int:
        return self._vertex(label).pred

    def position_cm(self, label: int) -> Point:
        """(x, y) of ``label`` relative to station 0."""
        station = self.tree_of(label)
        sx, sy = self._stations_cm[station]
        x, y = self._trees[station].position_cm(self._local[label])
        return (sx + x, sy + y)

    def prefix(self, n_robots: int) -> Forest:
        """The forest ``n_robots`` robots form: labels up to 2S-1 + (n_robots - S), nearest positions first.

        Algorithm 1 labels positions in order of distance to the nearest station, so each label hangs on a
        lower one and every such prefix is a forest; a forest whose labels hang on later ones has none.
        """
        if n_robots >= self.n_positions:
            return self
        if n_robots < self.n_stations:
            raise TreeError(f"a forest of {self.n_stations} stations needs a robot on each, not {n_robots} robots")
        last = self.n_stations + n_robots - 1
        kept = self._vertices[: last + 1]
        for v in kept:
            if v.pred > last:
                raise TreeError(f"labels 0..{last} are not a forest: label {v.label} hangs on label {v.pred}")
        return Forest(self._stations_cm, kept)

    def to_rows(self) -> tuple[Row, ...]:
        """(label, pred, dist_cm, bearing_deg) per vertex, in forest labels."""
        return tuple((v.label, v.pred, v.dist_cm, v.bearing_deg) for v in self._vertices)

    def _vertex(self, label: int) -> Vertex:
        if not 0 <= label < len(self._vertices):
            raise IndexError(f"no label {label} in a forest with labels 0..{self.n_labels}")
        return self._vertices[label]

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Forest) and self._stations_cm == other._stations_cm and self._vertices == other._vertices
        )

    def __hash__(self) -> int:
        return hash((self._stations_cm, self._vertices))

    def __repr__(self) -> str:
        return f"Forest({self.n_stations} stations, labels 0..{self.n_labels})"


def _root(vertices: Sequence[Vertex], label: int) -> int:
    while vertices[label].pred >= 0:
        label = vertices[label].pred
    return label


def forest_problem(stations_cm: Sequence[Point], vertices: Sequence[Vertex]) -> tuple[int, str] | None:
    """The first label that breaks the forest rules and why, or None for a valid forest."""
    n_stations = len(stations_cm)
    if n_stations < 1:
        return 0, "a forest needs at least one charging station"
    for station, (x, y) in enumerate(stations_cm):
        if not (math.isfinite(x) and math.isfinite(y)):
            return station, f"station {station} at ({x}, {y}) is not finite"
    if len(vertices) < 2 * n_stations:
        return len(vertices), f"{n_stations} stations need labels 0..{2 * n_stations - 1} (a charging spot each)"
    n_labels = len(vertices) - 1
    for index, v in enumerate(vertices):
        row = (v.pred, v.dist_cm, v.bearing_deg)
        if v.label != index:
            return index, f"labels must run 0..N in order, found label {v.label} in place {index}"
        if index < n_stations:
            if row != (-1, -1.0, -1.0):
                return index, f"label {index} is station {index}: its row must read {index},-1,-1,-1"
        elif index < 2 * n_stations:
            if row != (index - n_stations, 0.0, 0.0):
                station = index - n_stations
                return index, f"label {index} sits on station {station}: its row must read {index},{station},0,0"
        elif 0 <= v.pred < n_stations:
            return index, "only a charging spot may hang on a station"
        elif not n_stations <= v.pred <= n_labels:
            return index, f"unknown predecessor {v.pred} (labels run 0..{n_labels})"
        elif not (math.isfinite(v.dist_cm) and v.dist_cm > 0.0):
            return index, f"dist_cm must be a finite distance > 0, got {v.dist_cm}"
        elif not math.isfinite(v.bearing_deg):
            return index, f"bearing_deg must be finite, got {v.bearing_deg}"
    for v in vertices[2 * n_stations :]:
        node, steps = v.label, 0
        while node >= n_stations:
            node, steps = vertices[node].pred, steps + 1
            if steps > n_labels:
                return v.label, "its predecessors form a cycle that never reaches a station"
    return None


class Layout:
    """Which tree every label serves while some stations are off: the forest with their trees grafted on the others.

    A station whose charger is off keeps no tree. Its positions (its charging spot too) hang on the live trees, one at
    a time, the one nearest to a position already placed first (ties: the lower label, then the lower position),
    each on that nearest position if it is within ``reach_cm`` (a station takes no new successor); a position out of
    reach of all is dropped. A live tree keeps its own labels and their local numbers and gains the grafted ones
    after them, in the order they were hung, so a robot of a live tree keeps its place and its local label. With no
    station off, the layout is the forest's own trees.
    """

    __slots__ = ("dropped", "labels", "off", "tree_of", "trees")

    def __init__(self, forest: Forest, off: frozenset[int] = frozenset(), reach_cm: float = math.inf) -> None:
        n_stations = forest.n_stations
        live = [k for k in range(n_stations) if k not in off]
        self.off = off
        members: dict[int, list[int]] = {k: list(forest.labels(k)) for k in live}
        owner = {label: k for k in live for label in members[k]}
        preds = {label: forest.pred(label) for label in owner}
        orphans = sorted(label for label in range(n_stations, forest.n_labels + 1) if forest.tree_of(label) in off)
        placed = [label for label in sorted(owner) if label >= n_stations]
        while orphans and placed:
            best: tuple[float, int, int] | None = None
            for orphan in orphans:
                ox, oy = forest.position_cm(orphan)
                for label in placed:
                    x, y = forest.position_cm(label)
                    dist_cm = math.hypot(x - ox, y - oy)
                    if dist_cm <= reach_cm and (best is None or (dist_cm, orphan, label) < best):
                        best = (dist_cm, orphan, label)
            if best is None:
                break
            _, orphan, label = best
            tree = owner[label]
            members[tree].append(orphan)
            owner[orphan], preds[orphan] = tree, label
            orphans.remove(orphan)
            placed.append(orphan)
        self.dropped: tuple[int, ...] = tuple(orphans)
        self.labels: tuple[tuple[int, ...], ...] = tuple(tuple(members.get(k, ())) for k in range(n_stations))
        tree_of = [-1] * (forest.n_labels + 1)
        for label, tree in owner.items():
            tree_of[label] = tree
        self.tree_of: tuple[int, ...] = tuple(tree_of)
        self.trees: tuple[Tree | None, ...] = tuple(
            (forest.tree(k) if len(members[k]) == len(forest.labels(k)) else _grafted(forest, members[k], preds))
            if k in members
            else None
            for k in range(n_stations)
        )


def _grafted(forest: Forest, members: Sequence[int], preds: dict[int, int]) -> Tree:
    """The local tree of ``members`` (forest labels in local order): the forest's rows for its own labels, rows made
    from the positions for the grafted ones."""
    local = {label: index for index, label in enumerate(members)}
    own = set(forest.labels(members[0]))  # members[0] is the station, whose label is its number
    rows: list[Vertex] = []
    for index, label in enumerate(members):
        if index < 2:  # the station and its charging spot
            rows.append(Vertex(0, -1, -1.0, -1.0) if index == 0 else Vertex(1, 0, 0.0, 0.0))
            continue
        pred = preds[label]
        if label in own:
            v = forest.vertices[label]
            rows.append(Vertex(index, local[pred], v.dist_cm, v.bearing_deg))
            continue
        (px, py), (x, y) = forest.position_cm(pred), forest.position_cm(label)
        bearing_deg = math.degrees(math.atan2(y - py, x - px)) % 360.0
        rows.append(
            Vertex(index, local[pred], math.hypot(x - px, y - py), 0.0 if bearing_deg >= 360.0 else bearing_deg)
        )
    return Tree(rows)
