"""``swarmfw run``: run a scenario in process or over Zenoh, and write its summary, trace and plots.

The scenario comes from ``--scenario FILE`` (or the paper's defaults on pattern c), with the command-line flags laid
over it. ``--transport inproc`` runs :func:`run_inproc`: one :class:`deploy.experiment.experiment.Experiment` and one
firmware object per agent in this process, stepped by the one step driver (:class:`deploy.experiment.stepper.StepDriver`
with :class:`deploy.experiment.stepper.InProcessAgents`). ``--clock realtime`` only paces that loop, to one step per
``world.step_s`` of wall time. ``--transport zenoh`` hands the scenario to :func:`deploy.processes.launcher.run_zenoh`,
one process per agent.

Either way the outputs land in ``--out`` (default ``out/<pattern>-<robots>-s<seed>``) and their paths are printed. An
in-process summary adds up the radio frames the firmwares' codecs rejected, by reason (``codec_rejected``). A progress
bar shows on stderr when it is a terminal, unless ``--no-progress``. ``--rerun SPEC`` (``save:PATH.rrd``, ``spawn`` or
``connect[:ADDR]``) also draws the run in Rerun (:class:`deploy.views.viz.Viz`) every ``--rerun-every`` steps. Over
Zenoh the world process draws it: the launcher passes both flags to ``swarmfw world``. A bad flag or value is a one-line
:class:`base.errors.SwarmfwError` (exit status 2).
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

from base.errors import SwarmfwError
from deploy.config.faults import FAULTS_HELP
from deploy.config.plugin import firmware_rejected
from deploy.config.scenario import (
    CLOCKS,
    TRANSPORTS,
    Scenario,
    apply_overrides,
    default_scenario,
    fault_plan,
    load_scenario,
    swarm_firmware,
)
from deploy.experiment import run_files
from deploy.experiment.experiment import Experiment
from deploy.experiment.injector import FaultInjector, InProcessControl
from deploy.experiment.pacing import Pacer
from deploy.experiment.progress import Progress
from deploy.experiment.stepper import ControllerFactory, InProcessAgents, StepDriver
from deploy.experiment.summary import InProcessSummary, RunSummary
from deploy.views.viz import SPEC_HELP, Viz, VizSpec, parse_spec
from protocol.contract import radio_rejected


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise SwarmfwError(message)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="swarmfw run", description="Run a scenario and write summary, trace and plots.")
    parser.add_argument("--scenario", type=Path, help="scenario TOML file (default: pattern c, paper defaults)")
    parser.add_argument("--transport", choices=TRANSPORTS, help="inproc (one process) or zenoh (one per agent)")
    parser.add_argument("--clock", choices=CLOCKS, help="lockstep or realtime (zenoh transport)")
    parser.add_argument("--pattern", help="built-in pattern (a, b, c, d, fig2), forest (forest25 ...) or a CSV file")
    parser.add_argument("--robots", type=int, help="number of robots (default: one per position)")
    parser.add_argument("--steps", type=int, help="control steps of 0.1 s")
    parser.add_argument("--seed", type=int, help="random seed")
    parser.add_argument("--out", type=Path, help="output directory (default: out/<pattern>-<robots>-s<seed>)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    parser.add_argument(
        "--faults", metavar="SPEC", action="append", default=[], help=f"inject faults on a schedule: {FAULTS_HELP}"
    )
    parser.add_argument(
        "--restart-lost", action="store_true", default=None, help="zenoh: restart an agent process that dies"
    )
    parser.add_argument(
        "--no-zygote",
        action="store_true",
        help="zenoh: start every agent as a fresh interpreter, not forked from a warm zygote (SWARMFW_ZYGOTE=0)",
    )
    parser.add_argument(
        "--firmware",
        metavar="MODULE:FACTORY",
        help="run a firmware of your own: factory(robot_id, station, params) -> Controller (docs/firmware-api.md)",
    )
    parser.add_argument("--rerun", metavar="SPEC", help=f"show the run in Rerun: {SPEC_HELP}")
    parser.add_argument("--rerun-every", metavar="N", type=int, default=1, help="draw every N-th step (default 1)")
    return parser


def default_out_dir(scenario: Scenario) -> Path:
    """out/<pattern>-<robots>-s<seed>; a CSV pattern is named by its file name without .csv / .tree.csv."""
    name = scenario.pattern
    if name.endswith(".csv") or "/" in name or "\\" in name:
        name = Path(name).name.removesuffix(".csv").removesuffix(".tree").removesuffix(".points")
    return Path("out") / f"{name}-{scenario.robots}-s{scenario.seed}"


class InProcessRun:
    """One scenario with every agent's firmware in this process: the experiment, the agents, the fault injector and
    the step driver, built once; :meth:`run_to` steps it (as often as wanted), :meth:`finish` writes the outputs."""

    def __init__(
        self,
        scenario: Scenario,
        out_dir: Path | None,
        controllers: ControllerFactory | None = None,
        *,
        viz: Viz | None = None,
        progress: Callable[[int], None] | None = None,
    ) -> None:
        self.scenario = scenario
        self.exp = Experiment(scenario, out_dir, viz)
        build = controllers or swarm_firmware(scenario)
        world = self.exp.world
        self.agents = InProcessAgents({agent_id: build(agent_id, world.is_station(agent_id)) for agent_id in world.ids})
        control = InProcessControl(self.agents, build, world.n_stations)
        self.injector = FaultInjector(fault_plan(scenario), self.exp, control)
        pacer = Pacer(scenario.world.step_s) if scenario.clock == "realtime" else None
        self.driver = StepDriver(self.exp, self.agents, pacer=pacer, hooks=[self.injector], progress=progress)

    @property
    def step(self) -> int:
        """Steps done so far."""
        return self.driver.steps_done

    def run_to(self, step: int) -> None:
        """Step until ``step`` steps are done (at most the scenario's)."""
        self.driver.run(min(step, self.scenario.steps))

    def close(self) -> None:
        self.exp.close()

    def finish(self) -> InProcessSummary:
        """Write the outputs (summary.json last) and return the summary."""
        rejected: Counter[str] = Counter()
        outputs_rejected: Counter[str] = Counter()
        for controller in self.agents.controllers.values():  # the firmwares running now (a killed one is gone)
            rejected.update(radio_rejected(controller))
            outputs_rejected.update(firmware_rejected(controller))
        summary: InProcessSummary = {
            **self.exp.finish(self.driver.stepping_s),
            "transport": "inproc",
            "faults": self.injector.summary(),
            "codec_rejected": dict(sorted(rejected.items())),  # radio frames the firmwares dropped, by reason
            "firmware_rejected": dict(sorted(outputs_rejected.items())),  # a plug-in's outputs dropped, by reason
        }
        self.exp.write_summary(summary)
        return summary


def run_inproc(
    scenario: Scenario,
    out_dir: Path | None,
    progress: bool,
    controllers: ControllerFactory | None = None,
    *,
    rerun: str | VizSpec | None = None,
    rerun_every: int = 1,
) -> InProcessSummary:
    """Run every agent's firmware in this process, in lock-step with the world; return the summary.

    ``rerun`` (a --rerun SPEC or a parsed one) also shows the run in Rerun, every ``rerun_every`` steps.
    """
    viz = None if rerun is None else Viz(rerun, every=rerun_every)
    bar = Progress(scenario.steps, sys.stderr, enabled=progress)
    run = InProcessRun(scenario, out_dir, controllers, viz=viz, progress=bar.update)
    try:
        run.run_to(scenario.steps)
    finally:
        bar.close()
        run.close()
    return run.finish()


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    rerun = None if args.rerun is None else parse_spec(args.rerun)
    if args.rerun_every < 1:
        raise SwarmfwError(f"--rerun-every {args.rerun_every}: draw at least every step (N >= 1)")
    scenario = load_scenario(args.scenario) if args.scenario is not None else default_scenario()
    scenario = apply_overrides(
        scenario,
        pattern=args.pattern,
        robots=args.robots,
        steps=args.steps,
        seed=args.seed,
        transport=args.transport,
        clock=args.clock,
        faults=tuple(args.faults),
        restart_lost=args.restart_lost,
        firmware_entry=args.firmware,
    )
    out_dir: Path = args.out if args.out is not None else default_out_dir(scenario)
    progress = not args.no_progress and sys.stderr.isatty()
    if scenario.transport == "zenoh":
        from deploy.processes.launcher import run_zenoh

        summary: RunSummary = run_zenoh(
            scenario,
            out_dir,
            progress,
            rerun=args.rerun,
            rerun_every=args.rerun_every,
            zygote=False if args.no_zygote else None,
        )
    else:
        summary = run_inproc(scenario, out_dir, progress, rerun=rerun, rerun_every=args.rerun_every)
    _report(summary, out_dir)
    if rerun is not None and rerun.sink == "save":
        print(f"  {rerun.target} (open it with: rerun {rerun.target})")
    return 0


def _report(summary: RunSummary, out_dir: Path) -> None:
    print(
        f"pattern {summary['pattern']}, {summary['robots']} robots, {summary['steps']} steps: "
        f"formed at step {summary['formed_step']}, min SoC {summary['min_soc']}, depleted {summary['depleted']}, "
        f"exchanges {summary['exchanges']}, {summary['steps_per_s']} steps/s"
    )
    for name in (
        run_files.SUMMARY_FILE,
        run_files.TRACE_FILE,
        run_files.SOC_PLOT_FILE,
        run_files.AVAILABILITY_PLOT_FILE,
    ):
        path = out_dir / name
        if path.exists():
            print(f"  {path}")
