"""The occlusion benchmark runs every mode, prints a line per measurement and writes its figures (no timed
assertion)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from deploy.tools.benchmarks import occlusion


def test_the_benchmark_prints_and_writes_its_figures(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "occlusion.json"
    assert occlusion.main(["--robots", "20", "40", "--walls", "30", "--steps", "2", "--json", str(out)]) == 0
    rows = json.loads(out.read_text(encoding="utf-8"))["rows"]
    assert [(row["robots"], row["occlusion"]) for row in rows] == [
        (robots, mode) for robots in (20, 40) for mode in ("none", "walls", "walls+bodies")
    ]
    for size in (20, 40):
        none, walls, bodies = (row["frames_heard_per_step"] for row in rows if row["robots"] == size)
        assert none >= walls >= bodies and none > walls  # 30 walls over a small square cut some links
    assert capsys.readouterr().out.count("\n") == 6 + 1


def test_the_walls_are_seeded_and_of_two_metres() -> None:
    first, again = occlusion.random_walls(5, 3000.0, 1), occlusion.random_walls(5, 3000.0, 1)
    assert first == again and first != occlusion.random_walls(5, 3000.0, 2)
    assert all(abs(((w.b[0] - w.a[0]) ** 2 + (w.b[1] - w.a[1]) ** 2) ** 0.5 - 200.0) < 1e-9 for w in first)


@pytest.mark.parametrize("argv", [["--steps", "0"], ["--walls", "-1"], ["--robots", "0"]])
def test_bad_options_are_one_line_and_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert occlusion.main(argv) == 2
    assert capsys.readouterr().err.count("\n") == 1
