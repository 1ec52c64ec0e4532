"""Process life cycle over Zenoh: Ctrl-C or SIGKILL to the launcher leaves nothing behind; a killed agent is
noticed through liveliness; the world's telemetry reaches an outside subscriber."""

from __future__ import annotations

import functools
import os
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

from deploy.bus.zenoh_config import close_session, open_session, session_config
from deploy.config.scenario import apply_overrides, default_scenario
from deploy.processes import zygote
from deploy.processes.launcher import (
    ProcessGroup,
    RunLayout,
    free_port,
    new_run_id,
    start_run,
    swarmfw_command,
    wait_listening,
    write_scenario,
)
from protocol import keys
from protocol.contract import ProcessExit
from protocol.telemetry import SceneRecord, StepRecord, decode
from tests.helpers.processes import children_of, wait_gone, wait_until

pytestmark = pytest.mark.system

LOST = re.compile(r"agent (\d+) lost at T=([0-9.]+)")
SILENT = re.compile(r"agent (\d+) silent at T=([0-9.]+)")


def _start_launcher(tmp_path: Path, reaper: list[int]) -> tuple[subprocess.Popen[bytes], list[int]]:
    """``swarmfw run --transport zenoh`` (3 robots, far too many steps to finish) and the pids of its children."""
    argv = [*swarmfw_command(), "run", "--transport", "zenoh", "--robots", "3", "--steps", "1000000"]
    argv += ["--out", str(tmp_path / "out"), "--no-progress"]
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    # a shell's background job inherits SIGINT ignored, and Python then installs no handler for it: restore it
    restore = functools.partial(signal.signal, signal.SIGINT, signal.SIG_DFL)
    launcher = subprocess.Popen(argv, start_new_session=True, env=env, stderr=subprocess.PIPE, preexec_fn=restore)
    reaper.append(launcher.pid)
    children: list[int] = []

    def all_started() -> bool:  # the world, the zygote that forks the agents (unless SWARMFW_ZYGOTE=0), 4 agents
        children[:] = children_of(launcher.pid)
        return len(children) == 1 + int(zygote.wanted()) + 1 + 3

    started = wait_until(all_started, 30.0)
    reaper.extend(children)
    assert started, f"the launcher started {len(children)} processes"
    trace = tmp_path / "out" / "trace.csv"

    def stepping() -> bool:  # the world flushes its trace at least twice a second while it steps
        return trace.exists() and trace.stat().st_size > len("step,robot,x_cm,y_cm,heading_rad,state,label,soc\n")

    assert wait_until(stepping, 60.0), "the world never started stepping"
    return launcher, children


def test_sigint_to_the_launcher_stops_every_process(tmp_path: Path, reaper: list[int]) -> None:
    launcher, children = _start_launcher(tmp_path, reaper)
    try:
        launcher.send_signal(signal.SIGINT)
        _, stderr = launcher.communicate(timeout=20.0)
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait()
    assert launcher.returncode == 130, stderr.decode(errors="replace")
    assert wait_gone(children, 10.0) == []


def test_a_launcher_killed_outright_leaves_no_orphan(tmp_path: Path, reaper: list[int]) -> None:
    launcher, children = _start_launcher(tmp_path, reaper)
    launcher.kill()  # SIGKILL: no finally runs in the launcher
    launcher.wait()
    # the world sees its parent gone and stops; the agents see the world's liveliness token go and stop
    assert wait_gone(children, 10.0) == []


