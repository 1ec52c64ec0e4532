"""Faults on real processes: scheduled kill/restart/pause over Zenoh equal in process; hand kills do not end a run.

Every process is started through the launcher (or the test's own ``reaper``) and stopped by pid.
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from deploy.experiment.run_files import SUMMARY_FILE
from deploy.experiment.summary import read_summary, zenoh_run
from deploy.processes.launcher import swarmfw_command
from deploy.testing import Swarm
from tests.helpers.processes import children_of, wait_until


def test_a_scheduled_kill_restart_and_pause_over_zenoh_equal_the_same_run_in_process(
    tiny_pattern: Path, tmp_path: Path
) -> None:
    faults = ["kill=2@120", "restart=2@200", "pause=3@60-140", "loss=0.2@100-250"]
    with Swarm(
        tiny_pattern, out_dir=tmp_path / "zenoh", transport="zenoh", robots=3, steps=320, seed=3, faults=faults
    ) as over_zenoh:
        over_zenoh.run_to(320)
    with Swarm(tiny_pattern, out_dir=tmp_path / "inproc", robots=3, steps=320, seed=3, faults=faults) as inproc:
        inproc.finish()
    zenoh = zenoh_run(over_zenoh.summary)
    assert zenoh["trajectory_sha256"] == inproc.summary["trajectory_sha256"]
    assert zenoh["faults"]["robots"] == inproc.summary["faults"]["robots"]
    assert zenoh["launcher"]["fault_requests"] == {"kill": 1, "pause": 1, "restart": 1, "resume": 1}
    assert zenoh["launcher"]["agents_exited"] == []  # a scheduled kill is no loss
    assert zenoh["agents_lost"] == 0
    assert (tmp_path / "zenoh" / "trace.csv").read_bytes() == (tmp_path / "inproc" / "trace.csv").read_bytes()


def _launch(
    tmp_path: Path, pattern: Path, steps: int, clock: str, extra: tuple[str, ...] = ()
) -> subprocess.Popen[bytes]:
    argv = [*swarmfw_command(), "run", "--transport", "zenoh", "--clock", clock, "--pattern", str(pattern)]
    argv += ["--robots", "3", "--steps", str(steps), "--out", str(tmp_path / "out"), "--no-progress", *extra]
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    return subprocess.Popen(argv, start_new_session=True, env=env, stderr=subprocess.PIPE, stdout=subprocess.PIPE)


def _agent_pid(launcher: subprocess.Popen[bytes], robot: int) -> int | None:
    for pid in children_of(launcher.pid):
        try:
            argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"agent" in argv and argv[argv.index(b"--id") + 1] == str(robot).encode():
            return pid
    return None


def _stepping(
    tmp_path: Path, pattern: Path, steps: int, clock: str, reaper: list[int], extra: tuple[str, ...] = ()
) -> tuple[subprocess.Popen[bytes], Path]:
    """A launched run that has stepped a little (its processes in ``reaper``), and its trace's path."""
    launcher = _launch(tmp_path, pattern, steps, clock, extra)
    reaper.append(launcher.pid)
    trace = tmp_path / "out" / "trace.csv"
    assert wait_until(lambda: _trace_steps(trace) > 20, 60.0), "the run never started stepping"
    reaper.extend(children_of(launcher.pid))
    return launcher, trace


def _trace_steps(path: Path) -> int:
    if not path.exists():
        return 0
    with path.open(encoding="ascii") as file:
        rows = list(csv.reader(file))[1:]
    return int(rows[-1][0]) + 1 if rows else 0


@pytest.mark.parametrize("clock", ["lockstep", "realtime"])
def test_an_agent_killed_by_hand_does_not_end_the_run(
    clock: str, tiny_pattern: Path, tmp_path: Path, reaper: list[int]
) -> None:
    steps = 150 if clock == "realtime" else 3000
    launcher, trace = _stepping(tmp_path, tiny_pattern, steps, clock, reaper)
    victim = _agent_pid(launcher, 2)
    assert victim is not None
    os.kill(victim, signal.SIGKILL)
    _, stderr = launcher.communicate(timeout=120.0)
    assert launcher.returncode == 0, stderr.decode(errors="replace")
    summary = zenoh_run(read_summary(tmp_path / "out" / SUMMARY_FILE))
    assert summary["steps"] == steps and summary["complete"] is True
    assert summary["agents_lost"] == 1 and summary["agents_lost_steps"][0][0] == 2
    assert summary["launcher"]["agents_exited"] == [{"robot": 2, "status": -signal.SIGKILL}]
    lost_at = summary["agents_lost_steps"][0][1]
    with trace.open(encoding="ascii") as file:
        robot2 = [row for row in csv.DictReader(file) if row["robot"] == "2" and int(row["step"]) >= lost_at]
    assert robot2 and all(row["alive"] == "0" and row["state"] == "-1" for row in robot2)
    assert "agent 2 exited" in stderr.decode(errors="replace")


