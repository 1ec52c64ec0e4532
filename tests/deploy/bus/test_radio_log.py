"""The real-time proxy's frames as arrays: stamps equal to the links', envelopes equal to those protocol.envelope
writes from the same frames, in the order the frames came."""

from __future__ import annotations

import math
import random

import msgpack
import numpy as np
import pytest

from base.hal import RadioFrame, TickInputs
from deploy.bus.radio_log import FrameLog, Stamps, radio_rx_batch, sensor_envelope
from protocol.checks import MAX_FRAMES
from protocol.envelope import decode_radio_rx_batch, encode_radio_rx_batch, encode_sensor
from worldsim.links import Poses
from worldsim.params import RadioParams
from worldsim.radio import RadioMedium

RANGE_CM = 300.0


def layout(seed: int, ids: list[int], side_cm: float) -> Poses:
    rng = random.Random(seed)
    return Poses({i: (rng.uniform(0, side_cm), rng.uniform(0, side_cm), rng.uniform(-4.0, 4.0)) for i in ids})


def stamps_of(
    poses: Poses, ids: list[int], live: set[int] | None = None, ranges: dict[int, float] | None = None
) -> Stamps:
    slots = {agent_id: slot for slot, agent_id in enumerate(sorted(ids))}
    return Stamps(poses, slots, RANGE_CM, ranges or {}, set(ids) if live is None else live)


def stamped(stamps: Stamps, sender: int, receiver: int, payload: bytes) -> RadioFrame:
    """The frame ``receiver`` hears of ``sender``'s broadcast, with the stamps' own range and bearing."""
    s, r = stamps.slots[sender], stamps.slots[receiver]
    return RadioFrame(sender, float(stamps.range_be[s, r]), float(stamps.bearing_be[s, r]), payload)


@pytest.mark.parametrize("seed", range(6))
def test_stamps_hear_whom_the_links_do_with_their_range_and_bearing(seed: int) -> None:
    ids = [*range(0, 40), 130, 300, 70_000]  # ids of 1, 2, 3 and 5 msgpack bytes
    poses = layout(seed, [i for i in ids if i != 7], 900.0)  # 7 is not in the world (dead)
    ranges = {3: 120.0, 5: 700.0}
    live = set(ids) - {11}  # 11's process is not live: it hears nothing
    stamps = stamps_of(poses, ids, live, ranges)
    bearing_ulps = 0
    for sender in poses.ids:
        links = [link for link in poses.links(sender, ranges.get(sender, RANGE_CM)) if link[0] in live]
        s = stamps.slots[sender]
        heard = [ids_ for ids_ in sorted(ids) if stamps.heard[s, stamps.slots[ids_]]]
        assert heard == [link[0] for link in links]
        assert stamps.receivers(sender) == len(links)
        for receiver, range_cm, bearing in links:
            r = stamps.slots[receiver]
            assert float(stamps.range_be[s, r]) == range_cm
            got = float(stamps.bearing_be[s, r])
            assert -math.pi <= got < math.pi
            assert abs(got - bearing) <= abs(np.spacing(bearing))  # numpy's arctan2: within one unit in the last place
            bearing_ulps += got != bearing
    assert not stamps.heard[stamps.slots[7]].any() and not stamps.heard[:, stamps.slots[7]].any()
    assert not stamps.heard[:, stamps.slots[11]].any()
    assert bearing_ulps < 0.2 * int(stamps.heard.sum())


def random_payload(rng: random.Random, longest: int = 10) -> bytes:
    return bytes(rng.randrange(256) for _ in range(rng.randrange(1, longest + 1)))


@pytest.mark.parametrize("seed", range(4))
def test_each_receiver_gets_the_envelope_protocol_envelope_writes_of_its_frames_in_the_order_they_came(
    seed: int,
) -> None:
    rng = random.Random(seed)
    ids = [*range(0, 25), 200, 70_000]
    log = FrameLog(ids)
    expected: dict[int, list[RadioFrame]] = {i: [] for i in ids}
    for step in range(3):  # three steps: three stamps, the receivers' frames spanning them
        stamps = stamps_of(layout(seed * 10 + step, ids, 500.0), ids)
        for sender in rng.sample(ids, len(ids)):
            if rng.random() < 0.2:  # a frame the medium stamped itself (a fault's), between the broadcasts
                receiver = rng.choice(ids)
                frame = RadioFrame(sender, rng.uniform(0, 300), rng.uniform(-3, 3), random_payload(rng))
                log.add_frame(receiver, frame)
                expected[receiver].append(frame)
            payload = random_payload(rng, 40 if sender == 200 else 10)  # a longer one widens the lines
            log.add_broadcast(stamps, sender, payload)
            hearing = [r for r in ids if stamps.heard[stamps.slots[sender], stamps.slots[r]]]
            assert stamps.receivers(sender) == len(hearing)
            for receiver in hearing:
                expected[receiver].append(stamped(stamps, sender, receiver, payload))
        if step == 1:  # some receivers are sent their frames in the middle
            for rid, (count, rows) in zip(ids[::3], log.take(ids[::3]), strict=True):
                assert (count, radio_rx_batch(count, rows)) == (
                    len(expected[rid]),
                    encode_radio_rx_batch(expected[rid]),
                )
                expected[rid] = []
    taken = log.take(ids)
    for rid, (count, rows) in zip(ids, taken, strict=True):
        assert count == len(expected[rid])
        assert radio_rx_batch(count, rows) == encode_radio_rx_batch(expected[rid])
    assert log.take(ids) == [(0, b"")] * len(ids)  # nothing is sent twice


