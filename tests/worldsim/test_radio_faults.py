"""Radio medium faults: the untouched random stream, burst loss statistics, partitions, delay and jitter, switching."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import random
from collections.abc import Callable

import pytest

from base.errors import SwarmfwError
from base.hal import RadioFrame
from tests.helpers.stand_ins import Scripted
from worldsim.links import Poses
from worldsim.params import RadioParams, WorldParams
from worldsim.radio import Delivery, RadioMedium
from worldsim.radio_faults import BurstChains, RadioFaults, cut_masks
from worldsim.world import World

# Digests of the deliveries of stream_digest() computed with worldsim/radio.py as it was before burst loss,
# jitter and switchable faults existed (commit 0953486): the stream must be consumed exactly as then.
GOLDEN_FAULTY = "5fd7577b8ef27838f32187f2fcb552377b8aabaedf386c5ed91ba257e4cd6848"
GOLDEN_CLEAN = "4df6ca68d0d9606946ed0b4de77e77ad241cdc768180e7cdab9e117ab349b02f"
TODAYS_FAULTS = RadioParams(
    loss_probability=0.2,
    duplicate_probability=0.1,
    corrupt_probability=0.1,
    delay_probability=0.2,
    delay_ticks=2,
    range_noise_cm=2.0,
    bearing_noise_rad=0.05,
    partitions=((1, 2, 3),),
)


def medium(seed: int = 1, **params: object) -> RadioMedium:
    return RadioMedium(RadioParams(**params), random.Random(seed))  # type: ignore[arg-type]


def moving_poses(step: int) -> Poses:
    return Poses(
        {i: (40.0 * math.cos(0.01 * step * i + i), 40.0 * math.sin(0.02 * step + i), 0.1 * i * step) for i in range(8)}
    )


def stream_digest(radio: RadioMedium, each_step: Callable[[RadioMedium, int], None] = lambda radio, step: None) -> str:
    """300 steps of 8 agents, most broadcasting each step: a digest of every delivery and of the counters."""
    digest = hashlib.sha256()
    for step in range(300):
        each_step(radio, step)
        poses = moving_poses(step)
        for receiver, frame in radio.release(poses):
            digest.update(repr((step, receiver, frame)).encode())
        for sender in range(8):
            if (sender + step) % 3:
                for receiver, frame in radio.deliver(sender, bytes([sender, step % 256, 1, 2]), poses):
                    digest.update(repr((step, receiver, frame)).encode())
    stats = radio.stats.as_dict()
    assert stats.pop("burst_lost") == 0
    assert stats.pop("collided") == 0  # counters added after the golden digests, off in these runs
    digest.update(repr(sorted(stats.items())).encode())
    return digest.hexdigest()


def test_todays_faults_consume_the_stream_as_before() -> None:
    assert stream_digest(RadioMedium(TODAYS_FAULTS, random.Random(7))) == GOLDEN_FAULTY
    assert stream_digest(RadioMedium(RadioParams(), random.Random(7))) == GOLDEN_CLEAN


def test_switching_to_the_same_faults_or_to_none_draws_nothing() -> None:
    same = RadioFaults.of(TODAYS_FAULTS)
    radio = RadioMedium(TODAYS_FAULTS, random.Random(7))
    assert stream_digest(radio, lambda radio, step: radio.set_faults(same)) == GOLDEN_FAULTY

    rng = random.Random(7)
    clean = RadioMedium(RadioParams(), rng)
    state = rng.getstate()

    def on_and_off(radio: RadioMedium, step: int) -> None:
        if step == 100:  # partitions draw nothing; a burst switched on and off before any frame draws nothing
            radio.set_faults(RadioFaults(partitions=(frozenset({9}),)))
        if step == 200:
            radio.set_faults(RadioFaults(burst_probability=0.2))
            radio.set_faults(RadioFaults())

    assert stream_digest(clean, on_and_off) == GOLDEN_CLEAN
    assert rng.getstate() == state


def test_the_whole_run_faults_are_the_params() -> None:
    assert RadioFaults.of(RadioParams()) == RadioFaults()
    assert not RadioFaults().on
    faults = RadioFaults.of(TODAYS_FAULTS)
    assert medium().faults == RadioFaults()
    assert RadioMedium(TODAYS_FAULTS, random.Random(1)).faults == faults
    assert faults.partitions == (frozenset({1, 2, 3}),)
    assert (faults.loss_probability, faults.delay_probability, faults.delay_ticks) == (0.2, 0.2, 2)


def frames_heard(deliveries: list[Delivery]) -> list[tuple[int, int, bytes]]:
    return [(receiver, frame.sender, frame.payload) for receiver, frame in deliveries]


def test_burst_and_jitter_are_seeded() -> None:
    def run(seed: int) -> list[tuple[int, int, bytes]]:
        radio = medium(seed, burst_probability=0.3, burst_length=4.0, delay_probability=0.5, delay_jitter_ticks=3)
        out: list[tuple[int, int, bytes]] = []
        for step in range(200):
            poses = moving_poses(step)
            out += frames_heard(radio.release(poses))
            for sender in range(8):
                out += frames_heard(radio.deliver(sender, bytes([step % 256]), poses))
        return out

    assert run(3) == run(3)
    assert run(3) != run(4)


def burst_runs(lost: list[bool]) -> list[int]:
    """The lengths of the runs of consecutive lost frames."""
    runs: list[int] = []
    length = 0
    for gone in [*lost, False]:
        if gone:
            length += 1
        elif length:
            runs.append(length)
            length = 0
    return runs


@pytest.mark.parametrize(("share", "length"), [(0.2, 10.0), (0.05, 3.0), (0.5, 1.0), (0.4, 2.5)])
def test_burst_loss_share_and_mean_length(share: float, length: float) -> None:
    radio = medium(11, burst_probability=share, burst_length=length)
    poses = Poses({0: (0.0, 0.0, 0.0), 1: (10.0, 0.0, 0.0), 2: (0.0, 10.0, 0.0)})
    lost: dict[int, list[bool]] = {1: [], 2: []}
    frames = 50_000
    for _ in range(frames):
        heard = {receiver for receiver, _ in radio.deliver(0, b"b", poses)}
        for receiver, history in lost.items():
            history.append(receiver not in heard)
    for history in lost.values():
        runs = burst_runs(history)
        assert sum(history) / frames == pytest.approx(share, abs=0.03)
        assert sum(runs) / len(runs) == pytest.approx(length, rel=0.1)
    if share < length / (length + 1.0):  # at the bound the chain alternates: no randomness left
        assert lost[1] != lost[2]  # one chain per link: receivers fade independently
    assert radio.stats.burst_lost == sum(map(sum, lost.values()))
    assert radio.stats.delivered == 2 * frames - radio.stats.burst_lost
    assert radio.stats.lost == 0


def test_burst_chains_are_per_directed_link_and_heal_when_switched_off() -> None:
    faults = RadioFaults(burst_probability=0.5, burst_length=50.0)  # good -> bad and bad -> good: 2 % a frame
    radio = medium(5)
    radio.set_faults(faults)
    poses = Poses({0: (0.0, 0.0, 0.0), 1: (10.0, 0.0, 0.0)})
    there = [bool(radio.deliver(0, b"x", poses)) for _ in range(2000)]
    back = [bool(radio.deliver(1, b"x", poses)) for _ in range(2000)]
    assert there != back
    while radio.deliver(0, b"x", poses):  # until the link 0 -> 1 fades
        pass
    assert not radio.deliver(0, b"x", poses)  # a burst lasts
    radio.set_faults(RadioFaults())
    assert all(radio.deliver(0, b"x", poses) for _ in range(50))
    radio.set_faults(faults)  # switched on again, the link starts good
    assert radio.deliver(0, b"x", poses)


def test_partition_drops_exactly_the_crossing_frames_and_heals() -> None:
    radio = medium()
    poses = Poses({i: (float(i), 0.0, 0.0) for i in range(6)})

    def heard_by_all() -> set[tuple[int, int]]:
        return {(sender, receiver) for sender in range(6) for receiver, _ in radio.deliver(sender, b"p", poses)}

    everyone = heard_by_all()
    assert len(everyone) == 30
    radio.set_faults(RadioFaults(partitions=(frozenset({0, 2, 3}),)))
    inside = {0, 2, 3}
    expected = {(s, r) for s, r in everyone if (s in inside) == (r in inside)}
    assert heard_by_all() == expected
    assert radio.stats.partitioned == 30 - len(expected) == 2 * 3 * 3
    radio.set_faults(RadioFaults())
    assert heard_by_all() == everyone
    assert radio.stats.partitioned == 18


def test_partition_cuts_compose_as_groups() -> None:
    poses = Poses({i: (float(i), 0.0, 0.0) for i in range(6)})
    radio = medium()
    radio.set_faults(RadioFaults(partitions=(frozenset({1, 2}), frozenset({2, 3}))))
    heard = {(s, r) for s in range(6) for r, _ in radio.deliver(s, b"p", poses)}
    # cells: 1 in the first cut only, 2 in both, 3 in the second only, 0, 4 and 5 in none
    assert heard == {(s, r) for s in (0, 4, 5) for r in (0, 4, 5) if s != r}


def test_counters_by_kind_are_in_the_stats() -> None:
    radio = medium(
        2,
        loss_probability=0.2,
        duplicate_probability=0.2,
        corrupt_probability=0.2,
        delay_probability=0.2,
        burst_probability=0.2,
        burst_length=3.0,
    )
    radio.set_faults(dataclasses.replace(radio.faults, partitions=(frozenset({7}),)))
    poses = Poses({i: (float(i), 0.0, 0.0) for i in range(8)})
    handed = 0
    for _ in range(300):
        handed += len(radio.release(poses))
        for sender in range(8):
            handed += len(radio.deliver(sender, bytes(range(6)), poses))
    handed += sum(len(radio.release(poses)) for _ in range(3))
    stats = radio.stats.as_dict()
    kinds = ("lost", "burst_lost", "duplicated", "corrupted", "delayed", "partitioned")
    assert all(stats[kind] > 0 for kind in kinds)
    assert stats["partitioned"] == 300 * (7 + 7)  # 7 is cut off: its 7 frames out and the 7 in, every step
    per_receiver = 300 * 8 * 7
    offered = per_receiver - stats["partitioned"] - stats["lost"] - stats["burst_lost"]
    assert stats["delivered"] == handed == offered + stats["duplicated"]
    assert stats["burst_lost"] == pytest.approx(0.2 * (per_receiver - stats["partitioned"]), rel=0.15)


def test_delay_releases_frames_after_exactly_delay_ticks() -> None:
    radio = medium(delay_probability=1.0, delay_ticks=3)
    poses = Poses({0: (0.0, 0.0, 0.0), 1: (1.0, 0.0, 0.0)})
    arrivals: list[tuple[int, bytes]] = []
    for step in range(10):
        arrivals += [(step, frame.payload) for _, frame in radio.release(poses)]
        assert radio.deliver(0, bytes([step]), poses) == []
    assert arrivals == [(step + 3, bytes([step])) for step in range(7)]
    assert radio.stats.delayed == 10


def test_jitter_spreads_arrivals_uniformly_over_t_to_t_plus_j() -> None:
    radio = medium(4, delay_probability=1.0, delay_ticks=2, delay_jitter_ticks=3)
    poses = Poses({0: (0.0, 0.0, 0.0), 1: (1.0, 0.0, 0.0)})
    lateness: list[int] = []
    for step in range(4000):
        lateness += [step - frame.payload[0] * 256 - frame.payload[1] for _, frame in radio.release(poses)]
        radio.deliver(0, step.to_bytes(2, "big"), poses)
    counts = {late: lateness.count(late) for late in set(lateness)}
    assert set(counts) == {2, 3, 4, 5}
    assert all(count == pytest.approx(len(lateness) / 4, rel=0.1) for count in counts.values())


def test_zero_delay_is_on_time_and_zero_delay_with_jitter_is_sometimes_late() -> None:
    poses = Poses({0: (0.0, 0.0, 0.0), 1: (1.0, 0.0, 0.0)})
    on_time = medium(delay_probability=1.0, delay_ticks=0)
    assert all(on_time.deliver(0, b"x", poses) for _ in range(100))
    assert on_time.stats.delayed == 0
    jittery = medium(delay_probability=1.0, delay_ticks=0, delay_jitter_ticks=1)
    now = sum(len(jittery.deliver(0, b"x", poses)) for _ in range(1000))
    assert now + jittery.stats.delayed == 1000
    assert 400 < now < 600


def test_switching_delay_off_keeps_delayed_frames_due() -> None:
    radio = medium(delay_probability=1.0, delay_ticks=2)
    poses = Poses({0: (0.0, 0.0, 0.0), 1: (1.0, 0.0, 0.0)})
    radio.release(poses)
    radio.deliver(0, b"late", poses)
    radio.set_faults(RadioFaults())
    assert frames_heard(radio.deliver(0, b"now", poses)) == [(1, 0, b"now")]
    assert radio.release(poses) == []
    assert frames_heard(radio.release(poses)) == [(1, 0, b"late")]


@pytest.mark.parametrize(
    ("fields", "name"),
    [
        ({"burst_probability": 1.5}, "burst_probability"),
        ({"burst_length": 0.5}, "burst_length"),
        ({"burst_length": math.inf}, "burst_length"),
        ({"burst_probability": 0.6, "burst_length": 1.0}, "burst_probability"),
        ({"delay_jitter_ticks": -1}, "delay_jitter_ticks"),
        ({"delay_ticks": -1}, "delay_ticks"),
        ({"loss_probability": -0.1}, "loss_probability"),
    ],
)
def test_bad_fault_values_are_one_line_errors(fields: dict[str, float], name: str) -> None:
    for owner in (RadioParams, RadioFaults):
        with pytest.raises(SwarmfwError) as error:
            owner(**fields)  # type: ignore[arg-type]
        message = str(error.value)
        assert message.startswith(f"{owner.__name__}.{name} = ")
        assert "\n" not in message
    with pytest.raises(SwarmfwError, match="partitions"):
        RadioFaults(partitions=(frozenset({-1}),))


def test_burst_chain_probabilities() -> None:
    faults = RadioFaults(burst_probability=0.2, burst_length=10.0)
    enter, leave = faults.burst_enter_probability, faults.burst_exit_probability
    assert leave == pytest.approx(0.1)
    assert enter / (enter + leave) == pytest.approx(0.2)  # the stationary bad share
    assert RadioFaults().burst_enter_probability == 0.0
    assert RadioFaults(burst_probability=0.5, burst_length=1.0).burst_enter_probability == pytest.approx(1.0)


def test_a_burst_chain_draws_once_a_frame_and_keeps_its_link_bad_until_it_heals() -> None:
    rng, reference = random.Random(9), random.Random(9)
    chains = BurstChains(rng)
    chains.set_faults(RadioFaults(burst_probability=0.5, burst_length=2.0))  # enter 1/2, exit 1/2
    lost = [chains.lost((1, 2)) for _ in range(200)]
    draws = [reference.random() for _ in range(200)]
    assert rng.getstate() == reference.getstate()  # one draw a frame
    bad = False
    for was_lost, draw in zip(lost, draws, strict=True):  # the chain, replayed from the same draws
        bad = draw >= 0.5 if bad else draw < 0.5
        assert was_lost == bad
    chains.set_faults(RadioFaults())  # off: every link heals, and a link that is good stays good with p = 0
    assert not any(chains.lost((1, 2)) for _ in range(50))


def test_cut_masks_mark_each_id_with_the_cuts_it_is_in() -> None:
    assert cut_masks((frozenset({1, 2}), frozenset({2, 3}))) == {1: 0b01, 2: 0b11, 3: 0b10}
    assert cut_masks(()) == {}


def test_the_world_s_medium_can_be_partitioned_between_steps() -> None:
    world = World(WorldParams(), robots=2, seed=1)
    world.place(1, 50.0, 0.0, 0.0)
    world.place(2, 100.0, 0.0, 0.0)
    talk = {i: Scripted(broadcasts=(bytes([i]),)) for i in range(3)}

    def step() -> dict[int, tuple[RadioFrame, ...]]:
        """One step; the frames each agent will hear at the next."""
        inputs = world.sense()
        world.advance({i: talk[i].tick(inputs[i]) for i in inputs})
        return {i: heard.frames for i, heard in world.sense().items()}

    assert {i: len(frames) for i, frames in step().items()} == {0: 2, 1: 2, 2: 2}
    world.medium.set_faults(RadioFaults(partitions=(frozenset({2}),)))
    heard = step()
    assert [f.sender for f in heard[0]] == [1]
    assert heard[2] == ()
    world.medium.set_faults(RadioFaults())
    assert {i: len(frames) for i, frames in step().items()} == {0: 2, 1: 2, 2: 2}
    assert world.medium.stats.partitioned == 4
