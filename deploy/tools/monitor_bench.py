"""``swarmfw bench-monitor``: what a monitor costs a running swarm, measured in one run of this command.

It runs pattern c with 9 robots in lockstep over Zenoh (the world and 10 agent processes, on the launcher's
authenticated bus) ``--repeat`` times without a monitor, and as often with one ``swarmfw monitor --rerun
save:DIR/monitor-K.rrd`` attached from the start. The two kinds alternate, so that both see the same machine. The
monitor is started as its own process once the run's processes are, and stopped by its pid. It reads the world's run id
and endpoint from the world's command line, and its login from the run's ``bus-auth/``; it leaves at the run's last
step. The command prints each run's steps/s (the step loop alone, from the summary), the monitor's CPU time a step (all
its threads, start-up included), the means and their ratio. It also says whether every run has the same trajectory hash,
as it must: a monitor changes nothing. It writes ``DIR/monitor_bench.json``. A benchmark prints figures; nothing here
asserts on time.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from base.errors import SwarmfwError
from deploy.bus.bus_auth import CREDENTIALS_SUFFIX, MONITOR_USER
from deploy.config.scenario import apply_overrides, default_scenario
from deploy.experiment.run_files import AUTH_DIR
from deploy.experiment.summary import ZenohSummary
from deploy.processes.launcher import run_zenoh, swarmfw_command

MONITOR_EXIT_TIMEOUT_S = 60.0


def _world_flag(world_pid: int, flag: str) -> str:
    """The value of ``flag`` on the world process's command line."""
    argv = Path(f"/proc/{world_pid}/cmdline").read_bytes().decode().split("\0")
    return argv[argv.index(flag) + 1]


def _run(out: Path, steps: int, rrd: Path | None) -> tuple[ZenohSummary, float | None]:
    """One c-9 lockstep run over Zenoh, with a monitor saving to ``rrd`` attached (or none); its summary and the
    monitor's CPU seconds (None without a monitor)."""
    scenario = dataclasses.replace(apply_overrides(default_scenario("c"), robots=9, steps=steps), transport="zenoh")
    monitors: list[subprocess.Popen[bytes]] = []
    reapers: list[threading.Thread] = []

    def attach(pids: Sequence[int]) -> None:
        if rrd is None:
            return
        argv = [*swarmfw_command(), "monitor", "--run", _world_flag(pids[0], "--run")]
        argv += ["--connect", _world_flag(pids[0], "--listen"), "--rerun", f"save:{rrd}"]
        argv += ["--credentials", str(out / AUTH_DIR / f"{MONITOR_USER}{CREDENTIALS_SUFFIX}")]
        env = {**os.environ, "RERUN_ANALYTICS": "0"}
        monitors.append(subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, start_new_session=True))
        reapers.append(threading.Thread(target=reap, args=(monitors[0],), daemon=True))
        reapers[0].start()

    cpu_s = [0.0]

    def reap(monitor: subprocess.Popen[bytes]) -> None:
        """Wait for the monitor with wait4 (not Popen.wait), for its CPU time: user + system, all its threads."""
        _, status, usage = os.wait4(monitor.pid, 0)
        cpu_s[0] = usage.ru_utime + usage.ru_stime
        monitor.returncode = os.waitstatus_to_exitcode(status)

    try:
        summary = run_zenoh(scenario, out, on_start=attach)
    finally:
        for monitor, reaper in zip(monitors, reapers, strict=True):
            reaper.join(MONITOR_EXIT_TIMEOUT_S)
            if reaper.is_alive():
                monitor.kill()  # by its pid; the reaper then collects it
                reaper.join()
    if not monitors:
        return summary, None
    if monitors[0].returncode != 0:
        raise SwarmfwError(f"the monitor of {out} exited with status {monitors[0].returncode}")
    return summary, round(cpu_s[0], 3)


def _mean(values: Sequence[float]) -> float:
    return sum(values) / len(values)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog="swarmfw bench-monitor", description="Lockstep steps/s with a monitor vs none."
    )
    parser.add_argument("--out", type=Path, default=Path("out/bench-monitor"), help="output directory")
    parser.add_argument("--steps", type=int, default=3000, help="lockstep steps of each run (default 3000)")
    parser.add_argument("--repeat", type=int, default=2, help="runs of each kind, alternating (default 2)")
    args = parser.parse_args(argv)
    if args.steps < 1 or args.repeat < 1:
        raise SwarmfwError("--steps and --repeat must be positive")
    out: Path = args.out
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    bare: list[float] = []
    watched: list[float] = []
    hashes: set[str] = set()
    runs: list[dict[str, Any]] = []
    for k in range(args.repeat):
        for monitored in (False, True):
            name = f"{'monitored' if monitored else 'bare'}-{k}"
            summary, cpu = _run(out / name, args.steps, out / f"monitor-{k}.rrd" if monitored else None)
            rate = summary["steps_per_s"] or 0.0
            (watched if monitored else bare).append(rate)
            hashes.add(summary["trajectory_sha256"])
            telemetry = summary["telemetry"]
            runs.append({"run": name, "steps_per_s": rate, "telemetry": telemetry, "monitor_cpu_s": cpu})
            per_step = "" if cpu is None else f", the monitor's CPU {cpu / args.steps * 1e6:.0f} us a step"
            print(
                f"c-9 lockstep over Zenoh, {args.steps} steps, {name}: {rate} steps/s, telemetry {telemetry}{per_step}"
            )
    ratio = _mean(watched) / _mean(bare)
    result = {
        "scenario": "c-9",
        "steps": args.steps,
        "runs": runs,
        "bare_steps_per_s_mean": round(_mean(bare), 1),
        "monitored_steps_per_s_mean": round(_mean(watched), 1),
        "monitored_over_bare": round(ratio, 3),
        "same_trajectory_sha256": len(hashes) == 1,
        "load_average_at_end": list(os.getloadavg()),
    }
    print(
        f"no monitor: {result['bare_steps_per_s_mean']} steps/s; one monitor attached: "
        f"{result['monitored_steps_per_s_mean']} steps/s ({(1.0 - ratio) * 100.0:.1f} % slower); "
        f"same trajectory: {result['same_trajectory_sha256']}"
    )
    out.mkdir(parents=True, exist_ok=True)
    (out / "monitor_bench.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print(f"written {out / 'monitor_bench.json'}", file=sys.stderr)
    return 0