def test_a_broadcast_is_the_first_frame_only_for_receivers_with_none_waiting() -> None:
    ids = list(range(5))
    stamps = stamps_of(layout(1, ids, 10.0), ids)  # every one hears every other
    log = FrameLog(ids)
    assert stamps.receivers(0) == 4
    assert log.add_broadcast(stamps, 0, b"a") == [1, 2, 3, 4]
    assert log.add_frame(0, RadioFrame(9, 1.0, 0.0, b"x"))
    assert log.add_broadcast(stamps, 1, b"b") == []
    assert [log.waiting(rid) for rid in ids] == [True] * 5
    log.take([2])
    assert log.add_broadcast(stamps, 3, b"c") == [2]


def test_more_frames_than_an_envelope_carries_keeps_the_newest() -> None:
    ids = [0, 1]
    stamps = stamps_of(layout(2, ids, 10.0), ids)
    log = FrameLog(ids)
    payloads = [i.to_bytes(2, "big") for i in range(MAX_FRAMES + 5)]
    for index, payload in enumerate(payloads):
        if index == 3:
            log.add_frame(1, RadioFrame(0, 1.0, 0.5, b"old"))
        log.add_broadcast(stamps, 0, payload)
    ((count, rows),) = log.take([1])
    frames = decode_radio_rx_batch(radio_rx_batch(count, rows))
    assert count == MAX_FRAMES and [f.payload for f in frames] == payloads[5:]


def test_runs_every_waiting_receiver_is_past_are_dropped() -> None:
    ids = list(range(4))
    log = FrameLog(ids)
    for seed in range(5):
        log.add_broadcast(stamps_of(layout(seed, ids, 10.0), ids), 0, b"p")
        log.take(ids)
    assert len(log._runs) == 1  # only the newest step's is kept


def test_an_envelope_of_rows_is_the_one_protocol_envelope_encodes() -> None:
    frames = [RadioFrame(3, 12.5, -0.25, b"\x01\x02"), RadioFrame(200, 1.0, 3.0, b"")]
    rows = b"".join(msgpack.packb([f.sender, f.range_cm, f.bearing_rad, f.payload], use_bin_type=True) for f in frames)
    for proximity in ((), (3.0, 4.5)):
        reading = TickInputs(17, (), 0.75, proximity)
        assert sensor_envelope(42, reading, 2, rows) == encode_sensor(
            42, TickInputs(17, tuple(frames), 0.75, proximity)
        )
    many = [RadioFrame(1, 1.0, 1.0, b"z")] * 20  # 16 or more: another array mark
    rows = b"".join(msgpack.packb([f.sender, f.range_cm, f.bearing_rad, f.payload], use_bin_type=True) for f in many)
    assert radio_rx_batch(20, rows) == encode_radio_rx_batch(many)


def test_stamps_from_the_medium_s_own_frames_agree() -> None:
    # the frames RadioMedium.deliver makes and the stamps', for one broadcast: the same receivers, ranges and bearings
    ids = list(range(30))
    poses = layout(9, ids, 600.0)
    medium = RadioMedium(RadioParams(), random.Random(1))
    stamps = stamps_of(poses, ids)
    for sender in ids:
        frames = medium.deliver(sender, b"hello", poses)
        ours = [
            stamped(stamps, sender, r, b"hello") for r in ids if stamps.heard[stamps.slots[sender], stamps.slots[r]]
        ]
        assert [(f.sender, f.range_cm) for _, f in frames] == [(f.sender, f.range_cm) for f in ours]
        assert all(abs(a.bearing_rad - b.bearing_rad) <= 1e-15 for (_, a), b in zip(frames, ours, strict=True))
