"""Real time, a crowded radio: the proxy's frames as arrays, with no Python object per frame.

From the start cluster every robot hears nearly every other, so the frames a second grow as the square of the swarm:
some 250,000 a second at 200 agent processes. Frame by frame (:meth:`worldsim.radio.RadioMedium.deliver` makes a
:class:`base.hal.RadioFrame` per receiver, the outbox keeps each in its receiver's list and encodes it) the world's
one interpreter was busy 94 % of the time at 200, and the Zenoh threads waiting for it left links unserved until
agents lost the world (docs/performance.md, "A crowded radio as arrays"). Here the per-frame work is numpy's:
:class:`deploy.bus.realtime.RealtimeShell` takes this way for a step when the radio is crowded.

Theory of operation.

- :class:`Stamps`: at one step's poses, for every ordered pair of agents (sender, receiver), the sender's range and
  bearing in the receiver's frame and whether the receiver hears it: within the sender's radio range, both in the
  world, the receiver a live process, not itself. Computed with the IEEE operations of :mod:`worldsim.links`, in
  the same order: the same ranges bit for bit, bearings within one unit in the last place (numpy's ``arctan2`` is
  its own SIMD code, not the C library's; tests/deploy/bus/test_radio_log.py checks both against
  :meth:`worldsim.links.Poses.links` on random layouts). Agents are numbered by slot (the run's agent ids, sorted).
- :class:`FrameLog`: the outbox's frames not sent yet. A broadcast is one entry, whatever its receivers: its
  sender's slot, the step's stamps and its msgpack row with the range and bearing left blank (``[sender, range_cm,
  bearing_rad, payload]``, as :mod:`protocol.envelope` writes a frame). A receiver's frames are the entries since
  its first waiting one whose stamps say it hears their sender; :meth:`FrameLog.take` gathers their rows with numpy,
  fills in the stamps and hands back the rows' bytes, which an envelope carries as they are. Frames the medium
  stamped itself (faults, delayed frames) are kept per receiver as frames and take their place among the entries in
  the order they came. An entry is dropped once every receiver waiting for frames is past it.

The envelopes are byte for byte those :mod:`protocol.envelope` encodes from frames of the same stamps (the test), so
agents read them as ever.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Collection, Iterable, Mapping, Sequence
from typing import NamedTuple

import msgpack
import numpy as np
import numpy.typing as npt

from base.hal import RadioFrame, TickInputs
from protocol.checks import MAX_FRAMES
from protocol.envelope import encode_radio_rx_batch
from worldsim.links import Poses

BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.intp]
ByteArray = npt.NDArray[np.uint8]

_STAMP_AT = 7
"""Where a row's range starts in its line: after the longest head (the array mark, a sender of 5 bytes, the float's)."""
_LINE = 40
"""A line's bytes to begin with: a head, the stamps, a payload of up to 14 bytes (wider when a longer one comes)."""
_BLANK_FLOAT = b"\xcb" + bytes(8)  # msgpack: a float 64 (big-endian), 0.0


