"""Overload fails cleanly: more agent processes than the machine holds in real time end the run with one line, a
summary marked incomplete and the trace kept, never a hang or a run that reports robots lost to the machine as if
they had died; a world that stalls is stopped the same way (issue 23)."""

from __future__ import annotations

import csv
import json
import os
import signal
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path

import pytest

from base.errors import SwarmfwError
from deploy.config.scenario import apply_overrides, default_scenario
from deploy.processes.launcher import run_zenoh
from protocol.contract import EXIT_BUS_LOST
from tests.helpers.processes import wait_gone, wait_until

pytestmark = [pytest.mark.system, pytest.mark.slow]

AGENTS = 250
STEPS = 600
LEASE_MS = 1000  # a Zenoh session a peer has not heard for this long is closed (Zenoh's default: 10 s)
SESSION = """{{ mode: "{mode}", scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }},
  transport: {{ link: {{ tx: {{ lease: {lease} }} }}, shared_memory: {{ enabled: false }} }} }}"""


@pytest.fixture
def one_core() -> Iterator[None]:
    """This process and every process it starts on one core only (a machine far smaller than the run)."""
    before = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(before)})
    try:
        yield
    finally:
        os.sched_setaffinity(0, before)


def test_more_agents_than_the_machine_holds_end_the_run_with_one_line_and_what_was_recorded(
    tmp_path: Path, one_core: None
) -> None:
    # 250 agent processes on one core in real time, with a lease of 1 s: starved processes miss it, their sessions
    # close and they give up on the world (exit status 3); the world ends the run at the first of them
    router, client = tmp_path / "router.json5", tmp_path / "client.json5"
    router.write_text(SESSION.format(mode="router", lease=LEASE_MS), encoding="utf-8")
    client.write_text(SESSION.format(mode="client", lease=LEASE_MS), encoding="utf-8")
    scenario = apply_overrides(default_scenario("c"), robots=AGENTS - 1, steps=STEPS, seed=1, transport="zenoh")
    out = tmp_path / "out"
    pids: list[int] = []

    def started(group_pids: Sequence[int]) -> None:
        pids.extend(group_pids)

    with pytest.raises(SwarmfwError) as stopped:
        run_zenoh(
            scenario,
            out,
            clock="realtime",
            world_extra=["--zenoh-config", str(router)],
            agent_extra={rid: ["--zenoh-config", str(client)] for rid in range(AGENTS)},
            on_start=started,
        )
    message = str(stopped.value)
    assert "\n" not in message and message.startswith("the run stopped at step ")
    assert f"of {STEPS}: bus lost: agent " in message and "(summary marked incomplete)" in message
    assert pids and wait_gone(pids, 10.0) == []  # every process of the run stopped
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["complete"] is False and summary["stop_reason"].startswith("bus lost: agent ")
    assert 0 < summary["steps_done"] < STEPS
    assert summary["agents_lost"] == 0  # no robot counted dead for what the machine did
    exits = summary["launcher"]["agents_exited"]
    assert exits and all(exit["status"] == EXIT_BUS_LOST for exit in exits)
    with (out / "trace.csv").open(encoding="utf-8") as trace:
        steps = {int(row["step"]) for row in csv.DictReader(trace)}
    assert steps and max(steps) >= summary["steps_done"] - 10  # the trace holds the run up to its end


def _trace_steps(out: Path) -> set[int]:
    with (out / "trace.csv").open(encoding="utf-8") as trace:
        return {int(row["step"]) for row in csv.DictReader(trace)}


def test_a_world_that_stalls_while_stepping_is_stopped_and_the_run_ends_with_one_line(tmp_path: Path) -> None:
    # the world is frozen (SIGSTOP) once it steps: it says no step for 3 s, the launcher tells it to stop (it
    # resumes and writes what it recorded) and the run ends with one line instead of waiting for ever
    scenario = apply_overrides(default_scenario("c"), robots=3, steps=1_000_000, seed=1, transport="zenoh")
    out = tmp_path / "out"
    pids: list[int] = []
    frozen: list[int] = []

    def freeze_the_world() -> None:
        def stepping() -> bool:
            return (out / "trace.csv").exists() and len(_trace_steps(out)) > 20

        if wait_until(lambda: pids, 60.0) and wait_until(stepping, 60.0):
            world = next(pid for pid in pids if b"world" in Path(f"/proc/{pid}/cmdline").read_bytes())
            os.kill(world, signal.SIGSTOP)
            frozen.append(world)

    threading.Thread(target=freeze_the_world, daemon=True).start()
    with pytest.raises(SwarmfwError) as stopped:
        run_zenoh(scenario, out, on_start=pids.extend, stall_s=3.0)
    message = str(stopped.value)
    assert frozen, "the world was never frozen"
    assert "\n" not in message and message.startswith("the run stopped at step ")
    assert ": stalled: the world said no step for 3 s after step " in message
    assert wait_gone(pids, 10.0) == []
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["complete"] is False and summary["stop_reason"].startswith("stalled: the world said no step")
    assert summary["min_soc"] is not None  # the world's own summary, written once it was told to stop
    assert 20 < summary["steps_done"] < scenario.steps and max(_trace_steps(out)) >= summary["steps_done"] - 10
