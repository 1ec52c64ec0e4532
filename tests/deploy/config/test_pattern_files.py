"""Pattern files: Table I and the fig2 files, tree tables and point clouds read from CSV (with one-line errors
naming the file and the line), and trees written out as Table I or JSON and read back."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from agent.algorithm1 import build_tree
from agent.tree import Tree, TreeError
from deploy.config.pattern_files import (
    format_table,
    load_tree_file,
    parse_pattern_csv,
    parse_points_csv,
    parse_tree_csv,
    tree_to_json,
)
from deploy.config.patterns import BUILTIN_PATTERNS, resolve_pattern

IntPoint = tuple[int, int]


def _pattern_text(name: str) -> str:
    return resources.files("deploy.config").joinpath("patterns", name).read_text(encoding="utf-8")


def _approx_rows(tree: Tree) -> list[object]:
    return [pytest.approx(row, abs=1e-9) for row in tree.to_rows()]


# --- Table I ------------------------------------------------------------------------------------------------


def test_fig2_points_give_table_1_with_the_lowest_label_tie_break() -> None:
    built = parse_points_csv(_pattern_text("fig2.points.csv"), "fig2.points.csv")
    table_1 = parse_tree_csv(_pattern_text("fig2.tree.csv"), "fig2.tree.csv")
    # Label 9 at (-100, 100) sees labels 4 and 5, 100 cm each: Table I picks 5, the lowest-label rule picks 4.
    assert built.to_rows()[9] == pytest.approx((9, 4, 100.0, 90.0))
    assert table_1.to_rows()[9] == (9, 5, 100.0, 180.0)
    assert list(built.to_rows()[:9]) == _approx_rows(table_1)[:9]
    assert built.position_cm(9) == pytest.approx(table_1.position_cm(9), abs=1e-9)


def test_fig2_table_golden_text() -> None:
    assert format_table(resolve_pattern("fig2")) == "\n".join(
        [
            "Lab  Pred  Dis/(cm)  Bearing/(°)",
            "  0    -1        -1           -1",
            "  1     0         0            0",
            "  2     1       100            0",
            "  3     1       100          270",
            "  4     1       100          180",
            "  5     1       100           90",
            "  6     2       100           90",
            "  7     2       100          270",
            "  8     3       100          180",
            "  9     4       100           90",
        ]
    )


def test_non_integral_values_show_six_decimals() -> None:
    tree = build_tree([(0, 0), (1, 1), (-0.5, 0.25)])
    lines = format_table(tree).splitlines()
    assert lines[3].split() == ["2", "1", "0.559017", "153.434949"]
    assert lines[4].split() == ["3", "1", "1.414214", "45"]
    assert json.loads(tree_to_json(tree))[3] == {
        "label": 3,
        "pred": 1,
        "dist_cm": 1.414214,
        "bearing_deg": 45,
    }


# --- built-in pattern files ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", BUILTIN_PATTERNS)
def test_builtin_pattern_round_trips_through_table_and_json(name: str) -> None:
    tree = resolve_pattern(name)
    from_json = [tuple(row.values()) for row in json.loads(tree_to_json(tree))]
    from_table = [tuple(float(cell) for cell in line.split()) for line in format_table(tree).splitlines()[1:]]
    assert from_json == _approx_rows(tree)
    assert from_table == _approx_rows(tree)
    csv_text = "label,pred,dist_cm,bearing_deg\n" + "\n".join(",".join(map(str, row)) for row in from_json)
    assert list(parse_tree_csv(csv_text, name).to_rows()) == _approx_rows(tree)


@pytest.mark.parametrize("name", ["a", "b", "c", "d"])
def test_builtin_table_values_are_the_file_values(name: str) -> None:
    lines = _pattern_text(f"{name}.tree.csv").split()[1:]
    file_rows = [tuple(float(cell) for cell in line.split(",")) for line in lines]
    assert [tuple(map(float, row)) for row in resolve_pattern(name).to_rows()] == file_rows


# --- tree tables --------------------------------------------------------------------------------------------


def test_table_rows_may_come_in_any_order() -> None:
    text = "bearing_deg,dist_cm,pred,label\n90,100,1,2\n0,0,0,1\n-1,-1,-1,0\n"
    assert parse_tree_csv(text, "t").to_rows() == ((0, -1, -1.0, -1.0), (1, 0, 0.0, 0.0), (2, 1, 100.0, 90.0))


# --- bad input ----------------------------------------------------------------------------------------------

TREE_HEAD = "label,pred,dist_cm,bearing_deg\n0,-1,-1,-1\n1,0,0,0\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "bad.csv: empty file"),
        ("\n \n", "bad.csv: empty file"),
        ("x_cm,y_cm\n", "bad.csv: no rows after the header"),
        ("label,pred,dist_cm,bearing_deg\n", "bad.csv: no rows after the header"),
        ("x_cm\n0\n", "bad.csv: line 1: missing column 'y_cm'"),
        ("label,pred,dist_cm\n0,-1,-1\n", "bad.csv: line 1: missing column 'bearing_deg'"),
        ("foo,bar\n1,2\n", "bad.csv: line 1: unknown header 'foo,bar'"),
        ("x_cm,y_cm\n0,0\n1,abc\n", "bad.csv: line 3: y_cm is not a number: 'abc'"),
        ("x_cm,y_cm\n0,0\nnan,1\n", "bad.csv: line 3: x_cm must be finite"),
        ("x_cm,y_cm\n0,0\n1,inf\n", "bad.csv: line 3: y_cm must be finite"),
        ("x_cm,y_cm\n0,0\n1\n", "bad.csv: line 3: expected 2 values, found 1"),
        ("x_cm,y_cm\n0,0\n3,4\n\n3,4\n", r"bad.csv: line 5: duplicate point \(3, 4\), same as line 3"),
        ("x_cm,y_cm\n0,0\n0,0\n", "bad.csv: line 3: duplicate point"),
        (TREE_HEAD + "2,3,100,0\n3,2,100,0\n", "bad.csv: line 4: label 2: its predecessors form a cycle"),
        (TREE_HEAD + "2,9,100,0\n", "bad.csv: line 4: label 2: unknown predecessor 9"),
        (TREE_HEAD + "2,0,100,0\n", "bad.csv: line 4: label 2: only label 1 may hang on label 0"),
        (TREE_HEAD + "2,1,100,0\n2,1,100,90\n", "bad.csv: line 5: duplicate label 2 .also on line 4."),
        (TREE_HEAD + "3,1,100,0\n", "bad.csv: line 4: label 2 is missing"),
        (TREE_HEAD + "2.5,1,100,0\n", "bad.csv: line 4: label must be an integer"),
        (TREE_HEAD + "-2,1,100,0\n", "bad.csv: line 4: label must be >= 0"),
        (TREE_HEAD + "2,x,100,0\n", "bad.csv: line 4: pred is not a number"),
        ("label,pred,dist_cm,bearing_deg\n1,0,0,0\n2,1,100,0\n", "bad.csv: line 2: label 0 is missing"),
        ("label,pred,dist_cm,bearing_deg\n0,-1,-1,-1\n", "bad.csv: line 2: label 0: a tree needs label 0"),
    ],
)
def test_bad_input_is_one_line_naming_file_and_line(text: str, message: str) -> None:
    with pytest.raises(TreeError, match=message) as caught:
        parse_pattern_csv(text, "bad.csv")
    assert "\n" not in str(caught.value)


def test_load_tree_file_chooses_by_header_and_reports_unreadable_files(tmp_path: Path) -> None:
    cloud = tmp_path / "cloud.tree.csv"  # the name says tree; the header says points
    cloud.write_text("x_cm,y_cm\n0,0\n100,0\n", encoding="utf-8")
    assert load_tree_file(str(cloud)).to_rows()[2] == (2, 1, 100.0, 0.0)
    with pytest.raises(TreeError, match="Is a directory"):
        load_tree_file(str(tmp_path))
    with pytest.raises(TreeError, match="No such file"):
        load_tree_file(str(tmp_path / "missing.csv"))
    binary = tmp_path / "binary.csv"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(TreeError, match="not a UTF-8 text file"):
        load_tree_file(str(binary))


# --- round trips of built trees -----------------------------------------------------------------------------

coordinates = st.integers(min_value=-6, max_value=6)
small_points = st.tuples(coordinates, coordinates)


@given(st.lists(small_points, min_size=1, max_size=10, unique=True))
def test_built_trees_round_trip_through_csv_and_json(cloud: list[IntPoint]) -> None:
    tree = build_tree(cloud)
    rows = json.loads(tree_to_json(tree))
    text = "label,pred,dist_cm,bearing_deg\n" + "\n".join(",".join(str(v) for v in row.values()) for row in rows)
    again = parse_tree_csv(text, "round-trip")
    for label in range(tree.n_labels + 1):
        assert again.position_cm(label) == pytest.approx(tree.position_cm(label), abs=1e-4)
        assert again.pred(label) == tree.pred(label)
        assert again.children(label) == tree.children(label)
