"""Radio medium: range cut-off, bearing in the receiver's frame, MTU, every fault, partitions, and the world's use."""

from __future__ import annotations

import math
import random

import pytest
from hypothesis import given
from hypothesis import strategies as st

from base.hal import RadioFrame
from protocol.radio import MTU_BYTES
from tests.helpers.stand_ins import Scripted
from worldsim.links import Poses
from worldsim.params import RadioParams, WorldParams
from worldsim.radio import RadioMedium, wrap_pi
from worldsim.world import World

PI = math.pi


def medium(seed: int = 1, **params: object) -> RadioMedium:
    return RadioMedium(RadioParams(**params), random.Random(seed))  # type: ignore[arg-type]


def heard(deliveries: list[tuple[int, RadioFrame]]) -> dict[int, RadioFrame]:
    return dict(deliveries)


def inboxes_after(medium: RadioMedium, poses: Poses, payload: bytes) -> dict[int, list[RadioFrame]]:
    inboxes: dict[int, list[RadioFrame]] = {agent_id: [] for agent_id in poses.ids}
    medium.deliver_into(0, payload, poses, inboxes)
    return inboxes


def test_a_repeated_broadcast_over_the_same_links_hands_over_the_frames_of_the_step_before() -> None:
    still = {0: (0.0, 0.0, 0.0), 1: (100.0, 0.0, 1.0), 2: (0.0, 50.0, -2.0)}
    moved = {**still, 2: (0.0, 60.0, -2.0)}
    reused, fresh = medium(), medium()
    previous = Poses(still)
    before = inboxes_after(reused, previous, b"x")
    # nobody moved and the same payload; a new payload; a receiver moved (the other one keeps its link)
    for layout, payload, same in ((still, b"x", True), (still, b"y", False), (moved, b"y", False)):
        poses = Poses(layout, previous=previous)
        got = inboxes_after(reused, poses, payload)
        assert got == inboxes_after(fresh, Poses(layout), payload)
        assert (got[1][0] is before[1][0]) == same
        before, previous = got, poses


def test_default_mtu_is_the_protocols() -> None:
    assert RadioParams().mtu_bytes == MTU_BYTES == 10


def test_range_cut_off() -> None:
    poses = Poses({0: (0.0, 0.0, 0.0), 1: (299.9, 0.0, 1.0), 2: (0.0, 300.0, 2.0), 3: (0.0, -300.1, 0.0)})
    got = heard(medium().deliver(0, b"x", poses))
    assert sorted(got) == [1, 2]
    assert got[1].range_cm == pytest.approx(299.9)
    assert got[2].range_cm == pytest.approx(300.0)
    near = heard(medium(range_cm=100.0).deliver(0, b"x", poses))
    assert near == {}


@pytest.mark.parametrize(
    ("receiver", "sender_xy", "bearing"),
    [
        ((0.0, 0.0, 0.0), (100.0, 0.0), 0.0),
        ((0.0, 0.0, 0.0), (0.0, 100.0), PI / 2),
        ((0.0, 0.0, 0.0), (0.0, -100.0), -PI / 2),
        ((0.0, 0.0, 0.0), (-100.0, 0.0), -PI),  # straight behind wraps to -pi
        ((0.0, 0.0, PI / 2), (100.0, 0.0), -PI / 2),  # rotated receiver: +x is on its right
        ((0.0, 0.0, -PI / 2), (100.0, 0.0), PI / 2),
        ((50.0, 50.0, PI), (0.0, 50.0), 0.0),  # facing -x, the sender is dead ahead
        ((50.0, 50.0, PI), (50.0, 0.0), PI / 2),  # facing -x, -y is on its left
        ((10.0, -10.0, PI / 4), (20.0, 0.0), 0.0),
        ((10.0, -10.0, PI / 4), (0.0, 0.0), PI / 2),
    ],
)
def test_bearing_is_in_the_receivers_frame(
    receiver: tuple[float, float, float], sender_xy: tuple[float, float], bearing: float
) -> None:
    poses = Poses({1: receiver, 2: (*sender_xy, 1.234)})
    (receiver_id, frame), *_ = medium().deliver(2, b"p", poses)
    assert receiver_id == 1
    assert frame.sender == 2
    assert frame.payload == b"p"
    assert frame.bearing_rad == pytest.approx(bearing, abs=1e-12)
    assert frame.range_cm == pytest.approx(math.dist(receiver[:2], sender_xy))
    assert -PI <= frame.bearing_rad < PI


