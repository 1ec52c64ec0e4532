"""The README's fault-injection example runs as printed there (the README shows this very function)."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest

from deploy.testing import SwarmFactory


def test_a_killed_robot_is_replaced_and_nobody_runs_empty(swarm: SwarmFactory) -> None:
    s = swarm("c", robots=9, seed=5, steps=4000, faults=["kill=3@2500"])
    s.run_to(2600)
    assert not s.run.exp.world.alive(3)  # in process you can look inside at any step
    s.inject("loss=0.1@3000-3500")  # and add faults at steps not run yet
    summary = s.finish()
    assert summary["depleted"] == 0  # the killed robot does not count as depleted
    assert summary["faults"]["robots"]["killed"] == {"3": [2500]}
    assert any(row.robot == 3 and row.state == -1 for row in s.trace())  # shown as off, never as Joined


# 4000 steps: make test runs it, make test-fast does not (marked here, not by a decorator: the README shows the
# function's source as it is)
pytest.mark.slow(test_a_killed_robot_is_replaced_and_nobody_runs_empty)


def test_the_readme_shows_the_example_as_it_runs() -> None:
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    source = inspect.getsource(test_a_killed_robot_is_replaced_and_nobody_runs_empty)
    assert source in readme
