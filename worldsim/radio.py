"""The range-and-bearing radio medium: who hears a broadcast, and the range and bearing stamped on it.

Theory of operation: a robot broadcasts a payload; every other live agent within ``range_cm`` receives it as an
:class:`base.hal.RadioFrame` stamped with the sender's id and the sender's range and bearing in the *receiver's*
frame (bearing = atan2 of the sender's position in the receiver's body frame, wrapped to [-pi, pi); 0 = the
receiver's forward axis, counter-clockwise positive). The sender never hears itself. Frames longer than the MTU
are refused and counted. Dead robots are simply absent from the :class:`Poses` of the step: they neither send
nor receive.

:class:`Poses` is built once per step from every live agent's pose; it computes the cos/sin of each heading once
and, at the first broadcast of the step, the list of receivers in range of every sender with their range and
bearing, each pair of agents once for both directions (the distance is the same both ways); later frames of the
step cost only the frame objects. Plain ``math`` is used rather than numpy: for ten agents a numpy all-pairs
matrix costs about the same (measured: 21 us against 26 us for all 90 ordered pairs, about 0.3 us a pair), and
the per-sender lists would still have to be built in Python.

The pairs in range are found by scanning every pair while there are few agents (under :data:`GRID_MIN_AGENTS`)
and through a uniform grid of square cells ``range_cm`` wide (0.1 % more) otherwise: an agent within range of
another lies in the same cell or one of the eight around it, so a swarm costs the pairs of nearby robots, not all
pairs. Both compute range and bearing with the same operations as a sender-by-sender scan and list the receivers
in ascending id, so they give the same links, bit for bit (``tests/worldsim/test_radio_grid.py`` checks both
against that scan on random layouts).

Most robots stand still most of the time, and the link between two agents depends on their two poses only. So
the world hands each step's :class:`Poses` the one before (``previous``): an agent whose pose is the same as then
keeps its cos/sin, two such agents keep the link they had (the same range and bearing), and only the pairs with an
agent that moved, came or went are computed again (``tests/worldsim/test_radio_grid.py`` checks that this gives
the links computed from scratch, step after step).

Faults act per receiver, in this order, on each frame as it is sent; all are off by default, and all draw from
the medium's one seeded ``random.Random`` only while switched on (so a run without them consumes the stream
exactly as a medium that has never heard of them):

1. partition: the frame is dropped when it crosses a cut (exactly one of sender and receiver is in some cut);
2. burst loss: a Gilbert-Elliott chain per directed link (sender, receiver), a link's fade. It starts good and
   steps once per frame offered on that link; a frame is lost while the link is bad. Good -> bad with
   probability ``P / (L (1 - P))``, bad -> good with ``1 / L``: the stationary share of frames lost is
   ``P = burst_probability`` and a burst lasts ``L = burst_length`` frames on average (so ``P <= L / (L + 1)``);
3. loss (independent, ``loss_probability``);
4. corruption: one byte flipped; then Gaussian range/bearing noise;
5. duplication: handed over twice;
6. delay: with ``delay_probability`` held back ``delay_ticks`` plus a uniform 0..``delay_jitter_ticks`` calls of
   :meth:`RadioMedium.release` (jitter can reorder frames; 0 steps late is on time). The deterministic form
   "every frame T..T+J steps late" is ``delay_probability = 1``.

Channel capacity (``channel_capacity``, off by default): a receiver hears at most that many frames in one step,
the rest collide and are counted (``collided``). In a world step (:meth:`RadioMedium.limit`, once every broadcast
of the step is in) the frames it hears are drawn at random from all it was offered, with the medium's seeded rng
and in the order they came; through :meth:`RadioMedium.deliver` (a real-time proxy, frame by frame) the first
ones of the step are heard. Without it the medium draws nothing for it.

The noise and the whole-run faults come from :class:`worldsim.params.RadioParams`; the faults (all but the
noise) can be switched between steps with :meth:`RadioMedium.set_faults` and a :class:`RadioFaults`, which draws
nothing: frames already delayed stay due, and switching burst loss off heals every faded link.
:class:`RadioStats` counts frames sent, delivered, dropped per cause, and the longest frame offered.

One component, one API: the world's step loop and a real-time radio proxy both call :meth:`RadioMedium.deliver`.
Imports the standard library, ``base`` and ``worldsim.params`` only; never pymunk, numpy, a transport, the
firmware (``agent``) or ``deploy``.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

from base.errors import SwarmfwError
from base.hal import RadioFrame
from worldsim.params import RadioParams

Pose = tuple[float, float, float]  # x_cm, y_cm, heading_rad in the world frame
Link = tuple[int, float, float]  # receiver id, range_cm, bearing_rad of the sender in the receiver's frame
Delivery = tuple[int, RadioFrame]  # receiver id, the frame it hears

TWO_PI = 2.0 * math.pi

# RadioFrame is a frozen slotted dataclass; its generated __init__ sets each slot through object.__setattr__
# (0.8 us a frame). The medium builds one frame per receiver, so it fills the slots directly (0.5 us);
# tests/worldsim/test_radio.py pins that the result equals RadioFrame(...).
_new_frame = object.__new__
_set_sender, _set_range, _set_bearing, _set_payload = (
    vars(RadioFrame)[name].__set__ for name in ("sender", "range_cm", "bearing_rad", "payload")
)


def make_frame(sender: int, range_cm: float, bearing_rad: float, payload: bytes) -> RadioFrame:
    """``RadioFrame(sender, range_cm, bearing_rad, payload)``, faster."""
    frame: RadioFrame = _new_frame(RadioFrame)
    _set_sender(frame, sender)
    _set_range(frame, range_cm)
    _set_bearing(frame, bearing_rad)
    _set_payload(frame, payload)
    return frame


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % TWO_PI - math.pi


GRID_MIN_AGENTS = 40  # from this many live agents on, receivers are found through the grid (faster from ~30)
GRID_CELL_SLACK = 1.001  # cells a little wider than the range: rounding at a cell's border never hides a receiver

Geometry = tuple[float, float, float, float]  # x_cm, y_cm, cos(heading), sin(heading)


class Poses:
    """Every live agent's pose at one step, with what the radio needs precomputed."""

    __slots__ = ("_before", "_geometry", "_links", "_poses", "_still", "_use_grid")

    def __init__(self, poses: Mapping[int, Pose], *, grid: bool | None = None, previous: Poses | None = None) -> None:
        """``grid``: find receivers through the grid (True), by scanning every pair (False), or by the number of
        agents (None, the default); all three give the same links. ``previous``: the poses of the step before,
        whose links those of the agents that have not moved since are taken from (the same links, found faster)."""
        self._poses: dict[int, Pose] = dict(sorted(poses.items()))
        self._before = None if previous is None else previous._reusable()
        old_poses, old_geometry = (self._before[0], self._before[1]) if self._before is not None else ({}, {})
        cos, sin = math.cos, math.sin
        self._geometry: dict[int, Geometry] = {}
        self._still: set[int] = set()  # the agents at the pose they had in self._before
        for agent_id, pose in self._poses.items():
            if old_poses.get(agent_id) == pose:
                self._geometry[agent_id] = old_geometry[agent_id]
                self._still.add(agent_id)
            else:
                x, y, heading = pose
                self._geometry[agent_id] = (x, y, cos(heading), sin(heading))
        self._links: dict[float, dict[int, list[Link]]] = {}  # range_cm -> sender -> its links
        self._use_grid = len(self._geometry) >= GRID_MIN_AGENTS if grid is None else grid

    def __contains__(self, agent_id: object) -> bool:
        return agent_id in self._geometry

    def __len__(self) -> int:
        return len(self._geometry)

    @property
    def ids(self) -> tuple[int, ...]:
        """The live agents, ascending."""
        return tuple(self._geometry)

    def links(self, sender: int, range_cm: float) -> list[Link]:
        """The receivers within ``range_cm`` of ``sender`` (ascending id) with range and bearing. The first call
        for a range finds the links of every sender at once (each pair of agents once), later ones look them up."""
        every = self._links.get(range_cm)
        if every is None:
            every = self._links[range_cm] = self._link_all(range_cm)
        return every[sender]

    def _reusable(self) -> tuple[dict[int, Pose], dict[int, Geometry], dict[float, dict[int, list[Link]]]] | None:
        """What the next step's poses may reuse: these poses and their links, or, while none have been asked for,
        what these could reuse themselves (poses rebuilt between two steps by a fault lose nothing)."""
        return (self._poses, self._geometry, self._links) if self._links else self._before

    def _link_all(self, range_cm: float) -> dict[int, list[Link]]:
        before, self._before = self._before, None  # asked for once: the poses before are no longer needed
        old_links = None if before is None else before[2].get(range_cm)
        if old_links is not None and self._still:
            return self._relink(range_cm, old_links)
        links: dict[int, list[Link]] = {agent_id: [] for agent_id in self._geometry}
        range2 = range_cm * range_cm
        members = list(self._geometry.items())
        if not self._use_grid:  # pairs (i, j > i) in id order: every sender's receivers come out ascending
            for index, agent in enumerate(members):
                _link_pairs((agent,), members[index + 1 :], range2, links)
            return links
        grid = self._grid(range_cm)
        for (cx, cy), cell in grid.items():  # each pair of agents in one cell, or in two neighbouring cells, once
            for index, agent in enumerate(cell):
                _link_pairs((agent,), cell[index + 1 :], range2, links)
            for neighbour in ((cx + 1, cy - 1), (cx + 1, cy), (cx + 1, cy + 1), (cx, cy + 1)):
                other = grid.get(neighbour)
                if other is not None:
                    _link_pairs(cell, other, range2, links)
        for sender_links in links.values():
            sender_links.sort()  # ascending receiver id (ids are unique: the floats are never compared)
        return links

    def _relink(self, range_cm: float, old_links: dict[int, list[Link]]) -> dict[int, list[Link]]:
        """The links, from those of the step before: two agents that have not moved keep theirs; every pair with
        an agent that moved (or came) is computed, once."""
        still = self._still
        if len(still) == len(old_links) == len(self._geometry):  # nobody moved, came or went
            return old_links  # never changed once made: shared
        links = {
            agent_id: [link for link in old_links[agent_id] if link[0] in still] if agent_id in still else []
            for agent_id in self._geometry
        }
        range2 = range_cm * range_cm
        members = list(self._geometry.items())
        grid = self._grid(range_cm) if self._use_grid else None
        for mover in members:
            mover_id = mover[0]
            if mover_id in still:
                continue
            near = members if grid is None else _around(grid, mover[1], range_cm)
            # each pair once: with an agent that has not moved, or with a later mover (never with itself)
            _link_pairs((mover,), [m for m in near if m[0] in still or m[0] > mover_id], range2, links)
        for sender_links in links.values():
            sender_links.sort()  # ascending receiver id (ids are unique: the floats are never compared)
        return links

    def _grid(self, range_cm: float) -> dict[tuple[int, int], list[tuple[int, Geometry]]]:
        """The agents by square cell a little wider than ``range_cm``, each cell's in ascending id."""
        cell_cm = range_cm * GRID_CELL_SLACK
        grid: dict[tuple[int, int], list[tuple[int, Geometry]]] = {}
        for member in self._geometry.items():
            grid.setdefault((math.floor(member[1][0] / cell_cm), math.floor(member[1][1] / cell_cm)), []).append(member)
        return grid