class Stamps:
    """Range, bearing and who hears whom for every ordered pair of agents at one step (module docstring)."""

    __slots__ = ("bearing_be", "heard", "hearers", "poses", "range_be", "slots")

    def __init__(
        self,
        poses: Poses,
        slots: Mapping[int, int],
        range_cm: float,
        ranges: Mapping[int, float],
        live: Collection[int],
    ) -> None:
        """``slots``: agent id -> slot; ``range_cm``: the radio range, ``ranges`` the senders with another;
        ``live``: the agents whose processes hear (receivers)."""
        self.poses = poses
        self.slots = slots
        count = len(slots)
        x, y = np.zeros(count), np.zeros(count)
        cos, sin = np.ones(count), np.zeros(count)
        present = np.zeros(count, dtype=bool)
        for agent_id, (gx, gy, gc, gs) in poses.geometry.items():
            slot = slots.get(agent_id)
            if slot is not None:
                x[slot], y[slot], cos[slot], sin[slot], present[slot] = gx, gy, gc, gs, True
        hears = present.copy()
        hears[[slot for agent_id, slot in slots.items() if agent_id not in live]] = False
        reach = np.full(count, range_cm * range_cm)
        for agent_id, own in ranges.items():
            if agent_id in slots:
                reach[slots[agent_id]] = own * own
        dx = x[:, np.newaxis] - x[np.newaxis, :]  # [sender, receiver]: the sender's position minus the receiver's
        dy = y[:, np.newaxis] - y[np.newaxis, :]
        dist2 = dx * dx + dy * dy
        heard = (dist2 <= reach[:, np.newaxis]) & present[:, np.newaxis] & hears[np.newaxis, :]
        np.fill_diagonal(heard, False)
        c, s = cos[np.newaxis, :], sin[np.newaxis, :]  # the receiver's heading
        bearing = np.arctan2(c * dy - s * dx, c * dx + s * dy)
        bearing[bearing >= math.pi] -= 2.0 * math.pi  # [-pi, pi), as worldsim.links
        self.heard: BoolArray = heard
        self.hearers = np.count_nonzero(heard, axis=1).tolist()  # by sender slot: how many hear it
        self.range_be = np.sqrt(dist2).astype(">f8")  # big-endian, as msgpack writes a float
        self.bearing_be = bearing.astype(">f8")

    def receivers(self, sender: int) -> int:
        """How many agents hear a broadcast of ``sender``."""
        count: int = self.hearers[self.slots[sender]]
        return count


class _Run:
    """The entries that share one step's stamps, in the order they came: each row in a line of its own, placed so
    that its range starts at column :data:`_STAMP_AT` (whatever its sender's length), the line's other bytes marked
    unused (arrays grown by doubling)."""

    __slots__ = ("count", "last_seq", "lengths", "lines", "senders", "seqs", "stamps", "used")

    def __init__(self, stamps: Stamps) -> None:
        self.stamps = stamps
        self.count = 0
        self.seqs: IntArray = np.zeros(64, dtype=np.intp)
        self.senders: IntArray = np.zeros(64, dtype=np.intp)
        self.lengths: IntArray = np.zeros(64, dtype=np.intp)
        self.lines: ByteArray = np.zeros((64, _LINE), dtype=np.uint8)
        self.used: BoolArray = np.zeros((64, _LINE), dtype=bool)
        self.last_seq = -1

    def append(self, seq: int, sender_slot: int, row: bytes, stamp_at: int) -> None:
        index = self.count
        if index == len(self.seqs):
            grown = (np.resize(a, 2 * index) for a in (self.seqs, self.senders, self.lengths))
            self.seqs, self.senders, self.lengths = grown
            self.lines = np.resize(self.lines, (2 * index, self.lines.shape[1])).astype(np.uint8, copy=False)
            self.used = np.resize(self.used, (2 * index, self.used.shape[1])).astype(bool, copy=False)
        start = _STAMP_AT - stamp_at
        end = start + len(row)
        if end > self.lines.shape[1]:  # a row longer than a line (a radio of a larger MTU): wider lines
            extra = ((0, 0), (0, end - self.lines.shape[1]))
            self.lines, self.used = np.pad(self.lines, extra).astype(np.uint8), np.pad(self.used, extra).astype(bool)
        line, used = self.lines[index], self.used[index]
        line[start:end] = np.frombuffer(row, dtype=np.uint8)
        used[:] = False
        used[start:end] = True
        self.seqs[index], self.senders[index], self.lengths[index] = seq, sender_slot, len(row)
        self.last_seq = seq
        self.count = index + 1

    def gather(self, slots: IntArray, since: IntArray) -> list[_Rows]:
        """For each receiver (its slot, the seq of its first waiting frame) the rows of this run it hears, all
        receivers in one go (a few numpy calls, however many rows)."""
        low = int(np.searchsorted(self.seqs[: self.count], since.min()))
        senders, seqs = self.senders[low : self.count], self.seqs[low : self.count]
        stamps = self.stamps
        heard = stamps.heard[senders[np.newaxis, :], slots[:, np.newaxis]]  # [receiver, entry]
        heard &= seqs[np.newaxis, :] >= since[:, np.newaxis]
        receiver, entry = np.nonzero(heard)  # receiver by receiver, each one's entries in the order they came
        entry += low
        lines = self.lines[entry]
        pair = (self.senders[entry], slots[receiver])
        lines[:, _STAMP_AT : _STAMP_AT + 8] = stamps.range_be[pair].view(np.uint8).reshape(-1, 8)
        lines[:, _STAMP_AT + 9 : _STAMP_AT + 17] = stamps.bearing_be[pair].view(np.uint8).reshape(-1, 8)
        data = lines[self.used[entry]].tobytes()
        ends = np.cumsum(self.lengths[entry])
        rows_at = np.searchsorted(receiver, np.arange(len(slots) + 1))  # each receiver's first row
        bytes_at = np.concatenate(([0], ends))[rows_at].tolist()
        rows_at_list = rows_at.tolist()
        return [
            _Rows(last - first, data[start:end], entry[first:last], ends[first:last], start)
            for first, last, start, end in zip(rows_at_list, rows_at_list[1:], bytes_at, bytes_at[1:], strict=False)
        ]


