"""Real time: the world's outbox to the agents, one envelope per agent shortly before each of its ticks.

Each envelope holds the agent's battery reading and the radio frames delivered to it since the last one. The publishers
are handed in (anything with ``put(bytes)``), so the outbox itself needs no Zenoh (tests/test_import_claims.py).

Theory of operation. An agent reads its sensors and its radio only when it ticks, so what the world sends it between two
of its ticks is used no sooner for being sent sooner. Every envelope is one more wake-up of its process, and with
hundreds of agents on a few cores the wake-ups are what costs. So the world learns each agent's tick timer and sends it
one envelope a tick, just before the tick:

- **by tick** (the default, once the world has seen :data:`ALIGN_AFTER_TICKS` of the agent's ticks): every actuator
  envelope carries the agent's tick number and arrives a little after that tick started. The earliest ``arrival - tick *
  period`` seen (:meth:`RadioBatcher.ticked`) is when the agent's tick 0 was due plus its fastest reply, so the estimate
  is never early. ``lead_s`` before each of its ticks the agent gets one sensor envelope. It holds the newest battery
  reading (:meth:`RadioBatcher.read`, each world step) and every radio frame delivered to it since the last one
  (:meth:`RadioBatcher.add`, called by the proxy the moment each broadcast arrives). The frames delivered after that
  send but more than ``flush_s`` before the tick go in the tick's last call: one more sensor envelope (the same
  reading) ``flush_s`` before the tick, with all of them. By age (below) each would go out ``flush_s`` after it came,
  before that tick too, so no frame is heard later than it would be by age, and an agent gets at most two envelopes a
  tick. A frame delivered in the last ``flush_s`` waits for the next tick; by age it would miss this one too. A send
  that goes out after the tick it was for (an overloaded world) is counted in ``late_sends``, and its frames are heard
  a tick later. A robot the world has no reading of yet gets its frames in radio rx batches.
- **by age** (an agent the world has not seen tick yet, a fresh process, or ``lead_s=None``): the world step publishes
  the readings itself (:meth:`RadioBatcher.read` says for which robots). A receiver's frames go out as one radio rx
  batch ``flush_s`` after the oldest of them arrived, and at once after :meth:`RadioBatcher.flush_now` (each world
  step).

An agent's tick timer is forgotten (:meth:`RadioBatcher.forget`) when its liveliness changes, and restarts when its tick
numbers go back (a new process counts from 0). A robot with no new reading and no frame gets nothing (a paused one). The
flusher sends everything due within :data:`GROUP_S` of the earliest send in one round, earliest first, so it wakes a few
times a period however many agents there are. One thread sends, so an agent gets its frames in the order the proxy
delivered them: by age on its radio rx key, then by tick on its sensor key, and it reads the radio rx key first. Only
when an agent goes back from by tick to by age (a fresh process) may a tick's frames come out of order.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterable, Mapping
from typing import NamedTuple, Protocol

from base.hal import RadioFrame, TickInputs
from deploy.bus.radio_log import FrameLog, Stamps, radio_rx_batch, sensor_envelope

POLL_S = 0.05
"""The flusher's longest sleep with nothing due (it also looks for :meth:`RadioBatcher.close` this often)."""
GROUP_S = 0.005
"""Sends due within this long of the earliest one go out in the same round."""
ALIGN_AFTER_TICKS = 3
"""Ticks of an agent seen before the world sends by its tick timer (its first replies are its slowest)."""


class Publishing(Protocol):
    """What the outbox needs of a publisher (a :class:`zenoh.Publisher`)."""

    def put(self, payload: bytes) -> object: ...


class _Phase:
    """What the world has seen of one agent's tick timer."""

    __slots__ = ("seen", "tick", "zero_s")

    def __init__(self, tick: int, zero_s: float) -> None:
        self.tick = tick  # the last tick number seen
        self.zero_s = zero_s  # the earliest arrival - tick * period seen: when its tick 0 was due, never early
        self.seen = 1


