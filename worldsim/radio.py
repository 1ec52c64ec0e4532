"""The range-and-bearing radio medium: who hears a broadcast, what it hears, and when.

A robot broadcasts a payload; every other live agent within ``range_cm`` (the links of :class:`worldsim.links.Poses`)
receives it as a :class:`base.hal.RadioFrame` stamped with the sender's id and the sender's range and bearing in
the receiver's frame. The medium owns what happens to a frame on the way: the MTU (longer frames are refused and
counted), dead senders and receivers (absent from the step's poses: they neither send nor receive), noise, the
faults in force (:class:`worldsim.radio_faults.RadioFaults`), the delayed frames, channel capacity and the
counters (:class:`RadioStats`). One component, one API: the world's step loop and a real-time radio proxy both
call :meth:`RadioMedium.deliver`.

Theory of operation: faults act per receiver, in this order, on each frame as it is sent; all are off by default,
and all draw from the medium's one seeded ``random.Random`` only while switched on (so a run without them consumes
the stream exactly as a medium that has never heard of them):

1. partition: the frame is dropped when it crosses a cut (exactly one of sender and receiver is in some cut);
2. burst loss: the link's Gilbert-Elliott chain steps once and the frame is lost while the link is bad
   (:class:`worldsim.radio_faults.BurstChains`);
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

Frames are immutable, so a sender that repeats its payload over the same links as the step before (the same list
of :class:`worldsim.links.Poses`: nobody near it moved) hands its receivers the frame objects of the step before
(:meth:`RadioMedium.deliver_into`, without faults or noise): in a spread swarm 96 % of the broadcasts are such,
and a frame is made once rather than every step.

The noise and the whole-run faults come from :class:`worldsim.params.RadioParams`; the faults (all but the
noise) can be switched between steps with :meth:`RadioMedium.set_faults`, which draws nothing: frames already
delayed stay due, and switching burst loss off heals every faded link.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping
from dataclasses import asdict, dataclass

from base.hal import RadioFrame
from base.sensing import make_frame
from worldsim.links import TWO_PI, Link, LinkPassed, Poses
from worldsim.params import RadioParams
from worldsim.radio_faults import BurstChains, RadioFaults, cut_masks, flip_one_byte

Delivery = tuple[int, RadioFrame]  # receiver id, the frame it hears


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % TWO_PI - math.pi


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


class RadioMedium:
    """The shared medium of one run: range cut-off, MTU, noise and faults, all seeded."""

    def __init__(self, params: RadioParams, rng: random.Random, ranges: Mapping[int, float] | None = None) -> None:
        self.params = params
        self.ranges = dict(ranges or {})  # senders whose frames reach further or less far than params.range_cm
        self.stats = RadioStats()
        self._rng = rng
        self._noisy = bool(params.range_noise_cm or params.bearing_noise_rad)
        self._pending: dict[int, list[Delivery]] = {}
        self._releases = 0
        self._bursts = BurstChains(rng)
        self._heard: dict[int, int] = {}  # deliver(): frames each receiver heard this step (channel capacity)
        # deliver_into(): each sender's last clean broadcast (payload, links, frames). A frame is immutable, so when a
        # sender repeats its payload over the very same links (the same list: nobody near it moved) its receivers get
        # the frame objects of the step before, equal to new ones and not made again
        self._last_sent: dict[int, tuple[bytes, list[Link], list[RadioFrame]]] = {}
        self.set_faults(RadioFaults.of(params))

    @property
    def faults(self) -> RadioFaults:
        """The faults in force."""
        return self._faults

    def set_faults(self, faults: RadioFaults) -> None:
        """Put ``faults`` in force from the next broadcast on. Draws nothing; delayed frames stay due."""
        self._faults = faults
        self._faulty = self._noisy or faults.on
        self._cells = cut_masks(faults.partitions)
        self._bursts.set_faults(faults)

    @property
    def clean(self) -> bool:
        """No noise, no fault in force and no channel capacity: a frame is its broadcast stamped, nothing drawn
        (a proxy may then stamp frames itself, :meth:`admit` and :meth:`delivered` keep the counters)."""
        return not self._faulty and not self.params.channel_capacity

    def admit(self, sender: int, payload: bytes, poses: Poses) -> bool:
        """Count one broadcast as :meth:`deliver` does; whether it goes on the air (not oversize, a live sender).
        A proxy that stamps the frames itself counts them with :meth:`delivered`."""
        stats = self.stats
        stats.sent += 1
        size = len(payload)
        if size > stats.max_frame_bytes:
            stats.max_frame_bytes = size
        if size > self.params.mtu_bytes:
            stats.oversize += 1
            return False
        if sender not in poses:
            stats.dead += 1
            return False
        return True

    def delivered(self, frames: int) -> None:
        """Count ``frames`` handed to receivers by a proxy that stamped them itself (after :meth:`admit`)."""
        self.stats.delivered += frames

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

    def deliver_into(self, sender: int, payload: bytes, poses: Poses, inboxes: dict[int, list[RadioFrame]]) -> None:
        """:meth:`deliver`, appending each frame to its receiver's list (every live agent needs one)."""
        links = self._admit(sender, payload, poses)
        if not links:
            return
        if self._faulty:
            for receiver, frame in self._deliver_faulty(sender, payload, links):
                inboxes[receiver].append(frame)
            return
        self.stats.delivered += len(links)
        last = self._last_sent.get(sender)
        if last is not None and last[1] is links and last[0] == payload:
            frames = last[2]  # the frames of the step before: the same sender, payload and links
        else:
            frames = [make_frame(sender, range_cm, bearing, payload) for _, range_cm, bearing in links]
            self._last_sent[sender] = (payload, links, frames)
        # the frames were made from these links, one each, in order: a plain index pairs them (compiled, zip with
        # strict=True is a call into the interpreter with a keyword, once per broadcast), and a link unpacked as
        # typed reads its receiver natively, where indexing it as an object would not
        routed: LinkPassed = links  # range and bearing not read: not unboxed
        for index, (receiver, _, _) in enumerate(routed):
            inboxes[receiver].append(frames[index])

    def _admit(self, sender: int, payload: bytes, poses: Poses) -> list[Link]:
        """Count the broadcast; the sender's links, or [] when it is refused (oversize) or the sender is dead."""
        if not self.admit(sender, payload, poses):
            return []
        ranges = self.ranges
        return poses.links(sender, ranges.get(sender, self.params.range_cm) if ranges else self.params.range_cm)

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
            if bursts and self._bursts.lost((sender, receiver)):
                stats.burst_lost += 1
                continue
            if faults.loss_probability and rng.random() < faults.loss_probability:
                stats.lost += 1
                continue
            data = payload
            if faults.corrupt_probability and data and rng.random() < faults.corrupt_probability:
                data = flip_one_byte(data, rng)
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
