"""The in-process A/B benchmark: runs every case in every tree alternately, prints and writes its figures, and
says when trees move a trajectory (no timed assertion)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from base.errors import run_command
from deploy.tools.benchmarks import inproc_ab

REPO = Path(__file__).resolve().parents[3]


def test_one_run_reports_its_figures() -> None:
    figures = inproc_ab.run_one("c9", 3)
    assert figures["case"] == "c9" and figures["steps"] == 3
    assert len(str(figures["trajectory_sha256"])) == 64 and float(figures["steps_per_s"]) > 0


@pytest.mark.slow
def test_two_rounds_alternate_the_trees_and_write_medians(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(inproc_ab, "CASES", {"c9": 3, "spread1000": 1})
    out = tmp_path / "ab.json"
    assert inproc_ab.main([str(REPO), str(REPO), "--rounds", "2", "--json", str(out)]) == 0
    result = json.loads(out.read_text(encoding="utf-8"))
    for case in ("c9", "spread1000"):
        figures = result["cases"][case]
        assert len(figures["digests"]) == 1  # the same checkout moves no trajectory
        assert [len(runs) for runs in figures["runs"].values()] == [4]  # one tree, named twice: 2 rounds x 2
        assert figures["ratios"] == {str(REPO): 1.0}
    assert capsys.readouterr().out.count("round ") == 2 * 2 * 2


@pytest.mark.parametrize(
    "argv", [[], ["--rounds", "0", "."], ["/no/such/checkout"], ["--one", "c9", "x"], ["--one", "c8", "3"]]
)
def test_bad_input_is_one_line_and_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert run_command("inproc-ab", inproc_ab.main, argv) == 2
    assert capsys.readouterr().err.count("\n") == 1
