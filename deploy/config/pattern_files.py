"""Pattern files: tree tables and point clouds read from CSV, and trees written out as Table I or JSON.

A pattern file is CSV with a header. A tree table in the form of the paper's Table I has the columns
``label,pred,dist_cm,bearing_deg`` (rows in any order). A point cloud has ``x_cm,y_cm``, its first row the charging
station v0, and becomes a tree by Algorithm 1 (:func:`agent.algorithm1.build_tree`). A point cloud may carry a third
column ``station`` (1: a charging station, 0 or empty: a position); a cloud of several stations is a forest
(:func:`parse_forest_csv`), and the one-tree readers refuse it. :func:`parse_pattern_csv` and :func:`load_tree_file`
tell tables and clouds apart by the header, never by the file name. Given the scenario's walls (``walls``: segments in
the world frame), a cloud's tree hangs no position on one behind a wall and a tree table with an edge through a wall
is refused (:func:`agent.algorithm1.hidden_edge`). Every bad input raises
:class:`agent.tree.TreeError` (a :class:`base.errors.SwarmfwError`) with one line naming the file and the line. On the
way out, :func:`format_table` prints a tree as Table I and :func:`tree_to_json` as a JSON list (:func:`format_forest`,
:func:`forest_to_json` and :func:`forest_to_points_csv` a forest), values rounded to 1e-6. This module owns file I/O,
CSV parsing and output formatting, so the firmware never has to.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from agent.algorithm1 import build_forest, find_duplicate, hidden_edge
from agent.forest import Forest
from agent.tree import Row, Tree, TreeError, Vertex, first_problem
from base.geometry import Segment

TREE_COLUMNS = ("label", "pred", "dist_cm", "bearing_deg")
POINT_COLUMNS = ("x_cm", "y_cm")
STATION_COLUMN = "station"
"""Optional third column of a point cloud: 1 marks a charging station, 0 or empty a position of the pattern."""
_STATION_VALUES = {"1": True, "0": False, "": False}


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


def _points_forest(table: _Csv, walls: Sequence[Segment] = ()) -> Forest:
    lines: list[int] = []
    points: list[tuple[float, float]] = []
    stations: list[int] = []
    marked = STATION_COLUMN in table.header
    for line, values in _records(table, POINT_COLUMNS):
        where = f"{table.source}: line {line}"
        if marked:
            mark = values[STATION_COLUMN]
            if mark not in _STATION_VALUES:
                raise TreeError(
                    f"{where}: {STATION_COLUMN} must be 1 (a charging station) or 0 or empty (a position), got {mark!r}"
                )
            if _STATION_VALUES[mark]:
                stations.append(len(points))
        lines.append(line)
        points.append((_number(values, "x_cm", where), _number(values, "y_cm", where)))
    if not marked:
        stations = [0]
    if not stations:
        raise TreeError(
            f"{table.source}: line {table.header_line}: no charging station (mark one row or more {STATION_COLUMN}=1, "
            f"or drop the {STATION_COLUMN} column: then the first row is the station)"
        )
    duplicate = find_duplicate(points)
    if duplicate is not None:
        first, second = duplicate
        what = "two charging stations on one spot" if {first, second} <= set(stations) else "duplicate point"
        raise TreeError(
            f"{table.source}: line {lines[second]}: {what} "
            f"({points[second][0]:g}, {points[second][1]:g}), same as line {lines[first]}"
        )
    try:
        forest = build_forest(points, stations, walls)
    except TreeError as err:
        raise TreeError(f"{table.source}: {err}") from None
    if forest.n_stations > 1:
        for k, index in enumerate(stations):
            if forest.tree(k).n_labels == 1:
                raise TreeError(
                    f"{table.source}: line {lines[index]}: station {k} at ({points[index][0]:g}, "
                    f"{points[index][1]:g}) has no position besides its charging spot: every point is nearer to "
                    "another station's tree"
                )
    return forest


def _one_tree(forest: Forest, source: str) -> Tree:
    if forest.n_stations > 1:
        raise TreeError(
            f"{source}: a forest of {forest.n_stations} charging stations, where one tree is needed "
            "(a run takes it as a forest; swarmfw tree shows one)"
        )
    return forest.tree(0)


def _table_tree(table: _Csv, walls: Sequence[Segment] = ()) -> Tree:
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
    problem = first_problem(vertices)
    if problem is not None:
        label, message = problem
        raise TreeError(f"{table.source}: line {line_of[label]}: label {label}: {message}")
    tree = Tree(vertices)
    hidden = hidden_edge(Forest.of_tree(tree), walls) if walls else None
    if hidden is not None:
        label, pred = hidden
        raise TreeError(
            f"{table.source}: line {line_of[label]}: label {label} hangs on label {pred} across a wall "
            "(give the pattern as a point cloud, swarmfw tree --points, and Algorithm 1 hangs it around the wall)"
        )
    return tree


def parse_points_csv(text: str, source: str, walls: Sequence[Segment] = ()) -> Tree:
    """The tree of a point cloud in CSV (header ``x_cm,y_cm``; the first row is the charging station v0)."""
    return _one_tree(_points_forest(_read_csv(text, source), walls), source)


def parse_tree_csv(text: str, source: str) -> Tree:
    """A tree table in CSV (header ``label,pred,dist_cm,bearing_deg``), rows in any order."""
    return _table_tree(_read_csv(text, source))


def parse_pattern_csv(text: str, source: str, walls: Sequence[Segment] = ()) -> Tree:
    """A tree table or a point cloud of one station, told apart by the header."""
    table = _read_csv(text, source)
    return _table_tree(table, walls) if _is_tree_table(table) else _one_tree(_points_forest(table, walls), source)


def parse_forest_csv(text: str, source: str, walls: Sequence[Segment] = ()) -> Forest:
    """A point cloud of any number of stations, or a tree table (a forest of one tree), told apart by the header."""
    table = _read_csv(text, source)
    return Forest.of_tree(_table_tree(table, walls)) if _is_tree_table(table) else _points_forest(table, walls)


def _is_tree_table(table: _Csv) -> bool:
    if set(table.header) & set(TREE_COLUMNS):
        return True
    if set(table.header) & set(POINT_COLUMNS):
        return False
    raise TreeError(
        f"{table.source}: line {table.header_line}: unknown header {','.join(table.header)!r} "
        f"(expected {','.join(POINT_COLUMNS)}[,{STATION_COLUMN}] for a point cloud "
        f"or {','.join(TREE_COLUMNS)} for a tree table)"
    )


def read_pattern_file(path: str) -> str:
    """The text of a pattern file; an unreadable file is one TreeError line."""
    try:
        with open(path, encoding="utf-8-sig") as file:
            return file.read()
    except OSError as err:
        raise TreeError(f"{path}: cannot read file: {err.strerror or err}") from None
    except UnicodeDecodeError:
        raise TreeError(f"{path}: not a UTF-8 text file") from None


def load_tree_file(path: str, walls: Sequence[Segment] = ()) -> Tree:
    """A tree table or point cloud of one station from a CSV file, told apart by its header (not its name)."""
    return parse_pattern_csv(read_pattern_file(path), path, walls)


# --- output -------------------------------------------------------------------------------------------------


def _display(value: float) -> int | float:
    """A table value rounded to 1e-6 for display, as an int when integral."""
    rounded = round(value, 6)
    return int(rounded) if rounded.is_integer() else rounded


def _cell(value: float) -> str:
    shown = _display(value)
    return str(shown) if isinstance(shown, int) else f"{shown:.6f}".rstrip("0")


def _table(rows: Iterable[Row]) -> str:
    cells = [("Lab", "Pred", "Dis/(cm)", "Bearing/(°)")]
    cells += [(str(label), str(pred), _cell(d), _cell(b)) for label, pred, d, b in rows]
    widths = [max(len(row[column]) for row in cells) for column in range(4)]
    return "\n".join("  ".join(cell.rjust(width) for cell, width in zip(row, widths, strict=True)) for row in cells)


def format_table(tree: Tree) -> str:
    """The tree as the paper's Table I: columns Lab, Pred, Dis/(cm), Bearing/(°), right-aligned."""
    return _table(tree.to_rows())


