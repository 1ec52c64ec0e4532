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

- it takes the tree of the nearest robot or station it hears announcing a label, and keeps it while Free; it applies
  for the lowest free label of that tree whose predecessor it hears Joined, and orbits the robots of every tree (it
  hears the other trees' beacons without their labels), so it comes within earshot of the tree it looks for;
- a vacancy notice of another tree (a tree short of robots, :mod:`agent.healing`; a label never held
  counts too) draws a Free robot to that tree, and every robot passes other trees' notices on with a hop less: so
  notices cross tree borders, and robots to spare move across. A Free robot that hears a notice of its tree but
  none of its robots drives toward the robot that passed it on with the most hops left, upstream to the vacancy;
- a robot Free for ``forest_rebind_wait`` ticks in one tree (it found no free label there) takes the nearest other
  tree it hears (and never one whose station is off, below).

**A station that is off.** A station's gauge reads its charger's supply and its beacon carries it: below half
(:data:`STATION_OFF_WIRE`) the charger does not power (the fault ``station_off``). A robot that hears that beacon, or a
notice of it, counts the station off for ``station_off_memory`` ticks from then, and tells the robots in earshot
with a :class:`protocol.radio.VacancyNotice` naming the station's label (a station label is never a position, so
such a notice means "this station is off"; once a period, relayed ``station_notice_hops`` times: the robots of the
trees around must know). Each robot then serves the :class:`agent.forest.Layout` of the stations it counts off:
the off station's positions hang on the live trees nearby, after their own labels. A Joined robot of the off tree
keeps its place and serves the tree it now belongs to (its exchanges lead to a charger that works); a robot of a
tree that grew keeps its state; a robot on its way goes Free. No Free robot takes an off tree. A station heard on
again, or the memory run out, and the layout is the forest's own again (the grafted robots go back the same way).

