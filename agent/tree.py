"""The tree model of the paper's Section III: the shared map every robot uses to find its target position.

Theory of operation: a pattern is a tree of labelled vertices (:class:`Tree`). Label 0 is the charging
station (the root), label 1 is the robot sitting on the station, and every other label hangs on a
predecessor at a distance and bearing given in one shared reference frame (0 deg = +x, counter-clockwise).
A robot holding a label needs only its predecessor's label and this offset; positions relative to the
station are derived from the offsets.

:func:`build_tree` turns a point cloud G into a tree with Algorithm 1. Points are taken in order of distance
to the station v0; each hangs on the nearest labelled point it can see, i.e. with no point of G on the segment
between them. The station only ever takes label 1 as a successor (Section II-B), so later labels see label 1
(which sits on the station) instead. Two numerical rules make the result reproducible:

- a point lies on a segment if it is within :data:`POINT_TOLERANCE_CM` of the segment's line and its
  projection falls inside the segment, more than :data:`POINT_TOLERANCE_CM` from either end; two points closer
  than :data:`POINT_TOLERANCE_CM` are duplicates;
- when several visible predecessors are equally near (within :data:`TIE_TOLERANCE_CM`), the lowest label wins.

Tables in the form of Table I and point clouds are read from CSV (``label,pred,dist_cm,bearing_deg`` or
``x_cm,y_cm``); every bad input raises :class:`TreeError` with one line naming the file and the line.

Standard library only; this module must never import anything outside it (and ``base.errors``).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from base.errors import SwarmfwError

POINT_TOLERANCE_CM = 1e-6
"""Closer than this to a segment's line counts as on it; closer than this to another point is a duplicate."""

TIE_TOLERANCE_CM = 1e-9
"""Candidate predecessors whose distances differ by no more than this are tied; the lowest label wins."""

TREE_COLUMNS = ("label", "pred", "dist_cm", "bearing_deg")
POINT_COLUMNS = ("x_cm", "y_cm")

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
        problem = _first_problem(self._vertices)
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


def _first_problem(vertices: Sequence[Vertex]) -> tuple[int, str] | None:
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


# --- Algorithm 1 --------------------------------------------------------------------------------------------


def build_tree(points: Sequence[Point]) -> Tree:
    """Algorithm 1: the tree model of a point cloud whose first point is the charging station v0."""
    cloud = [(float(x), float(y)) for x, y in points]
    if not cloud:
        raise TreeError("a point cloud needs at least one point: the charging station v0")
    for index, (x, y) in enumerate(cloud):
        if not (math.isfinite(x) and math.isfinite(y)):
            raise TreeError(f"point {index} ({x}, {y}) is not finite")
    duplicate = _find_duplicate(cloud)
    if duplicate is not None:
        first, second = duplicate
        raise TreeError(f"points {first} and {second} coincide at ({cloud[second][0]:g}, {cloud[second][1]:g})")
    station = cloud[0]
    # Line 3: the copy of v0 (distance 0) comes first; the sort is stable, so ties keep the input order.
    unlabelled = sorted([station, *cloud[1:]], key=lambda point: math.dist(point, station))
    labelled = [station]
    vertices = [STATION]
    for candidate in unlabelled:
        label = len(labelled)
        pred = _nearest_visible(candidate, labelled, cloud, station_allowed=label == 1)
        if pred is None:  # impossible by Theorem 2; kept so a numerical surprise is an error, not a bad tree
            raise TreeError(f"point ({candidate[0]:g}, {candidate[1]:g}) sees no labelled point")
        vertices.append(_record(label, pred, labelled[pred], candidate))
        labelled.append(candidate)
    return Tree(vertices)


def _find_duplicate(cloud: Sequence[Point]) -> tuple[int, int] | None:
    """Indices (i, j), i < j, of the first pair of points closer than POINT_TOLERANCE_CM, or None."""
    for second in range(len(cloud)):
        for first in range(second):
            if math.dist(cloud[first], cloud[second]) <= POINT_TOLERANCE_CM:
                return first, second
    return None


