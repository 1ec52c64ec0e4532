"""``swarmfw bench``: the figures of the Zenoh transport, measured in one run on this machine.

Theory of operation: four measurements, printed as they come and written together to ``DIR/bench.json``:

1. **lockstep, in process**: pattern c with 9 robots, ``--steps`` steps, :func:`deploy.processes.run.run_inproc`;
2. **lockstep over Zenoh**: the same scenario with the world and 10 agent processes (:func:`run_zenoh`); its
   steps/s, the ratio to in process (both from this one bench run), whether the trajectory hash is the same (it
   must be), where a step's wall time goes in the world (``phase_s``: the step driver's phases) and the CPU
   time of a step in the world and of a tick in an agent (firmware and the rest); every launched run is on an
   authenticated bus with access control, so the same run follows on an open bus, and their ratio is the cost
   of the security;
3. **memory** of every agent process during run 2, sampled while it runs: resident (``VmRSS`` of
   ``/proc/PID/status``: every page it maps, the shared libraries' too), and every few seconds from
   ``/proc/PID/smaps_rollup`` (costly to read: the kernel walks the process's page tables) proportional (``Pss``:
   each shared page divided among the processes mapping it, what an agent really adds when many run) and private
   (``Private_*``: what would be freed if it exited); each as mean and max MiB, and the world's resident memory;
   while it runs): mean and max MiB, and the world's;
4. **real-time capacity**: real-time runs of pattern c with more and more agent processes (robots beyond the
   labels stay Free and keep talking), stopping at the first level that does not hold 10 Hz with under 1 % late
   ticks (agents' and world's), unless ``--all-levels``. Each level reports the late shares (and the world's first
   late steps), the radio frames the proxy sent per second and the batches they went in, the CPU share of the
   world and of all agents together (2.0 = both cores busy), an agent's CPU per tick (firmware and the rest), and
   the share of robot pairs within radio range at the start: what limits it. The ramp runs twice: from the start
   cluster (every robot hears every other) and on the spread layout (``start = "spread"``, robots at 0.25 per
   square metre, a handful within each one's range);
5. **scale, in process**: the cost of one robot-step (one robot's firmware tick and its share of the world's step)
   with 10, 100, 300 and 1,000 robots, from the cluster and on the spread layout, over a few steps each (fewer the
   larger the swarm: the cluster's cost grows with the square of its size), without trace files.

``--profile`` adds a second Zenoh lockstep run with the world and agent 1 under cProfile and prints the top
functions of each (the world's step loop: time spent waiting at the barrier shows as lock ``acquire``; the agent's
Zenoh thread, which runs its firmware). A benchmark prints figures; nothing here asserts on time.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pstats
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from agent.native import running_compiled
from base.errors import SwarmfwError
from deploy.config.scenario import Scenario, apply_overrides, default_scenario
from deploy.experiment.summary import ZenohSummary
from deploy.processes.launcher import run_zenoh
from deploy.processes.run import run_inproc
from worldsim.world import World

REALTIME_LEVELS = (10, 25, 50, 75, 100, 150, 200)
SPREAD_REALTIME_LEVELS = (50, 100, 150, 200, 250, 300)
QUICK_LEVELS = (10, 25)
SCALE_ROBOTS = (10, 100, 300, 1000)
SCALE_ROBOT_STEPS = {"spread": 30_000, "cluster": 3_000_000}  # per level: robots x steps, or robots^2 x steps
LATE_LIMIT = 0.01
MIB = 1024 * 1024


ROLLUP_FIELDS = {"Pss:": "pss", "Private_Clean:": "private", "Private_Dirty:": "private"}
"""The lines of ``/proc/PID/smaps_rollup`` sampled, and the figure each adds to."""
ROLLUP_EVERY = 20
"""``smaps_rollup`` is read every this many samples (at 200 agents, reading it 4 times a second took a core)."""


class ProcessMonitor:
    """Samples the memory of a set of pids from /proc until stopped and keeps each one's largest of each figure."""

    def __init__(self, period_s: float = 0.25) -> None:
        self._period_s = period_s
        self._pids: list[int] = []
        self.max_bytes: dict[str, dict[int, int]] = {"rss": {}, "pss": {}, "private": {}}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="bench-monitor", daemon=True)

    @property
    def pids(self) -> list[int]:
        return list(self._pids)

    def watch(self, pids: Sequence[int]) -> None:
        """Start sampling ``pids`` (the world first, then the agents)."""
        self._pids = list(pids)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()

    def _loop(self) -> None:
        samples = 0
        while not self._stop.wait(self._period_s):
            samples += 1
            for pid in self._pids:
                self._sample(pid, rollup=samples % ROLLUP_EVERY == 1)

    def _sample(self, pid: int, rollup: bool) -> None:
        sample: dict[str, int] = {}
        try:
            for line in Path(f"/proc/{pid}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    sample["rss"] = int(line.split()[1]) * 1024
            if rollup:
                for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
                    name, _, rest = line.partition(" ")
                    if name in ROLLUP_FIELDS:
                        figure = ROLLUP_FIELDS[name]
                        sample[figure] = sample.get(figure, 0) + int(rest.split()[0]) * 1024
        except OSError:
            return
        for figure, value in sample.items():
            largest = self.max_bytes[figure]
            largest[pid] = max(value, largest.get(pid, 0))

    def mib(self, pids: Sequence[int], figure: str = "rss") -> list[float]:
        """The largest ``figure`` (rss, pss, private) of each of ``pids`` that was sampled, in MiB."""
        largest = self.max_bytes[figure]
        return [largest[pid] / MIB for pid in pids if pid in largest]


def _share(cpu_s: Any, wall_s: Any) -> float:
    """CPU seconds per wall-clock second of the step loop (1.0 = one core busy)."""
    return round(float(cpu_s) / float(wall_s), 2) if float(wall_s) > 0 else 0.0


def _c9(steps: int) -> Scenario:
    return apply_overrides(default_scenario("c"), robots=9, steps=steps, seed=1)


def _say(text: str) -> None:
    print(text, flush=True)


def bench_lockstep(out: Path, steps: int, profile: bool) -> dict[str, Any]:
    scenario = _c9(steps)
    inproc = run_inproc(scenario, out / "inproc", progress=False)
    _say(f"lockstep in process:  c-9, {steps} steps: {inproc['steps_per_s']} steps/s")
    monitor = ProcessMonitor()
    try:
        zenoh = run_zenoh(
            dataclasses.replace(scenario, transport="zenoh"),
            out / "zenoh-lockstep",
            progress=False,
            on_start=monitor.watch,
        )
    finally:
        monitor.stop()
    pids = monitor.pids
    world_mib = monitor.mib(pids[:1])
    ratio = float(zenoh["steps_per_s"] or 0.0) / float(inproc["steps_per_s"] or 0.0)
    same = zenoh["trajectory_sha256"] == inproc["trajectory_sha256"]
    _say(
        f"lockstep over Zenoh:  c-9, {steps} steps, 10 agent processes: {zenoh['steps_per_s']} steps/s "
        f"({ratio:.2f} x in process; same trajectory hash: {same}; lagging ticks {zenoh['lagging_ticks']})"
    )
    costs = _lockstep_costs(zenoh)
    _say(
        "  a step in the world, wall us: "
        + ", ".join(f"{name} {us}" for name, us in costs["world_phase_us_per_step"].items())
        + f"; world CPU {costs['world_cpu_us_per_step']} us a step; an agent's tick: CPU "
        f"{costs['agent_cpu_us_per_tick']} us, of it firmware (wall) {costs['agent_firmware_us_per_tick']} us"
    )
    memory: dict[str, Any] = {}
    for figure in ("rss", "pss", "private"):
        agents_mib = monitor.mib(pids[1:], figure)
        memory[f"agent_{figure}_mib_mean"] = round(sum(agents_mib) / len(agents_mib), 1) if agents_mib else None
        memory[f"agent_{figure}_mib_max"] = round(max(agents_mib), 1) if agents_mib else None
    memory |= {
        "world_rss_mib": round(world_mib[0], 1) if world_mib else None,
        "agents_sampled": len(agents_mib),
    }
    _say(
        f"memory per agent process: resident mean {memory['agent_rss_mib_mean']} MiB, max "
        f"{memory['agent_rss_mib_max']} MiB; proportional (shared pages divided) mean {memory['agent_pss_mib_mean']}"
        f" MiB, max {memory['agent_pss_mib_max']} MiB; private mean {memory['agent_private_mib_mean']} MiB "
        f"(world resident {memory['world_rss_mib']} MiB)"
    )
    open_bus = run_zenoh(dataclasses.replace(scenario, transport="zenoh"), out / "zenoh-open", secure=False)
    auth_cost = float(zenoh["steps_per_s"] or 0.0) / float(open_bus["steps_per_s"] or 0.0)
    _say(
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
        "world_cpu_share": _share(zenoh["loop_cpu_s"], zenoh["wall_s"]),
        "agents_cpu_share": _share(zenoh["agent_cpu_s"], zenoh["wall_s"]),
        **costs,
        "memory": memory,
    }
    if profile:  # a second run: the profilers slow it down
        world_prof, agent_prof = out / "world.prof", out / "agent1.prof"
        profiled = run_zenoh(
            dataclasses.replace(scenario, transport="zenoh"),
            out / "zenoh-lockstep-profiled",
            progress=False,
            world_extra=["--profile", str(world_prof)],
            agent_extra={1: ["--profile", str(agent_prof)]},
        )
        result["profiled_steps_per_s"] = profiled["steps_per_s"]
        for who, path, what in (
            ("world", world_prof, "step loop (main thread)"),
            ("agent1", agent_prof, "its Zenoh thread, which ticks the firmware"),
        ):
            top = result[f"{who}_profile_top"] = _profile_top(path)
            _say(f"{who} under cProfile ({profiled['steps_per_s']} steps/s), {what}, by own time:")
            for row in top:
                _say(f"  {row['tottime_s']:7.3f} s  {row['calls']:>8} calls  {row['function']}")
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


def with_start(scenario: Scenario, start: str) -> Scenario:
    """The scenario with the world's start layout ``start`` ("cluster" or "spread")."""
    return dataclasses.replace(scenario, world=dataclasses.replace(scenario.world, start=start))


def scale_steps(start: str, robots: int, quick: bool) -> int:
    """Steps of one scale level: a fixed budget of robot-steps (spread) or robot-pair-steps (cluster)."""
    work = robots if start == "spread" else robots * robots
    return min(1000 if quick else 3000, max(3, SCALE_ROBOT_STEPS[start] // (work * (3 if quick else 1))))


def bench_scale(quick: bool) -> dict[str, Any]:
    """In process, pattern c: the wall time of one robot-step at every size, on both start layouts."""
    levels = []
    for start in ("spread", "cluster"):
        for robots in SCALE_ROBOTS:
            steps = scale_steps(start, robots, quick)
            scenario = with_start(apply_overrides(default_scenario("c"), robots=robots, steps=steps, seed=1), start)
            summary = run_inproc(scenario, None, progress=False)
            wall_s = float(summary["wall_s"])
            frames = summary["radio"]["delivered"]
            level: dict[str, Any] = {
                "start": start,
                "robots": robots,
                "steps": steps,
                "steps_per_s": summary["steps_per_s"],
                "us_per_robot_step": round(wall_s / (steps * robots) * 1e6, 1),
                "frames_heard_per_robot_step": round(int(frames) / (steps * robots), 1),
            }
            levels.append(level)
            _say(
                f"scale, in process, {start:>7}, {robots:>4} robots, {steps:>4} steps: {level['steps_per_s']} steps/s, "
                f"{level['us_per_robot_step']} us a robot-step ({level['frames_heard_per_robot_step']} frames heard)"
            )
    per = {(level["start"], level["robots"]): level["us_per_robot_step"] for level in levels}
    growth = {
        start: round(per[(start, SCALE_ROBOTS[-1])] / per[(start, SCALE_ROBOTS[0])], 2)
        for start in ("spread", "cluster")
    }
    _say(
        f"scale: a robot-step at {SCALE_ROBOTS[-1]} robots costs {growth['spread']} x that at {SCALE_ROBOTS[0]} "
        f"(spread), {growth['cluster']} x (cluster)"
    )
    return {"levels": levels, "cost_growth_largest_over_smallest": growth}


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
    monitor = ProcessMonitor()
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
        world_cpu_share=_share(summary["loop_cpu_s"], wall_s),
        agents_cpu_share=_share(summary["agent_cpu_s"], wall_s),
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
        _say(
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


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="swarmfw bench", description="Benchmark the in-process and Zenoh modes.")
    parser.add_argument("--out", type=Path, default=Path("out/bench"), help="output directory (default: out/bench)")
    parser.add_argument("--steps", type=int, help="lockstep steps (default 3000; --quick: 500)")
    parser.add_argument("--realtime-steps", type=int, help="steps of each real-time level (default 300; --quick 50)")
    parser.add_argument("--levels", help="comma-separated agent counts for the real-time ramp")
    parser.add_argument("--quick", action="store_true", help="short runs and two real-time levels")
    parser.add_argument("--profile", action="store_true", help="profile the Zenoh lockstep world and agent 1")
    parser.add_argument("--radio-flush-ms", type=float, help="real time: the world's --radio-flush-ms (default 5)")
    parser.add_argument(
        "--radio-by-age", action="store_true", help="real time: the world's --radio-by-age (frames not timed to ticks)"
    )
    parser.add_argument("--all-levels", action="store_true", help="run every real-time level, even after one fails")
    parser.add_argument("--skip-lockstep", action="store_true", help="no lockstep runs (c-9 in process, over Zenoh)")
    parser.add_argument("--skip-realtime", action="store_true", help="no real-time ramps")
    parser.add_argument("--skip-scale", action="store_true", help="no scale section (in process, 10 to 1000 robots)")
    return parser


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    steps: int = args.steps or (500 if args.quick else 3000)
    rt_steps: int = args.realtime_steps or (50 if args.quick else 300)
    if args.levels:
        try:
            levels = spread_levels = tuple(int(part) for part in args.levels.split(","))
        except ValueError:
            raise SwarmfwError(f"--levels {args.levels!r}: expected comma-separated integers") from None
    else:
        levels = QUICK_LEVELS if args.quick else REALTIME_LEVELS
        spread_levels = QUICK_LEVELS if args.quick else SPREAD_REALTIME_LEVELS
    if steps < 1 or rt_steps < 1 or any(n < 2 for n in levels):
        raise SwarmfwError("--steps and --realtime-steps must be positive, --levels at least 2 agents each")
    if args.radio_flush_ms is not None and not 0.0 <= args.radio_flush_ms <= 1000.0:
        raise SwarmfwError(f"--radio-flush-ms {args.radio_flush_ms:g}: expected 0 to 1000 ms")
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    started = time.monotonic()
    firmware = "compiled (mypyc)" if running_compiled() else "pure Python"
    _say(
        f"machine: {os.cpu_count()} cores, Python {sys.version.split()[0]}, load average {os.getloadavg()[0]:.2f}; "
        f"firmware {firmware}"
    )
    result: dict[str, Any] = {
        "firmware": firmware,
        "machine": {
            "cpus": os.cpu_count(),
            "python": sys.version.split()[0],
            "platform": sys.platform,
            "load_average_at_start": list(os.getloadavg()),
        },
    }
    if not args.skip_lockstep:
        result["lockstep"] = bench_lockstep(out, steps, args.profile)
        result["memory"] = result["lockstep"].pop("memory")
    if not args.skip_realtime:
        for key, start, ramp in (("realtime", "cluster", levels), ("realtime_spread", "spread", spread_levels)):
            result[key] = bench_realtime(
                out,
                ramp,
                rt_steps,
                flush_ms=args.radio_flush_ms,
                all_levels=args.all_levels,
                start=start,
                radio_by_age=args.radio_by_age,
            )
    if not args.skip_scale:
        result["scale"] = bench_scale(args.quick)
    result["bench_wall_s"] = round(time.monotonic() - started, 1)
    result["machine"]["load_average_at_end"] = list(os.getloadavg())
    path = out / "bench.json"
    path.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    for key in ("realtime", "realtime_spread"):
        if key in result:
            realtime = result[key]
            _say(
                f"real-time capacity ({realtime['start']} start): {realtime['limit_agents']} agent processes at 10 Hz "
                "with < 1 % late ticks"
                + (
                    f" (at {realtime['first_failing_level']}: {realtime['limited_by']})"
                    if realtime["limited_by"]
                    else ""
                )
            )
    _say(f"written {path}")
    return 0
