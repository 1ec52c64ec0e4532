"""``swarmfw replay RUN_DIR --rerun SPEC``: draw a finished run in Rerun from its files, without running it again.

A run's output directory holds what the view needs. ``scene.json`` is its scene record, written when the run starts
(:func:`deploy.experiment.records.write_scene`); a run from before it was written has its scene made again from its
``scenario.toml`` or its summary. ``trace.csv`` has every robot's pose, state, label, SoC and liveness after every step,
and ``events.csv`` every event with its step. ``summary.json`` holds the fault schedule, from which the partitions and
pauses in force at each step follow (:class:`deploy.config.faults.FaultPlan`); a run cut short may have no summary, and
is drawn without them. The pattern metrics of each step are measured again from the trace, by
:class:`deploy.experiment.metrics.Metrics` with the scene's tolerances. :func:`records` turns the files into one
:class:`~protocol.telemetry.StepRecord` per step, and the one drawing code, :class:`deploy.views.viz.Viz`, draws them as
it draws a live run. Positions are the trace's (0.1 cm, 1 mrad).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import sys
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path
from typing import NoReturn

from base.errors import SwarmfwError
from deploy.config.faults import FaultPlan, Pause, in_force, parse_faults
from deploy.config.scenario import apply_overrides, default_scenario, load_scenario
from deploy.experiment import outputs, run_files
from deploy.experiment.metrics import Metrics
from deploy.experiment.records import SceneForest, read_scene, scene_of, step_record
from deploy.experiment.run_files import SCENARIO_FILE, SCENE_FILE
from deploy.experiment.summary import read_summary
from deploy.views.viz import SPEC_HELP, Viz, parse_spec
from protocol.telemetry import LoggedEvent, SceneRecord, StepRecord
from worldsim.params import WorldParams
from worldsim.world import RobotColumns


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise SwarmfwError(message)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="swarmfw replay", description="Draw a finished run in Rerun from its output directory.")
    parser.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a run's --out directory")
    parser.add_argument("--rerun", required=True, metavar="SPEC", help=f"where to draw the run: {SPEC_HELP}")
    parser.add_argument("--rerun-every", metavar="N", type=int, default=1, help="draw every N-th step (default 1)")
    return parser


def records(run_dir: Path, scene: SceneRecord) -> Iterator[StepRecord]:
    """One record per step of the run in ``run_dir`` (module docstring)."""
    events = _events(run_dir / run_files.EVENTS_FILE)
    stations = min(scene.robot_ids, default=1)  # the robots follow the stations 0..S-1
    plan = _fault_plan(run_dir / run_files.SUMMARY_FILE, len(scene.robot_ids), scene.steps, stations)
    pauses = [fault for fault in plan.faults if isinstance(fault, Pause)] if plan is not None else []
    params = dataclasses.replace(
        WorldParams(),
        in_place_tolerance_cm=scene.in_place_tolerance_cm,
        network_tolerance_cm=scene.network_tolerance_cm,
    )
    metrics = Metrics(SceneForest(scene), params, len(scene.robot_ids))
    for step, columns in _trace_steps(run_dir / run_files.TRACE_FILE):
        robots = list(zip(columns.robot_id, columns.state, columns.alive, strict=True))
        removed = frozenset(rid for rid, state, alive in robots if state < 0 and not alive)  # by a fault, or lost
        live = {rid for rid, state, alive in robots if alive and state >= 0}
        metrics.record(step, columns, removed)
        paused = tuple(sorted(p.robot for p in pauses if in_force(p, step) and p.robot in live))
        partitions = tuple(tuple(sorted(group)) for group in plan.radio_at(step).partitions) if plan else ()
        yield step_record(step, columns, metrics, paused, partitions, tuple(events.pop(step, ())))


def _trace_steps(path: Path) -> Iterator[tuple[int, RobotColumns]]:
    """The trace, step by step, as the world's columns."""
    try:
        file = path.open(encoding="ascii", newline="")
    except OSError as err:
        raise SwarmfwError(f"cannot read {path}: {err.strerror or err}") from None
    with file:
        rows: list[list[str]] = []
        current = None
        reader = csv.reader(file)
        if next(reader, None) != outputs.TRACE_HEADER.strip().split(","):
            raise SwarmfwError(f"{path} is not a swarmfw trace")
        for row in reader:
            if row[0] != current and rows:
                yield _columns(path, rows)
                rows = []
            current = row[0]
            rows.append(row)
        if rows:
            yield _columns(path, rows)


def _columns(path: Path, rows: list[list[str]]) -> tuple[int, RobotColumns]:
    try:
        return int(rows[0][0]), RobotColumns(
            tuple(int(row[1]) for row in rows),
            tuple(float(row[2]) for row in rows),
            tuple(float(row[3]) for row in rows),
            tuple(float(row[4]) for row in rows),
            tuple(int(row[5]) for row in rows),
            tuple(int(row[6]) for row in rows),
            tuple(float(row[7]) for row in rows),
            tuple(row[8] == "1" for row in rows),
        )
    except (ValueError, IndexError):
        raise SwarmfwError(f"{path}: a malformed row at step {rows[0][0]!r}") from None


def _events(path: Path) -> dict[int, list[LoggedEvent]]:
    """events.csv by step (none when the run left no events file)."""
    by_step: dict[int, list[LoggedEvent]] = defaultdict(list)
    if not path.exists():
        return by_step
    with path.open(encoding="utf-8", newline="") as file:
        for row in csv.DictReader(file):
            step = int(row["step"])
            by_step[step].append(LoggedEvent(step, row["kind"], int(row["robot"]), row["level"], row["text"]))
    return by_step


def _fault_plan(path: Path, robots: int, steps: int, stations: int = 1) -> FaultPlan | None:
    """The run's fault schedule from its summary (None without a summary)."""
    if not path.exists():
        return None
    faults = read_summary(path).get("faults")
    spec = "" if faults is None else faults["spec"]
    return parse_faults([spec] if spec else [], robots, steps, stations)


def _scene(run_dir: Path) -> SceneRecord:
    """The run's scene: its scene.json; for a run from before there was one, made again from its scenario.toml
    (a run over Zenoh) or from the pattern, robots, steps and seed in its summary (every other setting default)."""
    if (run_dir / SCENE_FILE).exists():
        return read_scene(run_dir / SCENE_FILE)
    if (run_dir / SCENARIO_FILE).exists():
        return scene_of(load_scenario(run_dir / SCENARIO_FILE))
    if (run_dir / run_files.SUMMARY_FILE).exists():
        summary = read_summary(run_dir / run_files.SUMMARY_FILE)
        scenario = apply_overrides(
            default_scenario(),
            pattern=summary["pattern"],
            robots=summary["robots"],
            steps=summary["steps"],
            seed=summary["seed"],
        )
        return scene_of(scenario)
    raise SwarmfwError(f"{run_dir} holds no {SCENE_FILE} nor summary: not the output directory of a swarmfw run")


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    spec = parse_spec(args.rerun)
    if args.rerun_every < 1:
        raise SwarmfwError(f"--rerun-every {args.rerun_every}: draw at least every step (N >= 1)")
    run_dir: Path = args.run_dir
    scene = _scene(run_dir)
    viz = Viz(spec, every=args.rerun_every)
    viz.start(scene)
    steps = 0
    try:
        for record in records(run_dir, scene):
            viz.log(record)
            steps += 1
    finally:
        viz.close()
    print(f"swarmfw replay: drew {steps} steps of {run_dir}", file=sys.stderr)
    if spec.sink == "save":
        print(f"  {spec.target} (open it with: rerun {spec.target})")
    return 0
