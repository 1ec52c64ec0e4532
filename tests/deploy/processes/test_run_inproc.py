"""The in-process runner and its outputs: summary keys, trace rows, plots, the CLI flags and a real run."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
from pathlib import Path

import pytest

from agent.exchange import policy_parameters
from agent.firmware import Firmware
from agent.params import FirmwareParams
from base.errors import SwarmfwError
from base.hal import Controller, RadioFrame, TickInputs
from deploy.config.patterns import resolve_pattern
from deploy.config.scenario import Scenario, default_scenario
from deploy.experiment.experiment import Experiment
from deploy.experiment.outputs import TRACE_HEADER
from deploy.experiment.progress import Progress
from deploy.experiment.run_files import SUMMARY_FILE
from deploy.experiment.summary import read_summary
from deploy.processes import run
from protocol.contract import AgentReport, parse_report, radio_rejected
from tests.helpers.stand_ins import Circler

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def circlers(robot_id: int, station: bool) -> Controller:
    return Circler(robot_id)


def small(steps: int = 40, robots: int = 4) -> Scenario:
    return dataclasses.replace(default_scenario("d"), steps=steps, robots=robots)


def test_outputs_of_a_run(tmp_path: Path) -> None:
    scenario = small()
    summary = run.run_inproc(scenario, tmp_path, progress=False, controllers=circlers)
    assert read_summary(tmp_path / SUMMARY_FILE) == json.loads(json.dumps(summary))
    assert (summary["pattern"], summary["robots"], summary["steps"], summary["seed"]) == ("d", 4, 40, 1)
    assert (summary["transport"], summary["clock"]) == ("inproc", "lockstep")
    params = scenario.firmware
    assert summary["exchange_policy"] == params.exchange_policy
    assert summary["exchange_policy_parameters"] == policy_parameters(params)
    assert summary["exchange_policy_gauge"] == params.gauge == "linear"  # the world's own gauge
    assert summary["exchange_policy_parameters"]["lower_threshold_soc"] == params.lower_threshold_soc
    assert summary["radio_frames"] == 5 * 40  # every agent broadcasts one frame a step
    assert summary["radio_max_frame_bytes"] == 5
    assert summary["radio_oversize"] == 0
    assert len(str(summary["trajectory_sha256"])) == 64
    # the station is not in the trace: one row per robot per step
    with (tmp_path / "trace.csv").open() as file:
        header = file.readline()
        rows = list(csv.reader(file))
    assert header == TRACE_HEADER
    assert len(rows) == 4 * 40
    assert [(int(r[0]), int(r[1])) for r in rows[:5]] == [(0, 1), (0, 2), (0, 3), (0, 4), (1, 1)]
    assert {int(r[1]) for r in rows} == {1, 2, 3, 4}
    assert all(0.0 < float(r[7]) <= 1.0 for r in rows)
    for plot in ("soc.png", "availability.png"):
        assert (tmp_path / plot).read_bytes()[:8] == PNG_SIGNATURE


def test_the_trace_follows_the_world(tmp_path: Path) -> None:
    exp = Experiment(small(steps=3, robots=2), tmp_path)
    for _ in range(3):
        exp.sense()
        exp.advance({})
    x, y, heading = exp.world.pose(2)
    figures = exp.finish(1.0)
    last = (tmp_path / "trace.csv").read_text().splitlines()[-1].split(",")
    assert last[:2] == ["2", "2"]
    assert (float(last[2]), float(last[3]), float(last[4])) == pytest.approx((x, y, heading), abs=0.05)
    assert figures["steps"] == 3 and (tmp_path / "events.csv").exists()
    assert not (tmp_path / "summary.json").exists()  # the runner completes the summary and writes it


def test_without_an_output_directory_nothing_is_written(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    summary = run.run_inproc(small(steps=5), None, progress=False, controllers=circlers)
    assert summary["steps"] == 5
    assert list(tmp_path.iterdir()) == []


def test_same_scenario_same_digest() -> None:
    first = run.run_inproc(small(), None, progress=False, controllers=circlers)
    again = run.run_inproc(small(), None, progress=False, controllers=circlers)
    other = run.run_inproc(dataclasses.replace(small(), seed=2), None, progress=False, controllers=circlers)
    assert first["trajectory_sha256"] == again["trajectory_sha256"] != other["trajectory_sha256"]


def test_progress_bar_draws_only_when_enabled() -> None:
    stream = io.StringIO()
    bar = Progress(10, stream, enabled=True)
    bar.update(10)
    bar.close()
    assert "10/10 steps" in stream.getvalue() and "100.0%" in stream.getvalue()
    quiet = io.StringIO()
    off = Progress(10, quiet, enabled=False)
    off.update(10)
    off.close()
    assert quiet.getvalue() == ""


def test_default_out_dir() -> None:
    assert run.default_out_dir(default_scenario()) == Path("out/c-9-s1")
    scenario = dataclasses.replace(
        default_scenario(), pattern="deploy/config/patterns/fig2.points.csv", robots=3, seed=7
    )
    assert run.default_out_dir(scenario) == Path("out/fig2-3-s7")


def test_cli_runs_the_real_firmware_and_prints_where_outputs_are(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    code = run.main(
        ["--pattern", "b", "--robots", "3", "--steps", "30", "--seed", "4", "--out", str(out), "--no-progress"]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert str(out / "summary.json") in printed and str(out / "trace.csv") in printed
    summary = read_summary(out / SUMMARY_FILE)
    assert (summary["pattern"], summary["robots"], summary["steps"], summary["seed"]) == ("b", 3, 30, 4)
    assert summary["radio_oversize"] == 0
    assert summary["radio_max_frame_bytes"] <= 10


def test_cli_scenario_file_and_flags(tmp_path: Path) -> None:
    scenario = tmp_path / "tiny.toml"
    scenario.write_text('[run]\npattern = "d"\nrobots = 2\nsteps = 5000\n')
    out = tmp_path / "o"
    assert run.main(["--scenario", str(scenario), "--steps", "10", "--out", str(out), "--no-progress"]) == 0
    assert read_summary(out / SUMMARY_FILE)["steps"] == 10


@pytest.mark.parametrize(
    "argv",
    [
        ["--robots", "zero"],
        ["--robots", "0"],
        ["--steps", "-4"],
        ["--transport", "smoke-signals"],
        ["--clock", "sundial"],
        ["--pattern", "no-such-pattern"],
        ["--scenario", "/no/such/file.toml"],
        ["--bogus"],
    ],
)
def test_bad_flags_are_user_errors(argv: list[str]) -> None:
    """Each is one line, never a traceback."""
    with pytest.raises(SwarmfwError) as caught:
        run.main([*argv, "--no-progress"])
    assert "\n" not in str(caught.value)


def test_realtime_clock_in_process_is_paced_and_labelled() -> None:
    scenario = dataclasses.replace(small(steps=3), clock="realtime", transport="zenoh")
    summary = run.run_inproc(scenario, None, progress=False, controllers=circlers)
    assert (summary["clock"], summary["transport"], summary["steps"]) == ("realtime", "inproc", 3)


def test_an_output_directory_that_is_a_file_is_a_user_error(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(SwarmfwError, match="cannot write outputs"):
        run.main(["--steps", "2", "--out", str(blocker), "--no-progress"])


@pytest.mark.slow
def test_the_paper_pattern_c_forms_with_the_real_firmware() -> None:
    scenario = dataclasses.replace(default_scenario("c"), steps=2500)
    summary = run.run_inproc(scenario, None, progress=False)
    assert summary["formed_step"] is not None
    assert summary["depleted"] == 0
    assert summary["radio_oversize"] == 0
    assert float(str(summary["min_soc"])) > 0.5


def test_the_summary_adds_up_the_radio_frames_the_firmwares_rejected_by_reason() -> None:
    scenario = dataclasses.replace(default_scenario("c"), steps=200, robots=4, faults=("corrupt=0.2",))
    summary = run.run_inproc(scenario, None, progress=False)
    rejected = summary["codec_rejected"]
    assert isinstance(rejected, dict) and sum(rejected.values()) > 0
    assert set(rejected) <= {"empty", "unknown_type", "bad_length", "bad_crc", "out_of_range"}
    assert list(rejected) == sorted(rejected)
    clean = run.run_inproc(dataclasses.replace(scenario, faults=()), None, progress=False)
    assert clean["codec_rejected"] == {}
    assert run.run_inproc(scenario, None, progress=False, controllers=circlers)["codec_rejected"] == {}  # no stats


def test_an_agent_report_carries_the_firmwares_rejected_radio_frames() -> None:
    firmware = Firmware(3, resolve_pattern("c"), FirmwareParams())
    firmware.tick(TickInputs(0, (RadioFrame(4, 50.0, 0.0, b""), RadioFrame(4, 50.0, 0.0, b"\xff")), 1.0))
    report = AgentReport(3, "lockstep", radio_rejected=radio_rejected(firmware))
    assert report.radio_rejected == {"empty": 1, "unknown_type": 1}
    assert parse_report(report.line()) == report
    assert radio_rejected(Circler(1)) == {}
