"""Silent and gone: a robot whose liveliness goes is silent (body, battery, no commands) until its process is known to
have exited (the launcher's word, or a bound); only gone is lost. A silent robot heard again carries on."""

from __future__ import annotations

from pathlib import Path

import pytest
import zenoh

from deploy.bus.agent_control import ZenohControl
from deploy.bus.lockstep import LockstepShell
from deploy.bus.zenoh_config import StopFlag
from deploy.config.scenario import apply_overrides, default_scenario
from deploy.experiment.experiment import Experiment
from protocol import keys
from protocol.contract import ProcessExit, parse_agent_exit
from tests.deploy.bus.fakes import Session, arriving

RUN = "liveness-test"


@pytest.fixture
def exp(tmp_path: Path) -> Experiment:
    scenario = apply_overrides(default_scenario("c"), robots=3, steps=10, seed=1, transport="zenoh")
    return Experiment(scenario, None)


def make_shell(exp: Experiment, gone_after_s: float | None = None) -> LockstepShell:
    ids = frozenset(exp.world.ids)
    shell = LockstepShell(Session(), RUN, exp, ids, StopFlag(), gone_after_s=gone_after_s)  # type: ignore[arg-type]
    for rid in sorted(ids):
        token(shell, rid, zenoh.SampleKind.PUT)
    return shell


@pytest.fixture
def shell(exp: Experiment) -> LockstepShell:
    return make_shell(exp)


def token(shell: LockstepShell, rid: int, kind: zenoh.SampleKind) -> None:
    shell._on_alive(arriving(keys.alive(RUN, rid), kind=kind))


def boundary(shell: LockstepShell, step: int) -> None:
    shell._liveness_hook(step)


def kinds(exp: Experiment, robot: int) -> list[str]:
    return [event.kind for event in exp.events.events if event.robot == robot]


def test_a_robot_whose_token_goes_is_silent_its_body_stays_and_it_carries_on_when_heard(
    shell: LockstepShell, exp: Experiment
) -> None:
    token(shell, 2, zenoh.SampleKind.DELETE)
    boundary(shell, 5)
    assert shell.silent == {2} and 2 not in shell.live
    exp.advance({})
    assert exp.record_of(0).silent == (2,)  # the records (Rerun, monitors) show it silent
    assert exp.world.alive(2) and 2 not in exp.removed
    assert shell.stats.agents_lost == 0 and shell.stats.agents_silent_steps == [[2, 5]]
    token(shell, 2, zenoh.SampleKind.PUT)  # SIGCONT, or a fresh process: either way it carries on
    boundary(shell, 9)
    assert shell.silent == set() and 2 in shell.live and exp.world.alive(2) and exp.silent == frozenset()
    assert shell.stats.agents_heard_steps == [[2, 9]] and shell.stats.agents_rejoined_steps == []
    assert kinds(exp, 2) == ["silent", "heard"]


def test_a_silent_robot_whose_process_exits_is_lost_and_a_fresh_one_boots_on_a_revived_body(
    shell: LockstepShell, exp: Experiment
) -> None:
    token(shell, 1, zenoh.SampleKind.DELETE)
    boundary(shell, 3)
    shell.agent_exited(1, 4242, -9)
    boundary(shell, 4)
    assert shell.stats.agents_lost == 1 and shell.stats.agents_lost_steps == [[1, 4]]
    assert not exp.world.alive(1) and shell.silent == set()
    token(shell, 1, zenoh.SampleKind.PUT)  # --restart-lost
    boundary(shell, 8)
    assert exp.world.alive(1) and shell.stats.agents_rejoined_steps == [[1, 8]]
    assert kinds(exp, 1) == ["silent", "fault", "rejoined"]


def test_an_exit_told_before_the_token_goes_is_lost_when_it_goes_with_no_silent_step(
    shell: LockstepShell, exp: Experiment
) -> None:
    shell.agent_exited(3, 4243, 1)
    boundary(shell, 2)
    assert exp.world.alive(3)  # its token still stands: nothing yet
    token(shell, 3, zenoh.SampleKind.DELETE)
    boundary(shell, 3)
    assert not exp.world.alive(3) and shell.stats.agents_lost_steps == [[3, 3]]
    assert shell.stats.agents_silent_steps == []


def test_a_token_and_an_exit_within_one_step_are_simply_gone(shell: LockstepShell, exp: Experiment) -> None:
    token(shell, 2, zenoh.SampleKind.DELETE)
    shell.agent_exited(2, 4244, -9)
    boundary(shell, 6)
    assert not exp.world.alive(2) and shell.stats.agents_silent_steps == [] and kinds(exp, 2) == ["fault"]


def test_with_no_launcher_silence_past_the_bound_counts_as_gone(exp: Experiment) -> None:
    shell = make_shell(exp, gone_after_s=0.0)
    token(shell, 2, zenoh.SampleKind.DELETE)
    boundary(shell, 5)
    assert not exp.world.alive(2) and shell.stats.agents_lost == 1
    unbounded = make_shell(Experiment(exp.scenario, None))
    token(unbounded, 2, zenoh.SampleKind.DELETE)
    boundary(unbounded, 5)
    assert unbounded.silent == {2} and unbounded.stats.agents_lost == 0


def test_a_kill_of_a_silent_robot_ends_its_silence_and_its_exit_is_no_loss(
    shell: LockstepShell, exp: Experiment, capsys: pytest.CaptureFixture[str]
) -> None:
    token(shell, 1, zenoh.SampleKind.DELETE)
    boundary(shell, 3)
    assert exp.silent == {1}
    ZenohControl(shell).kill(1)
    assert exp.silent == frozenset()
    shell.agent_exited(1, 4245, -9)
    boundary(shell, 4)
    assert shell.silent == set() and shell.stats.agents_lost == 0
    assert "swarmfw-fault-request" in capsys.readouterr().out


def test_agents_leaving_at_the_end_are_neither_silent_nor_lost(shell: LockstepShell) -> None:
    shell.announce_stop()
    token(shell, 2, zenoh.SampleKind.DELETE)
    shell.agent_exited(3, 4246, 0)
    boundary(shell, 9)
    assert shell.silent == set() and shell.stats.agents_lost == 0 and shell.stats.agents_silent_steps == []


@pytest.mark.parametrize(
    ("line", "parsed"),
    [
        ('swarmfw-agent-exit {"pid": 4242, "robot": 3, "status": -9}', ProcessExit(3, 4242, -9)),
        ('swarmfw-agent-exit {"pid": 4242, "robot": true, "status": -9}', None),
        ('swarmfw-agent-exit {"pid": 4242, "robot": 3}', None),
        ("swarmfw-agent-exit {", None),
        ('swarmfw-fault-request {"action": "kill", "robot": 3}', None),
    ],
)
def test_the_agent_exit_line_round_trips_and_junk_is_no_exit(line: str, parsed: ProcessExit | None) -> None:
    assert parse_agent_exit(line) == parsed
    if parsed is not None:
        assert parsed.line() == line
