"""The firmware in a forest: one tree's firmware at a time, behind a translation of labels at the radio.

Theory of operation. A robot of a forest (:class:`agent.forest.Forest`) serves one tree at a time, the tree of one
station, and runs that tree's firmware (:class:`agent.firmware.Firmware` over ``forest.tree(k)``) unchanged: Table II,
the exchanges toward the tree's own station (so Theorem 1 holds per tree), healing. Frames carry forest labels, so a
label names one position of the whole forest and a frame still fits in 10 bytes. The shell here translates:

- **in**: a frame whose label belongs to the tree served is handed on with the label in that tree's own numbering
  (0: its station, 1: its charging spot); a frame without a label (a Free robot's beacon) is handed on as it is; a
  frame of another tree is not handed on (it is another tree's business) but is read here, to choose a tree;
- **out**: every frame the tree's firmware sends has its label put back in forest labels, and so has the telemetry.

Every frame type carries its one label at a fixed place (:data:`LABEL_AT`), so translating is rewriting two bytes.

**Which tree.** A station serves its own tree for ever. A robot chooses while it is Free (it holds no label), and
keeps its choice from then on:

- it takes the tree of the nearest robot or station it hears announcing a label, and keeps it while Free (a Free
  robot orbits the robots of its tree and applies for the lowest free label whose predecessor it hears Joined);
- a vacancy notice of another tree (a tree short of robots, :mod:`agent.healing`) draws a Free robot to that tree:
  so notices cross tree borders, and robots to spare move across;
- a robot Free for ``forest_rebind_wait`` ticks in one tree (it found no free label there) takes the nearest other
  tree it hears;
- a tree whose station beacons a charger that does not power (the station's gauge reads its charger's supply:
  below ``station_off_soc``, the fault ``station_off``) is off for ``station_off_memory`` ticks from the last such
  beacon: no robot chooses it, and a robot of it that hears the beacon gives its label up and goes Free, to find a
  tree whose charger works. The robots beyond follow as the hole travels down their branch (healing).

A forest of one station is the tree's firmware itself (:func:`make_forest_firmware` returns it), so one-station runs
keep their trajectories. Standard library only; no clock, no randomness.
"""

from __future__ import annotations

from agent.firmware import Firmware, make_firmware
from agent.forest import Forest
from agent.fsm import NO_LABEL, State
from agent.params import FirmwareParams
from agent.sense import DecodeMemo
from agent.state import free_robot_state
from base.hal import Controller, RadioFrame, Telemetry, TickInputs, TickOutputs
from protocol import radio

BEACON = int(radio.FrameType.BEACON)
VACANCY_NOTICE = int(radio.FrameType.VACANCY_NOTICE)
LABEL_AT: dict[int, int] = {int(kind): 1 for kind in radio.FrameType}
"""Where each frame type carries its label (a big-endian u16): at byte 1, after the type; a beacon has its state
first, so at byte 2 (protocol/SPEC.md)."""
LABEL_AT[BEACON] = 2
NO_LABEL_WIRE = radio.NO_LABEL_WIRE
CRC_BYTES = radio.CRC_BYTES
crc8 = radio.crc8
NO_TREE: dict[int, int] = {}
"""The translation of a robot that serves no tree: every labelled frame is dropped."""


def relabel(payload: bytes, table: dict[int, int]) -> bytes | None:
    """``payload`` with its label mapped through ``table`` and its CRC trailer made anew; None when the label is not
    in ``table``. A frame without a label, too short, of an unknown type or with a bad CRC is handed on as it is
    (the decoder rejects what is bad: a corrupted frame never gets a good CRC here)."""
    at = LABEL_AT.get(payload[0]) if payload else None
    if at is None or len(payload) < at + 2 + CRC_BYTES:
        return payload
    wire = (payload[at] << 8) | payload[at + 1]
    if wire == NO_LABEL_WIRE:
        return payload
    mapped = table.get(wire)
    if mapped is None:
        return None
    if mapped == wire or crc8(payload[:-1]) != payload[-1]:
        return payload
    body = payload[:at] + bytes(((mapped >> 8) & 0xFF, mapped & 0xFF)) + payload[at + 2 : -1]
    return body + bytes((crc8(body),))


def label_of(payload: bytes) -> int:
    """The forest label a frame carries, or NO_LABEL (none, or a frame too short to tell)."""
    at = LABEL_AT.get(payload[0]) if payload else None
    if at is None or len(payload) < at + 2:
        return NO_LABEL
    wire = (payload[at] << 8) | payload[at + 1]
    return NO_LABEL if wire == NO_LABEL_WIRE else wire


