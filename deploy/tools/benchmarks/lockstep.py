"""The lockstep benchmarks: c-9 in process and over Zenoh, beside the two ceilings measured in the same run.

:func:`bench_lockstep` runs ``repeats`` rounds. Each round measures, one after the other on the same machine:

- **in process**: pattern c, 9 robots (:func:`deploy.processes.run.run_inproc`);
- **authenticated**: the same over Zenoh, the world and 10 agent processes on a bus with per-process credentials
  and access control (:func:`deploy.processes.launcher.run_zenoh`, its default);
- **open bus**: the same without authentication or access control;
- **null firmware**: the authenticated run's processes and envelopes with every agent running
  :mod:`deploy.tools.benchmarks.null_firmware`, which answers each step at once: swarmfw's transport's ceiling;
- **bare Zenoh**: :mod:`deploy.tools.benchmarks.zenoh_barrier`, a ping-pong barrier of as many Python processes
  with no swarmfw in it: Zenoh's own ceiling.

The Zenoh runs go in that order in even rounds and in the reverse order in odd ones, so that no variant always
follows the same one (the machine's load drifts). Each figure is printed as the median of its rounds with the
spread (min-max), and every c-9 figure over Zenoh also as a share of each ceiling (ratios of medians). No sampler
runs during these rounds: the **memory** of every agent process (:class:`deploy.tools.proc_memory.MemorySampler`:
resident, proportional and private, each as mean and max MiB, and the world's resident memory) is sampled in one
more authenticated run of its own, whose steps/s is printed but kept out of the comparison. Every c-9 run must have
the in-process trajectory hash. For the authenticated run with the median steps/s the bench prints where a step's
wall time goes in the world (``phase_s``: the step driver's phases) and the CPU time of a step in the world and of a
tick in an agent (firmware and the rest). ``profile`` adds one more run with the world and agent 1 under cProfile
and prints the top functions of each (the world's step loop: time spent waiting at the barrier shows as lock
``acquire``; the agent's Zenoh thread, which runs its firmware).
"""

from __future__ import annotations

import dataclasses
import pstats
from pathlib import Path
from typing import Any

from deploy.config.scenario import Scenario, agent_ids, apply_overrides, default_scenario
from deploy.experiment.summary import ZenohSummary
from deploy.processes.launcher import run_zenoh
from deploy.processes.run import run_inproc
from deploy.tools.benchmarks.common import alternated, cpu_share, median_spread, ratio, say, spread_text
from deploy.tools.benchmarks.null_firmware import ENTRY as NULL_ENTRY
from deploy.tools.benchmarks.zenoh_barrier import bench_zenoh_barrier
from deploy.tools.proc_memory import FIGURES, MemorySampler

ZENOH_VARIANTS = ("authenticated", "open_bus", "null_firmware", "bare_zenoh")
"""The runs of a round after the one in process, in the order of even rounds (odd rounds: reversed)."""
CEILINGS = ("null_firmware", "bare_zenoh")
"""The variants that measure a ceiling; the c-9 figures over Zenoh are also printed as shares of each."""
LABELS = {
    "inproc": "in process",
    "authenticated": "over Zenoh, authenticated",
    "open_bus": "over Zenoh, open bus",
    "null_firmware": "ceiling: null firmware over Zenoh",
    "bare_zenoh": "ceiling: bare Zenoh barrier",
}
CEILING_NAMES = {"null_firmware": "the null firmware", "bare_zenoh": "bare Zenoh"}


def _c9(steps: int) -> Scenario:
    return apply_overrides(default_scenario("c"), robots=9, steps=steps, seed=1)


def round_order(round_index: int) -> tuple[str, ...]:
    """The Zenoh runs of round ``round_index`` (from 0), alternated (:func:`alternated`)."""
    return alternated(ZENOH_VARIANTS, round_index)


