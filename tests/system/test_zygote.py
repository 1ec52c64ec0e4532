"""Agents forked by the zygote: they join lockstep runs that equal in process, restarts come from the same zygote,
they fail as a fresh ``swarmfw agent`` does, and every one of them (and the zygote) is stopped by pid.

Every process is started through a :class:`ProcessGroup` or ``run_zenoh`` and stopped by pid (``reaper``).
"""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
from collections.abc import Sequence
from pathlib import Path

import pytest

from deploy.config.scenario import apply_overrides, default_scenario
from deploy.experiment.run_files import SUMMARY_FILE
from deploy.experiment.summary import read_summary
from deploy.processes.launcher import (
    ProcessGroup,
    RunLayout,
    free_port,
    new_run_id,
    run_zenoh,
    start_run,
    supervise,
    write_scenario,
)
from deploy.processes.run import run_inproc
from deploy.processes.zygote import ForkedProcess, available
from tests.helpers.processes import children_of, pid_running, wait_gone, wait_until

pytestmark = [pytest.mark.system, pytest.mark.skipif(not available(), reason="the zygote needs Linux")]


def _cmdline(pid: int) -> list[str]:
    raw = Path(f"/proc/{pid}/cmdline").read_bytes().rstrip(b"\0")
    return [part.decode() for part in raw.split(b"\0")]


def _layout(tmp_path: Path, robots: int, steps: int, faults: tuple[str, ...] = ()) -> RunLayout:
    scenario = apply_overrides(default_scenario("c"), robots=robots, steps=steps, seed=3, faults=faults)
    path = tmp_path / "scenario.toml"
    write_scenario(dataclasses.replace(scenario, transport="zenoh"), path)
    return RunLayout(new_run_id(), free_port(), path, tmp_path / "zenoh", "lockstep")


def test_forked_agents_and_a_restarted_one_give_the_in_process_run(tmp_path: Path, reaper: list[int]) -> None:
    faults = ("kill=2@60", "restart=2@90")
    layout = _layout(tmp_path, robots=3, steps=160, faults=faults)
    scenario = apply_overrides(default_scenario("c"), robots=3, steps=160, seed=3, faults=faults)
    inproc = run_inproc(scenario, tmp_path / "inproc", progress=False)
    with ProcessGroup(zygote=True) as group:
        world, agents, supervisor = start_run(group, layout, 3)
        reaper.extend(group.pids)
        assert group.zygote is not None
        reaper.append(group.zygote.pid)
        assert all(isinstance(agent.popen, ForkedProcess) for agent in agents)
        assert set(children_of(os.getpid())) >= {*group.pids, group.zygote.pid}  # the agents are ours to wait for
        # asked for at once, each answered with its own pid; ps shows what a fresh interpreter would
        assert [_cmdline(agent.pid) for agent in agents] == [layout.agent_argv(rid) for rid in range(4)]
        assert _cmdline(group.zygote.pid) == ["swarmfw", "zygote"]
        supervise(world, supervisor)
        group.wait_all(10.0)
        restarted = supervisor.agents[2]
        assert restarted is not agents[2] and isinstance(restarted.popen, ForkedProcess)  # the same zygote forked it
        codes = [(child.name, child.popen.returncode) for child in group.children]
    summary = read_summary(layout.out_dir / SUMMARY_FILE)
    assert summary["trajectory_sha256"] == inproc["trajectory_sha256"]
    assert (layout.out_dir / "trace.csv").read_bytes() == (tmp_path / "inproc" / "trace.csv").read_bytes()
    assert supervisor.requests == {"kill": 1, "restart": 1} and supervisor.exited == []
    assert [code for name, code in codes if name == "agent 2"] == [-signal.SIGKILL, 0]
    assert {code for name, code in codes if name != "agent 2"} == {0}
    assert len(group.reports()) == 4  # a report line on stdout from each agent that ran to the end, the restart's too
    assert wait_gone(reaper, 10.0) == []


