"""Bad input at the command line: one clear line on stderr, exit status 2, nothing started and nothing lost."""

from __future__ import annotations

from pathlib import Path

import pytest

from deploy import cli

POINTS_ONLY_STATION = "x_cm,y_cm\n0,0\n"


def run_cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = cli.main(["run", "--no-progress", *argv])
    return code, capsys.readouterr().err


@pytest.mark.parametrize(
    ("toml", "message"),
    [
        ("[firmware]\nlower_threshold_soc = 0.9\n", "must be 0 <= lower < upper <= 1"),
        ("[firmware]\nupper_threshold_soc = 1.5\n", "must be 0 <= lower < upper <= 1"),
        ("[firmware]\nlower_threshold_soc = -0.1\n", "must not be negative"),
        ("[firmware]\nupper_threshold_soc = nan\n", "finite"),
        ("[firmware]\nexchange_margin_soc = inf\n", "finite"),
        ('[firmware]\nexchange_policy = "greedy"\n', "exchange_policy = 'greedy': must be one of"),
        ("[firmware]\nbeacon_period_still = 0\n", "beacon_period_still = 0: must be at least 1 (ticks)"),
        ("[firmware]\nbeacon_period_free = 0\n", "beacon_period_free = 0: must be at least 1 (ticks)"),
        ("[firmware]\nretry_jitter_modulus = 0\n", "retry_jitter_modulus = 0: must be at least 1 (ticks)"),
        ("[firmware]\nexchange_policy = 1\n", "expected a string"),
        ('[faults]\nschedule = ["partition=10-20:1+42"]\n', "42"),
        ('[faults]\nschedule = "kill=1@2"\n', "expected an array"),
        ("[faults]\nwhen = 3\n", "unknown key 'when'"),
        ("[[world.walls]]\nfrom = [1, 2]\nto = [1, 2]\n", "a wall must have a length > 0"),
        ("[[world.walls]]\nmin = [0, 0]\nmax = [0, 5]\n", "min must be below max"),
        ("[[world.walls]]\nfrom = [0, 0]\nmax = [1, 1]\n", "expected from and to (a segment) or min and max"),
        ("[[world.walls]]\nfrom = [0, 0, 0]\nto = [1, 1]\n", "expected an array of 2 values"),
        ('[world.radio]\nocclusion = "glass"\n', "occlusion = 'glass': must be one of none, walls, walls+bodies"),
        ("[[world.walls]]\nfrom = [50, -20]\nto = [50, 20]\n", "label 2 hangs on label 1 across a wall"),
    ],
)
def test_a_bad_scenario_value_is_one_line(
    toml: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario = tmp_path / "bad.toml"
    scenario.write_text("[run]\nrobots = 3\nsteps = 20\n" + toml, encoding="utf-8")
    code, err = run_cli(["--scenario", str(scenario), "--out", str(tmp_path / "out")], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and message in err, err
    assert not (tmp_path / "out").exists()


def test_more_robots_than_the_radio_can_name(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, err = run_cli(["--robots", "70000", "--steps", "1", "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and "1..65535" in err and len(err.strip().splitlines()) == 1


def test_more_agent_processes_than_the_machine_holds(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["--transport", "zenoh", "--robots", "60000", "--steps", "1", "--out", str(tmp_path / "out")]
    code, err = run_cli(argv, capsys)
    assert code == 2 and "processes" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("transport", ["inproc", "zenoh"])
def test_an_out_that_is_a_file(transport: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "a-file"
    out.write_text("keep me", encoding="utf-8")
    argv = ["--transport", transport, "--robots", "2", "--steps", "2", "--out", str(out)]
    code, err = run_cli(argv, capsys)
    assert code == 2 and "cannot write outputs" in err and len(err.strip().splitlines()) == 1
    assert out.read_text(encoding="utf-8") == "keep me"


def test_a_pattern_with_nothing_besides_the_station(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pattern = tmp_path / "lonely.points.csv"
    pattern.write_text(POINTS_ONLY_STATION, encoding="utf-8")
    code, err = run_cli(["--pattern", str(pattern), "--steps", "2", "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and "nothing to form" in err


@pytest.mark.parametrize(
    ("flag", "value"), [("--radio-lead-ms", "100"), ("--radio-lead-ms", "-1"), ("--radio-flush-ms", "2000")]
)
def test_a_radio_timing_the_world_cannot_keep_is_one_line(
    flag: str, value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario = Path(__file__).resolve().parents[2] / "deploy" / "config" / "scenarios" / "c9.toml"  # ticks of 100 ms
    code = cli.main(["world", "--scenario", str(scenario), "--out", str(tmp_path / "out"), flag, value])
    err = capsys.readouterr().err
    assert code == 2 and f"{flag} {value}:" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()  # refused before anything was started or written