A forest of one station is the tree's firmware itself (:func:`make_forest_firmware` returns it), so one-station runs
keep their trajectories. Standard library only; no clock, no randomness.
"""

from __future__ import annotations

import dataclasses
import math

from agent import navigation as nav
from agent.act import IN_PATTERN, obstacles
from agent.firmware import Firmware, make_firmware
from agent.forest import Forest, Layout
from agent.fsm import NO_LABEL, State
from agent.neighbours import NeighbourTable
from agent.params import FirmwareParams
from agent.sense import DecodeMemo
from agent.state import FirmwareState, Setup, free_robot_state
from agent.tree import Tree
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
        self._off_until = [-1] * n  # tick until which a station's charger counts as off
        self._off: frozenset[int] = frozenset()  # the stations believed off now
        self._free_since = 0  # when the robot last became Free
        self._was_free = True
        self._switches = 0  # trees taken since start (the first one included)
        self._first_range: float | None = None  # how near the first tree was heard when taken (None once applying)
        self._first_stations: frozenset[int] = frozenset()  # the stations heard then
        self._tried: dict[int, int] = {}  # tree -> when we last took it
        self._passed_on: dict[int, int] = {}  # label -> when we last sent a notice of it (a station's: it is off)
        self._follow: Follow | None = None  # a notice to follow
        self._drawn = False  # taken to our tree by another tree's vacancy notice
        # a tree's firmware in a forest notices beside Free robots too (they may be looking in another tree)
        self._inner_params = dataclasses.replace(params, notice_beside_free=True)
        self._layout = layout_of(forest, self._off, params.graft_reach_cm)
        if station:
            if not 0 <= robot_id < n:
                raise ValueError(f"station {robot_id} is not one of the forest's stations 0..{n - 1}")
            self._tree = robot_id
            self._inner = Firmware(
                robot_id, forest.tree(robot_id), self._inner_params, station=True, decode_memo=self._memo
            )
        else:
            self._tree = -1  # none chosen yet
            self._inner = Firmware(robot_id, forest.tree(0), self._inner_params, decode_memo=self._memo)

    # ------------------------------------------------------------------ the tick
    def tick(self, inputs: TickInputs) -> TickOutputs:
        frames = inputs.frames
        notices = self._read(frames, inputs.tick) if not self.station else []
        translation = translation_of(self._layout, self._tree)
        looking = not self.station and self._inner.state_value.label == NO_LABEL
        inbound = translation.inbound_looking if looking else translation.inbound
        to_local = translation.to_local
        local: list[RadioFrame] = []
        for frame in frames:
            payload = frame.payload
            moved = inbound.get(payload, UNSEEN)
            if moved is UNSEEN:
                moved = self._translate_in(payload, to_local, looking)
                if len(inbound) >= MEMO_SIZE:
                    inbound.clear()
                inbound[payload] = moved
            if moved is payload:
                local.append(frame)
            elif moved is not None:
                local.append(RadioFrame(frame.sender, frame.range_cm, frame.bearing_rad, moved))
        out = self._inner.tick(TickInputs(inputs.tick, tuple(local), inputs.battery_soc, inputs.proximity_cm))
        if looking and self._inner.state is State.FREE:
            steered = self._toward_vacancy(out, inputs.tick) if self._follow is not None else None
            out = steered if steered is not None else self._walk(out, inputs.tick)
        if self._tree < 0 and not notices:  # no tree chosen: a Free robot's frames carry no label
            return out
        outbound, to_forest = translation.outbound, translation.to_forest  # only _read changes our tree
        sent: list[bytes] = []
        for payload in out.broadcasts:
            moved = outbound.get(payload, UNSEEN)
            if moved is UNSEEN:
                moved = relabel(payload, to_forest)
                if len(outbound) >= MEMO_SIZE:
                    outbound.clear()
                outbound[payload] = moved
            if moved is not None:
                sent.append(moved)
        label = out.telemetry.label
        telemetry = Telemetry(out.telemetry.state, to_forest.get(label, label) if label >= 0 else label)
        return TickOutputs(
            out.wheel_left_cm_s, out.wheel_right_cm_s, tuple(sent + notices), out.processing_load, telemetry
        )

    def _toward_vacancy(self, out: TickOutputs, t: int) -> TickOutputs | None:
        """A Free robot drawn to its tree by a vacancy notice, which does not hear the vacant label's predecessor
        Joined, drives toward the robot that passed the notice on with the most hops left (upstream, toward the
        vacancy), keeping clear of Joined robots; in earshot of the predecessor, its tree's firmware applies. None
        when it does not steer."""
        follow = self._follow
        assert follow is not None
        label, bearing_rad, _, heard_tick, sender = follow
        if t - heard_tick > self.params.vacancy_notice_period * 2 or self._tree < 0:
            self._follow = None
            return None
        to_local = translation_of(self._layout, self._tree).to_local
        local = to_local.get(label)
        if local is None:
            return None
        s, p = self._inner.state_value, self.params
        pred = self._inner.setup.tree.pred(local)
        if not self._drawn or any(n.label == pred and n.state == State.JOINED for n in s.neighbours.by_id.values()):
            return out  # not drawn here by a notice, or in earshot: its tree's firmware applies for the label
        relay = s.neighbours.get(sender)
        if relay is not None:  # where the robot that passed the notice on is now (the notice's bearing is old)
            bearing_rad = relay.bearing_rad
        ux, uy = nav.polar(p.orbit_distance_cm, bearing_rad)
        rx, ry = nav.repulsion(obstacles(s), p.safety_distance_cm, p.repulsion_gain)
        left, right = nav.wheel_speeds(
            (ux + rx, uy + ry), p.max_speed_cm_s, p.wheel_base_cm, p.heading_gain, p.distance_gain
        )
        return TickOutputs(left, right, out.broadcasts, out.processing_load, out.telemetry)

    def _walk(self, out: TickOutputs, t: int) -> TickOutputs:
        """A robot looking for a label that hears pattern robots all around it (no gap between their bearings wider
        than ``walk_gap_deg``) is inside the forest, where the orbit field of Section IV-B cancels and holds it in
        place: it walks instead, straight ahead and clear of Joined robots, turning at the start of every leg by an
        angle drawn from its id and the leg, until it comes out or within earshot of a free label. Outside, the
        orbit field applies."""
        s, p = self._inner.state_value, self.params
        bearings = sorted(n.bearing_rad % TAU for n in s.neighbours.by_id.values() if n.state in IN_PATTERN)
        if len(bearings) < 3:
            return out
        gap = bearings[0] + TAU - bearings[-1]
        for i in range(1, len(bearings)):
            gap = max(gap, bearings[i] - bearings[i - 1])
        if gap > math.radians(p.walk_gap_deg):
            return out
        clock = t + self.robot_id * WALK_STAGGER
        turn = 0.0
        if clock % p.walk_leg_ticks < p.walk_turn_ticks:
            leg = clock // p.walk_leg_ticks
            turn = math.radians((self.robot_id * 7919 + leg * 104729) % 360 - 180)
        ux, uy = nav.polar(p.orbit_distance_cm, turn)
        rx, ry = nav.repulsion(obstacles(s), p.safety_distance_cm, p.repulsion_gain)
        left, right = nav.wheel_speeds(
            (ux + rx, uy + ry), p.max_speed_cm_s, p.wheel_base_cm, p.heading_gain, p.distance_gain
        )
        return TickOutputs(left, right, out.broadcasts, out.processing_load, out.telemetry)

    def _translate_in(self, payload: bytes, to_local: dict[int, int], looking: bool) -> bytes | None:
        """A frame in the labels of the tree served (module docstring); never a notice that a station is off. A
        robot looking for a label (it holds none) hears another tree's beacons too, without their labels: it orbits
        the whole pattern, and so comes within earshot of the tree it looks for, as a Free robot does in one tree."""
        if payload and payload[0] == VACANCY_NOTICE and label_of(payload) < self.forest.n_stations:
            return None
        moved = relabel(payload, to_local)
        if moved is None and looking and payload[0] == BEACON:
            return relabel(payload, {label_of(payload): NO_LABEL_WIRE})
        return moved

    # ------------------------------------------------------------------ which tree
    def _read(self, frames: tuple[RadioFrame, ...], t: int) -> list[bytes]:
        """Read what every tree says this tick; a Free robot may take another tree (module docstring). Returns the
        notices that a station is off this robot sends this tick."""
        p, off_until, tree_of = self.params, self._off_until, self._layout.tree_of
        infos = _INFO.setdefault(self.forest.n_stations, {})
        free = self._inner.state is State.FREE
        nearest: dict[int, float] = {}  # tree -> range of the nearest robot heard announcing one of its labels
        noticed: list[int] = []  # trees whose vacancy notices we heard
        heard_notices: dict[int, Follow] = {}  # tree -> the notice to follow
        station_ranges: dict[int, float] = {}  # tree -> range of its station, heard this tick ...
        # ... while the first-tree rule may act (:meth:`_nearer_station`; else no station counts: 0)
        n_stations = self.forest.n_stations if self._tree < 0 or self._first_range is not None else 0
        followed = self._follow[4] if self._follow is not None else -1
        sends: list[bytes] = []
        for frame in frames:
            payload = frame.payload
            info = infos.get(payload)
            if info is None:
                info = _info(payload, self.forest.n_stations)
                if len(infos) >= MEMO_SIZE:
                    infos.clear()
                infos[payload] = info
            label, code = info
            if code == STATION_OFF:
                off_until[label] = t + p.station_off_memory
                self._pass_on(label, p.station_notice_hops + 1, p.station_notice_period, t, sends)
            elif code == STATION_ON:
                off_until[label] = -1
            elif code == STATION_NOTICE:
                off_until[label] = max(off_until[label], t + p.station_off_memory)
                self._pass_on(label, payload[3], p.station_notice_period, t, sends)
                continue
            elif code == NOTICE and tree_of[label] >= 0:
                if tree_of[label] != self._tree:
                    if free:
                        noticed.append(tree_of[label])
                    self._pass_on(label, payload[3], p.vacancy_notice_period, t, sends)
                if free:  # per tree, the notice with the most hops left came from nearest the vacancy
                    best = heard_notices.get(tree_of[label])
                    if best is None or payload[3] > best[2] or (payload[3] == best[2] and frame.sender == followed):
                        heard_notices[tree_of[label]] = (label, frame.bearing_rad, payload[3], t, frame.sender)
            if free and label >= 0:
                tree = tree_of[label]
                if tree >= 0 and frame.range_cm < nearest.get(tree, 1e18):
                    nearest[tree] = frame.range_cm
                if label < n_stations and tree >= 0:  # the station itself
                    station_ranges[tree] = frame.range_cm
        off = self._off
        if any(until > t for until in off_until) or off:
            off = frozenset(k for k, until in enumerate(off_until) if until > t)
            if off != self._off:
                self._relayout(off, t)
        state = self._inner.state
        if state is not State.FREE:
            self._was_free, self._first_range = False, None
            return sends
        if not self._was_free:
            self._was_free, self._free_since = True, t
        current = self._tree
        self._keep_following(heard_notices.get(current), t)
        usable = {tree: r for tree, r in nearest.items() if tree not in off}
        stations = {tree: r for tree, r in station_ranges.items() if tree not in off}
        if not usable:
            return sends
        follow = self._follow
        if self._drawn and follow is not None and t - follow[3] <= 2 * p.vacancy_notice_period:
            return sends  # on our way to a vacancy of our tree: no other tree draws us away meanwhile
        drawn = {tree: r for tree, r in usable.items() if tree != current and tree in noticed}
        others = {tree: r for tree, r in usable.items() if tree != current}
        if current < 0:
            self._take(_nearest(usable), t)
            self._first_range, self._first_stations = usable[self._tree], frozenset(stations)
        elif (nearer := self._nearer_station(stations, current, t)) is not None:
            self._take(nearer, t)
            self._first_range = None  # once
        elif drawn:
            self._take(_nearest(drawn), t)
            self._drawn = True
            self._keep_following(heard_notices.get(self._tree), t)
        elif t - self._free_since >= p.forest_rebind_wait:
            if others:  # the tree we tried longest ago (or never), the nearest of those
                tried = self._tried
                self._take(min(others, key=lambda k: (tried.get(k, -1), others[k], k)), t)
            else:
                self._free_since = t
        return sends

    def _keep_following(self, heard: Follow | None, t: int) -> None:
        """The notice of our tree to follow: this tick's if it has more hops left than the one we follow, or comes
        from the robot we follow, or that one has not repeated its notice for a period (relays repeat once a
        period): a robot keeps driving to one relay, not to and fro between relays of as many hops."""
        follow = self._follow
        if heard is not None and (
            follow is None
            or heard[2] > follow[2]
            or heard[4] == follow[4]
            or t - follow[3] > self.params.vacancy_notice_period
        ):
            self._follow = heard

    def _pass_on(self, label: int, hops: int, period: int, t: int, sends: list[bytes]) -> None:
        """Send a vacancy notice of ``label`` with one hop less than we heard, at most once every ``period`` ticks:
        that a station is off (a station's label), or another tree's vacancy (robots to spare in the trees around
        hear of it; our own tree's notices are its firmware's to relay)."""
        if hops > 0 and t - self._passed_on.get(label, -(10**9)) >= period:
            self._passed_on[label] = t
            sends.append(radio.encode(radio.VacancyNotice(label, hops - 1)))

    def _relayout(self, off: frozenset[int], t: int) -> None:
        """The stations believed off have changed: serve the label we hold in the tree it now belongs to."""
        old_labels = self._layout.labels[self._tree] if self._tree >= 0 else ()
        self._off = off
        layout = layout_of(self.forest, off, self.params.graft_reach_cm)
        self._layout = layout
        if self._tree < 0:
            return
        s = self._inner.state_value
        held = old_labels[s.label] if 0 <= s.label < len(old_labels) else NO_LABEL
        new_labels = layout.labels[self._tree]
        if held == NO_LABEL:  # Free (or applying from Free): start afresh in our tree, or with none if it is off
            if new_labels != old_labels:
                self._take(self._tree if new_labels else -1, t)
            return
        tree = layout.tree_of[held]
        grown = tree == self._tree and new_labels[: len(old_labels)] == old_labels
        if grown:  # our tree gained grafted labels after its own: every label we know keeps its number
            self._inner.setup = Setup(self.robot_id, _tree(layout, tree), self._inner_params)
        elif tree >= 0 and s.state is State.JOINED:  # in place: hold the same position in the tree it belongs to now
            self._tree, self._free_since = tree, t
            self._switches += 1
            start = joined_state(self.params, layout.labels[tree].index(held), s, t)
            self._inner = Firmware(
                self.robot_id, _tree(layout, tree), self._inner_params, decode_memo=self._memo, start=start
            )
        else:
            self._take(tree, t)

    def _nearer_station(self, stations: dict[int, float], current: int, t: int) -> int | None:
        """Just started (the first ``label_search_wait`` ticks of the first tree, before any application): the tree
        of a station heard nearer than the tree we took. Over Zenoh in real time each agent powers on and ticks at a
        phase of its own, so a robot may take a far tree before its own station's first beacon reaches it (forest100:
        the 7 robots around station 16 took other trees, and tree 16 stayed empty for 3,000 steps). Only a station
        not heard when we took the tree counts: in lockstep every station in range sends its first beacon in the
        robot's first tick, so nothing changes there (a robot orbiting nearer another station it heard does not
        switch)."""
        first = self._first_range
        if first is None or self._switches != 1 or t - self._free_since >= self.params.label_search_wait:
            return None
        known = self._first_stations
        nearer = {tree: r for tree, r in stations.items() if tree not in known and r < first}
        return _nearest(nearer) if nearer else None

    def _take(self, tree: int, t: int) -> None:
        """Serve ``tree`` from now (-1: none), as a fresh Free robot: labels mean another tree's positions now."""
        self._tree, self._free_since, self._was_free, self._drawn, self._follow = tree, t, True, False, None
        self._switches += 1
        self._tried[tree] = t
        start = free_robot_state(self.params)
        model = _tree(self._layout, tree) if tree >= 0 else self.forest.tree(0)
        self._inner = Firmware(self.robot_id, model, self._inner_params, decode_memo=self._memo, start=start)

    # ------------------------------------------------------------------ read-only views
    @property
    def tree(self) -> int:
        """The station whose tree this robot serves (-1: none chosen yet)."""
        return self._tree

    @property
    def off(self) -> frozenset[int]:
        """The stations this robot believes off (their chargers do not power)."""
        return self._off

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
        return translation_of(self._layout, self._tree).to_forest.get(label, label) if label >= 0 else label

    @property
    def inner(self) -> Firmware:
        """The firmware of the tree served now."""
        return self._inner


