"""The lockstep benchmarks: c-9 in process and over Zenoh, and the memory of the agent processes meanwhile.

Three measurements of :func:`bench_lockstep`: **lockstep in process** (pattern c, 9 robots,
:func:`deploy.processes.run.run_inproc`); **lockstep over Zenoh**, the same scenario with the world and 10 agent
processes (:func:`deploy.processes.launcher.run_zenoh`): its steps/s, the ratio to in process, whether the
trajectory hash is the same (it must be), where a step's wall time goes in the world (``phase_s``: the step
driver's phases) and the CPU time of a step in the world and of a tick in an agent (firmware and the rest); every
launched run is on an authenticated bus with access control, so the same run follows on an open bus, and their
ratio is the cost of the security; and the **memory** of every agent process during that run
(:class:`deploy.tools.proc_memory.MemorySampler`: resident, proportional and private, each as mean and max MiB,
and the world's resident memory). ``profile`` adds a second Zenoh run with the world and agent 1 under cProfile
and prints the top functions of each (the world's step loop: time spent waiting at the barrier shows as lock
``acquire``; the agent's Zenoh thread, which runs its firmware).
"""

from __future__ import annotations

import dataclasses
import pstats
from pathlib import Path
from typing import Any

from deploy.config.scenario import Scenario, apply_overrides, default_scenario
from deploy.experiment.summary import ZenohSummary
from deploy.processes.launcher import run_zenoh
from deploy.processes.run import run_inproc
from deploy.tools.benchmarks.common import cpu_share, say
from deploy.tools.proc_memory import FIGURES, MemorySampler


def _c9(steps: int) -> Scenario:
    return apply_overrides(default_scenario("c"), robots=9, steps=steps, seed=1)


def bench_lockstep(out: Path, steps: int, profile: bool) -> dict[str, Any]:
    scenario = _c9(steps)
    inproc = run_inproc(scenario, out / "inproc", progress=False)
    say(f"lockstep in process:  c-9, {steps} steps: {inproc['steps_per_s']} steps/s")
    monitor = MemorySampler()
    try:
        zenoh = run_zenoh(
            dataclasses.replace(scenario, transport="zenoh"),
            out / "zenoh-lockstep",
            progress=False,
            on_start=monitor.watch,
        )
    finally:
        monitor.stop()
    ratio = float(zenoh["steps_per_s"] or 0.0) / float(inproc["steps_per_s"] or 0.0)
    same = zenoh["trajectory_sha256"] == inproc["trajectory_sha256"]
    say(
        f"lockstep over Zenoh:  c-9, {steps} steps, 10 agent processes: {zenoh['steps_per_s']} steps/s "
        f"({ratio:.2f} x in process; same trajectory hash: {same}; lagging ticks {zenoh['lagging_ticks']})"
    )
    costs = _lockstep_costs(zenoh)
    say(
        "  a step in the world, wall us: "
        + ", ".join(f"{name} {us}" for name, us in costs["world_phase_us_per_step"].items())
        + f"; world CPU {costs['world_cpu_us_per_step']} us a step; an agent's tick: CPU "
        f"{costs['agent_cpu_us_per_tick']} us, of it firmware (wall) {costs['agent_firmware_us_per_tick']} us"
    )
    memory = _memory(monitor)
    open_bus = run_zenoh(dataclasses.replace(scenario, transport="zenoh"), out / "zenoh-open", secure=False)
    auth_cost = float(zenoh["steps_per_s"] or 0.0) / float(open_bus["steps_per_s"] or 0.0)
    say(
        f"the same on an open bus (no authentication, no access control): {open_bus['steps_per_s']} steps/s; "
        f"authenticated / open = {auth_cost:.3f} (same trajectory: "
        f"{open_bus['trajectory_sha256'] == zenoh['trajectory_sha256']})"
    )
    result: dict[str, Any] = {
        "scenario": "c-9",
        "steps": steps,
        "zenoh_open_bus_steps_per_s": open_bus["steps_per_s"],
        "zenoh_authenticated_over_open": round(auth_cost, 3),
        "inproc_steps_per_s": inproc["steps_per_s"],
        "zenoh_steps_per_s": zenoh["steps_per_s"],
        "zenoh_over_inproc": round(ratio, 3),
        "same_trajectory_sha256": same,
        "lagging_ticks": zenoh["lagging_ticks"],
        "world_cpu_share": cpu_share(zenoh["loop_cpu_s"], zenoh["wall_s"]),
        "agents_cpu_share": cpu_share(zenoh["agent_cpu_s"], zenoh["wall_s"]),
        **costs,
        "memory": memory,
    }
    if profile:  # a second run: the profilers slow it down
        result |= _profiled(scenario, out)
    return result


