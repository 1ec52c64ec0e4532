"""The example firmwares (examples/) under faults, with the ``swarm`` fixture: what each must do to its world."""

from __future__ import annotations

import math
from collections import deque
from pathlib import Path

import pytest

from deploy.testing import Swarm, SwarmFactory

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
GRADIENT = EXAMPLES / "gradient" / "gradient.toml"
DISPERSION = EXAMPLES / "dispersion" / "dispersion.toml"


def true_hops(s: Swarm, removed: set[int] = frozenset()) -> dict[int, int]:  # type: ignore[assignment]
    """Every agent's hop count from the station over the radio graph of the robots that still run (breadth first)."""
    world = s.run.exp.world
    live = [i for i in world.ids if i not in removed and world.alive(i)]
    reach = s.scenario.world.radio.range_cm
    hops, queue = {0: 0}, deque([0])
    while queue:
        at = queue.popleft()
        x, y, _ = world.pose(at)
        for other in live:
            ox, oy, _ = world.pose(other)
            if other not in hops and math.hypot(ox - x, oy - y) <= reach:
                hops[other] = hops[at] + 1
                queue.append(other)
    return {i: hops.get(i, -1) for i in live}


def shown_hops(s: Swarm, agents: list[int]) -> dict[int, int]:
    """The hop count each agent's firmware reports (its telemetry label; -1: unreached)."""
    return {i: s.run.exp.world.telemetry(i).label for i in agents}


def most_relied_on(s: Swarm) -> tuple[int, int]:
    """The robot whose loss changes the most hop counts, and how many."""
    before = true_hops(s)
    changed = {
        robot: sum(1 for i, h in true_hops(s, {robot}).items() if h != before[i]) for robot in before if robot != 0
    }
    robot = max(changed, key=lambda r: (changed[r], -r))
    return robot, changed[robot]


def test_the_gradient_heals_after_its_busiest_relay_is_killed(swarm: SwarmFactory) -> None:
    s = swarm(GRADIENT, steps=400)
    s.run_to(100)
    hops = true_hops(s)
    assert shown_hops(s, list(hops)) == hops  # formed: every robot knows its hop count
    relay, changed = most_relied_on(s)
    assert sum(1 for h in hops.values() if h >= 3) >= 5  # a gradient of several hops
    assert changed >= 2  # killing it makes a hole the gradient must route around
    s.inject(f"kill={relay}@101")  # (at 100 it would be too late: the boundary before step 100 has passed)
    s.run_to(102)
    healed = true_hops(s, {relay})
    assert shown_hops(s, list(healed)) != healed  # right after the kill the old counts are wrong
    s.run_to(200)
    assert shown_hops(s, list(healed)) == healed  # and forget_ticks + a few hops later right again
    assert s.finish()["faults"]["robots"]["killed"] == {str(relay): [101]}


def test_the_gradient_holds_under_loss_and_heals_after_a_partition(swarm: SwarmFactory) -> None:
    s = swarm(GRADIENT, steps=400, faults=["loss=0.2@50-400"])
    s.run_to(150)
    hops = true_hops(s)
    assert shown_hops(s, list(hops)) == hops  # a neighbour is forgotten only after 10 ticks unheard
    cut = sorted(i for i, h in hops.items() if h == 1)[:2]  # the station and two of its neighbours
    s.inject(f"partition=160-260:0+{'+'.join(map(str, cut))}")
    s.run_to(240)
    cut_off = {i: h for i, h in shown_hops(s, list(hops)).items() if i not in (0, *cut)}
    assert all(h == -1 for h in cut_off.values())  # nobody else hears the station: unreached
    s.run_to(330)
    assert shown_hops(s, list(hops)) == true_hops(s)
    assert s.finish().get("firmware_rejected") == {}


def nearest_neighbour_cm(s: Swarm) -> float:
    """The robots' mean distance to their nearest neighbour, the station left out."""
    world = s.run.exp.world
    poses = [world.pose(i)[:2] for i in world.ids if i != 0]
    return sum(min(math.dist(p, q) for q in poses if q is not p) for p in poses) / len(poses)


@pytest.mark.parametrize("faults", [[], ["loss=0.3", "kill=4@200", "partition=100-400:1+2+3"]], ids=["clean", "faults"])
def test_dispersion_spreads_the_swarm(swarm: SwarmFactory, faults: list[str]) -> None:
    s = swarm(DISPERSION, steps=800, faults=faults)
    s.run_to(1)
    start = nearest_neighbour_cm(s)
    s.run_to(800)
    end = nearest_neighbour_cm(s)
    assert start < 60 and end > 2 * start and end > 100  # from a clustered start to about the spacing
    summary = s.finish()
    assert summary["depleted"] == 0 and summary.get("firmware_rejected") == {}