def _around(
    grid: dict[tuple[int, int], list[tuple[int, Geometry]]], geometry: Geometry, range_cm: float
) -> list[tuple[int, Geometry]]:
    """The agents of :meth:`Poses._grid` in the 3 x 3 cells around the one ``geometry`` is in: every agent within
    ``range_cm`` of it, and others."""
    cell_cm, empty = range_cm * GRID_CELL_SLACK, ()
    cx, cy = math.floor(geometry[0] / cell_cm), math.floor(geometry[1] / cell_cm)
    return [member for x in (cx - 1, cx, cx + 1) for y in (cy - 1, cy, cy + 1) for member in grid.get((x, y), empty)]


def _link_pairs(
    first: Sequence[tuple[int, Geometry]],
    second: Sequence[tuple[int, Geometry]],
    range2: float,
    links: dict[int, list[Link]],
) -> None:
    """Append to ``links`` both directions of every pair (one agent of ``first``, one of ``second``) in range.

    Range and bearing are those a sender-by-sender scan computes: the sender's position minus the receiver's,
    turned into the receiver's frame; the distance is computed once, as the square of a difference does not
    depend on its sign (IEEE subtraction is antisymmetric, but for the sign of a zero)."""
    atan2, sqrt, pi = math.atan2, math.sqrt, math.pi
    for i, (xi, yi, ci, si) in first:
        links_i = links[i]
        for j, (xj, yj, cj, sj) in second:
            dx, dy = xi - xj, yi - yj  # i sends, j receives
            dist2 = dx * dx + dy * dy
            if dist2 > range2:
                continue
            dist = sqrt(dist2)
            bearing = atan2(cj * dy - sj * dx, cj * dx + sj * dy)
            if bearing >= pi:  # atan2 returns +pi straight behind; the interval is [-pi, pi)
                bearing -= TWO_PI
            links_i.append((j, dist, bearing))
            dx, dy = xj - xi, yj - yi  # j sends, i receives (not -dx: a zero difference must stay +0.0)
            bearing = atan2(ci * dy - si * dx, ci * dx + si * dy)
            if bearing >= pi:
                bearing -= TWO_PI
            links[j].append((i, dist, bearing))


