"""The real-time radio proxy's batcher: each receiver's frames go out together, in order, as one envelope."""

from __future__ import annotations

import threading
from collections.abc import Iterator

import pytest

from base.hal import RadioFrame
from deploy.radio_batcher import RadioBatcher
from protocol.envelope import decode_radio_rx_batch
from tests.helpers.processes import wait_until


class Recorder:
    """A publisher that keeps every payload it is handed."""

    def __init__(self) -> None:
        self.sent: list[bytes] = []
        self.arrived = threading.Event()

    def put(self, payload: bytes) -> None:
        self.sent.append(payload)
        self.arrived.set()

    def frames(self) -> list[tuple[RadioFrame, ...]]:
        return [decode_radio_rx_batch(payload) for payload in self.sent]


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
