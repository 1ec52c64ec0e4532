"""The lines the launcher, the world and the agents exchange: what one says, the other reads back."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from protocol.contract import (
    ProcessExit,
    parse_agent_exit,
    parse_world_step,
    world_step_line,
)


@given(st.integers(min_value=0, max_value=10**9))
def test_a_world_step_line_reads_back_as_its_step(step: int) -> None:
    assert parse_world_step(world_step_line(step)) == step


def test_the_world_says_done_once_its_steps_are_over_and_other_lines_are_not_steps() -> None:
    assert parse_world_step(world_step_line(None)) == "done"
    for line in ("swarmfw-world-step", "swarmfw-world-step -3", "swarmfw-world-step 1e3", "step 4", ""):
        assert parse_world_step(line) is None


def test_an_agent_exit_line_reads_back_and_a_bad_one_is_none() -> None:
    exit_line = ProcessExit(robot=3, pid=4242, status=3).line()
    assert parse_agent_exit(exit_line) == ProcessExit(3, 4242, 3)
    assert parse_agent_exit(exit_line.replace("4242", '"x"')) is None