def format_forest(forest: Forest) -> str:
    """One Table I per tree, in forest labels, each under a line naming its station and its positions."""
    rows = forest.to_rows()
    blocks = []
    for k in range(forest.n_stations):
        labels = forest.labels(k)
        x, y = forest.stations_cm[k]
        title = f"tree {k}: station {k} at ({_cell(x)}, {_cell(y)}) cm, {forest.tree(k).n_labels} positions"
        blocks.append(title + "\n" + _table(rows[label] for label in labels))
    return "\n\n".join(blocks)


def _json_row(row: Row) -> dict[str, int | float]:
    label, pred, d, b = row
    return {"label": label, "pred": pred, "dist_cm": _display(d), "bearing_deg": _display(b)}


def tree_to_json(tree: Tree) -> str:
    """The tree as a JSON list of {label, pred, dist_cm, bearing_deg} objects."""
    return json.dumps([_json_row(row) for row in tree.to_rows()], indent=2)


def forest_to_json(forest: Forest) -> str:
    """The forest as a JSON list of {label, pred, dist_cm, bearing_deg, tree} objects (tree: its station)."""
    rows = [{**_json_row(row), "tree": forest.tree_of(row[0])} for row in forest.to_rows()]
    return json.dumps(rows, indent=2)


def forest_to_points_csv(forest: Forest) -> str:
    """The forest as a point cloud (``x_cm,y_cm,station``, relative to station 0, rounded to 1e-6): the stations
    first, then the other positions in label order, so it reads back to the same forest."""
    lines = [",".join((*POINT_COLUMNS, STATION_COLUMN))]
    lines += [f"{_cell(x)},{_cell(y)},1" for x, y in forest.stations_cm]
    for label in range(2 * forest.n_stations, forest.n_labels + 1):
        x, y = forest.position_cm(label)
        lines.append(f"{_cell(x)},{_cell(y)},0")
    return "\n".join(lines) + "\n"
