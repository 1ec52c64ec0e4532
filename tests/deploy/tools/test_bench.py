"""``swarmfw bench`` without running it: its bad input, the scale section's step budget, the real-time ramp's
share of robot pairs in radio range."""

from __future__ import annotations

from pathlib import Path

import pytest

from deploy import cli
from deploy.config.scenario import apply_overrides, default_scenario
from deploy.tools import bench
from deploy.tools.benchmarks.common import with_start
from deploy.tools.benchmarks.realtime import hearing_fraction
from deploy.tools.benchmarks.scale import scale_steps


@pytest.mark.parametrize(
    ("argv", "said"),
    [
        (["--levels", "10,many"], "--levels '10,many': expected comma-separated integers"),
        (["--levels", "1"], "--levels at least 2 agents each"),
        (["--steps", "0"], "--steps and --realtime-steps must be positive"),
        (["--realtime-steps", "-1"], "--steps and --realtime-steps must be positive"),
        (["--radio-flush-ms", "2000"], "--radio-flush-ms 2000: expected 0 to 1000 ms"),
    ],
)
def test_bad_input_is_one_line_and_runs_nothing(
    argv: list[str], said: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def ran(*_args: object, **_options: object) -> None:
        raise AssertionError("a benchmark ran")

    for name in ("bench_lockstep", "bench_realtime", "bench_scale"):
        monkeypatch.setattr(bench, name, ran)
    out = tmp_path / "bench"
    assert cli.main(["bench", "--out", str(out), *argv]) == 2
    captured = capsys.readouterr()
    assert said in captured.err and len(captured.err.strip().splitlines()) == 1
    assert captured.out == "" and not out.exists()


def test_scale_levels_share_a_budget_of_robot_steps_or_robot_pair_steps() -> None:
    assert [scale_steps("spread", robots, False) for robots in (10, 100, 300, 1000)] == [3000, 300, 100, 30]
    assert [scale_steps("cluster", robots, False) for robots in (10, 100, 300, 1000)] == [3000, 300, 33, 3]
    assert [scale_steps("spread", robots, True) for robots in (10, 100, 1000)] == [1000, 100, 10]


def test_the_cluster_hears_every_pair_and_the_spread_layout_few() -> None:
    scenario = apply_overrides(default_scenario("c"), robots=99, steps=1, seed=1)
    assert hearing_fraction(scenario) == 1.0
    assert 0.0 < hearing_fraction(with_start(scenario, "spread")) < 0.2
