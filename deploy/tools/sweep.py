"""``swarmfw sweep``: scenarios x seeds x a parameter grid, in process on every core, resumable, with a report.

The sweep file (:mod:`deploy.config.sweep_file`) is read and every run's scenario built first, so a bad file is one line
and exit status 2 before anything runs. A run whose directory holds a summary.json and the same scenario.toml (the run's
resolved scenario, written before it starts) is finished and skipped. Every other run goes to a pool of ``--jobs``
worker processes (default: every core), each an in-process run of its own (:class:`deploy.processes.run.InProcessRun`)
in its own directory. A worker writes summary.json last and whole (:func:`deploy.experiment.outputs.write_summary`), so
a run cut short leaves no summary and runs again next time. The workers ignore Ctrl-C; the sweep stops them and says how
many runs are finished, and the same command resumes. The progress bar counts the steps of the runs to do, reported by
the workers through one shared counter.

Then the report (:mod:`deploy.tools.sweep_report`) is made from the summaries on disk: ``runs.csv``, ``results.md`` (the
command, the table of medians and worst cases, the box plots) and one SVG box plot per figure, in the output directory.
``--readme FILE`` also puts the results section between the file's two markers, and ``--figures DIR`` copies the plots
there for it. A run that fails is reported on one line (its traceback in its directory's error.txt) and the sweep goes
on; the exit status is then 1. By default a run keeps only summary.json: a sweep of hundreds of runs would otherwise
write gigabytes of traces and spend a second per run plotting. ``--full-outputs`` keeps every run's trace, events and
plots.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import shlex
import signal
import sys
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, replace
from multiprocessing.sharedctypes import Synchronized
from pathlib import Path
from typing import Any, NoReturn

from base.errors import SwarmfwError
from deploy.config.scenario import Scenario, dump_scenario
from deploy.config.sweep_file import Run, Sweep, grid_from_options, load_sweep, parse_seeds, plan, point_label
from deploy.experiment import outputs, run_files
from deploy.experiment.progress import Progress
from deploy.experiment.summary import RunSummary, read_summary
from deploy.tools import sweep_report

COUNT_EVERY_STEPS = 100
"""A worker adds its steps to the shared progress counter this often."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise SwarmfwError(message)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="swarmfw sweep", description="Run scenarios x seeds x a parameter grid and report.")
    parser.add_argument("sweep", type=Path, help="the sweep file (TOML), e.g. deploy/config/sweeps/results.toml")
    parser.add_argument("--seeds", help='seeds instead of the file\'s, e.g. "1-3" or "1,4"')
    parser.add_argument("--steps", type=int, help="steps of every run instead of the file's")
    parser.add_argument("--only", action="append", default=[], metavar="NAME", help="only these scenario entries")
    parser.add_argument(
        "--grid", action="append", default=[], metavar="KEY=V1,V2", help="a grid axis (replaces the file's key)"
    )
    parser.add_argument("--out", type=Path, help="output directory instead of the file's")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes (default: cores)")
    parser.add_argument("--readme", type=Path, help="put the results section between this file's markers")
    parser.add_argument("--figures", type=Path, help="also write the box plots here (linked from --readme)")
    parser.add_argument("--full-outputs", action="store_true", help="keep every run's trace, events and plots")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    return parser


def configure(args: argparse.Namespace) -> Sweep:
    """The sweep file with the command line's changes."""
    sweep = load_sweep(args.sweep)
    changes: dict[str, Any] = {}
    if args.seeds is not None:
        changes["seeds"] = parse_seeds(args.seeds, "--seeds")
    if args.steps is not None:
        if args.steps < 1:
            raise SwarmfwError(f"--steps {args.steps}: must be at least 1")
        changes["steps"] = args.steps
    if args.only:
        names = [entry.name for entry in sweep.entries]
        unknown = [name for name in args.only if name not in names]
        if unknown:
            raise SwarmfwError(f"--only {unknown[0]}: no such scenario entry (the file has {', '.join(names)})")
        changes["entries"] = tuple(entry for entry in sweep.entries if entry.name in args.only)
    if args.grid:
        extra = dict(grid_from_options(args.grid, "--grid"))
        changes["grid"] = tuple((k, extra.pop(k, v)) for k, v in sweep.grid) + tuple(extra.items())
    if args.out is not None:
        changes["out"] = args.out
    return replace(sweep, **changes)


