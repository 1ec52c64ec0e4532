"""The real-time capacity benchmark: how many agent processes the world holds at 10 Hz on this machine.

:func:`bench_realtime` runs real-time runs of pattern c with more and more agent processes (robots beyond the
labels stay Free and keep talking), stopping at the first level that does not hold 10 Hz with under 1 % late
ticks (agents' and world's), unless ``all_levels``. Each level (:func:`bench_realtime_level`) reports the late
shares (and the world's first late steps), the radio frames the proxy sent per second and the batches they went
in, the CPU share of the world and of all agents together (2.0 = both cores busy), an agent's CPU per tick
(firmware and the rest), the agents' largest memory, and the share of robot pairs within radio range at the start
(:func:`hearing_fraction`): what limits it. ``swarmfw bench`` runs the ramp twice: from the start cluster (every
robot hears every other) and on the spread layout (``start = "spread"``, robots at 0.25 per square metre, a
handful within each one's range).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from base.errors import SwarmfwError
from deploy.config.scenario import Scenario, apply_overrides, default_scenario
from deploy.processes.launcher import run_zenoh
from deploy.tools.benchmarks.common import cpu_share, say, with_start
from deploy.tools.proc_memory import MemorySampler
from worldsim.world import World

REALTIME_LEVELS = (10, 25, 50, 75, 100, 150, 200, 250)  # the aim is 200; 250 shows how far past it
SPREAD_REALTIME_LEVELS = (50, 100, 150, 200, 250, 300, 350, 400)
QUICK_LEVELS = (10, 25)
LATE_LIMIT = 0.01


def hearing_fraction(scenario: Scenario) -> float:
    """The share of ordered pairs of agents within radio range of each other at the start of ``scenario``."""
    world = World(scenario.world, scenario.robots, scenario.seed)
    range2 = scenario.world.radio.range_cm**2
    points = [world.pose(agent_id)[:2] for agent_id in world.ids]
    heard = sum(
        1
        for i, (xi, yi) in enumerate(points)
        for j, (xj, yj) in enumerate(points)
        if i != j and (xi - xj) ** 2 + (yi - yj) ** 2 <= range2
    )
    pairs = len(points) * (len(points) - 1)
    return heard / pairs if pairs else 0.0


def bench_realtime_level(
    out: Path,
    agents: int,
    steps: int,
    flush_ms: float | None = None,
    start: str = "cluster",
    *,
    radio_by_age: bool = False,
) -> dict[str, Any]:
    robots = agents - 1
    scenario = apply_overrides(default_scenario("c"), robots=robots, steps=steps, seed=1, transport="zenoh")
    scenario = with_start(scenario, start)
    monitor = MemorySampler()
    level: dict[str, Any] = {"agents": agents, "steps": steps, "hearing_fraction": round(hearing_fraction(scenario), 3)}
    try:
        summary = run_zenoh(
            scenario,
            out / f"realtime-{start}-{agents}",
            progress=False,
            clock="realtime",
            on_start=monitor.watch,
            world_extra=[
                *([] if flush_ms is None else ["--radio-flush-ms", f"{flush_ms:g}"]),
                *(["--radio-by-age"] if radio_by_age else []),
            ],
        )
    except SwarmfwError as err:
        level.update(ok=False, why=f"run failed: {err}")
        return level
    finally:
        monitor.stop()
    pids = monitor.pids
    wall_s = float(summary["wall_s"]) or 1.0
    world_late = int(summary["late_ticks"]) / int(summary["steps"])
    agent_late = float(summary["agent_late_fraction"])
    frames, batches = int(summary["radio_rx_sent"]), int(summary.get("radio_rx_batches", 0))
    readings = int(summary.get("radio_rx_by_tick", 0))  # sensor envelopes with the frames since the last
    ticks = max(int(summary["agent_ticks"]), 1)
    level.update(
        agent_ticks=summary["agent_ticks"],
        agent_late_fraction=round(agent_late, 4),
        world_late_fraction=round(world_late, 4),
        world_late_steps=summary.get("late_steps", [])[:10],
        agents_lost=summary["agents_lost"],
        radio_rx_per_s=round(frames / wall_s),
        radio_rx_batches_per_s=round(batches / wall_s),
        frames_per_batch=round(frames / (batches + readings), 1) if batches + readings else None,
        radio_rx_batches_per_tick=round(batches / ticks, 2),
        radio_rx_by_tick=readings,
        readings_by_tick_per_tick=round(readings / ticks, 2),
        radio_rx_late=summary.get("radio_rx_late", 0),
        radio_rx_wait_max_ms=summary.get("radio_rx_wait_max_ms"),
        world_cpu_share=cpu_share(summary["loop_cpu_s"], wall_s),
        agents_cpu_share=cpu_share(summary["agent_cpu_s"], wall_s),
        agent_cpu_us_per_tick=round(float(summary["agent_cpu_s"]) / ticks * 1e6),
        agent_firmware_us_per_tick=round(float(summary.get("agent_firmware_s", 0.0)) / ticks * 1e6),
        agent_rss_mib_max=round(max(monitor.mib(pids[1:]), default=0.0), 1),
        agent_pss_mib_max=round(max(monitor.mib(pids[1:], "pss"), default=0.0), 1),
    )
    problems = []
    if agent_late >= LATE_LIMIT:
        problems.append(f"agents {agent_late:.1%} late ticks")
    if world_late >= LATE_LIMIT:
        problems.append(f"world {world_late:.1%} late steps")
    if summary["agents_lost"]:
        problems.append(f"{summary['agents_lost']} agents lost")
    level["ok"] = not problems
    level["why"] = "; ".join(problems) if problems else "holds 10 Hz"
    return level


def bench_realtime(
    out: Path,
    levels: Sequence[int],
    steps: int,
    *,
    flush_ms: float | None = None,
    all_levels: bool = False,
    start: str = "cluster",
    radio_by_age: bool = False,
) -> dict[str, Any]:
    results = []
    limit = 0
    for agents in levels:
        level = bench_realtime_level(out, agents, steps, flush_ms, start, radio_by_age=radio_by_age)
        results.append(level)
        say(
            f"real time, {start}, {agents:>3} agent processes: {'ok  ' if level['ok'] else 'FAIL'} {level['why']}"
            + (
                f" (agents late {level['agent_late_fraction']:.2%}, world late {level['world_late_fraction']:.2%}, "
                f"radio rx {level['radio_rx_per_s']}/s in {level['radio_rx_batches_per_s']} batches/s "
                f"(an agent tick: {level['readings_by_tick_per_tick']} sensor envelopes with frames, "
                f"{level['radio_rx_batches_per_tick']} radio rx batches; {level['radio_rx_late']} sends late), "
                f"CPU world {level['world_cpu_share']} agents {level['agents_cpu_share']}, agent tick "
                f"{level['agent_cpu_us_per_tick']} us CPU / {level['agent_firmware_us_per_tick']} us firmware, "
                f"{level['hearing_fraction']:.0%} of pairs in range)"
                if "agent_ticks" in level
                else ""
            )
        )
        if not level["ok"] and not all_levels:
            break
    for level in results:  # the largest level that holds, with every smaller one
        if not level["ok"]:
            break
        limit = level["agents"]
    failing = next((level for level in results if not level["ok"]), None)
    return {
        "start": start,
        "levels": results,
        "limit_agents": limit,
        "levels_holding": [level["agents"] for level in results if level["ok"]],
        "first_failing_level": None if failing is None else failing["agents"],
        "limited_by": None if failing is None else failing["why"],
        "radio_flush_ms": flush_ms,
        "radio_by_age": radio_by_age,
    }
