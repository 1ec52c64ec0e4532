"""``swarmfw bench``: the figures of the Zenoh transport, measured in one run on this machine.

Six measurements, in this order, printed as they come and written together to ``DIR/bench.json``; each benchmark's
module says what it measures and how (:mod:`deploy.tools.benchmarks.lockstep` makes the first three):

1. **lockstep, in process**: c-9, ``--steps`` steps;
2. **lockstep over Zenoh**: the same with the world and 10 agent processes on an authenticated and on an open
   bus, beside two ceilings: the same processes with a null firmware, and a bare Zenoh barrier of as many
   processes; ``--repeats`` rounds (default 3, ``--quick`` 1) with the runs alternated, printed as medians with
   their spread and as ratios of medians, the trajectory hash (the same), where a step's time goes
   (``--profile`` adds a run under cProfile);
3. **memory** of every agent process, sampled (:mod:`deploy.tools.proc_memory`) in one more run of its own;
4. **lockstep at 100 agent processes** (``--wide-agents``), beside the null firmware and a bare Zenoh barrier of as
   many processes, rounds alternated (:mod:`deploy.tools.benchmarks.lockstep_wide`);
5. **scale, in process**: the cost of one robot-step from 10 to 1,000 robots (:mod:`deploy.tools.benchmarks.scale`),
   before the real-time ramps, whose hundreds of processes leave the machine loaded for a while after them;
6. **real-time capacity**: how many agent processes the world holds at 10 Hz, from the start cluster and on the
   spread layout (:mod:`deploy.tools.benchmarks.realtime`).

``--skip-lockstep`` (1 to 3), ``--skip-wide`` (4), ``--skip-scale`` and ``--skip-realtime`` leave measurements out.
``--readme FILE`` also writes the run's table, every figure beside its ratios (:mod:`deploy.tools.bench_report`),
between the file's markers; ``--from bench.json --readme FILE`` writes it from a run on disk. A benchmark prints
figures; nothing here asserts on time.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from agent.native import running_compiled
from base.errors import SwarmfwError
from deploy.tools import bench_report
from deploy.tools.benchmarks.common import say
from deploy.tools.benchmarks.lockstep import bench_lockstep
from deploy.tools.benchmarks.lockstep_wide import AGENTS as WIDE_AGENTS
from deploy.tools.benchmarks.lockstep_wide import STEPS as WIDE_STEPS
from deploy.tools.benchmarks.lockstep_wide import bench_lockstep_wide
from deploy.tools.benchmarks.realtime import QUICK_LEVELS, REALTIME_LEVELS, SPREAD_REALTIME_LEVELS, bench_realtime
from deploy.tools.benchmarks.scale import bench_scale

MAX_REPEATS = 20
"""The most lockstep rounds ``--repeats`` takes (each round is five runs)."""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="swarmfw bench", description="Benchmark the in-process and Zenoh modes.")
    parser.add_argument("--out", type=Path, default=Path("out/bench"), help="output directory (default: out/bench)")
    parser.add_argument("--steps", type=int, help="lockstep steps (default 3000; --quick: 500)")
    parser.add_argument("--realtime-steps", type=int, help="steps of each real-time level (default 300; --quick 50)")
    parser.add_argument("--levels", help="comma-separated agent counts for the real-time ramp")
    parser.add_argument(
        "--repeats", type=int, help="lockstep rounds, each of every variant, alternated (default 3; --quick 1)"
    )
    parser.add_argument("--quick", action="store_true", help="short runs, one lockstep round, two real-time levels")
    parser.add_argument("--profile", action="store_true", help="profile the Zenoh lockstep world and agent 1")
    parser.add_argument("--radio-flush-ms", type=float, help="real time: the world's --radio-flush-ms (default 5)")
    parser.add_argument(
        "--radio-by-age", action="store_true", help="real time: the world's --radio-by-age (frames not timed to ticks)"
    )
    parser.add_argument("--all-levels", action="store_true", help="run every real-time level, even after one fails")
    parser.add_argument("--skip-lockstep", action="store_true", help="no lockstep runs (c-9, its ceilings, memory)")
    parser.add_argument(
        "--wide-agents",
        type=int,
        help=f"agent processes of the wide lockstep section (default {WIDE_AGENTS}; --quick 20)",
    )
    parser.add_argument("--wide-steps", type=int, help=f"steps of each wide lockstep run (default {WIDE_STEPS})")
    parser.add_argument("--skip-wide", action="store_true", help="no wide lockstep section (100 agent processes)")
    parser.add_argument("--skip-realtime", action="store_true", help="no real-time ramps")
    parser.add_argument("--skip-scale", action="store_true", help="no scale section (in process, 10 to 1000 robots)")
    parser.add_argument(
        "--readme", type=Path, help="put the table of figures and ratios between this file's swarmfw bench markers"
    )
    parser.add_argument(
        "--from",
        dest="from_json",
        type=Path,
        metavar="BENCH_JSON",
        help="measure nothing: write --readme's table from this bench.json",
    )
    return parser


def world_running_compiled() -> bool:
    """True when this process runs the world's compiled modules (:data:`base.native.WORLD_COMPILED`)."""
    from worldsim import world

    return not str(world.__file__).endswith(".py")


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    command = shlex.join(["swarmfw", "bench", *argv])
    if args.readme is not None:
        bench_report.check_markers(args.readme)  # before anything runs
    if args.from_json is not None:
        if args.readme is None:
            raise SwarmfwError("--from writes --readme's table from a bench.json: give --readme too")
        measured = bench_report.load_result(args.from_json)
        bench_report.write_readme(args.readme, measured, str(measured.get("command", command)))
        say(f"written the table of {args.from_json} into {args.readme}")
        return 0
    steps: int = (500 if args.quick else 3000) if args.steps is None else args.steps
    rt_steps: int = (50 if args.quick else 300) if args.realtime_steps is None else args.realtime_steps
    repeats: int = (1 if args.quick else 3) if args.repeats is None else args.repeats
    wide_agents: int = (20 if args.quick else WIDE_AGENTS) if args.wide_agents is None else args.wide_agents
    wide_steps: int = (200 if args.quick else WIDE_STEPS) if args.wide_steps is None else args.wide_steps
    if args.levels:
        try:
            levels = spread_levels = tuple(int(part) for part in args.levels.split(","))
        except ValueError:
            raise SwarmfwError(f"--levels {args.levels!r}: expected comma-separated integers") from None
    else:
        levels = QUICK_LEVELS if args.quick else REALTIME_LEVELS
        spread_levels = QUICK_LEVELS if args.quick else SPREAD_REALTIME_LEVELS
    if steps < 1 or rt_steps < 1 or wide_steps < 1 or any(n < 2 for n in levels):
        raise SwarmfwError(
            "--steps, --realtime-steps and --wide-steps must be positive, --levels at least 2 agents each"
        )
    if wide_agents < 2:
        raise SwarmfwError(f"--wide-agents {wide_agents}: at least 2 (the station and a robot)")
    if not 1 <= repeats <= MAX_REPEATS:
        raise SwarmfwError(f"--repeats {repeats}: expected 1 to {MAX_REPEATS} rounds")
    if args.radio_flush_ms is not None and not 0.0 <= args.radio_flush_ms <= 1000.0:
        raise SwarmfwError(f"--radio-flush-ms {args.radio_flush_ms:g}: expected 0 to 1000 ms")
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    started = time.monotonic()
    firmware = "compiled (mypyc)" if running_compiled() else "pure Python"
    world = "compiled (mypyc)" if world_running_compiled() else "pure Python"
    say(
        f"machine: {os.cpu_count()} cores, Python {sys.version.split()[0]}, load average {os.getloadavg()[0]:.2f}; "
        f"firmware {firmware}, world {world}"
    )
    result: dict[str, Any] = {
        "command": command,
        "firmware": firmware,
        "world": world,
        "machine": {
            "cpus": os.cpu_count(),
            "python": sys.version.split()[0],
            "platform": sys.platform,
            "load_average_at_start": list(os.getloadavg()),
        },
    }
    if not args.skip_lockstep:
        result["lockstep"] = bench_lockstep(out, steps, args.profile, repeats)
        result["memory"] = result["lockstep"].pop("memory")
    if not args.skip_wide:
        result["lockstep_wide"] = bench_lockstep_wide(out, wide_agents, wide_steps, repeats)
    if not args.skip_scale:
        result["scale"] = bench_scale(args.quick)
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
    result["bench_wall_s"] = round(time.monotonic() - started, 1)
    result["machine"]["load_average_at_end"] = list(os.getloadavg())
    path = out / "bench.json"
    path.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    for key in ("realtime", "realtime_spread"):
        if key in result:
            realtime = result[key]
            say(
                f"real-time capacity ({realtime['start']} start): {realtime['limit_agents']} agent processes at 10 Hz "
                "with < 1 % late ticks"
                + (
                    f" (at {realtime['first_failing_level']}: {realtime['limited_by']})"
                    if realtime["limited_by"]
                    else ""
                )
            )
    say(f"written {path}")
    if args.readme is not None:
        bench_report.write_readme(args.readme, result, command)
        say(f"written the table into {args.readme}")
    return 0
