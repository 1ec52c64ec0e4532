"""The world's telemetry on the bus: every step's record on ``keys.telemetry`` for monitors, never in a step's way.

:class:`TelemetryPublisher` is one of the experiment's views (:class:`deploy.experiment.records.View`). It declares a
publisher on the run's telemetry key and listens to its matching status. While no telemetry reader is subscribed it
wants no records, so the experiment makes none and a run without a monitor costs nothing more.

Theory of operation. While a reader is subscribed, :meth:`TelemetryPublisher.log` hands each step's record to a bounded
queue (``QUEUE_RECORDS``) and returns at once. A record that finds the queue full is dropped and counted (``dropped``);
the next record sent carries how many went missing before it. A sender thread encodes the records and puts them with
congestion control *drop*, so a slow or stuck monitor never holds up the world: publishing never blocks a step. The
scene record goes out when a reader appears, and again every ``SCENE_PERIOD_S`` of wall time while one is there, so a
monitor attached at any step soon knows what it draws. :meth:`TelemetryPublisher.close` sends what is queued (for at
most ``CLOSE_TIMEOUT_S``) and stops the thread. :meth:`TelemetryPublisher.stats` goes into the summary (``telemetry``).
"""

from __future__ import annotations

import queue
import threading
import time

import zenoh

from deploy.experiment.summary import TelemetryCounts
from protocol import keys
from protocol.telemetry import SceneRecord, StepRecord, encode_scene, encode_step

QUEUE_RECORDS = 4096
"""Records waiting to be sent: about 7 s of a lockstep run at its fastest; more are dropped."""
SCENE_PERIOD_S = 1.0
CLOSE_TIMEOUT_S = 2.0


class TelemetryPublisher:
    """The world's records on ``keys.telemetry(run)`` while a telemetry reader listens (module docstring)."""

    def __init__(self, session: zenoh.Session, run: str) -> None:
        self._pub = session.declare_publisher(keys.telemetry(run), congestion_control=zenoh.CongestionControl.DROP)
        self._matched: bool = self._pub.matching_status.matching  # type: ignore[attr-defined]  # (stubs say bool)
        self._listener = self._pub.declare_matching_listener(self._on_matching)
        self._queue: queue.Queue[StepRecord | None] = queue.Queue(QUEUE_RECORDS)
        self._scene = b""
        self._scene_due_s = 0.0
        self.published = 0
        self.dropped = 0
        self._dropped_unsent = 0  # dropped since the last record sent (that record says so)
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._closed = False

    def _on_matching(self, status: zenoh.MatchingStatus) -> None:
        self._matched = status.matching
        self._scene_due_s = 0.0  # a new reader gets the scene with the next record

    # --- the view -------------------------------------------------------------------------------------------------

    def start(self, scene: SceneRecord) -> None:
        self._scene = encode_scene(scene)
        self._thread = threading.Thread(target=self._send_loop, name="telemetry", daemon=True)
        self._thread.start()

    def wants(self) -> bool:
        return self._matched and not self._closed

    def log(self, record: StepRecord) -> None:
        """Queue ``record`` for sending, or drop and count it when the queue is full (never waits)."""
        if not self.wants():
            return
        try:
            self._queue.put_nowait(record)
        except queue.Full:
            with self._lock:
                self.dropped += 1
                self._dropped_unsent += 1

    def close(self) -> None:
        """Send what is queued (for at most CLOSE_TIMEOUT_S), then stop; idempotent."""
        if self._closed:
            return
        self._closed = True
        thread = self._thread
        if thread is not None:
            deadline = time.monotonic() + CLOSE_TIMEOUT_S
            while thread.is_alive() and time.monotonic() < deadline:
                try:
                    self._queue.put(None, timeout=0.05)
                    break
                except queue.Full:
                    continue
            thread.join(max(0.0, deadline - time.monotonic()))
        self._listener.undeclare()  # type: ignore[no-untyped-call]
        self._pub.undeclare()  # type: ignore[no-untyped-call]

    def stats(self) -> TelemetryCounts:
        """The summary's ``telemetry``: records published and dropped."""
        with self._lock:
            return {"published": self.published, "dropped": self.dropped}

    # --- the sender thread ------------------------------------------------------------------------------------------

    def _send_loop(self) -> None:
        pub, records = self._pub, self._queue
        while (record := records.get()) is not None:
            now = time.monotonic()
            if now >= self._scene_due_s:
                self._scene_due_s = now + SCENE_PERIOD_S
                pub.put(self._scene)
            with self._lock:
                dropped, self._dropped_unsent = self._dropped_unsent, 0
            pub.put(encode_step(record._replace(dropped=dropped) if dropped else record))
            with self._lock:
                self.published += 1