def _memory(monitor: MemorySampler) -> dict[str, Any]:
    """The memory of the run ``monitor`` sampled: each agent figure's mean and max MiB, and the world's resident."""
    pids = monitor.pids
    world_mib = monitor.mib(pids[:1])
    memory: dict[str, Any] = {}
    for figure in FIGURES:
        agents_mib = monitor.mib(pids[1:], figure)
        memory[f"agent_{figure}_mib_mean"] = round(sum(agents_mib) / len(agents_mib), 1) if agents_mib else None
        memory[f"agent_{figure}_mib_max"] = round(max(agents_mib), 1) if agents_mib else None
    memory |= {
        "world_rss_mib": round(world_mib[0], 1) if world_mib else None,
        "agents_sampled": len(agents_mib),
    }
    say(
        f"memory per agent process: resident mean {memory['agent_rss_mib_mean']} MiB, max "
        f"{memory['agent_rss_mib_max']} MiB; proportional (shared pages divided) mean {memory['agent_pss_mib_mean']}"
        f" MiB, max {memory['agent_pss_mib_max']} MiB; private mean {memory['agent_private_mib_mean']} MiB "
        f"(world resident {memory['world_rss_mib']} MiB)"
    )
    return memory


def _profiled(scenario: Scenario, out: Path) -> dict[str, Any]:
    """The same Zenoh run with the world and agent 1 under cProfile: its steps/s and each one's top functions."""
    world_prof, agent_prof = out / "world.prof", out / "agent1.prof"
    profiled = run_zenoh(
        dataclasses.replace(scenario, transport="zenoh"),
        out / "zenoh-lockstep-profiled",
        progress=False,
        world_extra=["--profile", str(world_prof)],
        agent_extra={1: ["--profile", str(agent_prof)]},
    )
    result: dict[str, Any] = {"profiled_steps_per_s": profiled["steps_per_s"]}
    for who, path, what in (
        ("world", world_prof, "step loop (main thread)"),
        ("agent1", agent_prof, "its Zenoh thread, which ticks the firmware"),
    ):
        top = result[f"{who}_profile_top"] = _profile_top(path)
        say(f"{who} under cProfile ({profiled['steps_per_s']} steps/s), {what}, by own time:")
        for row in top:
            say(f"  {row['tottime_s']:7.3f} s  {row['calls']:>8} calls  {row['function']}")
    return result


def _lockstep_costs(summary: ZenohSummary) -> dict[str, Any]:
    """Where a lockstep step goes: the world's phases (wall), its CPU, and an agent's CPU and firmware per tick."""
    steps = max(int(summary["steps"]), 1)
    ticks = max(int(summary["agent_ticks"]), 1)
    phases: dict[str, float] = summary.get("phase_s") or {}
    return {
        "world_phase_us_per_step": {name: round(s / steps * 1e6) for name, s in phases.items()},
        "world_cpu_us_per_step": round(float(summary["loop_cpu_s"]) / steps * 1e6),
        "agent_cpu_us_per_tick": round(float(summary["agent_cpu_s"]) / ticks * 1e6),
        "agent_firmware_us_per_tick": round(float(summary.get("agent_firmware_s", 0.0)) / ticks * 1e6),
    }


def _profile_top(path: Path, rows: int = 12) -> list[dict[str, Any]]:
    stats = pstats.Stats(str(path))
    entries: list[tuple[float, int, str]] = []
    raw: dict[Any, Any] = stats.stats  # type: ignore[attr-defined]
    for (filename, line, name), (_cc, calls, tottime, _ct, _callers) in raw.items():
        where = f"{Path(filename).name}:{line}({name})" if line else name
        entries.append((tottime, calls, where))
    entries.sort(reverse=True)
    return [{"function": where, "calls": calls, "tottime_s": round(t, 3)} for t, calls, where in entries[:rows]]
