"""A firmware plug-in over Zenoh: every agent process finds it beside the scenario, lockstep equals in process, and
a monitor attached to the run draws it with the plug-in's state names.

Every process is started by the test and stopped by its pid."""

from __future__ import annotations

import dataclasses
import shlex
import subprocess
from pathlib import Path

import pytest

from deploy.config.scenario import apply_overrides, load_scenario
from deploy.experiment.run_files import SUMMARY_FILE
from deploy.experiment.summary import read_summary
from deploy.processes.launcher import run_zenoh, swarmfw_command
from deploy.processes.run import run_inproc
from tests.helpers.monitoring import WATCH, Lines, env, start_monitor, steps_done
from tests.helpers.processes import children_of, wait_until
from tests.helpers.recordings import read_rrd, read_trace

pytestmark = pytest.mark.system

GRADIENT = Path(__file__).resolve().parents[2] / "examples" / "gradient" / "gradient.toml"


def test_a_plug_in_over_zenoh_lockstep_equals_in_process(tmp_path: Path, reaper: list[int]) -> None:
    scenario = apply_overrides(load_scenario(GRADIENT), robots=6, steps=120, faults=("kill=2@60", "loss=0.1"))
    inproc = run_inproc(scenario, tmp_path / "inproc", progress=False)
    zenoh = run_zenoh(
        dataclasses.replace(scenario, transport="zenoh"), tmp_path / "zenoh", progress=False, on_start=reaper.extend
    )
    assert zenoh["trajectory_sha256"] == inproc["trajectory_sha256"]
    assert (tmp_path / "zenoh" / "trace.csv").read_bytes() == (tmp_path / "inproc" / "trace.csv").read_bytes()
    assert zenoh["agent_reports"] == 6  # the killed agent reports nothing
    assert zenoh["firmware_rejected"] == {} and zenoh["radio_frames"] > 0


def test_a_plug_in_runs_in_real_time(tmp_path: Path, reaper: list[int]) -> None:
    scenario = apply_overrides(load_scenario(GRADIENT), robots=4, steps=60, transport="zenoh", clock="realtime")
    summary = run_zenoh(scenario, tmp_path / "rt", progress=False, on_start=reaper.extend)
    assert summary["steps"] == 60 and summary["agent_ticks"] > 4 * 30 and summary["radio_rx_sent"] > 0
    assert summary["firmware_rejected"] == {}


def test_groups_over_zenoh_lockstep_equal_in_process(tmp_path: Path, reaper: list[int]) -> None:
    dispersion = GRADIENT.parents[1] / "dispersion"
    groups = f"""
[[robots]]
name = "loud"
ids = "1-2"
[robots.body]
range_cm = 300.0
capacity_mah = 20.0

[[robots]]
name = "movers"
ids = "3,5"
[robots.firmware]
entry = "dispersion:make"
path = "{dispersion}"
"""
    path = tmp_path / "mixed.toml"
    base = GRADIENT.read_text(encoding="utf-8").replace(
        'entry = "gradient:make"', f'entry = "gradient:make"\npath = "{GRADIENT.parent}"'
    )
    path.write_text(base + groups, encoding="utf-8")
    scenario = apply_overrides(load_scenario(path), robots=6, steps=150)
    inproc = run_inproc(scenario, tmp_path / "inproc", progress=False)
    zenoh = run_zenoh(
        dataclasses.replace(scenario, transport="zenoh"), tmp_path / "zenoh", progress=False, on_start=reaper.extend
    )
    assert zenoh["trajectory_sha256"] == inproc["trajectory_sha256"]
    assert zenoh["groups"] == {"loud": [1, 2], "movers": [3, 5]}
    assert zenoh["swarm"] == inproc["swarm"] and inproc["swarm"]["distance_m"] > 0  # the movers moved