@dataclass(slots=True)
class RadioStats:
    """Counters of one medium over its whole life."""

    sent: int = 0  # frames offered by senders (one per broadcast, whatever happened to it)
    delivered: int = 0  # frames handed to receivers (a broadcast heard by 3 robots counts 3)
    oversize: int = 0  # broadcasts refused: longer than the MTU
    dead: int = 0  # broadcasts from a dead or unknown sender, and delayed frames whose receiver died
    lost: int = 0  # per receiver: dropped by the (independent) loss fault
    burst_lost: int = 0  # per receiver: dropped in a burst of the link's Gilbert-Elliott chain
    partitioned: int = 0  # per receiver: dropped because sender and receiver are in different groups
    corrupted: int = 0  # per receiver: a byte flipped
    duplicated: int = 0  # per receiver: extra copies handed over
    delayed: int = 0  # per receiver: frames held back
    collided: int = 0  # per receiver: frames not heard, more than channel_capacity were offered that step
    max_frame_bytes: int = 0  # the longest payload offered (oversize ones included)

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


@dataclass(frozen=True, slots=True)
class RadioFaults:
    """The medium's switchable faults: what a step driver may turn on or off between two steps.

    The fields mean what the fields of the same names in :class:`worldsim.params.RadioParams` mean, except
    ``partitions``: cuts, each a set of ids (the station is 0) that hears nobody outside it and is heard by nobody
    outside it; several cuts may overlap. RadioParams' disjoint groups are the same cuts.
    """

    loss_probability: float = 0.0
    duplicate_probability: float = 0.0
    corrupt_probability: float = 0.0
    delay_probability: float = 0.0
    delay_ticks: int = 1
    delay_jitter_ticks: int = 0
    burst_probability: float = 0.0
    burst_length: float = 10.0
    partitions: tuple[frozenset[int], ...] = ()

    def __post_init__(self) -> None:
        RadioParams.check_faults(self)
        if any(agent_id < 0 for cut in self.partitions for agent_id in cut):
            raise SwarmfwError(f"RadioFaults.partitions = {self.partitions!r}: must be sets of ids >= 0")

    @classmethod
    def of(cls, params: RadioParams) -> RadioFaults:
        """The whole-run faults of ``params``."""
        return cls(
            params.loss_probability,
            params.duplicate_probability,
            params.corrupt_probability,
            params.delay_probability,
            params.delay_ticks,
            params.delay_jitter_ticks,
            params.burst_probability,
            params.burst_length,
            tuple(frozenset(group) for group in params.partitions),
        )

    @property
    def on(self) -> bool:
        """True when any fault or partition is switched on."""
        return bool(
            self.loss_probability
            or self.duplicate_probability
            or self.corrupt_probability
            or self.delay_probability
            or self.burst_probability
            or self.partitions
        )

    @property
    def burst_enter_probability(self) -> float:
        """Per frame on a good link: the chance it turns bad, ``P / (L (1 - P))`` (0 when burst loss is off)."""
        share, length = self.burst_probability, self.burst_length
        return min(1.0, share / (length * (1.0 - share))) if share else 0.0

    @property
    def burst_exit_probability(self) -> float:
        """Per frame on a bad link: the chance it turns good again, ``1 / L``."""
        return 1.0 / self.burst_length


