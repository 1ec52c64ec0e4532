"""Real time: the radio proxy's outbox, one batch of delivered frames per receiver, sent a few milliseconds' worth
at a time.

Theory of operation: the proxy stamps each radio tx frame the moment it arrives and hands the deliveries to
:meth:`RadioBatcher.add`, which appends each frame to its receiver's batch. One flusher thread sends every waiting
batch, one radio rx batch envelope per receiver, once the oldest frame waiting is ``flush_s`` old, or at once after
:meth:`RadioBatcher.flush_now` (each world step). Before batching, one Zenoh message per delivered frame capped real
time at about 50 agents.

Imports the standard library, ``base.hal`` and ``protocol.envelope``; the publishers are handed in (anything
with ``put(bytes)``), so the batcher itself needs no Zenoh.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterable, Mapping
from typing import Protocol

from base.hal import RadioFrame
from protocol.envelope import encode_radio_rx_batch

POLL_S = 0.05


class Publishing(Protocol):
    """What the radio batcher needs of a publisher (a :class:`zenoh.Publisher`)."""

    def put(self, payload: bytes) -> object: ...


class RadioBatcher:
    """Real time: per receiver, the radio frames the proxy delivered and has not sent yet.

    :meth:`add` (the proxy's callback) appends each delivery to its receiver's batch; one flusher thread sends every
    waiting batch, one radio rx batch envelope per receiver, once the oldest frame waiting is ``flush_s`` old, or
    at once after :meth:`flush_now` (each world step). One thread sends, so a receiver gets its frames in the order
    the proxy delivered them.
    """

    def __init__(self, publishers: Mapping[int, Publishing], flush_s: float) -> None:
        self._publishers = publishers
        self._flush_s = flush_s
        self._lock = threading.Lock()
        self._batches: dict[int, list[RadioFrame]] = {}
        self._oldest_s = 0.0  # when the oldest frame waiting was added
        self._waiting = threading.Event()  # some frame waits
        self._now = threading.Event()  # send without waiting out flush_s
        self._closed = threading.Event()
        self.frames_sent = 0
        self.batches_sent = 0
        self.max_wait_s = 0.0  # the longest a frame stayed in the batcher: added to the end of its round of sends
        self._thread = threading.Thread(target=self._run, name="radio-flusher", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def add(self, deliveries: Iterable[tuple[int, RadioFrame]]) -> None:
        with self._lock:
            batches = self._batches
            if not batches:
                self._oldest_s = time.monotonic()
            for rid, frame in deliveries:
                batch = batches.get(rid)
                if batch is None:
                    batches[rid] = [frame]
                else:
                    batch.append(frame)
            if batches:
                self._waiting.set()

    def flush_now(self) -> None:
        if self._waiting.is_set():
            self._now.set()

    def close(self) -> None:
        self._closed.set()
        if self._thread.is_alive():
            self._thread.join()

    def _run(self) -> None:
        while not self._closed.is_set():
            if not self._waiting.wait(POLL_S):
                continue
            wait_s = self._oldest_s + self._flush_s - time.monotonic()
            if wait_s > 0.0:
                self._now.wait(wait_s)
            self._now.clear()
            self._send()

    def _send(self) -> None:
        with self._lock:
            batches, self._batches = self._batches, {}
            oldest_s = self._oldest_s
            self._waiting.clear()
        publishers = self._publishers
        for rid, frames in batches.items():
            publishers[rid].put(encode_radio_rx_batch(frames))
            self.frames_sent += len(frames)
        self.batches_sent += len(batches)
        if batches:
            self.max_wait_s = max(self.max_wait_s, time.monotonic() - oldest_s)
