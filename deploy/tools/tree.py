"""``swarmfw tree FILE_OR_NAME [--json]``: build and print the tree model of a pattern (Algorithm 1, Table I).

A forest (a pattern of several charging stations) prints one Table I per tree, each with the energy budget of its
charger (:mod:`deploy.config.energy_budget`, with the currents of ``--scenario``) and a warning line on stderr where a
tree has more positions than that; ``--points`` prints the pattern as a point cloud. When the ``--scenario`` has walls,
the tree is the one its run uses: hung around them (:func:`agent.algorithm1.build_forest`). A bad pattern raises
:class:`base.errors.SwarmfwError`, which the ``swarmfw`` dispatcher prints as one line on stderr with exit status 2.
"""

from __future__ import annotations

import argparse
import sys

from agent.forest import Forest
from deploy.config.energy_budget import FORMULA, EnergyBudget
from deploy.config.pattern_files import forest_to_json, forest_to_points_csv, format_forest
from deploy.config.patterns import BUILTIN_FORESTS, BUILTIN_PATTERNS, resolve_forest
from deploy.config.scenario import load_scenario
from worldsim.params import WorldParams
from worldsim.walls import wall_segments


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog="swarmfw tree",
        description="Build and print the tree model of a pattern (Algorithm 1, Table I): one table per charging "
        "station's tree, and how many robots each station's charger keeps alive.",
    )
    parser.add_argument(
        "pattern",
        metavar="FILE_OR_NAME",
        help=f"a built-in pattern ({', '.join((*BUILTIN_PATTERNS, *BUILTIN_FORESTS))}) or a CSV file: "
        "a tree table (label,pred,dist_cm,bearing_deg) or a point cloud (x_cm,y_cm, station first; "
        "or x_cm,y_cm,station with station=1 on every charging station)",
    )
    output = parser.add_mutually_exclusive_group()
    output.add_argument("--json", action="store_true", help="print a JSON list of rows instead of the tables")
    output.add_argument("--points", action="store_true", help="print the pattern as a point cloud (x_cm,y_cm,station)")
    parser.add_argument(
        "--scenario",
        metavar="FILE",
        help="take the currents of the energy budget and the walls (a tree never hangs a position behind one) from "
        "this scenario file or name",
    )
    args = parser.parse_args(argv)
    world = load_scenario(args.scenario).world if args.scenario else WorldParams()
    forest = resolve_forest(args.pattern, wall_segments(world.walls))
    budget = EnergyBudget.of_world(world)
    if args.json:
        print(forest_to_json(forest))
    elif args.points:
        print(forest_to_points_csv(forest), end="")
    else:
        print(format_forest(forest))
        print()
        print("\n".join(budget_lines(forest, budget)))
    for warning in over_budget(forest, budget):
        print(f"swarmfw tree: warning: {warning}", file=sys.stderr)
    return 0


def budget_lines(forest: Forest, budget: EnergyBudget) -> list[str]:
    """The energy budget section: the formula worked out, then one line per tree."""
    lines = [
        f"energy budget per charger: {FORMULA}",
        f"  = {budget.worked()}",
        "  I_c: the charger's current; I_J: a Joined robot's draw (idle + processing); I_T: a travelling robot's",
        "  (idle + drive); D: the share of time the charger charges a robot; m: the share of time a robot travels",
    ]
    robots = budget.robots
    for k, tree in enumerate(forest.trees):
        over = robots is not None and tree.n_labels > robots
        shown = "no limit" if robots is None else robots
        lines.append(f"tree {k}: {tree.n_labels} positions, budget {shown}" + (" (over budget)" if over else ""))
    return lines


def over_budget(forest: Forest, budget: EnergyBudget) -> list[str]:
    """One warning per tree with more positions than its charger keeps alive."""
    robots = budget.robots
    if robots is None:
        return []
    return [
        f"tree {k} has {tree.n_labels} positions, more than the {robots} robots its charger keeps alive"
        for k, tree in enumerate(forest.trees)
        if tree.n_labels > robots
    ]
