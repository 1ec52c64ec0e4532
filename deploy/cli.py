"""The ``swarmfw`` command: a thin dispatcher to one module per subcommand.

Each subcommand module exposes ``main(argv: list[str]) -> int`` with its own argparse parser. User errors
(:class:`base.errors.SwarmfwError`) become one line on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import importlib
import sys

from base.errors import run_command

SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "tree": ("deploy.tools.tree", "build and print the tree model of a pattern (Algorithm 1, Table I)"),
    "run": ("deploy.processes.run", "run a scenario (in-process or over Zenoh) and write summary, trace and plots"),
    "world": ("deploy.processes.world", "the world process: physics, battery, charger, radio proxy, metrics"),
    "agent": ("deploy.processes.agent", "one robot (or the charging station) as a firmware process over Zenoh"),
    "router": ("deploy.processes.router", "a Zenoh router that carries a run's traffic to agents on another machine"),
    "sweep": ("deploy.tools.sweep", "scenarios x seeds x a parameter grid on every core: CSV, table, box plots"),
    "monitor": (
        "deploy.views.monitor",
        "watch a running swarm in Rerun: its telemetry over Zenoh, from outside the run",
    ),
    "replay": ("deploy.views.replay", "draw a finished run in Rerun from its trace, events and scene"),
    "bench": ("deploy.tools.bench", "benchmarks: in-process and Zenoh steps/s, real-time capacity, memory"),
    "bench-monitor": ("deploy.tools.monitor_bench", "lockstep steps/s over Zenoh with one monitor attached vs none"),
    "reliability": (
        "deploy.tools.reliability",
        "the fault runs of docs/RELIABILITY.md: run them, check them, write it",
    ),
    "chaos": ("deploy.tools.chaos", "random fault schedules against a scenario, each run checked; reproducers"),
    "fuzz": ("deploy.tools.fuzz", "feed every bus decoder random and mutated inputs; count crashes (must be 0)"),
}


def _usage() -> str:
    lines = ["usage: swarmfw <command> [options]", "", "commands:"]
    lines += [f"  {name:<11} {help_}" for name, (_, help_) in SUBCOMMANDS.items()]
    lines.append("")
    lines.append("swarmfw <command> --help shows a command's options.")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if not args or args[0] in ("-h", "--help"):
        print(_usage())
        return 0
    name, rest = args[0], args[1:]
    if name not in SUBCOMMANDS:
        print(f"swarmfw: error: unknown command {name!r} (try: {', '.join(SUBCOMMANDS)})", file=sys.stderr)
        return 2
    module = importlib.import_module(SUBCOMMANDS[name][0])
    return run_command(name, module.main, rest)


if __name__ == "__main__":
    sys.exit(main())
