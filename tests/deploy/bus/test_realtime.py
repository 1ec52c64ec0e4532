"""The real-time world's radio proxy: broadcasts inside actuator envelopes and raw frames on a radio tx key both go
on the air when they arrive, stamped in each receiver's frame; the command kept for the next step has none."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import zenoh

from base.hal import Telemetry, TickOutputs
from deploy.bus.radio_log import Stamps
from deploy.bus.realtime import ARRAY_FANOUT, RealtimeShell
from deploy.bus.zenoh_config import StopFlag
from deploy.config.scenario import apply_overrides, default_scenario
from deploy.experiment.experiment import Experiment
from protocol import keys, radio
from protocol.envelope import decode_radio_rx_batch, encode_actuator
from tests.deploy.bus.fakes import Recorder, Session, arriving
from tests.helpers.processes import wait_until

RUN = "proxy-test"
BEACON = radio.encode(radio.Beacon(3, 1, 1.0))


def make_shell(out: Path, array_fanout: float = ARRAY_FANOUT) -> RealtimeShell:
    scenario = apply_overrides(default_scenario("c"), robots=3, steps=10, seed=1, transport="zenoh")
    exp = Experiment(scenario, out)
    ids = frozenset(exp.world.ids)
    session = Session()
    shell = RealtimeShell(session, RUN, exp, ids, StopFlag(), radio_flush_s=60.0, array_fanout=array_fanout)  # type: ignore[arg-type]
    shell.live = set(ids)
    return shell


@pytest.fixture(params=["frames", "arrays"])
def shell(request: pytest.FixtureRequest, tmp_path: Path) -> RealtimeShell:
    """Both ways of stamping: frame by frame (a swarm this small) and as arrays (a crowded radio: here always)."""
    return make_shell(tmp_path / "out", ARRAY_FANOUT if request.param == "frames" else 0.0)


def heard(shell: RealtimeShell, rid: int) -> list[tuple[int, bytes]]:
    """Every frame robot ``rid`` was sent so far, as (sender, payload)."""
    recorder: Recorder = shell._session.publishers[keys.radio_rx(RUN, rid)]  # type: ignore[attr-defined]
    return [(frame.sender, frame.payload) for batch in recorder.sent for frame in decode_radio_rx_batch(batch)]


def flushed(shell: RealtimeShell, receivers: tuple[int, ...]) -> None:
    shell.radio.start()
    try:
        shell.radio.flush_now()
        wait_until(lambda: all(heard(shell, rid) for rid in receivers), 10.0, poll_s=0.01)
    finally:
        shell.radio.close()


def stamps_now(shell: RealtimeShell) -> Stamps | None:
    """The stamps the shell would stamp a broadcast with now (None: frame by frame)."""
    return shell._stamps(*shell._exp.air())


def actuator(tick: int, broadcasts: tuple[bytes, ...], left_cm_s: float = 1.0) -> zenoh.Sample:
    outputs = TickOutputs(left_cm_s, 0.0, broadcasts, False, Telemetry(0, 1))
    return arriving(keys.actuator(RUN, 1), encode_actuator(tick, outputs))


def raw_frame(rid: int) -> zenoh.Sample:
    return arriving(keys.radio_tx(RUN, rid), BEACON)


def test_broadcasts_inside_an_actuator_envelope_reach_every_robot_in_range_and_leave_the_command(
    shell: RealtimeShell,
) -> None:
    shell._on_actuator(actuator(5, (BEACON,)))
    flushed(shell, (0, 2, 3))  # the start cluster: every robot hears every other
    for rid in (0, 2, 3):
        assert heard(shell, rid) == [(1, BEACON)]
    assert heard(shell, 1) == []  # a robot does not hear itself
    tick, command = shell.latest[1]
    assert (tick, command.broadcasts, command.wheel_left_cm_s) == (5, (), 1.0)


def test_an_older_command_is_not_kept_but_its_broadcasts_still_go_out(shell: RealtimeShell) -> None:
    shell._on_actuator(actuator(7, (), left_cm_s=2.0))
    shell._on_actuator(actuator(6, (BEACON,), left_cm_s=3.0))  # arrived late: sent before tick 7's
    flushed(shell, (2,))
    assert heard(shell, 2) == [(1, BEACON)]
    assert shell.latest[1][0] == 7 and shell.latest[1][1].wheel_left_cm_s == 2.0


def test_a_raw_frame_on_a_radio_tx_key_goes_on_the_air_like_a_broadcast(shell: RealtimeShell) -> None:
    shell._on_radio_tx(raw_frame(2))
    flushed(shell, (0, 1, 3))
    for rid in (0, 1, 3):
        assert heard(shell, rid) == [(2, BEACON)]
    assert 2 not in shell.latest  # a raw frame is no command


def test_nothing_goes_on_the_air_from_a_robot_that_is_not_live(shell: RealtimeShell) -> None:
    shell.live.discard(1)
    shell._on_actuator(actuator(5, (BEACON,)))
    shell._on_radio_tx(raw_frame(1))
    shell._on_radio_tx(raw_frame(2))  # a live one, to know the flush went out
    flushed(shell, (0, 3))
    assert heard(shell, 0) == heard(shell, 3) == [(2, BEACON)]
    assert heard(shell, 1) == []  # nor is a robot that is not live sent anything


def test_a_fresh_process_s_commands_count_from_its_own_first(shell: RealtimeShell) -> None:
    shell._on_actuator(actuator(7, (), left_cm_s=2.0))
    shell._on_alive(arriving(keys.alive(RUN, 1)))  # a restarted process declares its token anew
    shell._on_actuator(actuator(0, (), left_cm_s=3.0))  # it counts its ticks from 0
    assert shell.latest[1][0] == 0 and shell.latest[1][1].wheel_left_cm_s == 3.0


def test_both_ways_hand_every_receiver_the_same_frames_and_count_them_alike(tmp_path: Path) -> None:
    shells = [make_shell(tmp_path / "frames"), make_shell(tmp_path / "arrays", 0.0)]
    for shell in shells:
        for tick, sender in enumerate((1, 2, 3, 0, 1)):
            if sender == 1:
                shell._on_actuator(actuator(tick, (BEACON,)))
            else:
                shell._on_radio_tx(raw_frame(sender))
        flushed(shell, (0, 1, 2, 3))
    frames, arrays = shells
    assert stamps_now(frames) is None and stamps_now(arrays) is not None
    assert [heard(frames, rid) for rid in range(4)] == [heard(arrays, rid) for rid in range(4)]
    assert frames._exp.air()[1].stats == arrays._exp.air()[1].stats
    assert arrays._exp.air()[1].stats.delivered == 15  # five broadcasts, three receivers each


def test_a_medium_that_draws_is_stamped_frame_by_frame(tmp_path: Path) -> None:
    shell = make_shell(tmp_path / "out", 0.0)
    medium = shell._exp.air()[1]
    medium.set_faults(dataclasses.replace(medium.faults, loss_probability=0.5))
    assert stamps_now(shell) is None  # the loss fault draws for every frame: the medium stamps them
    shell._exp.advance({})  # a step later, the fault off again: arrays
    medium.set_faults(dataclasses.replace(medium.faults, loss_probability=0.0))
    assert stamps_now(shell) is not None