PLAIN, NOTICE, STATION_OFF, STATION_ON, STATION_NOTICE = range(5)
"""What a frame says to the shell: nothing (a frame of some tree), a vacancy notice of a position, a station's
beacon with its charger off or on, a notice that a station is off."""

STATION_OFF_WIRE = 128
"""A station's beacon whose SoC byte is below this (a supply below half) says its charger does not power."""

TAU = 2.0 * math.pi
WALK_STAGGER = 37
"""Robots' walking legs start this many ticks apart per id (so they do not all turn at once)."""

UNSEEN = b"unseen"
"""The memos' marker of a payload not translated yet (compared by identity)."""

MEMO_SIZE = 8192
"""Payloads a memo keeps before it forgets them all (beacons and guidance repeat byte for byte)."""

_INFO: dict[int, dict[bytes, tuple[int, int]]] = {}
"""station count -> payload -> (its forest label, what it says): the same for every robot of a process's forests
of that many stations (what a label below S means depends on S)."""


def _info(payload: bytes, n_stations: int) -> tuple[int, int]:
    label = label_of(payload)
    if label < 0 or crc8(payload[:-1]) != payload[-1]:
        return (label, PLAIN) if label < 0 else (NO_LABEL, PLAIN)  # a bad frame: the decoder's business
    kind = payload[0]
    if label >= n_stations:
        return (label, NOTICE if kind == VACANCY_NOTICE else PLAIN)
    if kind == BEACON and len(payload) == 6:
        return (label, STATION_OFF if payload[4] < STATION_OFF_WIRE else STATION_ON)
    if kind == VACANCY_NOTICE and len(payload) == 5:
        return (label, STATION_NOTICE)
    return (label, PLAIN)


