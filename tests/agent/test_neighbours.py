"""The neighbour table forgets exactly the neighbours unheard for more than ``expiry`` ticks, whenever it is asked
(it skips its scan while none can be stale: checked here against a scan at every tick)."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from agent.neighbours import NeighbourTable

ticks = st.lists(st.tuples(st.integers(1, 4), st.lists(st.integers(0, 6), max_size=4)), max_size=60)


@given(st.integers(0, 5), ticks, st.lists(st.booleans(), min_size=60, max_size=60))
def test_expiry_forgets_exactly_the_stale_neighbours(
    expiry: int, schedule: list[tuple[int, list[int]]], asked: list[bool]
) -> None:
    table = NeighbourTable(expiry)
    last_heard: dict[int, int] = {}  # the model: robot -> tick last heard, forgotten after expiry ticks
    tick = 0
    for (gap, robots), ask in zip(schedule, asked, strict=False):
        tick += gap
        for robot in robots:
            table.heard(robot, 10.0, 0.0, tick)
            last_heard[robot] = tick
        if ask:  # sensing asks every tick; asking now and then must give the same table
            table.expire(tick)
            last_heard = {robot: heard for robot, heard in last_heard.items() if tick - heard <= expiry}
            assert {robot: n.heard_tick for robot, n in table.by_id.items()} == last_heard