class ForestFirmware:
    """A robot or a station of a forest of several stations (see the module docstring)."""

    def __init__(
        self,
        robot_id: int,
        forest: Forest,
        params: FirmwareParams,
        station: bool = False,
        decode_memo: DecodeMemo | None = None,
    ) -> None:
        self.forest, self.params, self.robot_id, self.station = forest, params, robot_id, station
        self._memo = decode_memo or DecodeMemo(params.decode_cache_size)
        n = forest.n_stations
        self._to_local: list[dict[int, int]] = [{g: j for j, g in enumerate(forest.labels(k))} for k in range(n)]
        self._to_forest: list[dict[int, int]] = [dict(enumerate(forest.labels(k))) for k in range(n)]
        self._tree_of = [forest.tree_of(label) for label in range(forest.n_labels + 1)]
        self._off_until = [-1] * n  # tick until which a station's charger counts as off
        self._free_since = 0  # when the robot last became Free
        self._was_free = True
        self._switches = 0  # trees taken since start (the first one included)
        if station:
            if not 0 <= robot_id < n:
                raise ValueError(f"station {robot_id} is not one of the forest's stations 0..{n - 1}")
            self._tree = robot_id
            self._inner = Firmware(robot_id, forest.tree(robot_id), params, station=True, decode_memo=self._memo)
        else:
            self._tree = -1  # none chosen yet
            self._inner = Firmware(robot_id, forest.tree(0), params, decode_memo=self._memo)

    # ------------------------------------------------------------------ the tick
    def tick(self, inputs: TickInputs) -> TickOutputs:
        if not self.station:
            self._choose(inputs.frames, inputs.tick)
        out = self._inner.tick(self._frames_in(inputs))
        if self._tree < 0:  # no tree chosen: a Free robot's frames carry no label
            return out
        back = self._to_forest[self._tree]
        broadcasts = tuple(frame for frame in (relabel(p, back) for p in out.broadcasts) if frame is not None)
        label = out.telemetry.label
        telemetry = Telemetry(out.telemetry.state, back.get(label, label) if label >= 0 else label)
        return TickOutputs(out.wheel_left_cm_s, out.wheel_right_cm_s, broadcasts, out.processing_load, telemetry)

    def _frames_in(self, inputs: TickInputs) -> TickInputs:
        """The frames of the tree served, in its labels, and the unlabelled ones (all of them with no tree)."""
        table = self._to_local[self._tree] if self._tree >= 0 else NO_TREE
        frames: list[RadioFrame] = []
        for frame in inputs.frames:
            payload = relabel(frame.payload, table)
            if payload is frame.payload:
                frames.append(frame)
            elif payload is not None:
                frames.append(RadioFrame(frame.sender, frame.range_cm, frame.bearing_rad, payload))
        return TickInputs(inputs.tick, tuple(frames), inputs.battery_soc)

    # ------------------------------------------------------------------ which tree
    def _choose(self, frames: tuple[RadioFrame, ...], t: int) -> None:
        """Read what every tree says this tick; a Free robot may take another tree (module docstring)."""
        p, tree_of, n_labels, off_until = self.params, self._tree_of, len(self._tree_of), self._off_until
        nearest: dict[int, float] = {}  # tree -> range of the nearest robot heard announcing one of its labels
        noticed: list[int] = []  # trees whose vacancy notices we heard
        told_off = False  # our own station says its charger is off
        for frame in frames:
            payload = frame.payload
            label = label_of(payload)
            if not 0 <= label < n_labels:
                continue
            tree = tree_of[label]
            kind = payload[0]
            if kind == BEACON and label == tree and len(payload) >= 5 and payload[4] < p.station_off_soc * 255:
                off_until[tree] = t + p.station_off_memory
                told_off = told_off or tree == self._tree
            elif kind == VACANCY_NOTICE:
                noticed.append(tree)
            if frame.range_cm < nearest.get(tree, 1e18):
                nearest[tree] = frame.range_cm
        state = self._inner.state
        if state is not State.FREE:
            self._was_free = False
            if told_off:
                self._take(self._tree, t)  # give our label up and go Free, to find a tree whose charger works
            return
        if not self._was_free:
            self._was_free, self._free_since = True, t
        usable = {tree: r for tree, r in nearest.items() if off_until[tree] <= t}
        current = self._tree
        if current >= 0 and off_until[current] > t:
            self._take(-1, t)
            current = -1
        if not usable:
            return
        drawn = {tree: r for tree, r in usable.items() if tree != current and tree in noticed}
        others = {tree: r for tree, r in usable.items() if tree != current}
        if current < 0:
            self._take(_nearest(usable), t)
        elif drawn:
            self._take(_nearest(drawn), t)
        elif t - self._free_since >= p.forest_rebind_wait:
            if others:
                self._take(_nearest(others), t)
            else:
                self._free_since = t

    def _take(self, tree: int, t: int) -> None:
        """Serve ``tree`` from now (-1: none), as a fresh Free robot: labels mean another tree's positions now."""
        self._tree, self._free_since, self._was_free = tree, t, True
        self._switches += 1
        start = free_robot_state(self.params)
        self._inner = Firmware(
            self.robot_id, self.forest.tree(max(tree, 0)), self.params, decode_memo=self._memo, start=start
        )

    # ------------------------------------------------------------------ read-only views
    @property
    def tree(self) -> int:
        """The station whose tree this robot serves (-1: none chosen yet)."""
        return self._tree

    @property
    def switches(self) -> int:
        """How many times this robot has taken a tree (the first included)."""
        return self._switches

    @property
    def state(self) -> State:
        return self._inner.state

    @property
    def label(self) -> int:
        """Our label in forest labels (NO_LABEL when we hold none)."""
        label = self._inner.label
        return self._to_forest[self._tree].get(label, label) if label >= 0 and self._tree >= 0 else label

    @property
    def inner(self) -> Firmware:
        """The firmware of the tree served now."""
        return self._inner


def _nearest(ranges: dict[int, float]) -> int:
    """The tree heard nearest (the lower station on a tie)."""
    return min(ranges, key=lambda tree: (ranges[tree], tree))


def make_forest_firmware(
    robot_id: int, forest: Forest, params: FirmwareParams, station: bool = False, decode_memo: DecodeMemo | None = None
) -> Controller:
    """The firmware of agent ``robot_id`` (stations 0..S-1, robots from S on); one tree's own firmware for a forest
    of one station."""
    if forest.n_stations == 1:
        return make_firmware(robot_id, forest.tree(0), params, station, decode_memo)
    return ForestFirmware(robot_id, forest, params, station, decode_memo)
