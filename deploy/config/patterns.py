"""The built-in patterns, and how a pattern named on the command line or in a scenario becomes a tree.

A pattern spec is either a built-in name or a path to a CSV file holding a tree table or a point cloud
(:mod:`deploy.config.pattern_files`). The built-ins are the four evaluation patterns a..d of the paper's Fig. 4, as tree
tables, and fig2, the point cloud of Fig. 2 turned into a tree by Algorithm 1. They ship as package data in
``deploy/config/patterns/``.
"""

from __future__ import annotations

import os
from pathlib import Path

from agent.tree import Tree
from base.errors import SwarmfwError
from deploy.config.pattern_files import load_tree_file, parse_pattern_csv

_BUILTIN_FILES = {
    "a": "a.tree.csv",
    "b": "b.tree.csv",
    "c": "c.tree.csv",
    "d": "d.tree.csv",
    "fig2": "fig2.points.csv",
}

BUILTIN_PATTERNS: tuple[str, ...] = tuple(_BUILTIN_FILES)
_BUILTIN_DIR = Path(__file__).resolve().parent / "patterns"


def resolve_pattern(spec: str) -> Tree:
    """The tree of a built-in pattern name or of a CSV file (tree table or point cloud)."""
    if spec in _BUILTIN_FILES:
        text = (_BUILTIN_DIR / _BUILTIN_FILES[spec]).read_text(encoding="utf-8")
        return parse_pattern_csv(text, f"built-in pattern {spec}")
    if os.path.exists(spec):
        return load_tree_file(spec)
    raise SwarmfwError(f"{spec!r} is neither a built-in pattern ({', '.join(BUILTIN_PATTERNS)}) nor an existing file")