def _nearest_visible(
    candidate: Point, labelled: Sequence[Point], cloud: Sequence[Point], station_allowed: bool
) -> int | None:
    """Lines 7-8: the label of the nearest labelled point that sees ``candidate``; ties go to the lowest."""
    best: int | None = None
    best_dist_cm = math.inf
    for label in range(0 if station_allowed else 1, len(labelled)):
        dist_cm = math.dist(labelled[label], candidate)
        if dist_cm < best_dist_cm - TIE_TOLERANCE_CM and _visible(labelled[label], candidate, cloud):
            best, best_dist_cm = label, dist_cm
    return best


def _visible(a: Point, b: Point, cloud: Iterable[Point]) -> bool:
    """No point of the cloud lies on the segment ab (its ends excluded)."""
    return not any(_on_segment(point, a, b) for point in cloud)


def _on_segment(point: Point, a: Point, b: Point) -> bool:
    length_cm = math.dist(a, b)
    if length_cm <= POINT_TOLERANCE_CM:
        return False
    ux, uy = (b[0] - a[0]) / length_cm, (b[1] - a[1]) / length_cm
    px, py = point[0] - a[0], point[1] - a[1]
    along_cm = px * ux + py * uy
    across_cm = abs(px * uy - py * ux)
    return across_cm <= POINT_TOLERANCE_CM and POINT_TOLERANCE_CM < along_cm < length_cm - POINT_TOLERANCE_CM


def _record(label: int, pred: int, pred_point: Point, point: Point) -> Vertex:
    """Lines 13-20: the table row of ``point`` seen from its predecessor."""
    dx, dy = point[0] - pred_point[0], point[1] - pred_point[1]
    bearing_deg = math.degrees(math.atan2(dy, dx)) % 360.0
    if bearing_deg >= 360.0:  # a tiny negative angle rounds up to 360
        bearing_deg = 0.0
    return Vertex(label, pred, math.hypot(dx, dy), bearing_deg)


# --- CSV input ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class _Csv:
    source: str
    header_line: int
    header: tuple[str, ...]
    rows: tuple[tuple[int, tuple[str, ...]], ...]  # (line number, cells), blank lines dropped


def _read_csv(text: str, source: str) -> _Csv:
    reader = csv.reader(io.StringIO(text))
    lines: list[tuple[int, tuple[str, ...]]] = []
    try:
        for row in reader:
            if any(cell.strip() for cell in row):
                lines.append((reader.line_num, tuple(cell.strip() for cell in row)))
    except csv.Error as err:
        raise TreeError(f"{source}: line {reader.line_num}: not valid CSV: {err}") from None
    if not lines:
        raise TreeError(
            f"{source}: empty file (expected a header {','.join(POINT_COLUMNS)} or {','.join(TREE_COLUMNS)})"
        )
    (header_line, header), *rows = lines
    return _Csv(source, header_line, header, tuple(rows))


def _records(table: _Csv, columns: tuple[str, ...]) -> list[tuple[int, dict[str, str]]]:
    """(line number, {column: cell}) per data row, after checking the header and the row lengths."""
    for column in columns:
        if column not in table.header:
            raise TreeError(
                f"{table.source}: line {table.header_line}: missing column {column!r} "
                f"(header must name {','.join(columns)})"
            )
    if not table.rows:
        raise TreeError(f"{table.source}: no rows after the header")
    records = []
    for line, cells in table.rows:
        if len(cells) != len(table.header):
            raise TreeError(f"{table.source}: line {line}: expected {len(table.header)} values, found {len(cells)}")
        records.append((line, dict(zip(table.header, cells, strict=True))))
    return records


def _number(values: dict[str, str], column: str, where: str) -> float:
    text = values[column]
    try:
        value = float(text)
    except ValueError:
        raise TreeError(f"{where}: {column} is not a number: {text!r}") from None
    if not math.isfinite(value):
        raise TreeError(f"{where}: {column} must be finite, got {text!r}")
    return value


def _integer(values: dict[str, str], column: str, where: str) -> int:
    value = _number(values, column, where)
    if not value.is_integer():
        raise TreeError(f"{where}: {column} must be an integer, got {values[column]!r}")
    return int(value)


def _points_tree(table: _Csv) -> Tree:
    lines, points = [], []
    for line, values in _records(table, POINT_COLUMNS):
        where = f"{table.source}: line {line}"
        lines.append(line)
        points.append((_number(values, "x_cm", where), _number(values, "y_cm", where)))
    duplicate = _find_duplicate(points)
    if duplicate is not None:
        first, second = duplicate
        raise TreeError(
            f"{table.source}: line {lines[second]}: duplicate point "
            f"({points[second][0]:g}, {points[second][1]:g}), same as line {lines[first]}"
        )
    try:
        return build_tree(points)
    except TreeError as err:
        raise TreeError(f"{table.source}: {err}") from None