coordinate = st.floats(-250.0, 250.0, allow_nan=False)
heading = st.floats(-10.0, 10.0, allow_nan=False)


@given(coordinate, coordinate, heading, coordinate, coordinate, heading)
def test_range_and_bearing_locate_the_sender(rx: float, ry: float, rh: float, sx: float, sy: float, sh: float) -> None:
    poses = Poses({0: (rx, ry, rh), 1: (sx, sy, sh)})
    deliveries = medium(range_cm=1000.0).deliver(1, b"", poses)
    assert [receiver for receiver, _ in deliveries] == [0]
    frame = deliveries[0][1]
    assert -PI <= frame.bearing_rad < PI
    assert frame.range_cm == pytest.approx(math.hypot(sx - rx, sy - ry), abs=1e-9)
    x = rx + frame.range_cm * math.cos(rh + frame.bearing_rad)
    y = ry + frame.range_cm * math.sin(rh + frame.bearing_rad)
    assert x == pytest.approx(sx, abs=1e-6)
    assert y == pytest.approx(sy, abs=1e-6)


def test_the_sender_never_hears_itself_and_receivers_come_in_id_order() -> None:
    poses = Poses({3: (0.0, 10.0, 0.0), 0: (0.0, 0.0, 0.0), 2: (10.0, 0.0, 0.0), 1: (5.0, 5.0, 0.0)})
    assert [r for r, _ in medium().deliver(2, b"z", poses)] == [0, 1, 3]


def test_frames_over_the_mtu_are_refused_and_counted() -> None:
    radio = medium()
    poses = Poses({0: (0.0, 0.0, 0.0), 1: (10.0, 0.0, 0.0)})
    assert len(radio.deliver(0, bytes(10), poses)) == 1
    assert radio.deliver(0, bytes(11), poses) == []
    assert radio.stats.sent == 2
    assert radio.stats.oversize == 1
    assert radio.stats.delivered == 1
    assert radio.stats.max_frame_bytes == 11


def test_a_dead_sender_is_dropped_and_counted() -> None:
    radio = medium()
    poses = Poses({0: (0.0, 0.0, 0.0), 1: (10.0, 0.0, 0.0)})
    assert radio.deliver(7, b"x", poses) == []
    assert radio.stats.dead == 1


def crowd() -> Poses:
    return Poses({i: (10.0 * i, 0.0, 0.1 * i) for i in range(11)})


def test_loss_all_or_some_seeded() -> None:
    radio = medium(loss_probability=1.0)
    assert radio.deliver(0, b"x", crowd()) == []
    assert radio.stats.lost == 10
    some = [r for r, _ in medium(seed=5, loss_probability=0.5).deliver(0, b"x", crowd())]
    again = [r for r, _ in medium(seed=5, loss_probability=0.5).deliver(0, b"x", crowd())]
    other = [r for r, _ in medium(seed=6, loss_probability=0.5).deliver(0, b"x", crowd())]
    assert some == again
    assert some != other
    assert 0 < len(some) < 10


def test_duplication_hands_every_frame_over_twice() -> None:
    radio = medium(duplicate_probability=1.0)
    receivers = [r for r, _ in radio.deliver(0, b"x", crowd())]
    assert receivers == [r for r in range(1, 11) for _ in range(2)]
    assert radio.stats.duplicated == 10
    assert radio.stats.delivered == 20


def test_corruption_flips_exactly_one_byte() -> None:
    payload = bytes(range(10))
    radio = medium(corrupt_probability=1.0)
    deliveries = radio.deliver(0, payload, crowd())
    assert len(deliveries) == 10
    for _, frame in deliveries:
        assert len(frame.payload) == len(payload)
        assert sum(a != b for a, b in zip(frame.payload, payload, strict=True)) == 1
    assert radio.stats.corrupted == 10
    assert radio.deliver(0, b"", crowd())[0][1].payload == b""  # nothing to flip


