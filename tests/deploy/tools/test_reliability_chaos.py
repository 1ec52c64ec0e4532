"""The chaos section of ``swarmfw reliability``: the batch's count of violations, its worst run, what chaos found."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import pytest

from base.errors import SwarmfwError
from deploy.tools import chaos, reliability


def result(index: int, min_soc: float, broken: list[str]) -> dict[str, Any]:
    return {
        "scenario": "c9",
        "index": index,
        "seed": 10 + index,
        "faults": "pause=2@2000-2100",
        "steps": 8000,
        "window": "1500-5000",
        "command": f"swarmfw run --scenario c9 --steps 8000 --seed {10 + index} --faults pause=2@2000-2100",
        "depleted": 0,
        "min_soc": min_soc,
        "healed_after": 100,
        "broken": broken,
    }


def test_the_section_counts_the_violations_names_the_worst_run_and_lists_what_chaos_found() -> None:
    args = chaos.parse_args(["--schedules", "3"])
    section = reliability._chaos_section(args, [result(0, 0.5, []), result(1, 0.2, ["min SoC >= 0.25: 0.2"])])
    assert "**1 of 2 runs broke an invariant.**" in section
    assert "| min SoC >= 0.25 | 1 |" in section
    assert "worst run: c9 #1, min SoC 0.2" in section
    assert "swarmfw run --scenario c9 --steps 8000 --seed 11 --faults pause=2@2000-2100" in section
    for command, *_ in reliability.CHAOS_FOUND:
        assert f"| `{command}` |" in section


def test_without_a_batch_the_section_still_lists_what_chaos_found() -> None:
    section = reliability._chaos_section(None, None)
    assert "broke an invariant" not in section
    assert section.count("| `swarmfw run --scenario ") == len(reliability.CHAOS_FOUND)


def test_chaos_only_runs_the_batch_and_replaces_its_own_section(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    batches: list[argparse.Namespace] = []

    def run_batch(args: argparse.Namespace) -> list[dict[str, Any]]:
        batches.append(args)
        return [result(0, 0.5, []), result(1, 0.4, [])]

    monkeypatch.setattr(chaos, "run_batch", run_batch)
    report = tmp_path / "RELIABILITY.md"
    old = f"# Reliability\n\nrows\n\n{reliability.CHAOS_HEADING}\n\nold figures\n\n## Hostile input\n\nfuzz\n"
    report.write_text(old, encoding="utf-8")
    argv = ["--chaos-only", "--chaos", "2", "--chaos-scenario", "d9", "--out", str(report), "--work", str(tmp_path)]
    assert reliability.main(argv) == 0
    text = report.read_text(encoding="utf-8")
    assert "old figures" not in text and text.count(reliability.CHAOS_HEADING) == 1
    assert text.startswith("# Reliability\n\nrows\n\n") and text.endswith("## Hostile input\n\nfuzz\n")
    assert "**0 of 2 runs broke an invariant.**" in text
    assert batches[0].scenario == ["d9"] and batches[0].schedules == 2 and batches[0].out == tmp_path / "chaos"


def test_chaos_only_without_a_batch_is_refused() -> None:
    with pytest.raises(SwarmfwError, match="--chaos-only"):
        reliability.main(["--chaos-only", "--chaos", "0"])