@pytest.mark.slow
def test_restart_lost_brings_a_dead_agent_back(tiny_pattern: Path, tmp_path: Path, reaper: list[int]) -> None:
    launcher, _ = _stepping(tmp_path, tiny_pattern, 200, "realtime", reaper, ("--restart-lost",))
    victim = _agent_pid(launcher, 3)
    assert victim is not None
    os.kill(victim, signal.SIGKILL)
    assert wait_until(lambda: (pid := _agent_pid(launcher, 3)) is not None and pid != victim, 30.0)
    reaper.extend(children_of(launcher.pid))
    _, stderr = launcher.communicate(timeout=120.0)
    assert launcher.returncode == 0, stderr.decode(errors="replace")
    summary = zenoh_run(read_summary(tmp_path / "out" / SUMMARY_FILE))
    assert summary["launcher"]["agents_restarted_lost"] == 1
    assert [robot for robot, _ in summary["agents_rejoined_steps"]] == [3]


def _robot_rows(trace: Path, robot: int) -> list[dict[str, str]]:
    with trace.open(encoding="ascii") as file:
        return [row for row in csv.DictReader(file) if row["robot"] == str(robot)]


def test_an_agent_that_exits_by_itself_is_lost(tiny_pattern: Path, tmp_path: Path, reaper: list[int]) -> None:
    launcher, trace = _stepping(tmp_path, tiny_pattern, 150, "realtime", reaper)
    leaving = _agent_pid(launcher, 2)
    assert leaving is not None
    os.kill(leaving, signal.SIGTERM)  # it closes its session and exits 0 on its own: its process is gone
    _, stderr = launcher.communicate(timeout=120.0)
    assert launcher.returncode == 0, stderr.decode(errors="replace")
    summary = zenoh_run(read_summary(tmp_path / "out" / SUMMARY_FILE))
    assert summary["agents_lost"] == 1 and [robot for robot, _ in summary["agents_lost_steps"]] == [2]
    lost_at = summary["agents_lost_steps"][0][1]
    assert all(row["alive"] == "0" for row in _robot_rows(trace, 2) if int(row["step"]) >= lost_at)
    assert summary["depleted"] == 0


@pytest.mark.slow
def test_an_agent_frozen_past_the_lease_is_silent_and_carries_on(
    tiny_pattern: Path, tmp_path: Path, reaper: list[int]
) -> None:
    launcher, trace = _stepping(tmp_path, tiny_pattern, 400, "realtime", reaper)
    frozen = _agent_pid(launcher, 1)
    assert frozen is not None
    os.kill(frozen, signal.SIGSTOP)
    try:
        time.sleep(14.0)  # past the Zenoh lease (10 s): the world sees its token go, its process still there
    finally:
        os.kill(frozen, signal.SIGCONT)
    _, stderr = launcher.communicate(timeout=120.0)
    assert launcher.returncode == 0, stderr.decode(errors="replace")
    summary = zenoh_run(read_summary(tmp_path / "out" / SUMMARY_FILE))
    assert summary["agents_lost"] == 0 and summary["agents_rejoined_steps"] == []
    assert [robot for robot, _ in summary["agents_silent_steps"]] == [1]
    assert [robot for robot, _ in summary["agents_heard_steps"]] == [1]
    assert all(row["alive"] == "1" for row in _robot_rows(trace, 1))  # its body stayed, its battery drained
    assert summary["depleted"] == 0
    reasons = summary["agent_stop_reasons"]
    assert reasons == {"world stop": 4}, reasons  # robot 1 did not give up on the world


@pytest.mark.slow
def test_a_scheduled_pause_past_the_lease_resumes_as_scheduled(
    tiny_pattern: Path, tmp_path: Path, reaper: list[int]
) -> None:
    launcher, trace = _stepping(tmp_path, tiny_pattern, 360, "realtime", reaper, ("--faults", "pause=1@40-190"))
    _, stderr = launcher.communicate(timeout=180.0)
    assert launcher.returncode == 0, stderr.decode(errors="replace")
    summary = zenoh_run(read_summary(tmp_path / "out" / SUMMARY_FILE))
    robots = summary["faults"]["robots"]
    assert robots["paused"] == {"1": [40]} and robots["resumed"] == {"1": [190]}
    assert list(robots["rejoined"]) == ["1"]
    assert summary["launcher"]["fault_requests"] == {"pause": 1, "resume": 1}
    assert summary["agents_lost"] == 0 and [robot for robot, _ in summary["agents_silent_steps"]] == [1]
    assert all(row["alive"] == "1" for row in _robot_rows(trace, 1))
    assert summary["depleted"] == 0


def test_a_world_killed_outright_leaves_its_trace_up_to_the_last_second(
    tiny_pattern: Path, tmp_path: Path, reaper: list[int]
) -> None:
    launcher = _launch(tmp_path, tiny_pattern, 100_000, "realtime")
    reaper.append(launcher.pid)
    trace = tmp_path / "out" / "trace.csv"
    assert wait_until(lambda: _trace_steps(trace) > 10, 60.0)
    seen, seen_at = _trace_steps(trace), time.monotonic()
    reaper.extend(children_of(launcher.pid))
    world = next(
        pid for pid in children_of(launcher.pid) if b"world" in Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    )
    time.sleep(3.0)  # a few seconds of stepping, 10 steps a second
    os.kill(world, signal.SIGKILL)
    stepped = seen + int((time.monotonic() - seen_at) * 10)  # about where the world was when it was killed
    launcher.communicate(timeout=60.0)
    on_disk = _trace_steps(trace)
    assert on_disk >= stepped - 10 - 3, (on_disk, stepped)  # at most the last second (10 steps) lost, +3 of slack