def test_a_killed_agent_is_noticed_through_liveliness(tmp_path: Path, reaper: list[int]) -> None:
    scenario = apply_overrides(default_scenario("c"), robots=3, steps=1_000_000, transport="zenoh")
    scenario_path = tmp_path / "scenario.toml"
    write_scenario(scenario, scenario_path)
    layout = RunLayout(new_run_id(), free_port(), scenario_path, tmp_path / "out", "lockstep")
    lines: list[tuple[float, str]] = []
    # the world writes its summary on SIGTERM: on a loaded machine that takes longer than the default grace
    with ProcessGroup(grace_s=20.0) as group:
        world, agents, _ = start_run(group, layout, scenario.robots, progress=True, world_stderr=subprocess.PIPE)
        reaper.extend(group.pids)
        assert world.popen.stderr is not None
        stream = world.popen.stderr

        def read() -> None:
            for raw in stream:
                lines.append((time.monotonic(), raw.decode(errors="replace")))

        threading.Thread(target=read, daemon=True).start()

        def stepping() -> bool:
            return any(" step " in line for _, line in lines)

        assert wait_until(stepping, 30.0), "".join(line for _, line in lines)
        victim = agents[2]  # robot 2
        killed_at = time.monotonic()
        os.kill(victim.pid, signal.SIGKILL)
        assert wait_until(lambda: any(SILENT.search(line) for _, line in lines), 30.0), "".join(
            text for _, text in lines
        )
        victim.popen.wait(timeout=10.0)  # what the launcher's supervisor does: it sees the exit and tells the world
        world.tell(ProcessExit(2, victim.pid, victim.popen.returncode).line())

        def lost() -> re.Match[str] | None:
            for _, line in lines:
                match = LOST.search(line)
                if match is not None:
                    return match
            return None

        assert wait_until(lambda: lost() is not None, 30.0), "".join(line for _, line in lines)
        match = lost()
        assert match is not None and int(match[1]) == 2
        print(f"robot 2 noticed lost {float(match[2]) - killed_at:.3f} s after its SIGKILL")  # a figure, not a test
        steps_seen = len([line for _, line in lines if " step " in line])
        assert wait_until(lambda: len([line for _, line in lines if " step " in line]) > steps_seen + 1, 30.0)
        assert world.popen.poll() is None  # the world goes on without robot 2
        group.stop_all()
        codes = {child.name: child.popen.returncode for child in group.children}
    assert codes.pop("agent 2") == -signal.SIGKILL
    assert codes.pop("world") == 130  # stopped early by SIGTERM: no outputs
    assert set(codes.values()) == {0}, codes  # every other agent closed its session and exited cleanly on SIGTERM
    assert wait_gone(group.pids, 10.0) == []


def test_the_world_publishes_a_record_of_every_step_to_a_reader(tmp_path: Path, reaper: list[int]) -> None:
    scenario = apply_overrides(default_scenario("c"), robots=3, steps=60, transport="zenoh")
    scenario_path = tmp_path / "scenario.toml"
    write_scenario(scenario, scenario_path)
    layout = RunLayout(new_run_id(), free_port(), scenario_path, tmp_path / "out", "lockstep")
    records: list[SceneRecord | StepRecord] = []
    with ProcessGroup() as group:
        world = group.spawn("world", layout.world_argv())
        reaper.append(world.pid)
        wait_listening(world, layout.port)
        session = open_session(session_config("client", connect=[layout.endpoint]), "test")
        try:
            subscriber = session.declare_subscriber(
                keys.telemetry(layout.run), lambda sample: records.append(decode(sample.payload.to_bytes()))
            )
            for rid in range(scenario.robots + 1):
                reaper.append(group.spawn(f"agent {rid}", layout.agent_argv(rid)).pid)
            assert world.popen.wait(timeout=60.0) == 0
            # the world sends its last records before it stops: wait for them, not for a fixed time
            assert wait_until(lambda: sum(isinstance(r, StepRecord) for r in records) >= 60, 30.0), len(records)
            subscriber.undeclare()  # type: ignore[no-untyped-call]
        finally:
            close_session(session)
    scene = records[0]
    assert isinstance(scene, SceneRecord)  # a reader gets the scene before the first step
    assert scene.robot_ids == (1, 2, 3) and scene.steps == 60
    steps = [record for record in records if isinstance(record, StepRecord)]
    assert [record.step for record in steps] == list(range(60))
    trace = (tmp_path / "out" / "trace.csv").read_text().splitlines()[1:]
    last = [row.split(",") for row in trace if row.startswith("59,")]
    assert [round(x, 1) for x in steps[-1].x_cm] == [float(row[2]) for row in last]  # the trace's positions
