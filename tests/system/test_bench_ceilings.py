"""The two ceilings of ``swarmfw bench``: a lockstep run of the null firmware over Zenoh, and the bare Zenoh barrier
(a few steps, a clean exit; SIGTERM closes the sessions and ends the processes).

Every process is started by the test (or by a process group that stops it by pid) and stopped by its pid."""

from __future__ import annotations

import dataclasses
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from deploy.config.scenario import apply_overrides, default_scenario
from deploy.processes.launcher import free_port, new_run_id, run_zenoh
from deploy.processes.run import run_inproc
from deploy.tools.benchmarks import zenoh_barrier
from deploy.tools.benchmarks.null_firmware import ENTRY
from tests.helpers.processes import wait_until

pytestmark = pytest.mark.system


@pytest.mark.slow
def test_a_lockstep_run_of_the_null_firmware_over_zenoh_completes(tmp_path: Path, reaper: list[int]) -> None:
    scenario = apply_overrides(default_scenario("c"), robots=9, steps=40, seed=1)
    null = dataclasses.replace(scenario, firmware_entry=ENTRY, transport="zenoh")
    summary = run_zenoh(null, tmp_path / "zenoh", progress=False, on_start=reaper.extend)
    assert summary["steps"] == 40 and summary["lagging_ticks"] == 0
    assert summary["agent_reports"] == 10 and summary["agent_ticks"] == 10 * 40  # every agent answered every step
    assert summary["firmware"] == ENTRY and summary["firmware_rejected"] == {}
    assert summary["radio_frames"] == 0 and summary["swarm"]["distance_m"] == 0  # it sends nothing, moves nothing
    assert summary["trajectory_sha256"] == run_inproc(null, tmp_path / "inproc", progress=False)["trajectory_sha256"]


def test_the_bare_barrier_runs_a_few_steps_and_every_process_exits_cleanly() -> None:
    result = zenoh_barrier.bench_zenoh_barrier(3, 30)
    assert result["agents"] == 3 and result["steps"] == 30
    assert result["steps_per_s"] > 0 and result["wall_s"] > 0
    assert result["agents_exited_cleanly"] is True


def _start(role: str, *argv: str) -> subprocess.Popen[str]:
    command = [sys.executable, "-m", zenoh_barrier.__name__, role, *argv]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_sigterm_closes_the_bare_barrier_sessions_and_ends_its_processes(reaper: list[int]) -> None:
    common = ["--run", new_run_id(), "--port", str(free_port())]
    hub = _start("hub", *common, "--agents", "1", "--steps", "100000000")  # runs until stopped
    reaper.append(hub.pid)
    agent = _start("agent", *common, "--id", "0")
    reaper.append(agent.pid)
    ready = threading.Event()

    def read_hub() -> None:
        assert hub.stdout is not None
        for line in hub.stdout:
            if line.strip() == zenoh_barrier.READY_LINE:
                ready.set()

    threading.Thread(target=read_hub, daemon=True).start()
    assert wait_until(ready.is_set, 60.0), "the hub never saw its agent answer"
    for process in (hub, agent):
        process.send_signal(signal.SIGTERM)
    assert agent.wait(timeout=15.0) == 0  # an open session would hang the interpreter at exit
    assert hub.wait(timeout=15.0) == 1
    assert hub.stderr is not None and agent.stderr is not None
    said = hub.stderr.read().strip().splitlines()
    assert said == ["zenoh_barrier hub: error: bare barrier: stopped by SIGTERM"]
    assert agent.stderr.read() == ""