def test_delay_holds_frames_back_for_delay_ticks_releases() -> None:
    radio = medium(delay_probability=1.0, delay_ticks=2)
    poses = crowd()
    radio.release(poses)  # the step's release comes before its broadcasts
    assert radio.deliver(0, b"late", poses) == []
    assert radio.stats.delayed == 10
    assert radio.release(poses) == []
    released = radio.release(poses)
    assert [r for r, _ in released] == list(range(1, 11))
    assert all(frame.payload == b"late" for _, frame in released)
    assert radio.release(poses) == []
    assert radio.stats.delivered == 10


def test_delayed_frames_to_a_receiver_that_died_are_dropped() -> None:
    radio = medium(delay_probability=1.0, delay_ticks=1)
    radio.deliver(0, b"x", Poses({0: (0.0, 0.0, 0.0), 1: (1.0, 0.0, 0.0), 2: (2.0, 0.0, 0.0)}))
    released = radio.release(Poses({0: (0.0, 0.0, 0.0), 2: (2.0, 0.0, 0.0)}))
    assert [r for r, _ in released] == [2]
    assert radio.stats.dead == 1


def test_noise_is_gaussian_seeded_and_keeps_bearings_wrapped() -> None:
    truth = medium().deliver(0, b"x", crowd())
    noisy = medium(seed=2, range_noise_cm=5.0, bearing_noise_rad=0.5).deliver(0, b"x", crowd())
    again = medium(seed=2, range_noise_cm=5.0, bearing_noise_rad=0.5).deliver(0, b"x", crowd())
    assert noisy == again
    errors = [n.range_cm - t.range_cm for (_, n), (_, t) in zip(noisy, truth, strict=True)]
    assert all(e != 0.0 for e in errors)
    assert max(abs(e) for e in errors) < 5.0 * 5
    assert all(-PI <= n.bearing_rad < PI and n.range_cm >= 0.0 for _, n in noisy)
    assert any(n.bearing_rad != t.bearing_rad for (_, n), (_, t) in zip(noisy, truth, strict=True))


def test_partitions_cut_groups_apart() -> None:
    radio = medium(partitions=((1, 2), (3,)))
    poses = Poses({i: (float(i), 0.0, 0.0) for i in range(5)})
    assert [r for r, _ in radio.deliver(1, b"x", poses)] == [2]
    assert [r for r, _ in radio.deliver(3, b"x", poses)] == []
    assert [r for r, _ in radio.deliver(0, b"x", poses)] == [4]  # the unlisted ids form one more group
    assert radio.stats.partitioned == 3 + 4 + 3


@given(st.floats(-100.0, 100.0, allow_nan=False))
def test_wrap_pi_interval(angle: float) -> None:
    wrapped = wrap_pi(angle)
    assert -PI <= wrapped < PI
    assert math.cos(wrapped) == pytest.approx(math.cos(angle), abs=1e-9)
    assert math.sin(wrapped) == pytest.approx(math.sin(angle), abs=1e-9)


def test_the_world_delivers_frames_at_the_next_sense() -> None:
    world = World(WorldParams(), robots=2, seed=1)
    world.place(1, 100.0, 0.0, PI / 2)
    world.place(2, 100.0, 400.0, 0.0)  # 400 cm from robot 1, 412 cm from the station: out of range
    talk = {0: Scripted(broadcasts=(b"station",)), 1: Scripted(broadcasts=(b"one", b"uno")), 2: Scripted()}
    inputs = world.sense()
    assert all(not i.frames for i in inputs.values())
    world.advance({i: talk[i].tick(inputs[i]) for i in inputs})
    inputs = world.sense()
    assert inputs[1].tick == 1
    (from_station,) = inputs[1].frames
    assert from_station.sender == 0
    assert from_station.range_cm == pytest.approx(100.0)
    assert from_station.bearing_rad == pytest.approx(PI / 2)  # facing +y, the station (at -x) is on its left
    assert [(f.sender, f.payload) for f in inputs[0].frames] == [(1, b"one"), (1, b"uno")]
    assert inputs[0].frames[0].bearing_rad == pytest.approx(0.0)  # the station's frame is the shared one
    assert inputs[2].frames == ()
    direct = world.deliver(1, b"now")
    assert [r for r, _ in direct] == [0]
    assert world.medium.stats.sent == 4
