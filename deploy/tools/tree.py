"""``swarmfw tree FILE_OR_NAME [--json]``: build and print the tree model of a pattern (Algorithm 1, Table I).

A bad pattern raises :class:`base.errors.SwarmfwError`, which the ``swarmfw`` dispatcher prints as one line on stderr
with exit status 2.
"""

from __future__ import annotations

import argparse

from deploy.config.pattern_files import format_table, tree_to_json
from deploy.config.patterns import BUILTIN_PATTERNS, resolve_pattern


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog="swarmfw tree", description="Build and print the tree model of a pattern (Algorithm 1, Table I)."
    )
    parser.add_argument(
        "pattern",
        metavar="FILE_OR_NAME",
        help=f"a built-in pattern ({', '.join(BUILTIN_PATTERNS)}) or a CSV file: "
        "a tree table (label,pred,dist_cm,bearing_deg) or a point cloud (x_cm,y_cm, station first)",
    )
    parser.add_argument("--json", action="store_true", help="print a JSON list instead of the table")
    args = parser.parse_args(argv)
    tree = resolve_pattern(args.pattern)
    print(tree_to_json(tree) if args.json else format_table(tree))
    return 0