def _table_tree(table: _Csv) -> Tree:
    line_of: dict[int, int] = {}
    vertices = []
    for line, values in _records(table, TREE_COLUMNS):
        where = f"{table.source}: line {line}"
        label = _integer(values, "label", where)
        if label < 0:
            raise TreeError(f"{where}: label must be >= 0, got {label}")
        if label in line_of:
            raise TreeError(f"{where}: duplicate label {label} (also on line {line_of[label]})")
        line_of[label] = line
        pred = _integer(values, "pred", where)
        vertices.append(Vertex(label, pred, _number(values, "dist_cm", where), _number(values, "bearing_deg", where)))
    vertices.sort(key=lambda vertex: vertex.label)
    for index, vertex in enumerate(vertices):
        if vertex.label != index:
            raise TreeError(
                f"{table.source}: line {line_of[vertex.label]}: label {index} is missing "
                f"(labels must run 0..N without gaps)"
            )
    problem = _first_problem(vertices)
    if problem is not None:
        label, message = problem
        raise TreeError(f"{table.source}: line {line_of[label]}: label {label}: {message}")
    return Tree(vertices)


def parse_points_csv(text: str, source: str) -> Tree:
    """The tree of a point cloud in CSV (header ``x_cm,y_cm``; the first row is the charging station v0)."""
    return _points_tree(_read_csv(text, source))


def parse_tree_csv(text: str, source: str) -> Tree:
    """A tree table in CSV (header ``label,pred,dist_cm,bearing_deg``), rows in any order."""
    return _table_tree(_read_csv(text, source))


def parse_pattern_csv(text: str, source: str) -> Tree:
    """A tree table or a point cloud, told apart by the header."""
    table = _read_csv(text, source)
    if set(table.header) & set(TREE_COLUMNS):
        return _table_tree(table)
    if set(table.header) & set(POINT_COLUMNS):
        return _points_tree(table)
    raise TreeError(
        f"{source}: line {table.header_line}: unknown header {','.join(table.header)!r} "
        f"(expected {','.join(POINT_COLUMNS)} for a point cloud or {','.join(TREE_COLUMNS)} for a tree table)"
    )


def load_tree_file(path: str) -> Tree:
    """A tree table or point cloud from a CSV file, told apart by its header (not its name)."""
    try:
        with open(path, encoding="utf-8-sig") as file:
            text = file.read()
    except OSError as err:
        raise TreeError(f"{path}: cannot read file: {err.strerror or err}") from None
    except UnicodeDecodeError:
        raise TreeError(f"{path}: not a UTF-8 text file") from None
    return parse_pattern_csv(text, path)


# --- output -------------------------------------------------------------------------------------------------


def _display(value: float) -> int | float:
    """A table value rounded to 1e-6 for display, as an int when integral."""
    rounded = round(value, 6)
    return int(rounded) if rounded.is_integer() else rounded


def _cell(value: float) -> str:
    shown = _display(value)
    return str(shown) if isinstance(shown, int) else f"{shown:.6f}".rstrip("0")


def format_table(tree: Tree) -> str:
    """The tree as the paper's Table I: columns Lab, Pred, Dis/(cm), Bearing/(°), right-aligned."""
    cells = [("Lab", "Pred", "Dis/(cm)", "Bearing/(°)")]
    cells += [(str(label), str(pred), _cell(d), _cell(b)) for label, pred, d, b in tree.to_rows()]
    widths = [max(len(row[column]) for row in cells) for column in range(4)]
    return "\n".join("  ".join(cell.rjust(width) for cell, width in zip(row, widths, strict=True)) for row in cells)


def tree_to_json(tree: Tree) -> str:
    """The tree as a JSON list of {label, pred, dist_cm, bearing_deg} objects."""
    rows = [
        {"label": label, "pred": pred, "dist_cm": _display(d), "bearing_deg": _display(b)}
        for label, pred, d, b in tree.to_rows()
    ]
    return json.dumps(rows, indent=2)