def command_line(args: argparse.Namespace) -> str:
    """The command that writes these results (what changes them, without --jobs, --no-progress or --out)."""
    words = ["swarmfw", "sweep", str(args.sweep)]
    if args.seeds is not None:
        words += ["--seeds", args.seeds]
    if args.steps is not None:
        words += ["--steps", str(args.steps)]
    for name in args.only:
        words += ["--only", name]
    for axis in args.grid:
        words += ["--grid", axis]
    if args.readme is not None:
        words += ["--readme", str(args.readme)]
    if args.figures is not None:
        words += ["--figures", str(args.figures)]
    return shlex.join(words)


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    if args.jobs < 1:
        raise SwarmfwError(f"--jobs {args.jobs}: must be at least 1")
    if args.figures is not None and args.readme is None:
        raise SwarmfwError("--figures is for the plots of --readme: give --readme too")
    sweep = configure(args)
    runs = plan(sweep)
    if args.readme is not None:
        sweep_report.check_markers(args.readme)  # before anything runs
    todo = [run for run in runs if not finished(run)]
    print(f"swarmfw sweep: {len(runs)} runs, {len(runs) - len(todo)} finished before, {len(todo)} to run", flush=True)
    progress = not args.no_progress and sys.stderr.isatty()
    try:
        failed = execute(todo, args.jobs, progress, args.full_outputs)
    except KeyboardInterrupt:
        done = sum(finished(run) for run in runs)
        print(
            f"swarmfw sweep: interrupted: {done} of {len(runs)} runs finished; the same command resumes",
            file=sys.stderr,
        )
        return 130
    for run, message in failed:
        print(f"swarmfw sweep: run {run.run_dir} failed: {message}", file=sys.stderr)
    report(sweep, runs, args)
    return 1 if failed else 0


# --- running ----------------------------------------------------------------------------------------------------


def finished(run: Run) -> bool:
    """A summary.json written for the same scenario as this run's."""
    summary, scenario = run.run_dir / run_files.SUMMARY_FILE, run.run_dir / run_files.SCENARIO_FILE
    try:
        return summary.is_file() and scenario.read_text(encoding="utf-8") == dump_scenario(run.scenario)
    except OSError:
        return False


@dataclass(frozen=True, slots=True)
class Job:
    """What a worker needs of one run."""

    scenario: Scenario
    run_dir: Path
    full_outputs: bool


Runner = Callable[[Job, Callable[[int], None]], RunSummary]
"""Runs one job in a worker, reporting its steps done to the callback, and returns its summary."""


def run_in_process(job: Job, progress: Callable[[int], None]) -> RunSummary:
    """The sweep's runner: an in-process run of the job's scenario (its outputs only with ``full_outputs``)."""
    from deploy.processes.run import InProcessRun

    run = InProcessRun(job.scenario, job.run_dir if job.full_outputs else None, progress=progress)
    try:
        run.run_to(job.scenario.steps)
    finally:
        run.close()
    return run.finish()


def execute(
    todo: Sequence[Run], jobs: int, progress: bool, full_outputs: bool, runner: Runner = run_in_process
) -> list[tuple[Run, str]]:
    """Run ``todo`` on ``jobs`` worker processes, each run by ``runner``; the runs that failed, with a one-line reason.

    The workers are forked after the jobs are set in :data:`_jobs`, so a worker finds its job by index and
    nothing of a scenario is pickled (the compiled firmware's frozen parameter classes cannot be). A worker
    that dies (a crash in native code, the OOM killer) breaks the pool: the runs it left undone are reported
    as failed, never waited for.
    """
    global _jobs, _runner
    if not todo:
        return []
    context = multiprocessing.get_context("fork")  # a worker starts at once, with everything already imported
    counter = context.Value("q", 0)
    bar = Progress(sum(run.scenario.steps for run in todo), sys.stderr, enabled=progress)
    failed: list[tuple[Run, str]] = []
    _jobs = tuple(Job(run.scenario, run.run_dir, full_outputs) for run in todo)
    _runner = runner
    try:
        with ProcessPoolExecutor(
            min(jobs, len(todo)), mp_context=context, initializer=_start_worker, initargs=(counter,)
        ) as pool:
            pending = {pool.submit(_run_one, index): run for index, run in enumerate(todo)}
            try:
                while pending:
                    done, _ = wait(pending, timeout=0.1, return_when=FIRST_COMPLETED)
                    for future in done:
                        run = pending.pop(future)
                        try:
                            message = future.result()
                        except BrokenProcessPool:
                            message = "a worker process died (killed, or a crash in native code); it did not finish"
                        if message is not None:
                            failed.append((run, message))
                    bar.update(int(counter.value))
            except BaseException:  # Ctrl-C: the workers ignore it; stop them now, their unfinished runs lose nothing
                for worker in multiprocessing.active_children():
                    worker.terminate()
                pool.shutdown(wait=False, cancel_futures=True)
                raise
    finally:
        _jobs = ()
        bar.close()
    return failed


