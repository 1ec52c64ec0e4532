"""The start-up benchmark's command line (its runs are measured by hand: figures, never timed assertions)."""

from __future__ import annotations

from pathlib import Path

import pytest

from deploy.tools.benchmarks import startup


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--agents", "1"], "--agents '1': counts of 2 or more"),
        (["--agents", "10,x"], "--agents '10,x': counts of 2 or more"),
        (["--repeat", "0"], "--repeat 0: at least 1"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert startup.main([*argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []  # nothing ran, nothing written


def test_medians_and_ratios_skip_what_was_not_measured() -> None:
    assert startup._median([3.0, None, 1.0, 2.0]) == 2.0
    assert startup._median([None]) is None
    assert startup._ratio(1.0, 4.0) == 0.25
    assert startup._ratio(None, 4.0) is None
