"""Pattern files: tree tables and point clouds read from CSV, and trees written out as Table I or JSON.

A pattern file is CSV with a header. A tree table in the form of the paper's Table I has the columns
``label,pred,dist_cm,bearing_deg`` (rows in any order). A point cloud has ``x_cm,y_cm``, its first row the charging
station v0, and becomes a tree by Algorithm 1 (:func:`agent.algorithm1.build_tree`). :func:`parse_pattern_csv` and
:func:`load_tree_file` tell the two apart by the header, never by the file name. Every bad input raises
:class:`agent.tree.TreeError` (a :class:`base.errors.SwarmfwError`) with one line naming the file and the line. On the
way out, :func:`format_table` prints a tree as Table I and :func:`tree_to_json` as a JSON list, both with values rounded
to 1e-6. This module owns file I/O, CSV parsing and output formatting, so the firmware never has to.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass

from agent.algorithm1 import build_tree, find_duplicate
from agent.tree import Tree, TreeError, Vertex, first_problem

TREE_COLUMNS = ("label", "pred", "dist_cm", "bearing_deg")
POINT_COLUMNS = ("x_cm", "y_cm")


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
    duplicate = find_duplicate(points)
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
    problem = first_problem(vertices)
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
