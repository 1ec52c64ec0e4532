"""The proxy-paths benchmark times both ways, checks they hand out the same frames, prints a line per size and writes
its figures (no timed assertion)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from base.hal import RadioFrame
from deploy.tools.benchmarks import proxy_paths
from protocol.envelope import encode_radio_rx_batch


def test_both_ways_are_timed_on_the_same_frames_and_written(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "proxy.json"
    assert proxy_paths.main(["--agents", "6", "30", "--steps", "2", "--json", str(out)]) == 0
    rows = json.loads(out.read_text(encoding="utf-8"))["rows"]
    assert [row["agents"] for row in rows] == [6, 30]
    assert all(row["same_frames"] for row in rows)
    assert rows[1]["frames_per_step"] == 30 * 29  # from the cluster every agent hears every other
    assert all(row["frame_by_frame_ms_per_step"] > 0 and row["arrays_ms_per_step"] > 0 for row in rows)
    assert capsys.readouterr().out.count("\n") == 2 + 1


def test_a_receiver_missing_or_a_frame_that_differs_is_told_apart() -> None:
    frames = {1: encode_radio_rx_batch([RadioFrame(2, 10.0, 0.5, b"a")])}
    assert proxy_paths.agree(frames, dict(frames))
    assert not proxy_paths.agree(frames, {})
    other = {1: encode_radio_rx_batch([RadioFrame(2, 10.0, 0.6, b"a")])}
    assert not proxy_paths.agree(frames, other)


@pytest.mark.parametrize("argv", [["--steps", "0"], ["--agents", "1"]])
def test_bad_options_are_one_line_and_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert proxy_paths.main(argv) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_an_unknown_start_is_refused_by_the_parser() -> None:
    with pytest.raises(SystemExit) as stopped:
        proxy_paths.main(["--start", "ring"])
    assert stopped.value.code == 2