class _Rows(NamedTuple):
    """Rows gathered for one receiver from one run."""

    rows: int
    data: bytes
    entries: IntArray  # the run's entries they are
    ends: IntArray  # where each ends, counted from ``start``
    start: int

    def split(self, run_seqs: IntArray) -> list[tuple[int, bytes]]:
        """Each row with its seq (``run_seqs``: the run's)."""
        bounds = [0, *(self.ends - self.start).tolist()]
        data = self.data
        return [(seq, data[bounds[i] : bounds[i + 1]]) for i, seq in enumerate(run_seqs[self.entries].tolist())]


def row_template(sender: int, payload: bytes) -> tuple[bytes, int]:
    """The msgpack row ``[sender, range_cm, bearing_rad, payload]`` with both floats 0.0 (the stamps go in later),
    and where the range's 8 bytes start in it (the bearing's 9 bytes later)."""
    head = b"\x94" + msgpack.packb(sender) + _BLANK_FLOAT[:1]
    return head + _BLANK_FLOAT[1:] + _BLANK_FLOAT + msgpack.packb(payload, use_bin_type=True), len(head)


def frame_row(frame: RadioFrame) -> bytes:
    """One frame's msgpack row, as :mod:`protocol.envelope` writes it inside an envelope: its batch of one, without
    the array mark."""
    return encode_radio_rx_batch((frame,))[1:]


def array_mark(count: int) -> bytes:
    """The msgpack mark of an array of ``count`` elements."""
    if count < 16:
        return bytes([0x90 | count])
    if count < 1 << 16:
        return b"\xdc" + count.to_bytes(2, "big")
    return b"\xdd" + count.to_bytes(4, "big")


def radio_rx_batch(count: int, rows: bytes) -> bytes:
    """A radio rx batch envelope of ``count`` rows (``rows``: their bytes), as ``encode_radio_rx_batch``."""
    return array_mark(count) + rows


def sensor_envelope(step: int, reading: TickInputs, count: int, rows: bytes) -> bytes:
    """A sensor envelope: ``reading`` with ``count`` rows in place of its frames, as ``encode_sensor``."""
    proximity = reading.proximity_cm
    parts = [
        b"\x95" if proximity else b"\x94",
        msgpack.packb(step),
        msgpack.packb(reading.tick),
        msgpack.packb(float(reading.battery_soc)),
        array_mark(count),
        rows,
    ]
    if proximity:
        parts.append(msgpack.packb([float(v) for v in proximity]))
    return b"".join(parts)