@pytest.mark.parametrize("zygote", [True, False], ids=["zygote", "fresh"])
def test_both_starts_give_the_same_run(tmp_path: Path, reaper: list[int], zygote: bool) -> None:
    scenario = apply_overrides(default_scenario("c"), robots=3, steps=120, seed=5)
    inproc = run_inproc(scenario, tmp_path / "inproc", progress=False)
    seen: list[list[str]] = []

    def on_start(pids: Sequence[int]) -> None:
        reaper.extend(pids)
        seen.extend(_cmdline(pid) for pid in children_of(os.getpid()) if pid not in pids and pid_running(pid))

    timings: dict[str, float] = {}
    zenoh = run_zenoh(
        dataclasses.replace(scenario, transport="zenoh"),
        tmp_path / "zenoh",
        progress=False,
        on_start=on_start,
        zygote=zygote,
        timings=timings,
    )
    assert zenoh["trajectory_sha256"] == inproc["trajectory_sha256"]
    assert zenoh["agent_reports"] == 4 and zenoh["agents_lost"] == 0
    assert (["swarmfw", "zygote"] in seen) is zygote
    assert 0.0 < timings["listening_s"] <= timings["started_s"]


def test_a_forked_agent_fails_on_bad_input_as_a_fresh_one_does(tmp_path: Path, reaper: list[int]) -> None:
    layout = _layout(tmp_path, robots=3, steps=10)
    argv = layout.agent_argv(1)
    argv[argv.index("--id") + 1] = "99"  # the scenario has robots 1..3
    results = {}
    for zygote in (True, False):
        err = tmp_path / f"stderr-{zygote}"
        with err.open("wb") as file, ProcessGroup(zygote=zygote) as group:
            child = group.spawn("agent 99", argv, capture_stdout=True, stderr=file.fileno(), fork=True)
            reaper.append(child.pid)
            assert isinstance(child.popen, ForkedProcess) is zygote
            code = child.popen.wait(timeout=60.0)
        results[zygote] = (code, err.read_text(), child.stdout_lines)
    assert results[True] == results[False]
    code, text, stdout = results[True]
    assert code == 2 and stdout == []
    assert text.startswith("swarmfw agent: error: --id 99: the scenario has robots 1..3") and text.count("\n") == 1


def test_the_group_stops_every_forked_agent_and_the_zygote_by_pid_when_a_test_fails(
    tmp_path: Path, reaper: list[int]
) -> None:
    layout = _layout(tmp_path, robots=3, steps=1_000_000)
    started: list[int] = []
    with pytest.raises(RuntimeError, match="a failing test"), ProcessGroup(zygote=True) as group:
        _, agents, _ = start_run(group, layout, 3)
        assert group.zygote is not None
        started += [*group.pids, group.zygote.pid]
        reaper.extend(started)
        trace = layout.out_dir / "trace.csv"
        assert wait_until(lambda: trace.exists() and len(trace.read_bytes().splitlines()) > 1, 60.0)  # it steps
        raise RuntimeError("a failing test")
    assert wait_gone(started, 1.0) == []  # stopped and reaped: no zombie either
    codes = [agent.popen.returncode for agent in agents]
    assert codes == [0, 0, 0, 0]  # SIGTERM: each closed its session and exited cleanly
    assert group.zygote is None


def test_an_agent_forked_while_the_zygote_is_gone_starts_fresh(tmp_path: Path, reaper: list[int]) -> None:
    layout = _layout(tmp_path, robots=3, steps=10)
    argv = [*layout.agent_argv(1), "--help"]
    with ProcessGroup(zygote=True) as group:
        group.start_zygote()
        assert group.zygote is not None
        reaper.append(group.zygote.pid)
        group.zygote.popen.kill()
        group.zygote.popen.wait()
        child = group.spawn("agent 1", argv, capture_stdout=True, fork=True)
        reaper.append(child.pid)
        assert isinstance(child.popen, subprocess.Popen)
        assert child.popen.wait(timeout=60.0) == 0
    assert any("usage: swarmfw agent" in line for line in child.stdout_lines)