def test_a_monitor_draws_a_plug_in_run_with_its_state_names(tmp_path: Path, reaper: list[int]) -> None:
    out, rrd, steps = tmp_path / "out", tmp_path / "monitor.rrd", 3000
    argv = [*swarmfw_command(), "run", "--scenario", str(GRADIENT), "--transport", "zenoh", "--robots", "4"]
    argv += ["--steps", str(steps), "--out", str(out), "--no-progress", "--faults", "kill=2@2500"]
    launcher = subprocess.Popen(
        argv, env=env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
    )
    reaper.append(launcher.pid)
    run_err = Lines(launcher)
    assert wait_until(lambda: any(WATCH in line for line in run_err.lines), 60.0), run_err.text()
    reaper.extend(children_of(launcher.pid))
    watch = shlex.split(next(line for line in run_err.lines if WATCH in line).split(WATCH, 1)[1])
    assert wait_until(lambda: steps_done(out / "trace.csv") > 100, 60.0), run_err.text()
    monitor = start_monitor(watch, rrd)
    reaper.append(monitor.pid)
    monitor_err = Lines(monitor)
    assert launcher.wait(timeout=300.0) == 0, run_err.text()
    assert monitor.wait(timeout=60.0) == 0, monitor_err.text()

    summary = read_summary(out / SUMMARY_FILE)
    assert summary["firmware"] == "gradient:make" and summary["pattern_firmware"] is False
    static, temporal = read_rrd(rrd)
    legend = [
        entry["class_description"]["info"]["label"] for entry in static["/swarm"]["AnnotationContext:context"][0][0]
    ]
    assert legend[:2] == ["unreached", "reached"]
    robots, trace, names = temporal["/swarm/robots"], read_trace(out / "trace.csv"), ("unreached", "reached")
    attached = robots["step"][0]
    assert 0 < attached < 2500 and robots["step"] == list(range(attached, steps))
    for row, step in enumerate(robots["step"]):
        for index, robot_id in enumerate((1, 2, 3, 4)):
            state, label = trace[robot_id][step][4], trace[robot_id][step][5]
            text = (
                f"R{robot_id} Off" if state < 0 else f"R{robot_id} {names[state]}" + ("" if label < 0 else f" L{label}")
            )
            assert robots["Points2D:labels"][row][index].startswith(text)
    logged = [cell[0] for cell in temporal["/events"]["TextLog:text"]]
    assert any("R2 killed" in text for text in logged)
    assert not any("Free" in text or "Joined" in text for text in logged)  # no paper's name for a plug-in's state


WALL_FOLLOWER = '''
"""Drives ahead and turns on the spot while its proximity ray ahead sees something near (a test firmware)."""
from collections.abc import Mapping

from base.hal import Telemetry, TickInputs, TickOutputs


class Avoid:
    def tick(self, inputs: TickInputs) -> TickOutputs:
        rays = inputs.proximity_cm
        if not rays:
            return TickOutputs(0.0, 0.0, (), False, Telemetry(0, -1))
        if rays[0] < 30.0:  # something ahead: turn on the spot
            return TickOutputs(-10.0, 10.0, (), False, Telemetry(1, int(rays[0])))
        return TickOutputs(20.0, 20.0, (), False, Telemetry(0, int(rays[0])))


def make(robot_id: int, station: bool, params: Mapping[str, object]) -> Avoid:
    return Avoid()
'''


def test_proximity_readings_over_zenoh_lockstep_equal_in_process(tmp_path: Path, reaper: list[int]) -> None:
    (tmp_path / "avoid.py").write_text(WALL_FOLLOWER, encoding="utf-8")
    (tmp_path / "avoid.toml").write_text(
        '[run]\nrobots = 4\nsteps = 150\n[firmware]\nentry = "avoid:make"\n[world]\nproximity_rays = 6\n'
        "[[world.walls]]\nmin = [-120, -120]\nmax = [120, 120]\n",
        encoding="utf-8",
    )
    scenario = load_scenario(tmp_path / "avoid.toml")
    inproc = run_inproc(scenario, tmp_path / "inproc", progress=False)
    zenoh = run_zenoh(
        dataclasses.replace(scenario, transport="zenoh"), tmp_path / "zenoh", progress=False, on_start=reaper.extend
    )
    assert zenoh["trajectory_sha256"] == inproc["trajectory_sha256"]
    assert (tmp_path / "zenoh" / "trace.csv").read_bytes() == (tmp_path / "inproc" / "trace.csv").read_bytes()
    assert inproc["swarm"]["distance_m"] > 0 and zenoh["firmware_rejected"] == {}
    states = {line.split(",")[5] for line in (tmp_path / "inproc" / "trace.csv").read_text().splitlines()[1:]}
    assert "1" in states  # some robot came within 30 cm of something and turned
