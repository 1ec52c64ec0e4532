"""``swarmfw tree`` as a user runs it: a real process, its stdout, its stderr and its exit status."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from deploy.config.patterns import BUILTIN_FORESTS, BUILTIN_PATTERNS


def _swarmfw_tree(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "deploy.cli", "tree", *args],
        capture_output=True,
        text=True,
        encoding="utf-8",
        timeout=60,
        check=False,
    )


BUDGET_OF_THE_PAPERS_CURRENTS = [
    "energy budget per charger: N = floor(D * I_c / ((1 - m) * I_J + m * I_T))",
    "  = floor(0.8 * 15 A / (0.9 * 1.2 A + 0.1 * 1 A)) = 10 robots",
    "  I_c: the charger's current; I_J: a Joined robot's draw (idle + processing); I_T: a travelling robot's",
    "  (idle + drive); D: the share of time the charger charges a robot; m: the share of time a robot travels",
]


def test_table_of_pattern_c() -> None:
    result = _swarmfw_tree("c")
    assert (result.returncode, result.stderr) == (0, "")
    assert result.stdout == "\n".join(
        [
            "tree 0: station 0 at (0, 0) cm, 9 positions",
            "Lab  Pred  Dis/(cm)  Bearing/(°)",
            "  0    -1        -1           -1",
            "  1     0         0            0",
            "  2     1       100            0",
            "  3     1       100          180",
            "  4     2       100          270",
            "  5     3       100          270",
            "  6     4       100            0",
            "  7     5       100          180",
            "  8     6       100           90",
            "  9     7       100           90",
            "",
            *BUDGET_OF_THE_PAPERS_CURRENTS,
            "tree 0: 9 positions, budget 10",
            "",
        ]
    )


def test_a_forest_prints_a_table_and_a_budget_per_tree() -> None:
    result = _swarmfw_tree("forest25")
    assert (result.returncode, result.stderr) == (0, "")
    lines = result.stdout.splitlines()
    titles = [line for line in lines if line.startswith("tree ") and " cm, " in line]
    assert titles[0] == "tree 0: station 0 at (0, 0) cm, 4 positions"
    assert titles[6] == "tree 6: station 6 at (200, 400) cm, 3 positions"
    assert len(titles) == 7
    assert lines[1:7] == [
        "Lab  Pred  Dis/(cm)  Bearing/(°)",
        "  0    -1        -1           -1",
        "  7     0         0            0",
        " 14     7       100          180",
        " 15     7       100            0",
        " 18     7       100           90",
    ]
    budget = lines.index(BUDGET_OF_THE_PAPERS_CURRENTS[0])
    assert lines[budget : budget + 4] == BUDGET_OF_THE_PAPERS_CURRENTS
    sizes = [4, 3, 4, 4, 3, 4, 3]
    assert lines[budget + 4 :] == [f"tree {k}: {n} positions, budget 10" for k, n in enumerate(sizes)]


def test_a_tree_over_its_budget_gets_a_warning_line(tmp_path: Path) -> None:
    path = tmp_path / "line.csv"
    path.write_text(
        "x_cm,y_cm,station\n" + "".join(f"{100 * i},0,{int(i in (0, 20))}\n" for i in range(21)), encoding="utf-8"
    )
    result = _swarmfw_tree(str(path))
    assert result.returncode == 0
    # 21 points, 2 stations: 23 labels; station 0 owns (100..1000, 0), station 1 at (2000, 0) the rest.
    assert result.stdout.splitlines()[-2:] == [
        "tree 0: 11 positions, budget 10 (over budget)",
        "tree 1: 10 positions, budget 10",
    ]
    assert result.stderr.splitlines() == [
        "swarmfw tree: warning: tree 0 has 11 positions, more than the 10 robots its charger keeps alive"
    ]


def test_the_budget_takes_the_currents_of_a_scenario(tmp_path: Path) -> None:
    scenario = tmp_path / "big-charger.toml"
    scenario.write_text(
        '[run]\npattern = "c"\n[world]\ncharger_current_a = 30.0\nidle_current_a = 0.4\n', encoding="utf-8"
    )
    result = _swarmfw_tree("forest120", "--scenario", str(scenario))
    assert (result.returncode, result.stderr) == (0, "")
    assert "  = floor(0.8 * 30 A / (0.9 * 1.4 A + 0.1 * 1.2 A)) = 17 robots" in result.stdout.splitlines()
    assert result.stdout.splitlines()[-20:] == [f"tree {k}: 6 positions, budget 17" for k in range(20)]


def test_points_output_reads_back_to_the_same_forest(tmp_path: Path) -> None:
    written = _swarmfw_tree("forest25", "--points")
    assert (written.returncode, written.stderr) == (0, "")
    assert written.stdout.splitlines()[:3] == ["x_cm,y_cm,station", "0,0,1", "200,0,1"]
    path = tmp_path / "forest25.csv"
    path.write_text(written.stdout, encoding="utf-8")
    assert _swarmfw_tree(str(path), "--json").stdout == _swarmfw_tree("forest25", "--json").stdout


def test_json_of_fig2() -> None:
    result = _swarmfw_tree("fig2", "--json")
    assert (result.returncode, result.stderr) == (0, "")
    rows = [(r["label"], r["pred"], r["dist_cm"], r["bearing_deg"]) for r in json.loads(result.stdout)]
    assert {r["tree"] for r in json.loads(result.stdout)} == {0}
    assert rows == [
        (0, -1, -1, -1),
        (1, 0, 0, 0),
        (2, 1, 100, 0),
        (3, 1, 100, 270),
        (4, 1, 100, 180),
        (5, 1, 100, 90),
        (6, 2, 100, 90),
        (7, 2, 100, 270),
        (8, 3, 100, 180),
        (9, 4, 100, 90),
    ]


def test_a_points_file_given_by_path(tmp_path: Path) -> None:
    path = tmp_path / "line.csv"
    path.write_text("x_cm,y_cm\n0,0\n200,0\n100,0\n", encoding="utf-8")
    result = _swarmfw_tree(str(path), "--json")
    assert result.returncode == 0
    assert [(r["label"], r["pred"], r["dist_cm"]) for r in json.loads(result.stdout)] == [
        (0, -1, -1),
        (1, 0, 0),
        (2, 1, 100),
        (3, 2, 100),
    ]


TREE_HEAD = "label,pred,dist_cm,bearing_deg\n0,-1,-1,-1\n1,0,0,0\n"

BAD_FILES = {
    "missing column": ("x_cm\n0\n", "missing column 'y_cm'"),
    "non-numeric value": ("x_cm,y_cm\n0,0\n1,one\n", "line 3: y_cm is not a number"),
    "duplicate points": ("x_cm,y_cm\n0,0\n5,5\n5,5\n", "line 4: duplicate point (5, 5), same as line 3"),
    "empty file": ("", "empty file"),
    "cycle": (TREE_HEAD + "2,3,100,0\n3,2,100,0\n", "line 4: label 2: its predecessors form a cycle"),
    "unknown predecessor": (TREE_HEAD + "2,8,100,0\n", "line 4: label 2: unknown predecessor 8"),
    "no station": ("x_cm,y_cm,station\n0,0,0\n100,0,0\n", "line 1: no charging station"),
    "a station with no position": (
        "x_cm,y_cm,station\n0,0,1\n100,0,0\n900,900,1\n",
        "line 4: station 1 at (900, 900) has no position besides its charging spot",
    ),
    "two stations on one spot": (
        "x_cm,y_cm,station\n0,0,1\n100,0,0\n0,0,1\n",
        "line 4: two charging stations on one spot (0, 0), same as line 2",
    ),
    "bad station value": ("x_cm,y_cm,station\n0,0,1\n100,0,x\n", "line 3: station must be 1 (a charging station)"),
}


@pytest.mark.parametrize("case", BAD_FILES)
def test_bad_file_is_one_line_and_exit_2(case: str, tmp_path: Path) -> None:
    text, message = BAD_FILES[case]
    path = tmp_path / "pattern.csv"
    path.write_text(text, encoding="utf-8")
    _assert_one_line_error(_swarmfw_tree(str(path)), f"{path}: ", message)


NOT_A_PATTERN = (
    "is neither a built-in pattern (" + ", ".join((*BUILTIN_PATTERNS, *BUILTIN_FORESTS)) + ") nor an existing file"
)


def test_a_directory_exits_2(tmp_path: Path) -> None:
    _assert_one_line_error(_swarmfw_tree(str(tmp_path)), f"{tmp_path}: ", "cannot read file: Is a directory")


def test_a_missing_file_exits_2_listing_the_built_in_names(tmp_path: Path) -> None:
    path = tmp_path / "missing.csv"
    _assert_one_line_error(_swarmfw_tree(str(path)), f"'{path}' ", NOT_A_PATTERN)


def test_an_unknown_name_exits_2_listing_the_built_in_names() -> None:
    _assert_one_line_error(_swarmfw_tree("e"), "'e' ", NOT_A_PATTERN)


def test_a_missing_argument_is_an_argparse_error() -> None:
    result = _swarmfw_tree()
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert "FILE_OR_NAME" in result.stderr


def _assert_one_line_error(result: subprocess.CompletedProcess[str], prefix: str, message: str) -> None:
    assert result.returncode == 2
    assert result.stdout == ""
    assert "Traceback" not in result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"swarmfw tree: error: {prefix}")
    assert message in lines[0]


def test_the_tree_of_a_scenario_with_walls_hangs_no_position_behind_one(tmp_path: Path) -> None:
    cloud = tmp_path / "cloud.csv"
    cloud.write_text("x_cm,y_cm\n0,0\n100,0\n150,80\n", encoding="utf-8")
    scenario = tmp_path / "walled.toml"
    scenario.write_text("[[world.walls]]\nfrom = [100, 40]\nto = [200, 40]\n", encoding="utf-8")
    rows = {row["label"]: row["pred"] for row in json.loads(_swarmfw_tree(str(cloud), "--json").stdout)}
    walled = _swarmfw_tree(str(cloud), "--json", "--scenario", str(scenario))
    assert (walled.returncode, walled.stderr) == (0, "")
    assert rows[3] == 2 and {row["label"]: row["pred"] for row in json.loads(walled.stdout)}[3] == 1


def test_a_position_walled_in_exits_2(tmp_path: Path) -> None:
    cloud = tmp_path / "cloud.csv"
    cloud.write_text("x_cm,y_cm\n0,0\n100,0\n300,0\n", encoding="utf-8")
    scenario = tmp_path / "walled.toml"
    scenario.write_text(f'[run]\npattern = "{cloud}"\n[[world.walls]]\nmin = [250, -50]\nmax = [350, 50]\n', "utf-8")
    message = "point (300, 0) sees no labelled point: a wall stands between it and every one"
    _assert_one_line_error(_swarmfw_tree(str(cloud), "--scenario", str(scenario)), "", message)