class FrameLog:
    """The frames the outbox holds per receiver, as entries of broadcasts and single frames (module docstring)."""

    def __init__(self, agent_ids: Iterable[int]) -> None:
        self.ids = sorted(agent_ids)
        self.slots: Mapping[int, int] = {agent_id: slot for slot, agent_id in enumerate(self.ids)}
        """Each agent's slot (its rank among the ids): what :class:`Stamps` for this log are numbered by."""
        self._seq = itertools.count()
        self._runs: list[_Run] = []
        self._waiting = np.zeros(len(self.ids), dtype=bool)
        self._since: dict[int, int] = {}  # receiver -> the seq of its first waiting frame
        self._frames: dict[int, list[tuple[int, RadioFrame]]] = {}  # receiver -> (seq, frame) stamped by the medium

    def waiting(self, rid: int) -> bool:
        """Whether frames wait for ``rid``."""
        return rid in self._since

    def add_frame(self, rid: int, frame: RadioFrame) -> bool:
        """A frame the medium stamped, for ``rid``; whether it is the first waiting for it."""
        seq = next(self._seq)
        self._frames.setdefault(rid, []).append((seq, frame))
        return self._wait(rid, seq)

    def _wait(self, rid: int, seq: int) -> bool:
        if rid in self._since:
            return False
        self._since[rid] = seq
        slot = self.slots.get(rid)
        if slot is not None:
            self._waiting[slot] = True
        return True

    def add_broadcast(self, stamps: Stamps, sender: int, payload: bytes) -> list[int]:
        """One broadcast, stamped by ``stamps``: the receivers it is the first frame for."""
        sender_slot = self.slots[sender]
        if not stamps.hearers[sender_slot]:
            return []
        heard = stamps.heard[sender_slot]
        seq = next(self._seq)
        runs = self._runs
        if not runs or runs[-1].stamps is not stamps:
            self._prune()
            runs.append(_Run(stamps))
        runs[-1].append(seq, sender_slot, *row_template(sender, payload))
        first = np.flatnonzero(heard & ~self._waiting)
        self._waiting[first] = True
        since, ids = self._since, self.ids
        fresh = [ids[slot] for slot in first.tolist()]
        for rid in fresh:
            since[rid] = seq
        return fresh

    def take(self, rids: Sequence[int]) -> list[tuple[int, bytes]]:
        """Every frame waiting for each of ``rids`` (the newest ``MAX_FRAMES``), as rows: how many, and their bytes;
        gathered for all of them at once."""
        since = self._since
        waiting = [rid for rid in rids if rid in since and rid in self.slots]
        found: dict[int, list[tuple[_Run, _Rows]]] = {rid: [] for rid in waiting}
        if waiting:
            slots = np.array([self.slots[rid] for rid in waiting], dtype=np.intp)
            firsts = np.array([since[rid] for rid in waiting], dtype=np.intp)
            self._waiting[slots] = False
            oldest = int(firsts.min())
            for run in self._runs:
                if run.last_seq >= oldest:
                    for rid, rows in zip(waiting, run.gather(slots, firsts), strict=True):
                        if rows.rows:
                            found[rid].append((run, rows))
        out = []
        for rid in rids:
            first = since.pop(rid, None)
            out.append((0, b"") if first is None else self._joined(found.get(rid, []), self._frames.pop(rid, [])))
        return out

    @staticmethod
    def _joined(parts: list[tuple[_Run, _Rows]], singles: list[tuple[int, RadioFrame]]) -> tuple[int, bytes]:
        """One receiver's rows from the runs and its single frames, in the order they came (the newest
        ``MAX_FRAMES``)."""
        count = len(singles) + sum(rows.rows for _, rows in parts)
        if not singles and count <= MAX_FRAMES:  # the usual case: the gathered rows as they are
            return count, b"".join(rows.data for _, rows in parts)
        every = [(seq, frame_row(frame)) for seq, frame in singles]
        for run, rows in parts:
            every.extend(rows.split(run.seqs))
        every.sort(key=lambda row: row[0])
        kept = every[-MAX_FRAMES:]
        return len(kept), b"".join(row for _, row in kept)

    def _prune(self) -> None:
        """Drop the runs every waiting receiver is past (there is a newer one)."""
        oldest = min(self._since.values(), default=math.inf)
        runs = self._runs
        while runs and runs[0].last_seq < oldest:
            runs.pop(0)
