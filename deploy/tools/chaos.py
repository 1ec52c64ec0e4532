"""``swarmfw chaos``: a nemesis. Random, valid fault schedules against a scenario, each run checked for what must hold.

Theory of operation: schedule ``i`` of scenario ``NAME`` is drawn by its own ``random.Random("chaos/SEED/NAME/i")``
(:func:`draw_schedule`): a run seed, then 2-5 faults of the chosen kinds, every step of them inside the window, built
as the fault grammar's records (:mod:`deploy.config.faults`) and kept only when the grammar accepts the schedule
so far, so that every schedule is valid and prints as the grammar. Each run goes to the sweep's pool of workers
(:func:`deploy.tools.sweep.execute`) with a runner of its own that also watches the run (:class:`Watch`): from
the last fault's step (the *quiet* step) on, when each robot was Joined, and when the swarm first held the tree's
prefix again, in a forest each tree's (:attr:`deploy.experiment.metrics.Metrics.tree_prefix_held`). In process the watch
is a boundary hook of the run; over Zenoh it replays the run's trace through the same metrics, and a lockstep run is
also run in process (its twin) to compare the trajectories. A run directory keeps scenario.toml, watch.json and
summary.json (written last); a run with all three for the same scenario is finished and skipped next time.

Then every run is checked (:func:`check`) and the command prints a table: the count of runs that broke each
invariant, the worst run, and for every violation the ``swarmfw run`` command that reproduces it. ``chaos.json``
in the output directory has every run, its figures and verdicts. Exit status 1 if any run broke an invariant.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shlex
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, NoReturn

from agent.fsm import State
from base.errors import SwarmfwError
from deploy.config.faults import (
    FORMS,
    Burst,
    Chance,
    Delay,
    Fault,
    FaultPlan,
    Partition,
    Pause,
    RobotEvent,
    StationOff,
    parse_faults,
)
from deploy.config.scenario import (
    CLOCKS,
    TRANSPORTS,
    Scenario,
    apply_overrides,
    fault_plan,
    load_scenario,
    scenario_model,
    scenario_stations,
)
from deploy.config.sweep_file import Run
from deploy.experiment import run_files
from deploy.experiment.metrics import Metrics, healed_since
from deploy.experiment.summary import ExperimentSummary, RunSummary
from deploy.tools import sweep
from worldsim.world import RobotColumns

WATCH_FILE = "watch.json"
"""In a chaos run's directory: what :class:`Watch` saw."""
RESULTS_FILE = "chaos.json"
"""In the output directory: every run, its figures and its verdicts."""
JOINED = int(State.JOINED)
KINDS = tuple(FORMS)


# --- drawing schedules ----------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Nemesis:
    """What the schedules may hold: how many faults, of which kinds, where, and how many robots go for good."""

    kinds: tuple[str, ...] = KINDS
    faults: tuple[int, int] = (2, 5)  # fewest and most faults of a schedule
    window: tuple[int, int] = (1500, 5000)  # every fault starts and ends at steps in here
    removed: int = 2  # robots that may be removed for good (dead, or killed and not restarted)


def removed_for_good(faults: Sequence[Fault]) -> frozenset[int]:
    """The robots a schedule takes out for good: emptied, or killed and not restarted after."""
    last: dict[int, str] = {}
    for fault in sorted((f for f in faults if isinstance(f, RobotEvent)), key=lambda f: f.start):
        last[fault.robot] = fault.name
    return frozenset(robot for robot, name in last.items() if name in ("dead", "kill"))


def quiet_step(plan: FaultPlan) -> int:
    """The last step boundary at which a fault starts or ends (0 without faults)."""
    return max((fault.start if fault.end is None else fault.end for fault in plan.faults), default=0)


def draw_schedule(rng: random.Random, robots: int, steps: int, nemesis: Nemesis, stations: int = 1) -> FaultPlan:
    """A valid schedule of ``nemesis.faults`` faults (fewer only if none fits after many tries) for a run of
    ``stations`` stations (agents 0..stations-1) and ``robots`` robots after them."""
    count = rng.randint(*nemesis.faults)
    faults: list[Fault] = []
    for _ in range(50 * count):
        if len(faults) >= count:
            break
        drawn = _draw(rng, rng.choice(nemesis.kinds), robots, nemesis.window, stations)
        candidate = [*faults, *drawn][:count]
        if len(removed_for_good(candidate)) > nemesis.removed:
            continue
        specs = FaultPlan(tuple(candidate)).to_specs()
        try:
            plan = parse_faults(specs, robots, steps, stations)
        except SwarmfwError:
            continue
        assert plan.faults == tuple(candidate), specs  # the grammar spells what was drawn
        faults = candidate
    return FaultPlan(tuple(faults))