_jobs: tuple[Job, ...] = ()
"""The runs of the sweep under way, set before the workers are forked (they inherit it)."""

_runner: Runner = run_in_process
"""What runs each of them (likewise)."""


_counter: Synchronized[int] | None = None
"""In a worker: the steps done by every worker, shared with the sweep for its progress bar."""


def _start_worker(counter: Synchronized[int]) -> None:
    global _counter
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the sweep's to handle: it stops the workers
    _counter = counter


class _StepCounter:
    """A run's progress callback: adds its steps to the shared counter every COUNT_EVERY_STEPS steps."""

    def __init__(self, total: int) -> None:
        self._total = total
        self._reported = 0

    def __call__(self, done: int) -> None:
        if _counter is not None and (done - self._reported >= COUNT_EVERY_STEPS or done == self._total):
            with _counter.get_lock():
                _counter.value += done - self._reported
            self._reported = done


def _run_one(index: int) -> str | None:
    """Run ``_jobs[index]`` in this worker: its scenario.toml first, its summary.json last; None, or why it failed."""
    job = _jobs[index]
    run_dir = job.run_dir
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / run_files.SUMMARY_FILE).unlink(missing_ok=True)
        (run_dir / run_files.ERROR_FILE).unlink(missing_ok=True)
        (run_dir / run_files.SCENARIO_FILE).write_text(dump_scenario(job.scenario), encoding="utf-8")
        summary = _runner(job, _StepCounter(job.scenario.steps))
        if not job.full_outputs:
            outputs.write_summary(run_dir / run_files.SUMMARY_FILE, summary)
    except SwarmfwError as err:
        return str(err)
    except OSError as err:
        return f"cannot write {run_dir}: {err.strerror or err}"
    except Exception as err:  # a bug in one run: the others go on, and the traceback is kept for whoever looks
        (run_dir / run_files.ERROR_FILE).write_text(traceback.format_exc(), encoding="utf-8")
        return f"{type(err).__name__}: {err} (traceback in {run_dir / run_files.ERROR_FILE})"
    return None


# --- the report -------------------------------------------------------------------------------------------------


def report(sweep: Sweep, runs: Sequence[Run], args: argparse.Namespace) -> None:
    """runs.csv, the box plots, results.md (and the README section): from the summaries on disk."""
    summaries: dict[Path, RunSummary] = {}
    for run in runs:
        if finished(run):
            summaries[run.run_dir] = read_summary(run.run_dir / run_files.SUMMARY_FILE)
    out = sweep.out
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / sweep_report.RUNS_CSV
    rows = sweep_report.write_csv(csv_path, runs, summaries)
    found = sweep_report.groups(runs, summaries)
    plots = sweep_report.write_plots(out, found)
    command = command_line(args)
    section = sweep_report.results_section(command, runs, found, [plot.name for plot in plots], csv_path)
    (out / sweep_report.RESULTS_MD).write_text(section, encoding="utf-8")
    if args.readme is not None:
        figures: list[str] = []
        if args.figures is not None:
            args.figures.mkdir(parents=True, exist_ok=True)
            for plot in sweep_report.write_plots(args.figures, found):
                figures.append(os.path.relpath(plot, args.readme.parent))
        section = sweep_report.results_section(command, runs, found, figures, csv_path)
        sweep_report.rewrite_between_markers(args.readme, section)
    print(sweep_report.markdown_table(found), end="")
    print(f"swarmfw sweep: {rows} runs in {csv_path}, table in {out / sweep_report.RESULTS_MD}")
    for run in runs:
        if run.run_dir not in summaries:
            print(f"  not finished: {run.entry} {point_label(run.point)} seed {run.seed}")
