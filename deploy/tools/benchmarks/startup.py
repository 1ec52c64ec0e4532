"""The start-up benchmark: agents forked by the zygote against agents that each start a fresh interpreter.

For each number of agents, :func:`bench_startup` runs the same short lockstep run over Zenoh twice, one start after the
other (pattern c; robots beyond its 9 labels stay Free), and prints, side by side: the seconds from the launcher's call
until the world's first step (when the world says every agent is alive), until the world listened, until every agent
process was started, and each agent's memory once the run steps (``/proc``: resident, proportional, private MiB;
the zygote's own proportional share is counted apart, and once more spread over the agents). The machine is shared:
compare the two starts of one run rather than figures across runs.

``python -m deploy.tools.benchmarks.startup [--agents 10,100] [--repeat K] [--out DIR]`` writes ``DIR/startup.json``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import re
import statistics
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from base.errors import SwarmfwError
from deploy.config.scenario import apply_overrides, default_scenario
from deploy.processes import zygote as zygotes
from deploy.processes.launcher import run_zenoh
from deploy.tools.benchmarks.common import say
from deploy.tools.proc_memory import FIGURES, MIB, children_of, rollup_bytes, status_bytes

ROBOT_STEPS = 6000
"""Each run has this many agent-steps (10 agents: 600 steps, 100: 60), a few seconds of stepping at either size."""
SETTLE_S = 0.5
"""How long after the world's first trace rows the memory is read (every agent has ticked by then)."""


def _memory(pid: int) -> dict[str, int]:
    try:
        return status_bytes(Path(f"/proc/{pid}/status").read_text()) | rollup_bytes(
            Path(f"/proc/{pid}/smaps_rollup").read_text()
        )
    except OSError:
        return {}


class _Reader:
    """Reads every agent's memory (and the zygote's) once, ``SETTLE_S`` after the run's trace has its first rows."""

    def __init__(self, trace: Path) -> None:
        self._trace = trace
        self.agents: list[dict[str, int]] = []
        self.zygote: dict[str, int] = {}
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    def watch(self, pids: Sequence[int]) -> None:
        self._thread = threading.Thread(target=self._read, args=(list(pids),), daemon=True)
        self._thread.start()

    def _read(self, pids: list[int]) -> None:
        while not self._stepping():
            if self._stop.wait(0.05):
                return
        if self._stop.wait(SETTLE_S):
            return
        world, agents = pids[0], set(pids[1:])
        self.agents = [sample for pid in agents if (sample := _memory(pid))]
        for pid in children_of(os.getpid()):
            if pid not in agents and pid != world and b"zygote" in Path(f"/proc/{pid}/cmdline").read_bytes():
                self.zygote = _memory(pid)

    def _stepping(self) -> bool:
        try:
            with self._trace.open("rb") as file:
                return len(file.read(4096).splitlines()) > 1  # a header and rows: the world steps
        except OSError:
            return False

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()


ALIVE = re.compile(r"swarmfw world: \d+ agents alive after")
"""The world's line (``--progress``) the moment every agent is alive, just before its first step."""
CHATTER = re.compile(rb"swarmfw world: (step \d|outputs in|\d+ agents alive)|swarmfw run: watch it live")
"""Progress lines of the runs, kept out of the benchmark's output (anything else on stderr is passed on)."""


@contextlib.contextmanager
def _stderr_marks(marks: dict[str, float]) -> Iterator[None]:
    """While inside, this process's fd 2 (which the world inherits) goes through a pipe: ``marks["alive"]`` is the
    ``time.monotonic()`` of the world's every-agent-alive line; every line is passed on to the real stderr."""
    saved = os.dup(2)
    read_fd, write_fd = os.pipe()
    os.dup2(write_fd, 2)
    os.close(write_fd)

    def pump() -> None:
        with os.fdopen(read_fd, "rb") as stream:
            for line in stream:
                if "alive" not in marks and ALIVE.search(line.decode(errors="replace")):
                    marks["alive"] = time.monotonic()
                if not CHATTER.match(line):
                    os.write(saved, line)

    reader = threading.Thread(target=pump, daemon=True)
    reader.start()
    try:
        yield
    finally:
        os.dup2(saved, 2)  # the pipe's last writer here is gone; the reader ends once the children's copies are
        os.close(saved)
        reader.join(timeout=5.0)


