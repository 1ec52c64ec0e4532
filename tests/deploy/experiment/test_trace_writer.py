"""trace.csv: every row is TRACE_ROW of the robot's values, whether its pose text was formatted again or kept."""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deploy.experiment.outputs import TRACE_HEADER, TRACE_ROW, TraceWriter
from tests.helpers.examples import examples


@settings(max_examples=examples(40), deadline=None)
@given(st.integers(min_value=0, max_value=10_000), st.integers(min_value=1, max_value=6))
def test_rows_are_trace_row_of_each_robots_values_step_after_step(
    tmp_path_factory: pytest.TempPathFactory, seed: int, n: int
) -> None:
    rng = random.Random(seed)
    path = tmp_path_factory.mktemp("trace") / "trace.csv"
    writer = TraceWriter(path)
    ids = list(range(1, n + 1))
    x = [rng.choice((0.0, -0.0, rng.uniform(-500, 500))) for _ in ids]
    y = [rng.uniform(-500, 500) for _ in ids]
    heading = [rng.uniform(-3.2, 3.2) for _ in ids]
    state, label = [rng.randrange(7) for _ in ids], [rng.randrange(-1, 9) for _ in ids]
    expected = TRACE_HEADER
    for step in range(8):
        for i in range(n):  # some robots move (or flip the sign of a zero), some change state, the rest stay
            roll = rng.random()
            if roll < 0.2:
                x[i] = -x[i] if x[i] == 0.0 else x[i] + rng.uniform(-1, 1)
            elif roll < 0.3:
                heading[i] += 0.001
            elif roll < 0.4:
                state[i], label[i] = rng.randrange(7), rng.randrange(-1, 9)
        soc = [rng.random() for _ in ids]
        alive = [rng.random() < 0.9 for _ in ids]
        writer.write_step(step, ids, tuple(x), tuple(y), tuple(heading), list(state), list(label), soc, alive)
        for i, robot in enumerate(ids):
            expected += TRACE_ROW % (step, robot, x[i], y[i], heading[i], state[i], label[i], soc[i], alive[i])
    writer.close()
    assert path.read_text(encoding="ascii") == expected
    assert writer.rows == 8 * n
