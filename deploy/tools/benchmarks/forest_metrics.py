"""What measuring a forest costs: :meth:`deploy.experiment.metrics.Metrics.record` per step, on hand-made records.

``python -m deploy.tools.benchmarks.forest_metrics [--steps N] [--json FILE]`` measures the metrics of one step
(the forest's and every tree's measures) on forest120 (20 stations) with 100 and 120 robots, each jittering within
5 cm of a position of its own (in shuffled order, as a swarm's ids are), once with the plain per-label search and
once with the grid search large swarms take (:data:`deploy.experiment.metrics.GRID_FROM_PAIRS`); both must give the
same summary. Then pattern c's one tree with 9 robots, and the share of its metrics' time its tree's measures take.
No world and no firmware run: the records are made first and only the measuring is timed. It prints figures and
writes them as JSON; nothing asserts on time.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import time
from pathlib import Path
from typing import Any

from agent.forest import Forest
from agent.fsm import State
from deploy.config.patterns import resolve_forest
from deploy.config.scenario import default_scenario, scenario_tree
from deploy.experiment.metrics import Metrics, pattern_labels
from deploy.experiment.summary import MetricsSummary
from worldsim.params import WorldParams
from worldsim.world import RobotColumns

JOINED = int(State.JOINED)


def records(forest: Forest, robots: int, steps: int, seed: int = 1) -> list[RobotColumns]:
    """``steps`` records of ``robots`` Joined robots, each within 5 cm of its label's position, ids shuffled."""
    rng = random.Random(seed)
    labels = list(pattern_labels(forest, robots))[:robots]
    rng.shuffle(labels)
    positions = [forest.position_cm(label) for label in labels]
    n = len(labels)
    ids = tuple(range(forest.n_stations, forest.n_stations + n))
    made = []
    for _ in range(steps):
        made.append(
            RobotColumns(
                ids,
                tuple(x + rng.uniform(-5.0, 5.0) for x, _ in positions),
                tuple(y + rng.uniform(-5.0, 5.0) for _, y in positions),
                (0.0,) * n,
                (JOINED,) * n,
                tuple(labels),
                tuple(rng.uniform(0.5, 1.0) for _ in range(n)),
                (True,) * n,
            )
        )
    return made


def measure(forest: Forest, made: list[RobotColumns], grid: bool) -> tuple[float, float, MetricsSummary]:
    """Seconds per step of Metrics.record and of its per-tree part, and the summary (grid search on or off)."""
    metrics = Metrics(forest, WorldParams(), len(made[0].robot_id))
    if not grid:
        metrics.grid_from_pairs = sys.maxsize
    trees = metrics.trees
    tree_s = 0.0
    record_trees = trees.record

    def timed(*args: Any) -> None:
        nonlocal tree_s
        start = time.perf_counter()
        record_trees(*args)
        tree_s += time.perf_counter() - start

    trees.record = timed  # type: ignore[method-assign,assignment]  # (times its share, the same measuring)
    start = time.perf_counter()
    for step, columns in enumerate(made):
        metrics.record(step, columns)
    total_s = time.perf_counter() - start
    return total_s / len(made), tree_s / len(made), metrics.summary()


def bench(steps: int) -> dict[str, Any]:
    forest = resolve_forest("forest120")
    figures: dict[str, Any] = {"steps": steps, "forest": []}
    for robots in (100, 120):
        made = records(forest, robots, steps)
        plain_s, _, plain = measure(forest, made, grid=False)
        grid_s, tree_s, gridded = measure(forest, made, grid=True)
        if plain != gridded:
            raise AssertionError("the grid search and the plain search disagree")
        row = {
            "pattern": "forest120",
            "stations": forest.n_stations,
            "robots": robots,
            "plain_us_per_step": round(plain_s * 1e6, 1),
            "grid_us_per_step": round(grid_s * 1e6, 1),
            "trees_us_per_step": round(tree_s * 1e6, 1),
        }
        figures["forest"].append(row)
        print(
            f"forest120, {forest.n_stations} stations, {robots} robots, {steps} steps: Metrics.record "
            f"{row['plain_us_per_step']} us a step with the plain search, {row['grid_us_per_step']} us with the "
            f"grid (of which {row['trees_us_per_step']} us the trees' measures)",
            flush=True,
        )
    one = Forest.of_tree(scenario_tree(default_scenario("c")))
    made = records(one, 9, steps)
    total_s, tree_s, _ = measure(one, made, grid=True)
    figures["one_tree"] = {
        "pattern": "c",
        "robots": 9,
        "us_per_step": round(total_s * 1e6, 1),
        "tree_us_per_step": round(tree_s * 1e6, 1),
    }
    print(
        f"pattern c, one tree, 9 robots, {steps} steps: Metrics.record {figures['one_tree']['us_per_step']} us a "
        f"step, of which {figures['one_tree']['tree_us_per_step']} us the tree's measures",
        flush=True,
    )
    return figures


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m deploy.tools.benchmarks.forest_metrics", description=__doc__)
    parser.add_argument("--steps", type=int, default=2000, help="records per measurement (default 2000)")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args(argv)
    if args.steps < 1:
        print(f"forest_metrics: --steps {args.steps}: must be at least 1", file=sys.stderr)
        return 2
    figures = bench(args.steps)
    if args.json is not None:
        args.json.write_text(json.dumps(figures, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
