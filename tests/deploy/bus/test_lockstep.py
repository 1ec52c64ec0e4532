"""The lockstep world's step: each live, unpaused agent is sent its reading and the step waits for its answer; a
laggard is counted and idles, a bad answer is counted and never acted on, an agent that goes is not waited for."""

from __future__ import annotations

from pathlib import Path

import pytest
import zenoh

from base.hal import Telemetry, TickInputs, TickOutputs
from deploy.bus.lockstep import LockstepAgents, LockstepShell
from deploy.bus.zenoh_config import StopFlag
from deploy.config.scenario import apply_overrides, default_scenario
from deploy.experiment.experiment import Experiment
from protocol import keys
from protocol.envelope import decode_sensor, encode_actuator
from tests.deploy.bus.fakes import Session, arriving

RUN = "lockstep-test"
STEP = 4


def command(left_cm_s: float) -> TickOutputs:
    return TickOutputs(left_cm_s, 0.0, (), False, Telemetry(0, 1))


@pytest.fixture
def shell(tmp_path: Path) -> LockstepShell:
    scenario = apply_overrides(default_scenario("c"), robots=3, steps=10, seed=1, transport="zenoh")
    exp = Experiment(scenario, tmp_path / "out")
    ids = frozenset(exp.world.ids)
    session = Session()
    shell = LockstepShell(session, RUN, exp, ids, StopFlag(), deadline_s=2.0, max_speed_cm_s=10.0)  # type: ignore[arg-type]
    shell.live = set(ids)
    return shell


def answers(shell: LockstepShell, rid: int, *commands: TickOutputs) -> None:
    """Robot ``rid`` answers every reading it is sent at once, with ``commands`` in turn (for the step it read)."""

    def on_reading(payload: bytes) -> None:
        step, _ = decode_sensor(payload)
        for outputs in commands:
            shell._on_actuator(arriving(keys.actuator(RUN, rid), encode_actuator(step, outputs)))

    shell._session.publishers[keys.sensor(RUN, rid)].on_put = on_reading  # type: ignore[attr-defined]


def readings_sent(shell: LockstepShell, rid: int) -> int:
    return len(shell._session.publishers[keys.sensor(RUN, rid)].sent)  # type: ignore[attr-defined]


def step(shell: LockstepShell) -> dict[int, TickOutputs]:
    inputs = {rid: TickInputs(STEP, (), 1.0) for rid in sorted(shell.live)}
    return LockstepAgents(shell).answer(STEP, inputs)


def test_the_step_returns_every_answer_and_counts_the_laggard(shell: LockstepShell) -> None:
    answers(shell, 0, command(0.0))
    answers(shell, 1, command(1.0))  # robot 2 never answers; robot 3 is paused
    shell.paused.add(3)
    outputs = step(shell)
    assert outputs == {0: command(0.0), 1: command(1.0)}
    assert [readings_sent(shell, rid) for rid in (0, 1, 2, 3)] == [1, 1, 1, 0]  # a paused firmware reads nothing
    assert shell.stats.lagging_ticks == 1
    assert shell.barrier is None  # between steps nothing waits


def test_a_bad_answer_is_counted_and_the_step_waits_for_the_good_one(shell: LockstepShell) -> None:
    for rid in (0, 2, 3):
        answers(shell, rid, command(0.0))
    answers(shell, 1, command(50.0), command(5.0))  # too fast for a 10 cm/s robot, then within its limit
    assert step(shell)[1] == command(5.0)
    assert shell.stats.rejected == {"outputs": {"too_fast": 1}}
    assert shell.stats.lagging_ticks == 0


def test_a_robot_that_answers_only_badly_idles_and_lags(shell: LockstepShell) -> None:
    for rid in (0, 2, 3):
        answers(shell, rid, command(0.0))
    answers(shell, 1, command(50.0))
    shell.deadline_s = 0.05
    assert 1 not in step(shell)
    assert shell.stats.lagging_ticks == 1 and shell.stats.decode_errors == 1


def test_an_agent_whose_token_goes_is_not_waited_for(shell: LockstepShell) -> None:
    for rid in (0, 1, 3):
        answers(shell, rid, command(0.0))

    def gone(_payload: bytes) -> None:  # robot 2's process dies with its reading in flight
        shell._on_alive(arriving(keys.alive(RUN, 2), kind=zenoh.SampleKind.DELETE))

    shell._session.publishers[keys.sensor(RUN, 2)].on_put = gone  # type: ignore[attr-defined]
    assert sorted(step(shell)) == [0, 1, 3]
    assert shell.stats.lagging_ticks == 0  # dropped from the barrier, not lagging
    assert shell.stats.agents_lost == 0 and 2 not in shell.live  # silent, not lost: its process may be there
