"""Fixtures for the system tests: a tiny pattern, and leftover clean-up by pid (tests/helpers/processes.py)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.helpers.processes import kill_all, pid_running

TINY_TREE = "label,pred,dist_cm,bearing_deg\n0,-1,-1,-1\n1,0,0,0\n2,1,60,0\n3,1,60,180\n"
"""Three labels: one on the station spot, two 60 cm either side of it (forms in under 20 s of robot time)."""


@pytest.fixture
def tiny_pattern(tmp_path: Path) -> Path:
    path = tmp_path / "tiny3.tree.csv"
    path.write_text(TINY_TREE, encoding="utf-8")
    return path


@pytest.fixture
def reaper() -> Iterator[list[int]]:
    """A list a test appends the pids it started to; whatever still runs at the end is SIGKILLed."""
    pids: list[int] = []
    yield pids
    kill_all(pid for pid in pids if pid_running(pid))