class RadioBatcher:
    """Real time: per agent, its newest reading and the radio frames the proxy delivered and has not sent yet.

    ``radio_publishers`` / ``sensor_publishers``: each robot's radio rx and sensor keys. ``flush_s``: how long
    after its oldest frame a radio rx batch goes out by age. ``lead_s``: how long before an agent's tick its
    envelope goes out by tick (None: by age only). ``period_s``: the agents' tick period.
    """

    def __init__(
        self,
        radio_publishers: Mapping[int, Publishing],
        flush_s: float,
        *,
        sensor_publishers: Mapping[int, Publishing] | None = None,
        lead_s: float | None = None,
        period_s: float = 0.1,
    ) -> None:
        if lead_s is not None and not (sensor_publishers is not None and 0.0 <= lead_s < period_s):
            raise ValueError(f"lead_s = {lead_s!r}: needs the sensor publishers and 0 <= lead_s < {period_s!r}")
        self._radio_pubs = radio_publishers
        self._sensor_pubs = sensor_publishers or {}
        self._flush_s = flush_s
        self._lead_s = lead_s
        self._period_s = period_s
        self._lock = threading.Lock()
        self._log = FrameLog(radio_publishers)  # frames waiting, per receiver
        self._since_s: dict[int, float] = {}  # when the oldest of them was added
        self._due_s: dict[int, float] = {}  # when they go out on their own (by age, or a last call)
        self._last_call_s: dict[int, float] = {}  # a last call: the tick it is for
        self._called_s: dict[int, float] = {}  # the tick each robot's last call went out for (one a tick)
        self._phases: dict[int, _Phase] = {}
        self._next_s: dict[int, float] = {}  # by tick: the next tick of each agent the world sends by
        self._readings: dict[int, tuple[int, TickInputs]] = {}  # by tick: (step, reading), the newest
        self._fresh: set[int] = set()  # by tick: robots whose newest reading has not been sent yet
        self._flusher_at_s = math.inf  # when the flusher means to wake next (others wake it only if sooner)
        self._wake = threading.Event()
        self._closed = threading.Event()
        self.frames_sent = 0
        self.batches_sent = 0  # radio rx batch envelopes
        self.readings_sent = 0  # sensor envelopes sent by tick or as last calls (each with the frames since the last)
        self.late_sends = 0  # sends by tick (and last calls) that went out after the tick they were for
        self.max_wait_s = 0.0  # the longest a frame stayed in the outbox: added to the end of its round of sends
        self._thread = threading.Thread(target=self._run, name="radio-flusher", daemon=True)

    @property
    def slots(self) -> Mapping[int, int]:
        """Each robot's slot, as :class:`deploy.bus.radio_log.Stamps` for :meth:`add_broadcast` number them."""
        return self._log.slots

    def start(self) -> None:
        self._thread.start()

    def close(self) -> None:
        self._closed.set()
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join()

    # --- what the world tells the outbox ---------------------------------------------------------------------------

    def ticked(self, rid: int, tick: int) -> None:
        """Robot ``rid``'s actuator envelope of tick ``tick`` arrived now."""
        if self._lead_s is None:  # by age only: nothing is timed by the agents' ticks
            return
        now = time.monotonic()
        zero_s = now - tick * self._period_s
        with self._lock:
            phase = self._phases.get(rid)
            if phase is None or tick <= phase.tick:  # the first tick seen, or a new process counting from 0
                self._phases[rid] = _Phase(tick, zero_s)
                self._by_age(rid, now)
                return
            phase.tick = tick
            phase.seen += 1
            if zero_s < phase.zero_s:
                phase.zero_s = zero_s
            if rid in self._next_s or phase.seen < ALIGN_AFTER_TICKS:
                return
            tick_s = self._next_s[rid] = self._tick_after(phase, now + self._lead_s)
            wake = tick_s - self._lead_s < self._flusher_at_s
        if wake:
            self._wake.set()

    def forget(self, rid: int) -> None:
        """Robot ``rid``'s process went or came: by age until its new ticks are seen."""
        with self._lock:
            self._phases.pop(rid, None)
            self._by_age(rid, time.monotonic())

    def _by_age(self, rid: int, now: float) -> None:
        """(Under the lock.) Stop sending ``rid``'s envelopes by its tick timer."""
        if self._next_s.pop(rid, None) is None:
            return
        self._readings.pop(rid, None)
        self._fresh.discard(rid)
        if self._log.waiting(rid) and rid not in self._due_s:  # its frames were waiting for its tick
            self._due_s[rid] = now + self._flush_s

    def read(self, step: int, readings: Mapping[int, TickInputs]) -> set[int]:
        """The world step's readings: those of the agents sent by tick are kept for their next send; the others'
        robots are returned (the world publishes those readings itself)."""
        with self._lock:
            by_tick = self._next_s
            kept, fresh = self._readings, self._fresh
            own = set()
            for rid, reading in readings.items():
                if rid in by_tick:
                    kept[rid] = (step, reading)
                    fresh.add(rid)
                else:
                    own.add(rid)
        return own

    def add(self, deliveries: Iterable[tuple[int, RadioFrame]]) -> None:
        """Radio frames delivered to their receivers now."""
        now = time.monotonic()
        due_s = math.inf
        with self._lock:
            add_frame = self._log.add_frame
            for rid, frame in deliveries:
                if add_frame(rid, frame):
                    due_s = min(due_s, self._first_frame(rid, now))
            wake = due_s < self._flusher_at_s
        if wake:
            self._wake.set()

    def add_broadcast(self, stamps: Stamps, sender: int, payload: bytes) -> None:
        """One broadcast of ``sender``, heard by those ``stamps`` say now."""
        now = time.monotonic()
        due_s = math.inf
        with self._lock:
            fresh = self._log.add_broadcast(stamps, sender, payload)
            for rid in fresh:
                due_s = min(due_s, self._first_frame(rid, now))
            wake = due_s < self._flusher_at_s
        if wake:
            self._wake.set()

    def _first_frame(self, rid: int, now: float) -> float:
        """(Under the lock.) The first frame waiting for ``rid`` came now: when it goes out on its own (by age
        ``flush_s`` from now, or in its tick's last call ``flush_s`` before the tick), or ``inf`` when it rides the
        next send by tick."""
        self._since_s[rid] = now
        flush_s = self._flush_s
        tick_s = self._next_s.get(rid)
        if tick_s is None:  # by age
            due_s = self._due_s[rid] = now + flush_s
            return due_s
        this_tick_s = tick_s - self._period_s
        # its tick's send has gone: the tick's last call, with the frames after it (one a tick: a round of sends
        # takes what is due within GROUP_S, so a last call may go before its time, and later frames wait)
        if now + flush_s < this_tick_s and self._called_s.get(rid) != this_tick_s:
            due_s = self._due_s[rid] = this_tick_s - flush_s
            self._last_call_s[rid] = this_tick_s
            return due_s
        return math.inf  # it rides the next send by tick

    def flush_now(self) -> None:
        """Send every radio rx batch going by age now (sends by tick and last calls keep their time)."""
        now = time.monotonic()
        with self._lock:
            due_s, last_call_s = self._due_s, self._last_call_s
            wake = False
            for rid in due_s:
                if rid not in last_call_s:
                    due_s[rid] = now
                    wake = True
        if wake:
            self._wake.set()

    # --- the flusher -----------------------------------------------------------------------------------------------

    def _tick_after(self, phase: _Phase, after_s: float) -> float:
        """The first tick of ``phase``'s agent due after ``after_s`` (for ``after_s`` on a tick, that tick or the
        next: the division rounds)."""
        period = self._period_s
        return phase.zero_s + (math.floor((after_s - phase.zero_s) / period) + 1) * period

    def _run(self) -> None:
        while not self._closed.is_set():
            self._wake.clear()
            now = time.monotonic()
            with self._lock:
                lead_s = self._lead_s or 0.0
                earliest = min(
                    min(self._due_s.values(), default=math.inf),
                    min(self._next_s.values(), default=math.inf) - lead_s,
                )
                wait_s = min(earliest - now, POLL_S)
                self._flusher_at_s = now + wait_s if wait_s > 0.0 else now
            if wait_s > 0.0:
                self._wake.wait(wait_s)
                continue
            self._send(earliest + GROUP_S)

    def _send(self, until_s: float) -> None:
        """Send everything due by ``until_s``, the earliest first."""
        now = time.monotonic()
        lead_s = self._lead_s or 0.0
        sends: list[_Send] = []
        oldest_s = now
        with self._lock:
            since_s, due_s, next_s = self._since_s, self._due_s, self._next_s
            by_tick = [rid for rid, tick_s in next_s.items() if tick_s - lead_s <= until_s]
            ticking = set(by_tick)
            by_age = [rid for rid, due in due_s.items() if due <= until_s and rid not in ticking]
            taken = self._log.take(by_tick + by_age)  # every receiver of the round at once
            for rid, rows in zip(by_tick, taken[: len(by_tick)], strict=True):
                tick_s = next_s[rid]
                # the tick after this one (half a period on: tick_s itself may come back from the float division)
                next_s[rid] = self._tick_after(self._phases[rid], max(tick_s + 0.5 * self._period_s, now + lead_s))
                if rows[0]:
                    oldest_s = min(oldest_s, since_s.pop(rid))
                    due_s.pop(rid, None)
                    self._last_call_s.pop(rid, None)
                if rows[0] or rid in self._fresh:  # nothing new (a paused robot): nothing to send
                    sends.append(self._envelope(rid, rows, tick_s - lead_s, tick_s))
            for rid, rows in zip(by_age, taken[len(by_tick) :], strict=True):
                oldest_s = min(oldest_s, since_s.pop(rid))
                call_s = self._last_call_s.pop(rid, None)
                if call_s is not None:
                    self._called_s[rid] = call_s
                sends.append(self._envelope(rid, rows, due_s.pop(rid), call_s))
        sends.sort(key=lambda send: send.due_s)
        for send in sends:
            send.publisher.put(send.payload)
            self.frames_sent += send.frames
            if send.reading:
                self.readings_sent += 1
            else:
                self.batches_sent += 1
            if send.tick_s is not None and time.monotonic() > send.tick_s:
                self.late_sends += 1
        if sends:
            self.max_wait_s = max(self.max_wait_s, time.monotonic() - oldest_s)

    def _envelope(self, rid: int, rows: tuple[int, bytes], due_s: float, tick_s: float | None) -> _Send:
        """(Under the lock.) What goes to ``rid``: by tick (``tick_s``) a sensor envelope with its newest reading and
        its frames (``rows``: how many, their bytes), so that everything for one tick comes in order on one key; by
        age (or with no reading yet) a radio rx batch."""
        count, data = rows
        kept = self._readings.get(rid) if tick_s is not None else None
        if kept is None:
            return _Send(due_s, self._radio_pubs[rid], radio_rx_batch(count, data), count, False, tick_s)
        self._fresh.discard(rid)
        step, reading = kept
        return _Send(due_s, self._sensor_pubs[rid], sensor_envelope(step, reading, count, data), count, True, tick_s)


class _Send(NamedTuple):
    due_s: float
    publisher: Publishing
    payload: bytes
    frames: int  # how many radio frames it carries
    reading: bool  # a sensor envelope (by tick, or a last call), else a radio rx batch
    tick_s: float | None  # the tick it is for (by tick and last calls)
