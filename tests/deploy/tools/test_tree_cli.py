"""``swarmfw tree`` as a user runs it: a real process, its stdout, its stderr and its exit status."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from deploy.config.patterns import BUILTIN_PATTERNS


def _swarmfw_tree(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "deploy.cli", "tree", *args],
        capture_output=True,
        text=True,
        encoding="utf-8",
        timeout=60,
        check=False,
    )


def test_table_of_pattern_c() -> None:
    result = _swarmfw_tree("c")
    assert (result.returncode, result.stderr) == (0, "")
    assert result.stdout == "\n".join(
        [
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
        ]
    )


def test_json_of_fig2() -> None:
    result = _swarmfw_tree("fig2", "--json")
    assert (result.returncode, result.stderr) == (0, "")
    rows = [(r["label"], r["pred"], r["dist_cm"], r["bearing_deg"]) for r in json.loads(result.stdout)]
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
}


@pytest.mark.parametrize("case", BAD_FILES)
def test_bad_file_is_one_line_and_exit_2(case: str, tmp_path: Path) -> None:
    text, message = BAD_FILES[case]
    path = tmp_path / "pattern.csv"
    path.write_text(text, encoding="utf-8")
    _assert_one_line_error(_swarmfw_tree(str(path)), f"{path}: ", message)


NOT_A_PATTERN = "is neither a built-in pattern (" + ", ".join(BUILTIN_PATTERNS) + ") nor an existing file"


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