def _draw(rng: random.Random, kind: str, robots: int, window: tuple[int, int], stations: int) -> tuple[Fault, ...]:
    """One fault of ``kind`` inside ``window`` (a kill may bring its restart along); robot events hit the robots
    (ids stations..stations+robots-1), partitions any agent. A charger goes off only in a forest, for a while: a
    tree's robots can go to the stations around (one station: the draw is skipped, the same random numbers used)."""
    lo, hi = window

    def span(shortest: int, longest: int) -> tuple[int, int]:
        start = rng.randrange(lo, hi - shortest)
        return start, min(hi, start + rng.randint(shortest, longest))

    robot = rng.randint(stations, stations + robots - 1)
    if kind in ("loss", "dup", "corrupt"):
        top = 0.1 if kind == "corrupt" else 0.3
        return (Chance(kind, round(rng.uniform(0.01, top), 2), *span(100, 1000)),)  # type: ignore[arg-type]
    if kind == "burst":
        return (Burst(round(rng.uniform(0.05, 0.3), 2), float(rng.randint(2, 20)), *span(100, 1000)),)
    if kind == "delay":
        return (Delay(rng.randint(1, 5), rng.randint(0, 3), *span(100, 1000)),)
    if kind == "partition":
        agents = stations + robots
        size = rng.randint(1, max(1, agents // 2))
        return (Partition(frozenset(rng.sample(range(agents), size)), *span(50, 600)),)
    if kind == "pause":
        return (Pause(robot, *span(50, 500)),)
    at = rng.randrange(lo, hi)
    if kind == "station_off":
        if stations == 1:
            return ()
        return (StationOff(rng.randrange(stations), *span(100, 1000)),)
    if kind == "kill" and rng.random() < 0.5 and at + 100 < hi:
        return RobotEvent("kill", robot, at), RobotEvent("restart", robot, rng.randint(at + 100, min(hi, at + 1000)))
    return (RobotEvent(kind, robot, at),)  # type: ignore[arg-type]


# --- watching a run -------------------------------------------------------------------------------------------


@dataclass(slots=True)
class Watch:
    """What a run did from its quiet step on: each robot's first step in Joined; and, from the run's metrics, the first
    step by which the swarm held the tree's prefix again (labels 1..live robots, each Joined within the coverage
    tolerance), in a forest every tree its own (:func:`deploy.experiment.metrics.healed_since`)."""

    quiet_step: int
    first_joined: dict[int, int] = field(default_factory=dict)

    def observe(self, step: int, robots: RobotColumns) -> None:
        """The world after ``step``."""
        if step < self.quiet_step:
            return
        for robot_id, state, alive in zip(robots.robot_id, robots.state, robots.alive, strict=True):
            if alive and state == JOINED:
                self.first_joined.setdefault(robot_id, step)

    def as_dict(self, metrics: Metrics) -> dict[str, object]:
        """The watch, with the healed step of ``metrics`` (the run's, every step recorded)."""
        return {
            "quiet_step": self.quiet_step,
            "healed_step": healed_since(metrics.tree_prefix_held, self.quiet_step),
            "first_joined": {str(k): v for k, v in sorted(self.first_joined.items())},
        }


def run_watched(job: sweep.Job, progress: Callable[[int], None]) -> RunSummary:
    """The chaos runner: run the job's scenario, write its watch (and a lockstep Zenoh run's twin) to watch.json."""
    scenario = job.scenario
    watch = Watch(quiet_step(fault_plan(scenario)))
    extra: dict[str, object] = {}
    if scenario.transport == "zenoh":
        from deploy.testing import Swarm

        swarm = Swarm(scenario, out_dir=job.run_dir, transport="zenoh", clock=scenario.clock)
        summary: RunSummary = swarm.finish()
        metrics = Metrics(scenario_model(scenario), scenario.world, scenario.robots)
        rows = swarm.trace()
        robots = scenario.robots
        for first in range(0, len(rows), robots):
            at = rows[first : first + robots]
            columns = RobotColumns(
                [r.robot for r in at],
                [r.x_cm for r in at],
                [r.y_cm for r in at],
                [r.heading_rad for r in at],
                [r.state for r in at],
                [r.label for r in at],
                [r.soc for r in at],
                [r.alive for r in at],
            )
            metrics.record(at[0].step, columns)
            watch.observe(at[0].step, columns)
        if scenario.clock == "lockstep":
            twin, _ = _run_in_process(replace(scenario, transport="inproc"), lambda _: None, Watch(watch.quiet_step))
            extra["twin_trajectory_sha256"] = twin["trajectory_sha256"]
    else:
        summary, metrics = _run_in_process(scenario, progress, watch)
    record = {**watch.as_dict(metrics), **extra}
    (job.run_dir / WATCH_FILE).write_text(json.dumps(record, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    return summary


def _run_in_process(scenario: Scenario, progress: Callable[[int], None], watch: Watch) -> tuple[RunSummary, Metrics]:
    """The run in this process, ``watch`` observing it: its summary and its metrics."""
    from deploy.processes.run import InProcessRun

    run = InProcessRun(scenario, None, progress=progress)
    exp = run.exp

    def observe(step: int) -> None:  # boundary ``step``: the world after step - 1, before any fault of this one
        if step > 0:
            watch.observe(step - 1, exp.world.columns())

    run.driver.hooks.insert(0, observe)
    try:
        run.run_to(scenario.steps)
    finally:
        run.close()
    return run.finish(), exp.metrics


# --- checking -------------------------------------------------------------------------------------------------


MIN_SOC = 0.25
"""The lowest SoC a robot not removed by a fault may have, by default."""
HEAL_WITHIN = 1500
"""Steps from the quiet step to the tree's prefix held again, by default."""


@dataclass(frozen=True, slots=True)
class Limits:
    """What every run must show."""

    min_soc: float = MIN_SOC
    heal_within: int = HEAL_WITHIN


def check(
    summary: Mapping[str, Any] | None, watch: Mapping[str, Any] | None, error: str | None, limits: Limits
) -> list[str]:
    """The invariants a run broke (none: it passed)."""
    if error is not None or summary is None or watch is None:
        return [f"ran: {error or 'no summary'}"]
    broken: list[str] = []
    missing = sorted(key for key in ExperimentSummary.__required_keys__ if key not in summary)
    if missing:
        broken.append(f"summary complete: no {', '.join(missing)}")
    if summary.get("depleted") != 0:
        broken.append(f"0 depleted: {summary.get('depleted')}")
    if summary.get("min_soc") is None or summary["min_soc"] < limits.min_soc:
        broken.append(f"min SoC >= {limits.min_soc}: {summary.get('min_soc')}")
    robots = summary.get("faults", {}).get("robots", {})
    gone = _removed(robots)
    first = len(summary.get("trees") or [None])  # the robots come after the stations
    never = [
        r
        for r in range(first, first + int(summary.get("robots", 0)))
        if r not in gone and str(r) not in watch["first_joined"]
    ]
    if never:
        broken.append(f"Joined again: robot(s) {'+'.join(map(str, never))} never after step {watch['quiet_step']}")
    healed = watch.get("healed_step")
    if healed is None or healed - watch["quiet_step"] > limits.heal_within:
        after = "never" if healed is None else f"after {healed - watch['quiet_step']} steps"
        broken.append(f"healed within {limits.heal_within} steps: {after}")
    twin = watch.get("twin_trajectory_sha256")
    if twin is not None and twin != summary.get("trajectory_sha256"):
        broken.append("same trajectory in process: differs")
    return broken


def _removed(robots: Mapping[str, Mapping[str, list[int]]]) -> frozenset[int]:
    """The robots a run's faults took out for good: emptied, or killed after their last (successful) restart."""
    gone = {int(r) for r in robots.get("dead", {})}
    for robot, kills in robots.get("killed", {}).items():
        if max(kills) > max(robots.get("restarted", {}).get(robot, [-1])):
            gone.add(int(robot))
    return frozenset(gone)


# --- the command ----------------------------------------------------------------------------------------------


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise SwarmfwError(message)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="swarmfw chaos", description="Run random fault schedules against a scenario and check them.")
    parser.add_argument(
        "--scenario", action="append", default=[], help="a scenario (name or file; again for more; default: c9)"
    )
    parser.add_argument("--schedules", type=int, default=20, help="schedules per scenario (default 20)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the schedules (default 1)")
    parser.add_argument("--steps", type=int, help="steps of every run (default: the scenario's)")
    parser.add_argument("--faults", default="2-5", metavar="MIN-MAX", help="faults per schedule (default 2-5)")
    parser.add_argument("--kinds", default=",".join(KINDS), help=f"fault kinds to draw (default: {','.join(KINDS)})")
    parser.add_argument(
        "--window",
        metavar="S-E",
        help="faults start and end at steps S..E (default: 3/16 to 5/8 of the run, --heal-within before its end)",
    )
    parser.add_argument("--removed", type=int, default=2, help="robots a schedule may remove for good (default 2)")
    parser.add_argument("--min-soc", type=float, default=MIN_SOC, help=f"lowest SoC allowed (default {MIN_SOC})")
    parser.add_argument(
        "--heal-within",
        type=int,
        default=HEAL_WITHIN,
        help=f"steps to heal after the last fault (default {HEAL_WITHIN})",
    )
    parser.add_argument("--transport", choices=TRANSPORTS, default="inproc")
    parser.add_argument("--clock", choices=CLOCKS, default="lockstep", help="lockstep or realtime (zenoh)")
    parser.add_argument("--jobs", type=int, help="worker processes (default: cores in process, 1 over Zenoh)")
    parser.add_argument("--out", type=Path, default=Path("out/chaos"), help="output directory (default out/chaos)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    return parser


def _pair(text: str, what: str) -> tuple[int, int]:
    low, dash, high = text.partition("-")
    try:
        pair = (int(low), int(high)) if dash else (int(low), int(low))
    except ValueError:
        raise SwarmfwError(f"{what} {text!r}: expected MIN-MAX, two whole numbers") from None
    if not 0 <= pair[0] <= pair[1]:
        raise SwarmfwError(f"{what} {text!r}: expected 0 <= MIN <= MAX")
    return pair


@dataclass(frozen=True, slots=True)
class ChaosRun:
    """One drawn schedule on one scenario, where it runs, and the command that reproduces it."""

    name: str
    index: int
    scenario: Scenario
    run_dir: Path
    command: str
    window: tuple[int, int]  # where its faults were drawn


def plan_runs(args: argparse.Namespace) -> list[ChaosRun]:
    """Every run of the batch, its schedule drawn (a bad option is one line before anything runs)."""
    kinds = tuple(kind.strip() for kind in args.kinds.split(",") if kind.strip())
    unknown = [kind for kind in kinds if kind not in KINDS]
    if unknown or not kinds:
        raise SwarmfwError(f"--kinds {args.kinds!r}: expected some of {', '.join(KINDS)}")
    if args.schedules < 1:
        raise SwarmfwError(f"--schedules {args.schedules}: must be at least 1")
    runs: list[ChaosRun] = []
    for given in args.scenario or ["c9"]:
        base = apply_overrides(load_scenario(given), steps=args.steps, transport=args.transport, clock=args.clock)
        if base.steps < 2:
            raise SwarmfwError(f"--steps {base.steps}: must be at least 2")
        window = (
            _pair(args.window, "--window")
            if args.window  # by default the faults end early enough to see the swarm heal
            else (base.steps * 3 // 16, min(base.steps * 5 // 8, base.steps - args.heal_within))
        )
        if window[1] > base.steps or window[1] - window[0] < 200:
            raise SwarmfwError(f"--window {window[0]}-{window[1]}: needs 200 steps or more within the {base.steps}")
        if window[1] + args.heal_within > base.steps:  # else a run that heals in time may end before it does
            raise SwarmfwError(
                f"--window {window[0]}-{window[1]}: a run of {base.steps} steps leaves {base.steps - window[1]} after "
                f"the last fault, --heal-within {args.heal_within} needs {window[1] + args.heal_within} steps"
            )
        if not 0 <= args.removed < base.robots:
            raise SwarmfwError(f"--removed {args.removed}: between 0 and {base.robots - 1} robots")
        nemesis = Nemesis(kinds, _pair(args.faults, "--faults"), window, args.removed)
        stations = scenario_stations(base)
        name = Path(given).stem
        for index in range(args.schedules):
            rng = random.Random(f"chaos/{args.seed}/{name}/{index}")
            seed = rng.randrange(1, 100_000)
            plan = draw_schedule(rng, base.robots, base.steps, nemesis, stations)
            scenario = replace(base, seed=seed, faults=(*base.faults, *plan.to_specs()))
            words = ["swarmfw", "run", "--scenario", given, "--steps", str(base.steps), "--seed", str(seed)]
            if plan.faults:
                words += ["--faults", plan.describe()]
            if args.transport != "inproc":
                words += ["--transport", args.transport, "--clock", args.clock]
            run_dir = args.out / f"{name}-{index:04d}"
            runs.append(ChaosRun(name, index, scenario, run_dir, shlex.join(words), window))
    return runs


def finished(run: ChaosRun) -> bool:
    """The run's summary and watch are there, for the same scenario."""
    return (run.run_dir / WATCH_FILE).is_file() and sweep.finished(_sweep_run(run))


def _sweep_run(run: ChaosRun) -> Run:
    return Run(run.name, (), run.scenario.seed, run.scenario, run.run_dir)


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    """The command line of a batch (also how ``swarmfw reliability`` asks for one)."""
    args = _parser().parse_args(list(argv))
    if args.jobs is None:
        args.jobs = 1 if args.transport == "zenoh" else os.cpu_count() or 1
    if args.jobs < 1:
        raise SwarmfwError(f"--jobs {args.jobs}: must be at least 1")
    return args


def run_batch(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Run the batch's unfinished runs, write OUT/chaos.json and return every run's result (see :func:`result`)."""
    limits = Limits(args.min_soc, args.heal_within)
    runs = plan_runs(args)
    todo = [run for run in runs if not finished(run)]
    print(f"swarmfw chaos: {len(runs)} runs, {len(runs) - len(todo)} finished before, {len(todo)} to run", flush=True)
    progress = not args.no_progress and sys.stderr.isatty()
    try:
        jobs = [_sweep_run(run) for run in todo]
        failed = {run.run_dir: why for run, why in sweep.execute(jobs, args.jobs, progress, False, run_watched)}
    except KeyboardInterrupt:
        done = sum(finished(run) for run in runs)
        print(f"swarmfw chaos: {done} of {len(runs)} runs finished; the same command resumes", file=sys.stderr)
        raise
    results = [result(run, failed.get(run.run_dir), limits) for run in runs]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / RESULTS_FILE).write_text(json.dumps(results, indent=1) + "\n", encoding="utf-8")
    return results


def main(argv: list[str]) -> int:
    args = parse_args(argv)
    results = run_batch(args)
    print(table(results), end="")
    print(f"  {args.out / RESULTS_FILE}")
    return 1 if any(r["broken"] for r in results) else 0


def result(run: ChaosRun, error: str | None, limits: Limits) -> dict[str, Any]:
    """One run's figures and verdicts, from its files."""
    summary = _read(run.run_dir / run_files.SUMMARY_FILE)
    watch = _read(run.run_dir / WATCH_FILE)
    healed = None if watch is None or watch["healed_step"] is None else watch["healed_step"] - watch["quiet_step"]
    return {
        "scenario": run.name,
        "index": run.index,
        "seed": run.scenario.seed,
        "faults": fault_plan(run.scenario).describe(),
        "steps": run.scenario.steps,
        "window": f"{run.window[0]}-{run.window[1]}",
        "run_dir": str(run.run_dir),
        "command": run.command,
        "depleted": None if summary is None else summary.get("depleted"),
        "min_soc": None if summary is None else summary.get("min_soc"),
        "healed_after": healed,
        "broken": check(summary, watch, error, limits),
    }


def _read(path: Path) -> dict[str, Any] | None:
    try:
        data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data


def table(results: Sequence[Mapping[str, Any]]) -> str:
    """Markdown: the count of runs that broke each invariant, the worst run, and every violation's command."""
    broken = [r for r in results if r["broken"]]
    counts: dict[str, int] = {}
    for r in broken:
        for verdict in r["broken"]:
            name = verdict.partition(":")[0]
            counts[name] = counts.get(name, 0) + 1
    lines = [f"{len(results)} runs, {len(broken)} broke an invariant", ""]
    if counts:
        lines += ["| invariant | runs that broke it |", "|---|---|"]
        lines += [f"| {name} | {count} |" for name, count in sorted(counts.items())]
        lines.append("")
    worst = worst_run(results)
    if worst is not None:
        lines += [
            f"worst run: {worst['scenario']} #{worst['index']}, min SoC {worst['min_soc']}, depleted "
            f"{worst['depleted']}, healed {worst['healed_after']} steps after the last fault: {worst['command']}",
            "",
        ]
    if broken:
        lines += ["| run | seed | faults | broke | reproduce |", "|---|---|---|---|---|"]
        lines += [
            f"| {r['scenario']} #{r['index']} | {r['seed']} | `{r['faults']}` | {'; '.join(r['broken'])} "
            f"| `{r['command']}` |"
            for r in broken
        ]
        lines.append("")
    return "\n".join(lines) + "\n"


def worst_run(results: Sequence[Mapping[str, Any]]) -> Mapping[str, Any] | None:
    """The run that came nearest to breaking: the most broken invariants, then the most depleted, the lowest SoC."""

    def badness(r: Mapping[str, Any]) -> tuple[int, int, float]:
        return len(r["broken"]), r["depleted"] or 0, -(r["min_soc"] if r["min_soc"] is not None else -1.0)

    return max(results, key=badness, default=None)