class Translation:
    """The label tables of one tree of one layout and the memos of frames translated with them (shared by the
    robots of a process that serve that tree)."""

    __slots__ = ("inbound", "inbound_looking", "outbound", "to_forest", "to_local")

    def __init__(self, labels: tuple[int, ...]) -> None:
        self.to_local: dict[int, int] = {g: j for j, g in enumerate(labels)}
        self.to_forest: dict[int, int] = dict(enumerate(labels))
        self.inbound: dict[bytes, bytes | None] = {}
        self.inbound_looking: dict[bytes, bytes | None] = {}  # for a robot that holds no label
        self.outbound: dict[bytes, bytes | None] = {}


_TRANSLATIONS: dict[tuple[int, int], tuple[Layout, Translation]] = {}


def translation_of(layout: Layout, tree: int) -> Translation:
    """The translation of ``tree`` in ``layout`` (tree -1: none, every labelled frame dropped)."""
    key = (id(layout), tree)
    found = _TRANSLATIONS.get(key)
    if found is not None and found[0] is layout:
        return found[1]
    translation = Translation(layout.labels[tree] if tree >= 0 else ())
    if len(_TRANSLATIONS) > 256:
        _TRANSLATIONS.clear()
    _TRANSLATIONS[key] = (layout, translation)
    return translation


