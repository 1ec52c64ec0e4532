"""Forest files: point clouds with a ``station`` column read into forests (one-line errors naming the file and the
line), written back as clouds that read to the same forest, as tables per tree and as JSON; the built-in forests."""

from __future__ import annotations

import json

import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from agent.algorithm1 import build_forest
from agent.forest import Forest
from agent.tree import TreeError
from base.errors import SwarmfwError
from deploy.config.pattern_files import (
    forest_to_json,
    forest_to_points_csv,
    format_forest,
    parse_forest_csv,
    parse_pattern_csv,
    parse_points_csv,
)
from deploy.config.patterns import BUILTIN_FORESTS, BUILTIN_PATTERNS, resolve_forest, resolve_pattern
from protocol import radio

TWO_STATIONS = "x_cm,y_cm,station\n100,0,0\n0,0,1\n400,0,1\n300,0,\n0,100,0\n"


# --- reading ------------------------------------------------------------------------------------------------


def test_a_cloud_without_the_station_column_keeps_its_meaning() -> None:
    plain = "x_cm,y_cm\n50,50\n150,50\n50,-50\n"
    marked = "x_cm,y_cm,station\n50,50,1\n150,50,0\n50,-50,\n"
    tree = parse_points_csv(plain, "plain")
    assert parse_forest_csv(plain, "plain") == Forest.of_tree(tree)
    assert parse_forest_csv(marked, "marked") == Forest.of_tree(tree)
    assert parse_points_csv(marked, "marked") == tree


def test_one_station_anywhere_in_the_file_is_a_tree_a_run_can_take() -> None:
    text = "x_cm,y_cm,station\n100,0,0\n0,0,1\n-100,0,0\n"
    assert parse_pattern_csv(text, "t").to_rows() == (
        (0, -1, -1.0, -1.0),
        (1, 0, 0.0, 0.0),
        (2, 1, 100.0, 0.0),
        (3, 1, 100.0, 180.0),
    )


def test_stations_are_numbered_in_file_order() -> None:
    forest = parse_forest_csv(TWO_STATIONS, "two")
    assert forest.stations_cm == ((0.0, 0.0), (400.0, 0.0))
    assert forest.labels(0) == (0, 2, 4, 6) and forest.labels(1) == (1, 3, 5)
    positions = [forest.position_cm(label) for label in (4, 5, 6)]
    assert positions == [pytest.approx(p, abs=1e-9) for p in ((100.0, 0.0), (300.0, 0.0), (0.0, 100.0))]


def test_a_tree_table_is_a_forest_of_one_tree() -> None:
    table = "label,pred,dist_cm,bearing_deg\n0,-1,-1,-1\n1,0,0,0\n2,1,100,90\n"
    assert parse_forest_csv(table, "t") == Forest.of_tree(parse_pattern_csv(table, "t"))


FOREST_BAD = {
    "no station": ("x_cm,y_cm,station\n0,0,0\n100,0,\n", "bad.csv: line 1: no charging station"),
    "bad station value": ("x_cm,y_cm,station\n0,0,1\n100,0,yes\n", "bad.csv: line 3: station must be 1 .* got 'yes'"),
    "station 2": ("x_cm,y_cm,station\n0,0,1\n100,0,2\n", "bad.csv: line 3: station must be 1 .* got '2'"),
    "station 1.0": ("x_cm,y_cm,station\n0,0,1.0\n", "bad.csv: line 2: station must be 1 .* got '1.0'"),
    "two stations on one spot": (
        "x_cm,y_cm,station\n0,0,1\n100,0,0\n0,0,1\n",
        r"bad.csv: line 4: two charging stations on one spot \(0, 0\), same as line 2",
    ),
    "a station on a position": (
        "x_cm,y_cm,station\n0,0,1\n100,0,0\n100,0,1\n",
        r"bad.csv: line 4: duplicate point \(100, 0\), same as line 3",
    ),
    "a station with no position": (  # (100, 0) is station 0's: station 1's charger would serve only its own spot
        "x_cm,y_cm,station\n0,0,1\n100,0,0\n0,1000,1\n",
        r"bad.csv: line 4: station 1 at \(0, 1000\) has no position besides its charging spot",
    ),
    "short row": ("x_cm,y_cm,station\n0,0,1\n100,0\n", "bad.csv: line 3: expected 3 values, found 2"),
}


@pytest.mark.parametrize("case", FOREST_BAD)
def test_bad_forest_input_is_one_line_naming_file_and_line(case: str) -> None:
    text, message = FOREST_BAD[case]
    with pytest.raises(TreeError, match=message) as caught:
        parse_forest_csv(text, "bad.csv")
    assert "\n" not in str(caught.value)


def test_the_one_tree_readers_refuse_a_forest() -> None:
    for read in (parse_pattern_csv, parse_points_csv):
        with pytest.raises(TreeError, match="two: a forest of 2 charging stations, where one tree is needed"):
            read(TWO_STATIONS, "two")
    with pytest.raises(SwarmfwError, match="built-in pattern forest25: a forest of 7 charging stations"):
        resolve_pattern("forest25")


def test_an_unknown_name_lists_every_built_in() -> None:
    with pytest.raises(SwarmfwError, match=", ".join((*BUILTIN_PATTERNS, *BUILTIN_FORESTS))):
        resolve_forest("no-such-pattern")


