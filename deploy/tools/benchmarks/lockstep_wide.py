"""Lockstep over Zenoh with many agent processes (100 by default), beside its two ceilings at that width.

The c-9 figures of :mod:`deploy.tools.benchmarks.lockstep` are ten agent processes. With a hundred, what a step costs
is mostly what a hundred processes cost the machine: each agent's answer wakes a process whose pages and caches the
ninety-nine others have just pushed out. So this section measures the same three things at the same width, in turn,
``repeats`` rounds alternated as the c-9 ones are:

- **firmware**: pattern c with ``agents - 1`` robots on the spread layout (robots beyond the 9 labels stay Free and
  keep talking; each hears the few within range), authenticated bus, the world and every robot and the station its
  own process (:func:`deploy.processes.launcher.run_zenoh`);
- **null firmware**: the same processes and envelopes, every agent answering at once
  (:mod:`deploy.tools.benchmarks.null_firmware`): swarmfw's transport at this width;
- **bare Zenoh**: :mod:`deploy.tools.benchmarks.zenoh_barrier` with as many Python processes: Zenoh's own.

Each figure is the median of its rounds with its spread (min-max), the firmware's also as a share of each ceiling
(ratios of medians). Every firmware run must have the trajectory hash of the same scenario run in process (run once
here, not timed against the others). The seconds from the call to :func:`run_zenoh` until the world saw every agent
alive and could step (its ``first_step_monotonic_s``: the machine's monotonic clock, which the launcher reads too)
are printed as the median of the firmware runs: agents are forked by the zygote (:mod:`deploy.processes.zygote`).

A run that fails (a machine that cannot hold this many processes ends a run with one line: bus lost, a stalled
world) is printed and recorded under ``failed`` with its reason, and the rounds go on: the figures are those of the
runs that completed, and a variant none of whose runs completed has none (nor its ratios), so the rest of
``swarmfw bench`` still runs and writes what it measured.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

from base.errors import SwarmfwError
from deploy.config.scenario import Scenario, apply_overrides, default_scenario
from deploy.processes.launcher import run_zenoh
from deploy.processes.run import run_inproc
from deploy.tools.benchmarks.common import alternated, median_spread, ratio, say, spread_text, with_start
from deploy.tools.benchmarks.null_firmware import ENTRY as NULL_ENTRY
from deploy.tools.benchmarks.zenoh_barrier import bench_zenoh_barrier

AGENTS = 100
"""Agent processes of the section (the station and ``AGENTS - 1`` robots)."""
STEPS = 600
"""Steps of each run."""
VARIANTS = ("firmware", "null_firmware", "bare_zenoh")
"""The runs of a round, in the order of even rounds (odd rounds: reversed)."""
CEILINGS = ("null_firmware", "bare_zenoh")
LABELS = {
    "firmware": "c over Zenoh, authenticated",
    "null_firmware": "ceiling: null firmware over Zenoh",
    "bare_zenoh": "ceiling: bare Zenoh barrier",
}


def wide_scenario(agents: int, steps: int) -> Scenario:
    """Pattern c with ``agents - 1`` robots spread, seed 1, over Zenoh in lockstep."""
    scenario = apply_overrides(default_scenario("c"), robots=agents - 1, steps=steps, seed=1, transport="zenoh")
    return dataclasses.replace(with_start(scenario, "spread"), clock="lockstep")


def bench_lockstep_wide(out: Path, agents: int = AGENTS, steps: int = STEPS, repeats: int = 3) -> dict[str, Any]:
    """``repeats`` rounds of the three runs at ``agents`` processes; the figures (module docstring)."""
    scenario = wide_scenario(agents, steps)
    null = dataclasses.replace(scenario, firmware_entry=NULL_ENTRY, firmware_path=None, firmware_params={})
    reference = str(
        run_inproc(dataclasses.replace(scenario, transport="inproc"), out / "inproc", False)["trajectory_sha256"]
    )
    runs: dict[str, list[float]] = {name: [] for name in VARIANTS}
    failed: list[dict[str, Any]] = []
    to_first_step: list[float] = []
    hashes: set[str] = set()
    lagging = 0
    barrier_clean = True
    say(f"lockstep, {agents} agent processes (c, {agents - 1} robots spread), {steps} steps, {repeats} round(s):")
    for index in range(repeats):
        said: list[str] = []
        for variant in alternated(VARIANTS, index):
            firmware = variant == "firmware"
            called = time.monotonic()
            try:
                if variant == "bare_zenoh":
                    bare = bench_zenoh_barrier(agents, steps)
                    barrier_clean = barrier_clean and bool(bare["agents_exited_cleanly"])
                    steps_per_s = float(bare["steps_per_s"] or 0.0)
                else:
                    summary = run_zenoh(scenario if firmware else null, out / f"wide-{variant.replace('_', '-')}")
                    steps_per_s = float(summary["steps_per_s"] or 0.0)
            except SwarmfwError as err:
                failed.append({"round": index + 1, "run": variant, "why": str(err)})
                said.append(f"{variant} failed ({err})")
                continue
            runs[variant].append(steps_per_s)
            said.append(f"{variant} {steps_per_s}")
            if firmware:
                hashes.add(str(summary["trajectory_sha256"]))
                lagging += int(summary["lagging_ticks"])
                to_first_step.append(round(float(summary["first_step_monotonic_s"]) - called, 2))
        say(f"  round {index + 1}: " + ", ".join(said))
    stats = {name: median_spread(values) for name, values in runs.items() if values}
    medians: dict[str, float | None] = {name: stats[name]["median"] if name in stats else None for name in VARIANTS}
    shares = {ceiling: ratio(medians["firmware"], medians[ceiling]) for ceiling in CEILINGS}
    null_over_bare = ratio(medians["null_firmware"], medians["bare_zenoh"])
    same = bool(hashes) and hashes == {reference}
    first = median_spread(to_first_step) if to_first_step else None
    say("  medians (min-max), steps/s:")
    for name, label in LABELS.items():
        if name not in stats:
            say(f"    {label}: no run completed")
            continue
        line = f"    {label}: {spread_text(stats[name])}"
        if name == "firmware":
            line += f" = {shares['null_firmware']} x the null firmware, {shares['bare_zenoh']} x bare Zenoh"
        elif name == "null_firmware":
            line += f" = {null_over_bare} x bare Zenoh"
        say(line)
    say(
        f"  same trajectory hash as in process, every run: {same}; {lagging} lagging ticks; first step "
        f"{'-' if first is None else spread_text(first)} s after the call (median, zygote); bare barrier agents "
        f"exited cleanly: {barrier_clean}" + (f"; {len(failed)} run(s) failed" if failed else "")
    )
    return {
        "agents": agents,
        "steps": steps,
        "repeats": repeats,
        "runs_steps_per_s": runs,
        "steps_per_s": stats,
        "over_null_firmware": shares["null_firmware"],
        "over_bare_zenoh": shares["bare_zenoh"],
        "null_firmware_over_bare_zenoh": null_over_bare,
        "same_trajectory_sha256": same,
        "lagging_ticks": lagging,
        "to_first_step_s": first,
        "bare_barrier_exited_cleanly": barrier_clean,
        "failed": failed,
    }