Follow = tuple[int, float, int, int, int]
"""A vacancy notice a Free robot follows: its label, the bearing it came from, its hops left, the tick it was heard,
and the robot that passed it on."""


def _tree(layout: Layout, tree: int) -> Tree:
    model = layout.trees[tree]
    if model is None:
        raise ValueError(f"station {tree} is off: it has no tree")
    return model


_LAYOUTS: dict[tuple[Forest, frozenset[int], float], Layout] = {}


def layout_of(forest: Forest, off: frozenset[int], reach_cm: float) -> Layout:
    """The layout of ``forest`` with ``off`` off, made once per process (every robot makes the same one)."""
    key = (forest, off, reach_cm)
    layout = _LAYOUTS.get(key)
    if layout is None:
        if len(_LAYOUTS) > 64:
            _LAYOUTS.clear()
        layout = _LAYOUTS[key] = Layout(forest, off, reach_cm)
    return layout


def joined_state(params: FirmwareParams, label: int, old: FirmwareState, t: int) -> FirmwareState:
    """A Joined robot at ``label`` of another tree, at the same position as before: it keeps its estimate and waits
    for its new predecessor's guidance; what it heard before was heard in the other tree's labels."""
    return FirmwareState(
        neighbours=NeighbourTable(params.neighbour_expiry),
        state=State.JOINED,
        label=label,
        entered_tick=old.entered_tick,
        error_angle_rad=old.error_angle_rad,
        label_tick=t,
        last_guidance_tick=t,
    )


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
