"""``swarmfw monitor`` attached to a running lockstep swarm over Zenoh: it draws every step from its attach step on,
every robot's SoC and the faults of the schedule, two can watch at once, one can leave, and the run is unchanged;
a monitor of a world still waiting for its agents waits with it.

Every process is started by the test and stopped by its pid.
"""

from __future__ import annotations

import shlex
import signal
import subprocess
from pathlib import Path
from typing import Any

import pytest

from deploy.config.scenario import apply_overrides, default_scenario
from deploy.experiment.run_files import SUMMARY_FILE
from deploy.experiment.summary import read_summary, zenoh_run
from deploy.processes.launcher import (
    ProcessGroup,
    RunLayout,
    free_port,
    new_run_id,
    swarmfw_command,
    wait_listening,
    write_scenario,
)
from deploy.testing import Swarm
from tests.helpers.monitoring import WATCH, Lines, env, start_monitor, steps_done
from tests.helpers.processes import children_of, wait_until
from tests.helpers.recordings import read_rrd, read_trace

pytestmark = pytest.mark.system

# long enough that, on a fast machine too, the monitors attach before the faults and the one that leaves does so
# before the end (with 6,000 steps an idle machine ran to the end while the monitor stopped)
STEPS = 20000
FIRST_FAULT = 16000
FAULTS = ["kill=2@16000", "restart=2@16300", "pause=3@16100-16400", "partition=16500-16800:1+3"]
FAULT_EVENTS = {
    "R2 killed: its firmware process is gone",
    "R2 restarted: a fresh firmware boots Free",
    "R3 paused: its firmware is frozen, its motors stop",
    "R3 resumed",
    "radio partition=16500-16800:1+3 starts",
    "radio partition=16500-16800:1+3 ends",
}


def _fault_texts(events: dict[str, list[Any]]) -> set[str]:
    return {cell[0].split(maxsplit=1)[1] for cell in events["TextLog:text"]}


def test_monitors_attached_to_a_running_swarm_draw_it_and_leave_it_unchanged(
    tiny_pattern: Path, tmp_path: Path, reaper: list[int]
) -> None:
    out, first_rrd, second_rrd = tmp_path / "out", tmp_path / "first.rrd", tmp_path / "second.rrd"
    argv = [*swarmfw_command(), "run", "--transport", "zenoh", "--pattern", str(tiny_pattern), "--robots", "3"]
    argv += ["--steps", str(STEPS), "--seed", "4", "--out", str(out), "--no-progress"]
    argv += [arg for fault in FAULTS for arg in ("--faults", fault)]
    launcher = subprocess.Popen(
        argv, env=env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
    )
    reaper.append(launcher.pid)
    run_err = Lines(launcher)
    assert wait_until(lambda: any(WATCH in line for line in run_err.lines), 60.0), run_err.text()
    reaper.extend(children_of(launcher.pid))
    watch = shlex.split(next(line for line in run_err.lines if WATCH in line).split(WATCH, 1)[1])
    assert watch[-2:] == ["--rerun", "spawn"] and "--credentials" in watch  # the run is authenticated
    assert wait_until(lambda: steps_done(out / "trace.csv") > 300, 60.0), run_err.text()  # it is well under way

    first, second = start_monitor(watch, first_rrd), start_monitor(watch, second_rrd)
    reaper += [first.pid, second.pid]
    first_err, second_err = Lines(first), Lines(second)
    assert wait_until(lambda: "attached at step" in second_err.text(), 60.0), second_err.text()
    drawing_from = steps_done(out / "trace.csv")
    assert wait_until(lambda: steps_done(out / "trace.csv") > drawing_from + 200, 60.0)  # it draws a while
    second.send_signal(signal.SIGTERM)  # one monitor leaves while the run goes on
    assert second.wait(timeout=30.0) == 0, second_err.text()
    assert launcher.wait(timeout=180.0) == 0, run_err.text()
    assert first.wait(timeout=60.0) == 0, first_err.text()

    summary = zenoh_run(read_summary(out / SUMMARY_FILE))
    assert summary["complete"] is True and summary["telemetry"]["dropped"] == 0
    static, temporal = read_rrd(first_rrd)
    robots = temporal["/swarm/robots"]
    attached = robots["step"][0]
    assert 0 < attached < FIRST_FAULT, f"the monitor attached at step {attached}: too late to see the faults"
    assert robots["step"] == list(range(attached, STEPS))  # one row per step from the attach step on
    trace = read_trace(out / "trace.csv")
    for row, step in enumerate(robots["step"]):
        for index, robot_id in enumerate((1, 2, 3)):
            _, x_cm, y_cm, *_ = trace[robot_id][step]
            assert robots["Points2D:positions"][row][index] == pytest.approx([x_cm, y_cm], abs=0.06)
    assert temporal["/soc"]["step"] == list(range(attached, STEPS))  # every robot's SoC, every step
    assert static["/soc"]["SeriesLines:names"] == [["R1", "R2", "R3"]]
    for row, step in enumerate(robots["step"]):
        assert temporal["/soc"]["Scalars:scalars"][row] == pytest.approx(
            [trace[r][step][6] for r in (1, 2, 3)], abs=1e-5
        )
    assert _fault_texts(temporal["/events"]) >= FAULT_EVENTS
    assert "steps" in first_err.text() and "0 missing" in first_err.text()

    left = read_rrd(second_rrd)[1]["/swarm/robots"]["step"]  # the one that left: a valid recording, no gaps
    assert left and left == list(range(left[0], left[-1] + 1)) and left[-1] < STEPS - 1

    with Swarm(tiny_pattern, out_dir=tmp_path / "alone", robots=3, steps=STEPS, seed=4, faults=FAULTS) as alone:
        alone.finish()  # the same run with no monitor (in process: it equals the lockstep run over Zenoh)
    assert summary["trajectory_sha256"] == alone.summary["trajectory_sha256"]


def test_a_monitor_waits_for_a_world_that_waits_for_its_agents_and_leaves_when_it_goes(
    tmp_path: Path, reaper: list[int]
) -> None:
    scenario = apply_overrides(default_scenario("c"), robots=2, steps=50, transport="zenoh")
    write_scenario(scenario, tmp_path / "scenario.toml")
    layout = RunLayout(new_run_id(), free_port(), tmp_path / "scenario.toml", tmp_path / "out", "lockstep")
    with ProcessGroup() as group:
        world = group.spawn("world", layout.world_argv(extra=["--start-timeout-s", "600"]))
        reaper.append(world.pid)
        wait_listening(world, layout.port)
        argv = [*swarmfw_command(), "monitor", "--run", layout.run, "--connect", layout.endpoint]
        monitor = subprocess.Popen(
            [*argv, "--rerun", f"save:{tmp_path / 'm.rrd'}", "--attach-timeout-s", "1"],
            env=env(),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            start_new_session=True,
        )
        reaper.append(monitor.pid)
        err = Lines(monitor)
        with pytest.raises(subprocess.TimeoutExpired):
            monitor.wait(timeout=4.0)  # well past its attach timeout: the world is there, no agent yet
        world.popen.send_signal(signal.SIGTERM)
        assert monitor.wait(timeout=30.0) == 0, err.text()
    assert "drew no step" in err.text() and "the world went away" in err.text()
