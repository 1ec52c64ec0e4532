"""In-process speed of two checkouts, measured alternately: c-9 and 1,000 robots spread, one run at a time.

``python -m deploy.tools.benchmarks.inproc_ab [--rounds K] [--json FILE] TREE [TREE ...]`` runs, in each of K rounds
(default 3), every case of :data:`CASES` once per tree (a checkout of this repository with its own native build, e.g.
main's and a branch's), in a fresh interpreter with ``PYTHONPATH`` and the working directory set to the tree, trees
in order in even rounds and reversed in odd ones, so that none always follows the same one while a shared machine's
load drifts. It prints each run's steps/s and trajectory digest, then per case the median of each tree and its ratio
to the first tree's, and writes every figure as JSON. Runs of one case must have one digest, whatever the tree:
a tree that moves a trajectory is named on stderr and the command exits with status 1.

``python -m deploy.tools.benchmarks.inproc_ab --one CASE STEPS`` runs one case in this interpreter and prints its
figures as one JSON line; under ``valgrind --tool=callgrind`` two such runs of different lengths give the instructions
a step (their difference over the difference of steps), a count the machine's load does not move.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

from base.errors import SwarmfwError, run_command

CASES = {"c9": 3000, "spread1000": 300}
"""Each case and its steps: c-9 (seed 1, trace written), and 1,000 robots of pattern c spread (seed 1, no files)."""


# One run, as source: a tree is run in a fresh interpreter that imports that tree's modules, and a tree from before
# this module (main's, say) has no copy of it. Only what every checkout of the last months has is used.
ONE_RUN = """
import tempfile
from pathlib import Path

import worldsim.radio
from agent.native import running_compiled
from deploy.config.scenario import apply_overrides, default_scenario
from deploy.processes.run import run_inproc
from deploy.tools.benchmarks.common import with_start


def one(case, steps):
    if case == "c9":
        scenario = apply_overrides(default_scenario("c"), robots=9, steps=steps, seed=1)
        with tempfile.TemporaryDirectory(prefix="swarmfw-ab-") as tmp:
            summary = run_inproc(scenario, Path(tmp) / "run", progress=False)
    else:
        scenario = with_start(apply_overrides(default_scenario("c"), robots=1000, steps=steps, seed=1), "spread")
        summary = run_inproc(scenario, None, progress=False)
    return {
        "case": case,
        "steps": steps,
        "steps_per_s": summary["steps_per_s"],
        "trajectory_sha256": summary["trajectory_sha256"],
        "firmware_compiled": running_compiled(),
        "world_compiled": not str(worldsim.radio.__file__).endswith(".py"),
    }
"""
_CHILD = ONE_RUN + "\nimport json, sys\nprint(json.dumps(one(sys.argv[1], int(sys.argv[2]))))\n"


def run_one(case: str, steps: int) -> dict[str, Any]:
    """One run of ``case`` in this process: its steps/s, its digest, and whether firmware and world ran compiled."""
    if case not in CASES:
        raise SwarmfwError(f"unknown case {case!r}: one of {', '.join(CASES)}")
    scope: dict[str, Any] = {}
    exec(compile(ONE_RUN, "<inproc_ab one run>", "exec"), scope)
    figures: dict[str, Any] = scope["one"](case, steps)
    return figures


def run_in(tree: Path, case: str, steps: int) -> dict[str, Any]:
    """One run of ``case`` in a fresh interpreter that imports from ``tree``."""
    done = subprocess.run(
        [sys.executable, "-c", _CHILD, case, str(steps)],
        cwd=tree,
        env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or [f"exit status {done.returncode}"])[-1]
        raise SwarmfwError(f"{case} in {tree} failed: {last}")
    figures: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    return figures


def compare(trees: list[Path], rounds: int) -> dict[str, Any]:
    """Every case in every tree, ``rounds`` times, alternately; the medians and their ratios to the first tree's."""
    runs: dict[str, dict[str, list[float]]] = {case: {str(tree): [] for tree in trees} for case in CASES}
    digests: dict[str, set[str]] = {case: set() for case in CASES}
    for index in range(rounds):
        order = trees if index % 2 == 0 else trees[::-1]
        for case, steps in CASES.items():
            for tree in order:
                figures = run_in(tree, case, steps)
                runs[case][str(tree)].append(float(figures["steps_per_s"]))
                digests[case].add(str(figures["trajectory_sha256"]))
                compiled = f"firmware {'compiled' if figures['firmware_compiled'] else 'pure'}, world " + (
                    "compiled" if figures["world_compiled"] else "pure"
                )
                print(f"round {index + 1} {case} {tree}: {figures['steps_per_s']} steps/s ({compiled})", flush=True)
    result: dict[str, Any] = {"rounds": rounds, "trees": [str(tree) for tree in trees], "cases": {}}
    for case, by_tree in runs.items():
        medians = {tree: statistics.median(values) for tree, values in by_tree.items()}
        first = medians[str(trees[0])]
        ratios = {tree: round(median / first, 2) if first > 0 else None for tree, median in medians.items()}
        result["cases"][case] = {"steps": CASES[case], "runs": by_tree, "medians": medians, "ratios": ratios}
        result["cases"][case]["digests"] = sorted(digests[case])
        for name in by_tree:
            print(f"{case}: {name} median {medians[name]} steps/s ({ratios[name]} x {trees[0]})", flush=True)
    return result


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m deploy.tools.benchmarks.inproc_ab", description=__doc__)
    parser.add_argument("trees", nargs="*", type=Path, help="checkouts to compare (the first is the reference)")
    parser.add_argument("--rounds", type=int, default=3, help="runs of each case in each tree (default 3)")
    parser.add_argument("--json", type=Path, default=Path("out/bench-inproc-ab.json"), help="where the figures go")
    parser.add_argument("--one", nargs=2, metavar=("CASE", "STEPS"), help="run one case here, print it as JSON")
    args = parser.parse_args(argv)
    if args.one is not None:
        case, steps = args.one
        if not steps.isdigit() or int(steps) < 1:
            raise SwarmfwError(f"--one {case} {steps}: STEPS is a positive whole number")
        print(json.dumps(run_one(case, int(steps))))
        return 0
    if not args.trees or args.rounds < 1:
        raise SwarmfwError("give at least one tree to measure, and --rounds >= 1")
    missing = [str(tree) for tree in args.trees if not (tree / "worldsim" / "world.py").exists()]
    if missing:
        raise SwarmfwError(f"not a checkout of this repository: {', '.join(missing)}")
    result = compare([tree.resolve() for tree in args.trees], args.rounds)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {args.json}")
    moved = [case for case, figures in result["cases"].items() if len(figures["digests"]) > 1]
    if moved:
        print(f"trajectories differ between the trees: {', '.join(moved)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(run_command("inproc-ab", main, sys.argv[1:]))