class RadioMedium:
    """The shared medium of one run: range cut-off, MTU, noise and faults, all seeded."""

    def __init__(self, params: RadioParams, rng: random.Random) -> None:
        self.params = params
        self.stats = RadioStats()
        self._rng = rng
        self._noisy = bool(params.range_noise_cm or params.bearing_noise_rad)
        self._pending: dict[int, list[Delivery]] = {}
        self._releases = 0
        self._faded: set[tuple[int, int]] = set()  # the directed links (sender, receiver) in a burst
        self._heard: dict[int, int] = {}  # deliver(): frames each receiver heard this step (channel capacity)
        self.set_faults(RadioFaults.of(params))

    @property
    def faults(self) -> RadioFaults:
        """The faults in force."""
        return self._faults

    def set_faults(self, faults: RadioFaults) -> None:
        """Put ``faults`` in force from the next broadcast on. Draws nothing; delayed frames stay due."""
        self._faults = faults
        self._faulty = self._noisy or faults.on
        cells: dict[int, int] = {}  # id -> the bit mask of the cuts it is in; a frame crosses when masks differ
        for bit, cut in enumerate(faults.partitions):
            for agent_id in cut:
                cells[agent_id] = cells.get(agent_id, 0) | 1 << bit
        self._cells = cells
        self._burst_enter = faults.burst_enter_probability
        self._burst_exit = faults.burst_exit_probability
        if not faults.burst_probability:
            self._faded.clear()

    def deliver(self, sender: int, payload: bytes, poses: Poses) -> list[Delivery]:
        """The frames to hand to each receiver now for one broadcast of ``payload`` by ``sender``."""
        links = self._admit(sender, payload, poses)
        if not links:
            return []
        if self._faulty:
            out = self._deliver_faulty(sender, payload, links)
        else:
            self.stats.delivered += len(links)
            out = [(receiver, make_frame(sender, range_cm, bearing, payload)) for receiver, range_cm, bearing in links]
        return self._first_heard(out) if self.params.channel_capacity else out

    def _first_heard(self, deliveries: list[Delivery]) -> list[Delivery]:
        """Channel capacity, frame by frame: a receiver whose channel is full this step does not hear the frame."""
        capacity, heard, out = self.params.channel_capacity, self._heard, []
        for delivery in deliveries:
            count = heard.get(delivery[0], 0)
            if count < capacity:
                heard[delivery[0]] = count + 1
                out.append(delivery)
        collided = len(deliveries) - len(out)
        self.stats.collided += collided
        self.stats.delivered -= collided
        return out

    def limit(self, inboxes: Mapping[int, list[RadioFrame]]) -> None:
        """Channel capacity, once a step's frames are all in: a receiver offered more than ``channel_capacity``
        hears that many, drawn at random (receivers in ascending id; kept in the order they came); the rest collide.
        """
        capacity, stats, rng = self.params.channel_capacity, self.stats, self._rng
        if not capacity:
            return
        for receiver in sorted(inboxes):
            frames = inboxes[receiver]
            extra = len(frames) - capacity
            if extra > 0:
                kept = sorted(rng.sample(range(len(frames)), capacity))
                frames[:] = [frames[index] for index in kept]
                stats.collided += extra
                stats.delivered -= extra

    def deliver_into(self, sender: int, payload: bytes, poses: Poses, inboxes: Mapping[int, list[RadioFrame]]) -> None:
        """:meth:`deliver`, appending each frame to its receiver's list (every live agent needs one)."""
        links = self._admit(sender, payload, poses)
        if not links:
            return
        if self._faulty:
            for receiver, frame in self._deliver_faulty(sender, payload, links):
                inboxes[receiver].append(frame)
            return
        self.stats.delivered += len(links)
        new, frame_type = _new_frame, RadioFrame
        set_sender, set_range, set_bearing, set_payload = _set_sender, _set_range, _set_bearing, _set_payload
        for receiver, range_cm, bearing in links:  # make_frame, inlined: the world's hottest loop
            frame = new(frame_type)
            set_sender(frame, sender)
            set_range(frame, range_cm)
            set_bearing(frame, bearing)
            set_payload(frame, payload)
            inboxes[receiver].append(frame)

    def _admit(self, sender: int, payload: bytes, poses: Poses) -> list[Link]:
        """Count the broadcast; the sender's links, or [] when it is refused (oversize) or the sender is dead."""
        stats = self.stats
        stats.sent += 1
        size = len(payload)
        if size > stats.max_frame_bytes:
            stats.max_frame_bytes = size
        if size > self.params.mtu_bytes:
            stats.oversize += 1
            return []
        if sender not in poses:
            stats.dead += 1
            return []
        return poses.links(sender, self.params.range_cm)

    def _deliver_faulty(self, sender: int, payload: bytes, links: list[Link]) -> list[Delivery]:
        params, faults, stats, rng = self.params, self._faults, self.stats, self._rng
        cells = self._cells
        sender_cell = cells.get(sender, 0)
        bursts = faults.burst_probability
        out: list[Delivery] = []
        for receiver, range_cm, bearing in links:
            if cells and cells.get(receiver, 0) != sender_cell:
                stats.partitioned += 1
                continue
            if bursts and self._in_burst((sender, receiver)):
                stats.burst_lost += 1
                continue
            if faults.loss_probability and rng.random() < faults.loss_probability:
                stats.lost += 1
                continue
            data = payload
            if faults.corrupt_probability and data and rng.random() < faults.corrupt_probability:
                data = _flip_one_byte(data, rng)
                stats.corrupted += 1
            measured_cm, measured_rad = range_cm, bearing
            if params.range_noise_cm:
                measured_cm = max(0.0, measured_cm + rng.gauss(0.0, params.range_noise_cm))
            if params.bearing_noise_rad:
                measured_rad = wrap_pi(measured_rad + rng.gauss(0.0, params.bearing_noise_rad))
            delivery = (receiver, make_frame(sender, measured_cm, measured_rad, data))
            copies = 1
            if faults.duplicate_probability and rng.random() < faults.duplicate_probability:
                copies = 2
                stats.duplicated += 1
            if faults.delay_probability and rng.random() < faults.delay_probability:
                late = faults.delay_ticks
                if faults.delay_jitter_ticks:
                    late += rng.randint(0, faults.delay_jitter_ticks)
                if late:
                    self._pending.setdefault(self._releases + late, []).extend([delivery] * copies)
                    stats.delayed += copies
                    continue
            out.extend([delivery] * copies)
            stats.delivered += copies
        return out

    def _in_burst(self, link: tuple[int, int]) -> bool:
        """Step the link's Gilbert-Elliott chain by one frame: True when the frame falls in a burst."""
        faded = self._faded
        if link in faded:
            if self._rng.random() < self._burst_exit:
                faded.discard(link)
                return False
            return True
        if self._rng.random() < self._burst_enter:
            faded.add(link)
            return True
        return False

    def release(self, poses: Poses) -> list[Delivery]:
        """Once per step, before the step's broadcasts: the delayed frames now due, to receivers still alive."""
        self._releases += 1
        self._heard.clear()
        due = self._pending.pop(self._releases, None)
        if not due:
            return []
        out = [delivery for delivery in due if delivery[0] in poses]
        self.stats.dead += len(due) - len(out)
        self.stats.delivered += len(out)
        return out


def _flip_one_byte(payload: bytes, rng: random.Random) -> bytes:
    data = bytearray(payload)
    data[rng.randrange(len(data))] ^= rng.randrange(1, 256)
    return bytes(data)
