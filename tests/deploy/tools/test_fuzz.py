"""The fuzz script: a short seeded run finds no crash, reaches every target, and a planted crash is caught."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from base.errors import SwarmfwError
from deploy.tools import fuzz
from protocol.checks import REASONS


def test_a_short_run_crashes_nothing_and_exercises_every_target() -> None:
    report = fuzz.fuzz(seed=7, inputs=7_000)
    assert report.crashes == 0, report.crash_examples
    assert report.inputs == 7_000 == report.accepted + sum(report.rejected.values())
    for name, stats in report.targets.items():
        assert stats.accepted > 0 and sum(stats.rejected.values()) > 0, name
    envelope_reasons = set().union(*(report.targets[n].rejected for n in fuzz._ENVELOPES))
    assert envelope_reasons <= set(REASONS)
    assert {"not_finite", "out_of_range", "bad_type", "not_msgpack"} <= envelope_reasons
    assert set(report.targets["radio"].rejected) <= {"empty", "unknown_type", "bad_length", "bad_crc", "out_of_range"}


def test_the_same_seed_gives_the_same_figures() -> None:
    first, second = fuzz.fuzz(3, 1_500).as_dict(), fuzz.fuzz(3, 1_500).as_dict()
    first.pop("seconds")
    second.pop("seconds")
    assert first == second


def test_an_undocumented_exception_is_a_crash(monkeypatch: Any) -> None:
    def broken(data: bytes) -> Any:
        raise TypeError("not the documented error")

    monkeypatch.setitem(fuzz._ENVELOPES, "telemetry", (broken, lambda d: b""))
    targets = 2 + len(fuzz._ENVELOPES)  # the radio, every envelope and record kind, the outputs check
    report = fuzz.fuzz(1, 100 * targets)
    assert len(report.targets) == targets
    assert report.crashes == report.targets["telemetry"].inputs == 100
    assert report.crash_examples[0]["error"] == "TypeError: not the documented error"


def test_main_writes_fuzz_json_and_fails_on_a_crash(tmp_path: Path, monkeypatch: Any, capsys: Any) -> None:
    assert fuzz.main(["--seed", "2", "--inputs", "700", "--out", str(tmp_path)]) == 0
    written = json.loads((tmp_path / "fuzz.json").read_text(encoding="utf-8"))
    assert written["inputs"] == 700 and written["crashes"] == 0
    assert "crashes" in capsys.readouterr().out
    monkeypatch.setitem(fuzz._ENVELOPES, "sensor", (lambda data: 1 / 0, lambda d: b""))
    assert fuzz.main(["--inputs", "70"]) == 1


def test_a_negative_count_is_a_user_error() -> None:
    with pytest.raises(SwarmfwError):
        fuzz.main(["--inputs", "-1"])
