"""``swarmfw world``: the world process (physics, battery, charger, metrics and the radio proxy) over Zenoh.

The process builds one :class:`deploy.experiment.experiment.Experiment`, the very object the in-process runner drives,
and opens the Zenoh **router** session every agent connects to. It hands both to the shell of the run's clock,
:class:`deploy.bus.lockstep.LockstepShell` or :class:`deploy.bus.realtime.RealtimeShell`, which waits for the agents and
steps the experiment with the one step driver. When the steps are done, the world announces stop on ``keys.control`` and
writes summary, trace, events and plots (``Experiment.finish``). SIGTERM/SIGINT end the run early (exit status 130) with
a summary marked ``"complete": false``; so does an agent that lost its bus session (exit status 3,
:data:`protocol.contract.EXIT_BUS_LOST`: an overloaded machine). A SIGKILL loses at most the last second of the trace,
which is flushed as the run goes. The session is always closed.

The run's fault schedule is applied at the step boundaries (:class:`deploy.experiment.injector.FaultInjector`); what it
does to agent processes goes to the launcher as request lines on stdout
(:class:`deploy.bus.agent_control.ZenohControl`). With ``--exit-with-parent`` (the launcher passes it) the world also
stops if its parent disappears, so no run outlives the command that started it. With ``--agent-exits-on-stdin`` (the
launcher passes it too) the world reads the launcher's agent exit lines on stdin
(:class:`protocol.contract.ProcessExit`): a robot whose liveliness goes away is silent until its process is known to be
gone. Without it (a world started by hand, agents on other hosts) a robot silent for ``--gone-after-s`` counts as gone.
While a telemetry reader (``swarmfw monitor``) is subscribed, the world publishes every step's record on
``keys.telemetry`` (:class:`deploy.bus.telemetry_pub.TelemetryPublisher`; its counts are ``telemetry`` in the summary).
With ``--rerun SPEC`` (``--rerun-every N``) the experiment draws the run in Rerun (:class:`deploy.views.viz.Viz`), as an
in-process run does.

A real-time world switches threads every :data:`REALTIME_SWITCH_INTERVAL_S`. Its step loop, radio flusher and Zenoh
threads all want the interpreter, and a short call into Zenoh lets go of it and takes it back. With CPython's default
switch interval (5 ms), a thread back from such a call waits for a busy one to give the interpreter up. A much shorter
interval makes the step loop, mostly physics, hand the interpreter over too often: at 200 spread agents 26 % of the
steps were late with 0.2 ms, 9 % with 2 ms.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import gc
import math
import os
import sys
import threading
import time
from pathlib import Path
from typing import cast

from base.errors import SwarmfwError
from deploy.bus import bus_auth
from deploy.bus.agent_control import ZenohControl
from deploy.bus.lockstep import DEFAULT_DEADLINE_S, LockstepShell
from deploy.bus.realtime import DEFAULT_RADIO_FLUSH_S, DEFAULT_RADIO_LEAD_S, RealtimeShell
from deploy.bus.telemetry_pub import TelemetryPublisher
from deploy.bus.world_shell import WorldShell, WorldStats, log
from deploy.bus.zenoh_config import StopFlag, close_session, open_session, session_config, use_small_runtime
from deploy.config.groups import bodies
from deploy.config.scenario import CLOCKS, fault_plan, load_scenario
from deploy.experiment.experiment import Experiment
from deploy.experiment.injector import FaultInjector
from deploy.experiment.stepper import BoundaryHook
from deploy.experiment.summary import WorldCounts, WorldEnd, ZenohWorldSummary
from deploy.views.viz import SPEC_HELP, Viz, parse_spec
from protocol import keys
from protocol.contract import EXIT_BUS_LOST, parse_agent_exit, world_step_line

DEFAULT_START_TIMEOUT_S = 60.0
DEFAULT_GONE_AFTER_S = 60.0
"""With no launcher telling the world of agent exits, a robot silent this long counts as gone."""

STEP_LINE_EVERY_S = 1.0
"""``--step-lines``: how often the world says which step it is at."""

REALTIME_SWITCH_INTERVAL_S = 0.002
"""The interpreter's switch interval in a real-time world (``sys.setswitchinterval``; CPython's default: 5 ms)."""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarmfw world", description="Run the world (physics, battery, radio proxy, metrics) over Zenoh."
    )
    parser.add_argument("--scenario", type=Path, required=True, help="scenario file (the agents load the same)")
    parser.add_argument("--out", type=Path, required=True, help="output directory (summary.json, trace.csv, plots)")
    parser.add_argument("--run", default="swarmfw", help="run id shared with the agents (default: swarmfw)")
    parser.add_argument("--clock", choices=CLOCKS, help="lockstep or realtime (default: the scenario's)")
    parser.add_argument(
        "--listen", action="append", metavar="ENDPOINT", help="endpoint to listen on (default: from router.json5)"
    )
    bus_auth.add_tls_arguments(parser)
    parser.add_argument(
        "--zenoh-config", type=Path, help="router session JSON5 (default: deploy/bus/zenoh/router.json5)"
    )
    parser.add_argument(
        "--credentials",
        type=Path,
        help="the world's credentials file (OUT/bus-auth/world.credentials.json): password and access control on",
    )
    parser.add_argument(
        "--deadline-s", type=float, default=DEFAULT_DEADLINE_S, help="lockstep: wait this long for a lagging agent"
    )
    parser.add_argument(
        "--start-timeout-s",
        type=float,
        default=DEFAULT_START_TIMEOUT_S,
        help="give up if the agents are not all alive after this long",
    )
    parser.add_argument(
        "--radio-flush-ms",
        type=float,
        default=DEFAULT_RADIO_FLUSH_S * 1000.0,
        help="real time, by age: send a robot's waiting radio frames once the oldest is this old (default 5 ms)",
    )
    parser.add_argument(
        "--radio-lead-ms",
        type=float,
        default=DEFAULT_RADIO_LEAD_S * 1000.0,
        help="real time, by tick: send a robot's waiting radio frames this long before its next tick (default 10 ms)",
    )
    parser.add_argument(
        "--radio-by-age",
        action="store_true",
        help="real time: send radio frames by age only, not timed to each robot's next tick",
    )
    parser.add_argument("--progress", action="store_true", help="print a progress line about every second")
    parser.add_argument("--profile", type=Path, help="write a cProfile of the step loop (main thread) here")
    parser.add_argument("--rerun", metavar="SPEC", help=f"show the run in Rerun: {SPEC_HELP}")
    parser.add_argument("--rerun-every", metavar="N", type=int, default=1, help="draw every N-th step (default 1)")
    parser.add_argument(
        "--exit-with-parent", action="store_true", help="stop when the process that started this one goes away"
    )
    parser.add_argument(
        "--agent-exits-on-stdin",
        action="store_true",
        help="read the launcher's agent exit lines on stdin: a robot is lost only once its process has exited",
    )
    parser.add_argument(
        "--step-lines",
        action="store_true",
        help="print the step it is at on stdout about once a second, for the launcher (swarmfw-world-step K)",
    )
    parser.add_argument(
        "--gone-after-s",
        type=float,
        metavar="S",
        help="a robot silent this long counts as gone (default: 60 s; never with --agent-exits-on-stdin; 0: never)",
    )
    return parser


def _watch_parent(stop: StopFlag) -> None:
    """Stop the run if the process that started the world goes away (its children are then re-parented)."""
    parent = os.getppid()

    def watch() -> None:
        while not stop.wait(0.25):
            if os.getppid() != parent:
                stop.set("launcher gone")

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


class StepLines:
    """A step boundary hook: the step on stdout (:func:`protocol.contract.world_step_line`) at most once every
    ``every_s``, from the step loop itself, so that the launcher hears it stall."""

    def __init__(self, every_s: float = STEP_LINE_EVERY_S) -> None:
        self._every_s = every_s
        self._due_s = 0.0

    def __call__(self, step: int) -> None:
        now = time.monotonic()
        if now >= self._due_s:
            self._due_s = now + self._every_s
            print(world_step_line(step), flush=True)


def _read_exits(shell: WorldShell) -> None:
    """Hand every agent exit line on stdin to the shell, on a thread of its own, until stdin closes."""

    def read() -> None:
        for line in sys.stdin:
            notice = parse_agent_exit(line.rstrip("\n"))
            if notice is not None:
                shell.agent_exited(notice.robot, notice.pid, notice.status)

    threading.Thread(target=read, name="agent-exits", daemon=True).start()


def gone_after_s(given: float | None, exits_on_stdin: bool) -> float | None:
    """How long a robot may be silent before it counts as gone (None: never, its exit is told or it is not gone)."""
    if given is None:
        return None if exits_on_stdin else DEFAULT_GONE_AFTER_S
    if not (math.isfinite(given) and given >= 0):
        raise SwarmfwError(f"--gone-after-s {given:g}: expected a number of seconds, 0 or more")
    return None if given == 0 else given


def world_counts(stats: WorldStats) -> WorldCounts:
    """The world's counters for the summary: every field but the transport and the clock (the experiment's)."""
    counts = dataclasses.asdict(stats)
    del counts["transport"], counts["clock"]
    return cast(WorldCounts, counts)  # WorldStats' fields, as tests/deploy/experiment checks


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    if args.deadline_s <= 0 or args.start_timeout_s <= 0:
        raise SwarmfwError("--deadline-s and --start-timeout-s must be positive")
    if not 0.0 <= args.radio_flush_ms <= 1000.0:
        raise SwarmfwError(f"--radio-flush-ms {args.radio_flush_ms:g}: expected 0 to 1000 ms")
    gone_after = gone_after_s(args.gone_after_s, args.agent_exits_on_stdin)
    run = keys.validate_run_id(args.run)
    scenario = load_scenario(args.scenario)
    tick_ms = scenario.world.step_s * 1000.0
    if not 0.0 <= args.radio_lead_ms < tick_ms:
        raise SwarmfwError(f"--radio-lead-ms {args.radio_lead_ms:g}: expected 0 to less than a tick ({tick_ms:g} ms)")
    clock: str = args.clock or scenario.clock
    scenario = dataclasses.replace(scenario, transport="zenoh", clock=clock)
    if clock == "realtime":
        sys.setswitchinterval(REALTIME_SWITCH_INTERVAL_S)
    viz = None if args.rerun is None else Viz(parse_spec(args.rerun), every=args.rerun_every)
    exp = Experiment(scenario, args.out, viz)
    robot_ids = frozenset(exp.world.ids)
    config = session_config("router", config_file=args.zenoh_config, listen=args.listen)
    if args.credentials is not None:
        bus_auth.apply(config, bus_auth.router_security(args.credentials, run, robot_ids))
    else:
        log("no --credentials: the bus is open to anyone who reaches its port")
    bus_auth.apply(config, bus_auth.tls_from_arguments("router", args))
    stop = StopFlag()
    stop.install_signal_handlers()
    if args.exit_with_parent:
        _watch_parent(stop)
    use_small_runtime()
    session = open_session(config, "world router")
    try:
        shell: WorldShell
        # the fastest body's top speed (a heterogeneous swarm's): the world clamps each robot to its own anyway
        body_speeds = [body.max_wheel_speed_cm_s for body in bodies(scenario.world, scenario.groups).values()]
        max_speed_cm_s = max([scenario.world.max_wheel_speed_cm_s, *body_speeds])
        if clock == "lockstep":
            shell = LockstepShell(
                session,
                run,
                exp,
                robot_ids,
                stop,
                deadline_s=args.deadline_s,
                progress=args.progress,
                max_speed_cm_s=max_speed_cm_s,
                gone_after_s=gone_after,
            )
        else:
            shell = RealtimeShell(
                session,
                run,
                exp,
                robot_ids,
                stop,
                period_s=scenario.world.step_s,
                radio_flush_s=args.radio_flush_ms / 1000.0,
                radio_lead_s=None if args.radio_by_age else args.radio_lead_ms / 1000.0,
                progress=args.progress,
                max_speed_cm_s=max_speed_cm_s,
                gone_after_s=gone_after,
            )
        injector = FaultInjector(fault_plan(scenario), exp, ZenohControl(shell))
        telemetry = TelemetryPublisher(session, run)
        exp.add_view(telemetry)
        shell.declare()
        if args.agent_exits_on_stdin:
            _read_exits(shell)
        shell.wait_for_agents(args.start_timeout_s)
        gc.freeze()  # the start-up heap (modules, physics, scenario) is never walked by a collection again
        cpu_start_s = time.process_time()
        hooks: list[BoundaryHook] = [injector, StepLines()] if args.step_lines else [injector]
        if args.profile is None:
            driver = shell.run(scenario.steps, hooks)
        else:
            profiler = cProfile.Profile()
            driver = profiler.runcall(shell.run, scenario.steps, hooks)
            profiler.dump_stats(args.profile)
        if args.step_lines:
            print(world_step_line(None), flush=True)  # the outputs next, however long they take
        shell.stats.loop_cpu_s = round(time.process_time() - cpu_start_s, 3)
        telemetry.close()  # the last records reach the monitors before the world says stop
        shell.announce_stop()
        stopped = stop.is_set()  # cut short: what was recorded is kept, and the summary says it is incomplete
        end: WorldEnd = {"complete": False, "stop_reason": stop.reason} if stopped else {"complete": True}
        summary: ZenohWorldSummary = {
            **exp.finish(driver.stepping_s),
            **world_counts(shell.stats),
            "faults": injector.summary(),
            "telemetry": telemetry.stats(),
            **end,
        }
        exp.write_summary(summary)
        if shell.bus_lost is not None:  # (told by the launcher, which says so in one line)
            return EXIT_BUS_LOST
        if stopped:
            log(f"stopped early ({stop.reason}) after {shell.stats.steps_done} steps; summary marked incomplete")
            return 130
    finally:
        close_session(session)
        exp.close()  # idempotent: finish closed it already unless the run was cut short
    if args.progress:
        log(f"outputs in {args.out} (formed_step={summary['formed_step']})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