# --- writing ------------------------------------------------------------------------------------------------


def test_a_forest_prints_one_table_i_per_tree() -> None:
    assert format_forest(parse_forest_csv(TWO_STATIONS, "two")) == "\n".join(
        [
            "tree 0: station 0 at (0, 0) cm, 3 positions",
            "Lab  Pred  Dis/(cm)  Bearing/(°)",
            "  0    -1        -1           -1",
            "  2     0         0            0",
            "  4     2       100            0",
            "  6     2       100           90",
            "",
            "tree 1: station 1 at (400, 0) cm, 2 positions",
            "Lab  Pred  Dis/(cm)  Bearing/(°)",
            "  1    -1        -1           -1",
            "  3     1         0            0",
            "  5     3       100          180",
        ]
    )


def test_json_rows_name_their_tree() -> None:
    rows = json.loads(forest_to_json(parse_forest_csv(TWO_STATIONS, "two")))
    assert [(row["label"], row["pred"], row["tree"]) for row in rows] == [
        (0, -1, 0),
        (1, -1, 1),
        (2, 0, 0),
        (3, 1, 1),
        (4, 2, 0),
        (5, 3, 1),
        (6, 2, 0),
    ]
    assert rows[5] == {"label": 5, "pred": 3, "dist_cm": 100, "bearing_deg": 180, "tree": 1}


def test_a_written_cloud_lists_stations_first_relative_to_station_0() -> None:
    assert forest_to_points_csv(parse_forest_csv(TWO_STATIONS, "two")) == (
        "x_cm,y_cm,station\n0,0,1\n400,0,1\n100,0,0\n300,0,0\n0,100,0\n"
    )


coordinates = st.integers(min_value=-6, max_value=6)


@given(st.lists(st.tuples(coordinates, coordinates), min_size=1, max_size=12, unique=True), st.data())
def test_written_clouds_read_back_to_the_same_forest(cloud: list[tuple[int, int]], data: st.DataObject) -> None:
    stations = data.draw(st.lists(st.integers(0, len(cloud) - 1), min_size=1, max_size=4, unique=True))
    forest = build_forest([(100 * x, 100 * y) for x, y in cloud], stations)
    assume(forest.n_stations == 1 or all(tree.n_labels > 1 for tree in forest.trees))  # else no file holds it
    assert parse_forest_csv(forest_to_points_csv(forest), "again") == forest


@pytest.mark.parametrize("name", BUILTIN_FORESTS)
def test_built_in_forests_read_back_from_their_written_cloud(name: str) -> None:
    forest = resolve_forest(name)
    assert parse_forest_csv(forest_to_points_csv(forest), name) == forest


# --- the built-in forests -----------------------------------------------------------------------------------

EXPECTED_FORESTS = {  # stations, positions (charging spots included), positions per tree
    "forest25": (7, 25, [4, 3, 4, 4, 3, 4, 3]),
    "forest50": (10, 50, [5, 5, 4, 5, 5, 6, 7, 6, 4, 3]),
    "forest75": (15, 75, [5, 5, 5, 4, 5, 5, 5, 5, 6, 7, 6, 6, 4, 4, 3]),
    "forest100": (20, 100, [5, 5, 4, 5, 5, 6, 6, 5, 5, 5, 5, 5, 4, 5, 5, 5, 7, 6, 4, 3]),
    "forest100s12": (12, 100, [9, 9, 9, 9, 9, 9, 7, 8, 8, 9, 8, 6]),
    "forest120": (20, 120, [6] * 20),
}
MAX_DEPTH = {"forest100s12": 3}  # 8-9 positions a tree on a 1 m grid: a ring beyond the station's neighbours


@pytest.mark.parametrize("name", BUILTIN_FORESTS)
def test_built_in_forests(name: str) -> None:
    forest = resolve_forest(name)
    stations, positions, per_tree = EXPECTED_FORESTS[name]
    assert (forest.n_stations, forest.n_positions) == (stations, positions)
    assert [tree.n_labels for tree in forest.trees] == per_tree
    for label in range(2 * stations, forest.n_labels + 1):
        assert forest.vertices[label].dist_cm == pytest.approx(100.0), "a 100 cm grid: every position 1 m on"
    depth = max(tree.depth(label) for tree in forest.trees for label in range(tree.n_labels + 1))
    assert depth <= MAX_DEPTH.get(name, 2)


def test_a_forest_label_is_one_radio_label_field() -> None:
    # A frame carries one u16 label (0..LABEL_MAX = 65534): forest120's 140 labels, stations included, fit in
    # every frame type as they are, the longest (guidance) still 10 bytes.
    forest = resolve_forest("forest120")
    top = forest.n_labels
    assert top == 139 < radio.LABEL_MAX
    assert len(radio.encode(radio.Guidance(top, 1.0, 100.0, 0.5))) == radio.MTU_BYTES
    assert radio.decode(radio.encode(radio.LabelConfirm(top, top + 1))) == radio.LabelConfirm(top, top + 1)
    with pytest.raises(radio.LocalProtocolError):
        radio.encode(radio.LabelApply(radio.LABEL_MAX + 1))