def bench_lockstep(out: Path, steps: int, profile: bool, repeats: int = 3) -> dict[str, Any]:
    scenario = _c9(steps)
    over_zenoh = dataclasses.replace(scenario, transport="zenoh")
    null = dataclasses.replace(over_zenoh, firmware_entry=NULL_ENTRY, firmware_path=None, firmware_params={})
    runs: dict[str, list[float]] = {name: [] for name in ("inproc", *ZENOH_VARIANTS)}
    summaries: list[ZenohSummary] = []  # the authenticated runs, for the costs of the median one
    hashes: set[str] = set()  # of the c-9 runs over Zenoh
    references: set[str] = set()  # of the runs in process
    barrier_clean = True
    say(f"lockstep c-9, {steps} steps, {repeats} round(s), Zenoh runs alternated (steps/s of each run):")
    for index in range(repeats):
        inproc = run_inproc(scenario, out / "inproc", progress=False)
        runs["inproc"].append(float(inproc["steps_per_s"] or 0.0))
        references.add(str(inproc["trajectory_sha256"]))
        for variant in round_order(index):
            if variant == "bare_zenoh":
                bare = bench_zenoh_barrier(len(agent_ids(scenario)), steps)
                barrier_clean = barrier_clean and bool(bare["agents_exited_cleanly"])
                runs[variant].append(float(bare["steps_per_s"] or 0.0))
                continue
            if variant == "null_firmware":
                summary = run_zenoh(null, out / "zenoh-null-firmware", progress=False)
            else:
                secure = variant == "authenticated"
                summary = run_zenoh(over_zenoh, out / ("zenoh-lockstep" if secure else "zenoh-open"), secure=secure)
                hashes.add(str(summary["trajectory_sha256"]))
                if secure:
                    summaries.append(summary)
            runs[variant].append(float(summary["steps_per_s"] or 0.0))
        say(
            f"  round {index + 1}: in process {runs['inproc'][-1]}; "
            + ", ".join(f"{name} {runs[name][-1]}" for name in round_order(index))
        )
    stats = {name: median_spread(values) for name, values in runs.items()}
    medians = {name: float(value["median"]) for name, value in stats.items()}
    same = len(references) == 1 and hashes == references
    shares = {
        ceiling: {name: ratio(medians[name], medians[ceiling]) for name in ("authenticated", "open_bus")}
        for ceiling in CEILINGS
    }
    shares["bare_zenoh"]["null_firmware"] = ratio(medians["null_firmware"], medians["bare_zenoh"])  # swarmfw's share
    _say_medians(stats, medians, shares)
    say(
        f"  same trajectory hash as in process, every c-9 run over Zenoh: {same}; bare barrier agents exited "
        f"cleanly: {barrier_clean}"
    )
    typical = _median_run(summaries)
    costs = _lockstep_costs(typical)
    say(
        "  a step in the world (the authenticated run with the median steps/s), wall us: "
        + ", ".join(f"{name} {us}" for name, us in costs["world_phase_us_per_step"].items())
        + f"; world CPU {costs['world_cpu_us_per_step']} us a step; an agent's tick: CPU "
        f"{costs['agent_cpu_us_per_tick']} us, of it firmware (wall) {costs['agent_firmware_us_per_tick']} us"
    )
    memory = _sampled(over_zenoh, out, medians)
    result: dict[str, Any] = {
        "scenario": "c-9",
        "steps": steps,
        "repeats": repeats,
        "runs_steps_per_s": runs,
        "steps_per_s": stats,
        "inproc_steps_per_s": medians["inproc"],
        "zenoh_steps_per_s": medians["authenticated"],
        "zenoh_open_bus_steps_per_s": medians["open_bus"],
        "null_firmware_steps_per_s": medians["null_firmware"],
        "bare_zenoh_steps_per_s": medians["bare_zenoh"],
        "zenoh_over_inproc": ratio(medians["authenticated"], medians["inproc"]),
        "zenoh_authenticated_over_open": ratio(medians["authenticated"], medians["open_bus"]),
        "over_null_firmware": shares["null_firmware"],
        "over_bare_zenoh": shares["bare_zenoh"],
        "same_trajectory_sha256": same,
        "bare_barrier_exited_cleanly": barrier_clean,
        "lagging_ticks": sum(int(summary["lagging_ticks"]) for summary in summaries),
        "world_cpu_share": cpu_share(typical["loop_cpu_s"], typical["wall_s"]),
        "agents_cpu_share": cpu_share(typical["agent_cpu_s"], typical["wall_s"]),
        **costs,
        "memory": memory,
    }
    if profile:  # one more run: the profilers slow it down
        result |= _profiled(scenario, out, medians)
    return result


