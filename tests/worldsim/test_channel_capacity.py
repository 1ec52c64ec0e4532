"""Channel capacity: at most K frames heard per receiver per step, the rest counted as collisions; seeded, and off
by default (then the medium draws nothing for it)."""

from __future__ import annotations

import dataclasses
import random

import pytest

from base.errors import SwarmfwError
from base.hal import IDLE_OUTPUTS, RadioFrame, TickOutputs
from deploy.config.scenario import apply_overrides, default_scenario
from deploy.processes.run import InProcessRun
from worldsim.links import Poses
from worldsim.params import RadioParams, WorldParams
from worldsim.radio import RadioMedium
from worldsim.world import World

CHATTY = TickOutputs(0.0, 0.0, (b"a", b"bb", b"ccc"), False, IDLE_OUTPUTS.telemetry)  # 3 frames from each, each step


def step_world(capacity: int, seed: int, robots: int = 8) -> tuple[World, list[list[tuple[int, int, bytes]]]]:
    """Two steps of a world where every agent sends three frames; what each agent heard at each step."""
    world = World(WorldParams(radio=RadioParams(channel_capacity=capacity)), robots, seed)
    heard = []
    for _ in range(2):
        world.advance({agent_id: CHATTY for agent_id in world.ids})
        inputs = world.sense()
        heard.append(
            [(agent_id, frame.sender, frame.payload) for agent_id in inputs for frame in inputs[agent_id].frames]
        )
    return world, heard


def test_every_receiver_hears_at_most_k_frames_and_the_rest_collide() -> None:
    unlimited, offered = step_world(0, seed=3)
    limited, heard = step_world(5, seed=3)
    for step in range(2):
        counts = [sum(1 for receiver, _, _ in heard[step] if receiver == agent_id) for agent_id in limited.ids]
        assert counts == [5] * len(limited.ids)  # 8 others x 3 frames offered to each
        assert set(heard[step]) <= set(offered[step])
    stats = limited.medium.stats
    assert stats.collided == unlimited.medium.stats.delivered - stats.delivered == 2 * 9 * (24 - 5)
    assert unlimited.medium.stats.collided == 0


def test_the_frames_kept_are_seeded_and_in_the_order_they_came() -> None:
    _, first = step_world(5, seed=3)
    _, again = step_world(5, seed=3)
    _, other = step_world(5, seed=4)
    assert first == again
    assert first != other
    _, offered = step_world(0, seed=3)
    for receiver in range(9):
        kept = [frame for frame in first[0] if frame[0] == receiver]
        order = [frame for frame in offered[0] if frame in kept]
        assert kept == order


def test_off_it_draws_nothing() -> None:
    rng = random.Random(7)
    medium = RadioMedium(RadioParams(), rng)
    state = rng.getstate()
    inbox: dict[int, list[RadioFrame]] = {0: [], 1: []}
    medium.deliver_into(0, b"x", Poses({0: (0.0, 0.0, 0.0), 1: (10.0, 0.0, 0.0)}), inbox)
    medium.limit(inbox)
    assert rng.getstate() == state and len(inbox[1]) == 1


def test_frame_by_frame_the_first_k_of_a_step_are_heard() -> None:
    medium = RadioMedium(RadioParams(channel_capacity=2), random.Random(1))
    poses = Poses({0: (0.0, 0.0, 0.0), 1: (10.0, 0.0, 0.0), 2: (20.0, 0.0, 0.0)})
    heard = [medium.deliver(sender, bytes([sender]), poses) for sender in (0, 2, 0)]
    assert [[receiver for receiver, _ in out] for out in heard] == [[1, 2], [0, 1], [2]]
    assert medium.stats.collided == 1  # robot 1's third frame of the step (robot 2 heard only robot 0 before)
    medium.release(poses)  # the next step: every channel is free again
    assert [receiver for receiver, _ in medium.deliver(0, b"x", poses)] == [1, 2]


def test_a_run_with_channel_capacity_is_reproducible_and_differs_from_one_without() -> None:
    base = apply_overrides(default_scenario("c"), robots=9, steps=300, seed=1)
    limited = dataclasses.replace(base, world=dataclasses.replace(base.world, radio=RadioParams(channel_capacity=2)))
    hashes = []
    for scenario in (limited, limited, base):
        run = InProcessRun(scenario, None)
        run.run_to(300)
        summary = run.finish()
        hashes.append((summary["trajectory_sha256"], summary["radio"]["collided"]))
    assert hashes[0] == hashes[1]
    assert hashes[0][1] > 0 and hashes[2][1] == 0
    assert hashes[0][0] != hashes[2][0]


@pytest.mark.parametrize("value", [-1, 1.5])
def test_a_bad_capacity_is_a_one_line_error(value: object) -> None:
    with pytest.raises(SwarmfwError, match="channel_capacity") as err:
        RadioParams(channel_capacity=value)  # type: ignore[arg-type]
    assert "\n" not in str(err.value)
