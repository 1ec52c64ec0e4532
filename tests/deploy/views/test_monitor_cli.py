"""``swarmfw monitor`` and ``swarmfw replay`` given bad input: one line on stderr, exit status 2, nothing written."""

from __future__ import annotations

from pathlib import Path

import pytest

from deploy import cli
from deploy.processes.launcher import free_port


def _monitor(*argv: str) -> list[str]:
    return ["monitor", "--run", "demo", "--connect", f"tcp/127.0.0.1:{free_port()}", *argv]


@pytest.mark.parametrize(
    "argv",
    [
        ["monitor", "--connect", "tcp/127.0.0.1:7447", "--rerun", "spawn"],  # no --run
        ["monitor", "--run", "demo", "--rerun", "spawn"],  # no --connect
        ["monitor", "--run", "de mo", "--connect", "tcp/127.0.0.1:7447", "--rerun", "spawn"],
        ["monitor", "--run", "demo", "--connect", "nowhere", "--rerun", "spawn"],
        ["monitor", "--run", "demo", "--connect", "tcp/127.0.0.1:7447", "--rerun", "show"],
        ["monitor", "--run", "demo", "--connect", "tcp/127.0.0.1:7447", "--rerun", "spawn", "--rerun-every", "0"],
        ["replay", "--rerun", "spawn"],  # no run directory
        ["replay", "out", "--rerun", "save:x.txt"],
    ],
)
def test_bad_arguments_are_one_line(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"swarmfw {argv[0]}: error:") and err.count("\n") == 1


def test_credentials_that_cannot_be_read_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rrd = tmp_path / "m.rrd"
    argv = _monitor("--credentials", str(tmp_path / "missing.json"), "--rerun", f"save:{rrd}")
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "cannot read credentials file" in err and err.count("\n") == 1
    assert not rrd.exists()