def bench_start(agents: int, out: Path, zygote: bool) -> dict[str, Any]:
    """One lockstep run of ``agents`` agent processes (the station and agents - 1 robots), started one way."""
    steps = max(ROBOT_STEPS // agents, 10)
    scenario = apply_overrides(default_scenario("c"), robots=agents - 1, steps=steps, seed=1)
    timings: dict[str, float] = {}
    run_dir = out / f"agents{agents}-{'zygote' if zygote else 'fresh'}"
    reader = _Reader(run_dir / "trace.csv")
    marks: dict[str, float] = {}
    called = time.monotonic()
    try:
        with _stderr_marks(marks):
            summary = run_zenoh(
                dataclasses.replace(scenario, transport="zenoh", clock="lockstep"),
                run_dir,
                progress=True,  # the world says when every agent is alive
                on_start=reader.watch,
                zygote=zygote,
                timings=timings,
                secure=True,
            )
    finally:
        reader.stop()
    if "alive" not in marks:
        raise SwarmfwError("the world never said that every agent was alive")
    result: dict[str, Any] = {
        "agents": agents,
        "zygote": zygote,
        "steps": steps,
        "to_first_step_s": round(marks["alive"] - called, 2),
        "world_listening_s": timings["listening_s"],
        "agents_started_s": timings["started_s"],
        "world_start_wait_s": round(float(summary["start_wait_s"]), 2),
        "steps_per_s": summary["steps_per_s"],
        "trajectory_sha256": summary["trajectory_sha256"],
        "agents_sampled": len(reader.agents),
    }
    for figure in FIGURES:
        values = [sample[figure] / MIB for sample in reader.agents if figure in sample]
        result[f"agent_{figure}_mib_mean"] = round(sum(values) / len(values), 1) if values else None
    zygote_pss = reader.zygote.get("pss", 0) / MIB
    result["zygote_pss_mib"] = round(zygote_pss, 1) if reader.zygote else None
    if result["agent_pss_mib_mean"] is not None and reader.agents:
        result["agent_pss_mib_with_zygote_share"] = round(result["agent_pss_mib_mean"] + zygote_pss / agents, 1)
    return result


def bench_startup(out: Path, agent_counts: Sequence[int], repeat: int = 1) -> dict[str, Any]:
    """Both starts, ``repeat`` times in turn, for each count in ``agent_counts``: the figures of each run, and for
    each count the medians and the ratios of the medians, zygote / fresh."""
    if not zygotes.available():
        raise SwarmfwError("this platform cannot fork agents from a zygote (Linux only)")
    levels: list[dict[str, Any]] = []
    medians: list[dict[str, Any]] = []
    for agents in agent_counts:
        runs: dict[bool, list[dict[str, Any]]] = {True: [], False: []}
        for _ in range(repeat):
            for zygote in (True, False):
                level = bench_start(agents, out, zygote)
                runs[zygote].append(level)
                levels.append(level)
                say(
                    f"start-up, {agents:>3} agents, {'zygote' if zygote else 'fresh '}: first step after "
                    f"{level['to_first_step_s']} s (world listening {level['world_listening_s']} s); per agent "
                    f"resident {level['agent_rss_mib_mean']}, proportional {level['agent_pss_mib_mean']}, private "
                    f"{level['agent_private_mib_mean']} MiB"
                    + (f" (zygote {level['zygote_pss_mib']} MiB proportional)" if zygote else "")
                )
        row: dict[str, Any] = {"agents": agents, "runs": repeat}
        for key in MEDIANS:
            for zygote, name in ((True, "zygote"), (False, "fresh")):
                row[f"{name}_{key}"] = _median([run[key] for run in runs[zygote]])
            row[f"ratio_{key}"] = _ratio(row[f"zygote_{key}"], row[f"fresh_{key}"])
        row["same_trajectory"] = len({run["trajectory_sha256"] for run in runs[True] + runs[False]}) == 1
        medians.append(row)
        say(
            f"  {agents} agents, median of {repeat}: first step {row['zygote_to_first_step_s']} s with the zygote, "
            f"{row['fresh_to_first_step_s']} s fresh ({row['ratio_to_first_step_s']}); proportional "
            f"{row['zygote_agent_pss_mib_mean']} / {row['fresh_agent_pss_mib_mean']} MiB, private "
            f"{row['zygote_agent_private_mib_mean']} / {row['fresh_agent_private_mib_mean']} MiB; same trajectory: "
            f"{row['same_trajectory']}"
        )
    return {"medians": medians, "levels": levels}


MEDIANS = ("to_first_step_s", "agent_pss_mib_mean", "agent_private_mib_mean", "agent_rss_mib_mean")
"""The figures compared, zygote against fresh."""


def _median(values: Sequence[Any]) -> float | None:
    known = sorted(float(value) for value in values if value is not None)
    return round(statistics.median(known), 2) if known else None


def _ratio(forked: float | None, fresh: float | None) -> float | None:
    return round(forked / fresh, 2) if forked and fresh else None


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m deploy.tools.benchmarks.startup", description=__doc__)
    parser.add_argument("--agents", default="10,100", help="agent process counts, comma-separated (default 10,100)")
    parser.add_argument("--repeat", type=int, default=1, help="runs of each start, in turn (default 1)")
    parser.add_argument("--out", type=Path, default=Path("out/bench-startup"), help="output directory")
    args = parser.parse_args(argv)
    try:
        counts = [int(part) for part in args.agents.split(",")]
        if any(count < 2 for count in counts):
            raise ValueError
    except ValueError:
        print(f"startup: error: --agents {args.agents!r}: counts of 2 or more, comma-separated", file=sys.stderr)
        return 2
    if args.repeat < 1:
        print(f"startup: error: --repeat {args.repeat}: at least 1", file=sys.stderr)
        return 2
    try:
        result = bench_startup(args.out, counts, args.repeat)
    except SwarmfwError as err:
        print(f"startup: error: {err}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "startup.json"
    path.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    say(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
