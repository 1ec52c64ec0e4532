"""The built-in patterns, and how a pattern named on the command line or in a scenario becomes a tree.

A pattern spec is either a built-in name or a path to a CSV file holding a tree table or a point cloud
(:mod:`deploy.config.pattern_files`). The built-ins are the four evaluation patterns a..d of the paper's Fig. 4, as tree
tables, and fig2, the point cloud of Fig. 2 turned into a tree by Algorithm 1. They ship as package data in
``deploy/config/patterns/``. The built-in forests (:data:`BUILTIN_FORESTS`, clouds of several charging stations) and
forest files are read by :func:`resolve_forest` (what runs use); :func:`resolve_pattern` takes one station only.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from agent.forest import Forest
from agent.tree import Tree
from base.errors import SwarmfwError
from base.geometry import Segment
from deploy.config.pattern_files import load_tree_file, parse_forest_csv, parse_pattern_csv, read_pattern_file

_BUILTIN_FILES = {
    "a": "a.tree.csv",
    "b": "b.tree.csv",
    "c": "c.tree.csv",
    "d": "d.tree.csv",
    "fig2": "fig2.points.csv",
}

_BUILTIN_FOREST_FILES = {
    "forest25": "forest25.points.csv",
    "forest50": "forest50.points.csv",
    "forest75": "forest75.points.csv",
    "forest100": "forest100.points.csv",
    "forest100s12": "forest100s12.points.csv",
    "forest120": "forest120.points.csv",
}

BUILTIN_PATTERNS: tuple[str, ...] = tuple(_BUILTIN_FILES)
"""The built-in patterns of one station (what a run takes)."""
BUILTIN_FORESTS: tuple[str, ...] = tuple(_BUILTIN_FOREST_FILES)
"""The built-in forests, positions 100 cm apart on a grid, stations among them: forestN has N positions (robots), on
7, 10, 15, 20 stations for N = 25, 50, 75, 100 (the follow-up paper's ratios) and 20 for 120; forest100s12 has 100 on
12 (denser: every tree at most 9 positions)."""
_BUILTIN_DIR = Path(__file__).resolve().parent / "patterns"
_ALL_FILES = {**_BUILTIN_FILES, **_BUILTIN_FOREST_FILES}


def resolve_pattern(spec: str, walls: Sequence[Segment] = ()) -> Tree:
    """The tree of a built-in pattern name or of a CSV file (tree table or point cloud) of one station, around
    ``walls`` (segments in the world frame)."""
    if spec in _ALL_FILES:
        return parse_pattern_csv(_builtin_text(spec), f"built-in pattern {spec}", walls)
    if os.path.exists(spec):
        return load_tree_file(spec, walls)
    raise SwarmfwError(f"{spec!r} is neither a built-in pattern ({', '.join(BUILTIN_PATTERNS)}) nor an existing file")


def resolve_forest(spec: str, walls: Sequence[Segment] = ()) -> Forest:
    """The forest of a built-in name or of a CSV file, of any number of stations (a tree table: one tree), around
    ``walls`` (segments in the world frame)."""
    if spec in _ALL_FILES:
        return parse_forest_csv(_builtin_text(spec), f"built-in pattern {spec}", walls)
    if os.path.exists(spec):
        return parse_forest_csv(read_pattern_file(spec), spec, walls)
    names = ", ".join((*BUILTIN_PATTERNS, *BUILTIN_FORESTS))
    raise SwarmfwError(f"{spec!r} is neither a built-in pattern ({names}) nor an existing file")


def _builtin_text(name: str) -> str:
    return (_BUILTIN_DIR / _ALL_FILES[name]).read_text(encoding="utf-8")
