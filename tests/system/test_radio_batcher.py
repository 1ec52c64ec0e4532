"""The real-time outbox: each receiver's frames go out together, in order, as one envelope; by age, or, once the
world has seen an agent tick, one sensor envelope with its reading and frames just before each of its ticks."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator

import pytest

from base.hal import RadioFrame, TickInputs
from deploy.bus.radio_batcher import ALIGN_AFTER_TICKS, GROUP_S, RadioBatcher
from deploy.processes.agent import tick_phase_s
from protocol.envelope import decode_radio_rx_batch, decode_sensor
from tests.helpers.processes import wait_until


class Recorder:
    """A publisher that keeps every payload it is handed, and when."""

    def __init__(self) -> None:
        self.sent: list[bytes] = []
        self.times: list[float] = []
        self.arrived = threading.Event()

    def put(self, payload: bytes) -> None:
        self.times.append(time.monotonic())
        self.sent.append(payload)
        self.arrived.set()

    def frames(self) -> list[tuple[RadioFrame, ...]]:
        return [decode_radio_rx_batch(payload) for payload in self.sent]

    def readings(self) -> list[tuple[int, TickInputs]]:
        return [decode_sensor(payload) for payload in self.sent]


def frame(sender: int, n: int) -> RadioFrame:
    return RadioFrame(sender, float(n), -float(n), bytes([n]))


@pytest.fixture
def recorders() -> dict[int, Recorder]:
    return {rid: Recorder() for rid in (1, 2, 3)}


@pytest.fixture
def batcher(recorders: dict[int, Recorder]) -> Iterator[RadioBatcher]:
    batcher = RadioBatcher(recorders, flush_s=60.0)  # nothing goes out by age during a test
    batcher.start()
    yield batcher
    batcher.close()


def wait_all(recorders: dict[int, Recorder], rids: tuple[int, ...], count: int) -> None:
    wait_until(lambda: all(len(recorders[rid].sent) >= count for rid in rids), 10.0, poll_s=0.01)


def test_a_flush_sends_one_envelope_per_receiver_in_delivery_order(
    batcher: RadioBatcher, recorders: dict[int, Recorder]
) -> None:
    batcher.add([(1, frame(2, 1)), (2, frame(1, 2)), (1, frame(3, 3))])
    batcher.add([(1, frame(2, 4)), (3, frame(2, 5))])
    batcher.flush_now()
    wait_all(recorders, (1, 2, 3), 1)
    assert recorders[1].frames() == [(frame(2, 1), frame(3, 3), frame(2, 4))]
    assert recorders[2].frames() == [(frame(1, 2),)]
    assert recorders[3].frames() == [(frame(2, 5),)]
    batcher.add([(2, frame(3, 6))])
    batcher.flush_now()
    wait_all(recorders, (2,), 2)
    batcher.close()
    assert recorders[2].frames() == [(frame(1, 2),), (frame(3, 6),)]
    assert len(recorders[1].sent) == 1 and len(recorders[3].sent) == 1  # no empty batch for the others
    assert (batcher.frames_sent, batcher.batches_sent) == (6, 4)


def test_frames_go_out_by_themselves_once_old_enough(recorders: dict[int, Recorder]) -> None:
    batcher = RadioBatcher(recorders, flush_s=0.002)
    batcher.start()
    try:
        batcher.add([(3, frame(1, 7)), (3, frame(2, 8))])
        assert recorders[3].arrived.wait(10.0)  # no flush_now: the flusher sends them once they are 2 ms old
    finally:
        batcher.close()
    assert recorders[3].frames() == [(frame(1, 7), frame(2, 8))]
    assert recorders[1].sent == [] and recorders[2].sent == []


def test_nothing_waiting_sends_nothing(batcher: RadioBatcher, recorders: dict[int, Recorder]) -> None:
    batcher.add([])
    batcher.flush_now()
    batcher.close()
    assert all(recorder.sent == [] for recorder in recorders.values())
    assert (batcher.frames_sent, batcher.batches_sent) == (0, 0)


# --- by tick ---------------------------------------------------------------------------------------------------------

PERIOD_S = 0.4
LEAD_S = 0.1
FLUSH_S = 0.02


@pytest.fixture
def sensors() -> dict[int, Recorder]:
    return {rid: Recorder() for rid in (1, 2, 3)}


@pytest.fixture
def by_tick(recorders: dict[int, Recorder], sensors: dict[int, Recorder]) -> Iterator[RadioBatcher]:
    batcher = RadioBatcher(recorders, FLUSH_S, sensor_publishers=sensors, lead_s=LEAD_S, period_s=PERIOD_S)
    batcher.start()
    yield batcher
    batcher.close()


def seen_ticking(batcher: RadioBatcher, rid: int) -> float:
    """Report ALIGN_AFTER_TICKS ticks of ``rid``, the last one due now; when its next tick is due."""
    for tick in range(10, 10 + ALIGN_AFTER_TICKS):
        batcher.ticked(rid, tick)
    return time.monotonic() + PERIOD_S


def reading(soc: float) -> TickInputs:
    return TickInputs(7, (), soc)


def test_an_agent_seen_ticking_gets_its_reading_and_frames_in_one_envelope_just_before_its_tick(
    by_tick: RadioBatcher, recorders: dict[int, Recorder], sensors: dict[int, Recorder]
) -> None:
    assert by_tick.read(5, {1: reading(0.5), 2: reading(0.6)}) == {1, 2}  # not seen ticking: the world publishes
    tick_s = seen_ticking(by_tick, 1)
    assert by_tick.read(6, {1: reading(0.7), 2: reading(0.8)}) == {2}  # robot 1's reading waits for its tick
    by_tick.add([(1, frame(2, 1)), (2, frame(1, 2))])
    by_tick.add([(1, frame(3, 3))])
    assert sensors[1].arrived.wait(10.0)
    by_tick.flush_now()  # robot 2 goes by age
    wait_all(recorders, (2,), 1)
    by_tick.close()
    assert sensors[1].readings() == [(6, TickInputs(7, (frame(2, 1), frame(3, 3)), 0.7))]
    assert recorders[1].sent == [] and recorders[2].frames() == [(frame(1, 2),)] and sensors[2].sent == []
    sent_s = sensors[1].times[0]
    assert tick_s - LEAD_S - GROUP_S - 0.01 <= sent_s <= tick_s  # just before the tick, not at once
    assert (by_tick.readings_sent, by_tick.batches_sent, by_tick.frames_sent, by_tick.late_sends) == (1, 1, 3, 0)


def test_a_frame_after_the_send_goes_in_a_last_call_unless_too_late_for_the_tick_anyway(
    by_tick: RadioBatcher, recorders: dict[int, Recorder], sensors: dict[int, Recorder]
) -> None:
    tick_s = seen_ticking(by_tick, 1)
    by_tick.read(6, {1: reading(0.7)})
    assert sensors[1].arrived.wait(10.0)  # the send for the tick at tick_s
    by_tick.add([(1, frame(2, 1))])  # lead_s before the tick: as by age, it makes the tick, in a last call
    wait_until(lambda: len(sensors[1].sent) >= 2, 10.0, poll_s=0.001)
    assert sensors[1].readings()[1] == (6, TickInputs(7, (frame(2, 1),), 0.7)) and sensors[1].times[1] <= tick_s
    wait_until(lambda: time.monotonic() > tick_s - FLUSH_S / 2, 10.0, poll_s=0.001)
    by_tick.add([(1, frame(2, 2))])  # within flush_s of the tick: it waits for the next tick's envelope
    by_tick.read(7, {1: reading(0.6)})
    wait_until(lambda: len(sensors[1].sent) >= 3, 10.0, poll_s=0.01)
    by_tick.close()
    assert sensors[1].readings()[2] == (7, TickInputs(7, (frame(2, 2),), 0.6))
    assert recorders[1].sent == []  # everything for a robot sent by tick comes on its sensor key, in order
    assert sensors[1].times[2] - sensors[1].times[0] == pytest.approx(PERIOD_S, abs=GROUP_S + 0.05)
    assert (by_tick.readings_sent, by_tick.batches_sent, by_tick.late_sends) == (3, 0, 0)


def test_the_frames_after_the_send_share_one_last_call_flush_s_before_the_tick(
    by_tick: RadioBatcher, sensors: dict[int, Recorder]
) -> None:
    tick_s = seen_ticking(by_tick, 1)
    by_tick.read(6, {1: reading(0.7)})
    assert sensors[1].arrived.wait(10.0)  # the send for the tick at tick_s, lead_s before it
    by_tick.add([(1, frame(2, 1))])
    time.sleep(3 * FLUSH_S)  # by age this one would have gone out on its own by now
    by_tick.add([(1, frame(3, 2))])
    wait_until(lambda: len(sensors[1].sent) >= 2, 10.0, poll_s=0.001)
    time.sleep(2 * GROUP_S)  # a second last call would come now
    by_tick.close()
    assert [inputs.frames for _, inputs in sensors[1].readings()] == [(), (frame(2, 1), frame(3, 2))]
    assert tick_s - FLUSH_S - GROUP_S - 0.01 <= sensors[1].times[1] <= tick_s  # flush_s before the tick
    assert (by_tick.readings_sent, by_tick.late_sends) == (2, 0)


def test_a_tick_gets_at_most_two_sensor_envelopes_however_its_sends_are_grouped(
    by_tick: RadioBatcher, sensors: dict[int, Recorder]
) -> None:
    """Ticks 2 ms apart share the flusher's rounds (sends due within GROUP_S go together, some before their time):
    each tick still gets one send lead_s before it and at most one last call, never a second send of its own."""
    ticks_s = {}
    for rid in (1, 2, 3):
        ticks_s[rid] = seen_ticking(by_tick, rid)
        time.sleep(0.002)
    end_s = time.monotonic() + 4 * PERIOD_S
    step = 0
    while time.monotonic() < end_s:
        step += 1
        by_tick.read(step, {rid: reading(0.5) for rid in (1, 2, 3)})
        for _ in range(20):
            by_tick.add([(rid, frame(4, 1)) for rid in (1, 2, 3)])
            time.sleep(0.005)
    by_tick.close()
    for rid, first_tick_s in ticks_s.items():
        per_tick: dict[int, int] = {}
        for sent_s in sensors[rid].times:
            tick = math.ceil((sent_s - first_tick_s) / PERIOD_S - 1e-6)  # the first tick at or after the send
            per_tick[tick] = per_tick.get(tick, 0) + 1
        assert len(per_tick) >= 3 and max(per_tick.values()) <= 2, (rid, per_tick)


def test_no_reading_and_no_frame_sends_nothing_and_frames_alone_go_as_a_batch(
    by_tick: RadioBatcher, recorders: dict[int, Recorder], sensors: dict[int, Recorder]
) -> None:
    seen_ticking(by_tick, 3)  # a paused robot: the world has no new reading for it
    time.sleep(PERIOD_S)  # its tick goes by with nothing to send
    assert sensors[3].sent == [] and recorders[3].sent == []
    by_tick.add([(3, frame(1, 4))])
    assert recorders[3].arrived.wait(10.0)
    by_tick.close()
    assert recorders[3].frames() == [(frame(1, 4),)] and sensors[3].sent == []


def test_a_new_process_or_a_liveliness_change_goes_back_to_by_age(
    by_tick: RadioBatcher, recorders: dict[int, Recorder], sensors: dict[int, Recorder]
) -> None:
    seen_ticking(by_tick, 1)
    seen_ticking(by_tick, 2)
    assert by_tick.read(6, {1: reading(0.7), 2: reading(0.7)}) == set()
    by_tick.add([(1, frame(2, 1)), (2, frame(1, 2))])
    by_tick.ticked(1, 0)  # robot 1: a fresh process counting from 0
    by_tick.forget(2)  # robot 2: its liveliness token went
    assert by_tick.read(7, {1: reading(0.5), 2: reading(0.5)}) == {1, 2}
    wait_all(recorders, (1, 2), 1)  # the frames that waited for their ticks go by age
    by_tick.close()
    assert recorders[1].frames() == [(frame(2, 1),)] and recorders[2].frames() == [(frame(1, 2),)]
    assert sensors[1].sent == [] and sensors[2].sent == []


def test_a_lead_that_is_not_within_a_period_is_refused(recorders: dict[int, Recorder]) -> None:
    with pytest.raises(ValueError, match="lead_s"):
        RadioBatcher(recorders, FLUSH_S, sensor_publishers=recorders, lead_s=PERIOD_S, period_s=PERIOD_S)
    with pytest.raises(ValueError, match="lead_s"):
        RadioBatcher(recorders, FLUSH_S, lead_s=LEAD_S, period_s=PERIOD_S)  # by tick needs the sensor keys


# --- the agents' tick phases -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("robots", [1, 2, 10, 50, 300])
def test_agents_that_power_on_together_tick_spread_over_the_period(robots: int) -> None:
    phases = sorted(tick_phase_s(rid, PERIOD_S) for rid in range(robots + 1))  # the station (0) and the robots
    assert all(0.0 <= phase < PERIOD_S for phase in phases)
    gaps = [later - earlier for earlier, later in zip(phases, [*phases[1:], phases[0] + PERIOD_S], strict=True)]
    assert max(gaps) <= 2.7 * PERIOD_S / (robots + 1)  # no two bunched up, no long quiet stretch (golden ratio)
