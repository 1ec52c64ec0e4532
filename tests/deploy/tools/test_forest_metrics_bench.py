"""The forest metrics benchmark runs, checks that the grid search agrees with the plain one, and writes its figures
(no timed assertion)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from deploy.tools.benchmarks import forest_metrics


def test_the_benchmark_prints_and_writes_its_figures(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "forest_metrics.json"
    assert forest_metrics.main(["--steps", "3", "--json", str(out)]) == 0
    figures = json.loads(out.read_text(encoding="utf-8"))
    assert [(row["stations"], row["robots"]) for row in figures["forest"]] == [(20, 100), (20, 120)]
    assert figures["one_tree"]["robots"] == 9
    assert capsys.readouterr().out.count("\n") == 3


def test_bad_steps_are_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert forest_metrics.main(["--steps", "0"]) == 2
    assert capsys.readouterr().err.count("\n") == 1