def _say_medians(
    stats: dict[str, dict[str, float | int]], medians: dict[str, float], shares: dict[str, dict[str, float | None]]
) -> None:
    """The medians (min-max) of every variant, each c-9 figure over Zenoh as shares of the two ceilings."""
    say("  medians (min-max), steps/s:")
    for name, label in LABELS.items():
        line = f"    {label}: {spread_text(stats[name])}"
        if name in ("authenticated", "open_bus"):
            of_ceilings = {ceiling: shares[ceiling][name] for ceiling in CEILINGS}
            line += f" = {ratio(medians[name], medians['inproc'])} x in process, " + _shares_text(of_ceilings)
        elif name == "null_firmware":
            line += f" = {shares['bare_zenoh'][name]} x bare Zenoh"
        say(line)
    say(f"  authenticated / open bus = {ratio(medians['authenticated'], medians['open_bus'])} (ratio of medians)")


def _median_run(summaries: list[ZenohSummary]) -> ZenohSummary:
    """The run whose steps/s is the median (of an even number, the lower middle one)."""
    ordered = sorted(summaries, key=lambda summary: float(summary["steps_per_s"] or 0.0))
    return ordered[(len(ordered) - 1) // 2]


def ceiling_shares(steps_per_s: float, medians: dict[str, float]) -> dict[str, float | None]:
    """``steps_per_s`` as a share of each ceiling's median."""
    return {ceiling: ratio(steps_per_s, medians[ceiling]) for ceiling in CEILINGS}


def _shares_text(shares: dict[str, float | None]) -> str:
    return ", ".join(f"{share} x {CEILING_NAMES[ceiling]}" for ceiling, share in shares.items())


def _sampled(scenario: Scenario, out: Path, medians: dict[str, float]) -> dict[str, Any]:
    """One more authenticated run with the memory sampler running: the memory, and that run's steps/s."""
    monitor = MemorySampler()
    try:
        sampled = run_zenoh(scenario, out / "zenoh-memory", progress=False, on_start=monitor.watch)
    finally:
        monitor.stop()
    steps_per_s = float(sampled["steps_per_s"] or 0.0)
    shares = ceiling_shares(steps_per_s, medians)
    say(
        f"  the memory, sampled in a run of its own (authenticated, sampler running): {steps_per_s} steps/s = "
        + _shares_text(shares)
    )
    return _memory(monitor) | {"sampled_run_steps_per_s": steps_per_s, "sampled_run_over_ceilings": shares}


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


def _profiled(scenario: Scenario, out: Path, medians: dict[str, float]) -> dict[str, Any]:
    """The same Zenoh run with the world and agent 1 under cProfile: its steps/s and each one's top functions."""
    world_prof, agent_prof = out / "world.prof", out / "agent1.prof"
    profiled = run_zenoh(
        dataclasses.replace(scenario, transport="zenoh"),
        out / "zenoh-lockstep-profiled",
        progress=False,
        world_extra=["--profile", str(world_prof)],
        agent_extra={1: ["--profile", str(agent_prof)]},
    )
    steps_per_s = float(profiled["steps_per_s"] or 0.0)
    shares = ceiling_shares(steps_per_s, medians)
    say(f"  under cProfile (world and agent 1): {steps_per_s} steps/s = " + _shares_text(shares))
    result: dict[str, Any] = {"profiled_steps_per_s": steps_per_s, "profiled_over_ceilings": shares}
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
