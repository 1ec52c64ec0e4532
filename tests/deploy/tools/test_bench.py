"""``swarmfw bench`` without running it: its bad input, the scale section's step budget, the real-time ramp's
share of robot pairs in radio range, the statistics of repeated runs, the lockstep rounds' order, the null
firmware, and the wide lockstep section's rounds with runs that fail (stand-ins for the runs)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest

from base.errors import SwarmfwError
from base.hal import RadioFrame, TickInputs
from deploy import cli
from deploy.config.plugin import load_factory, plugin_firmware
from deploy.config.scenario import apply_overrides, default_scenario
from deploy.tools.benchmarks import lockstep_wide
from deploy.tools.benchmarks.common import alternated, median_spread, ratio, spread_text, with_start
from deploy.tools.benchmarks.lockstep import ZENOH_VARIANTS, round_order
from deploy.tools.benchmarks.lockstep_wide import VARIANTS as WIDE_VARIANTS
from deploy.tools.benchmarks.lockstep_wide import wide_scenario
from deploy.tools.benchmarks.null_firmware import ENTRY, NULL_OUTPUTS
from deploy.tools.benchmarks.realtime import hearing_fraction
from deploy.tools.benchmarks.scale import scale_steps


@pytest.mark.parametrize(
    ("argv", "said"),
    [
        (["--levels", "10,many"], "--levels '10,many': expected comma-separated integers"),
        (["--levels", "1"], "--levels at least 2 agents each"),
        (["--steps", "0"], "--steps, --realtime-steps and --wide-steps must be positive"),
        (["--realtime-steps", "-1"], "--steps, --realtime-steps and --wide-steps must be positive"),
        (["--wide-steps", "0"], "--steps, --realtime-steps and --wide-steps must be positive"),
        (["--wide-agents", "1"], "--wide-agents 1: at least 2 (the station and a robot)"),
        (["--radio-flush-ms", "2000"], "--radio-flush-ms 2000: expected 0 to 1000 ms"),
        (["--repeats", "0"], "--repeats 0: expected 1 to 20 rounds"),
        (["--quick", "--repeats", "21"], "--repeats 21: expected 1 to 20 rounds"),
    ],
)
def test_bad_input_is_one_line_and_runs_nothing(
    argv: list[str], said: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], no_benchmarks: None
) -> None:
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


def test_repeated_runs_give_their_median_and_spread() -> None:
    assert median_spread([411.0, 645.0, 520.5]) == {"median": 520.5, "min": 411.0, "max": 645.0, "runs": 3}
    assert median_spread([438.0, 734.0]) == {"median": 586.0, "min": 438.0, "max": 734.0, "runs": 2}
    assert median_spread([100.04]) == {"median": 100.0, "min": 100.0, "max": 100.0, "runs": 1}
    with pytest.raises(ValueError, match="no values"):
        median_spread([])


def test_a_median_prints_with_its_spread_and_a_single_run_alone() -> None:
    assert spread_text(median_spread([3.0, 1.0, 2.0])) == "2.0 (1.0-3.0)"
    assert spread_text(median_spread([7.0])) == "7.0"


def test_a_ratio_of_medians_needs_a_positive_denominator() -> None:
    assert ratio(520.5, 586.0) == 0.888
    assert ratio(1.0, 0.0) is None and ratio(None, 2.0) is None and ratio(2.0, None) is None


def test_the_lockstep_rounds_alternate_the_order_of_the_zenoh_runs() -> None:
    assert round_order(0) == ZENOH_VARIANTS == ("authenticated", "open_bus", "null_firmware", "bare_zenoh")
    assert round_order(1) == tuple(reversed(ZENOH_VARIANTS)) == round_order(3)
    assert round_order(2) == ZENOH_VARIANTS


def test_the_wide_section_alternates_its_runs_over_a_spread_swarm_of_that_many_agents() -> None:
    assert alternated(WIDE_VARIANTS, 0) == WIDE_VARIANTS == ("firmware", "null_firmware", "bare_zenoh")
    assert alternated(WIDE_VARIANTS, 1) == tuple(reversed(WIDE_VARIANTS)) == alternated(WIDE_VARIANTS, 3)
    scenario = wide_scenario(100, 600)
    assert (scenario.robots, scenario.steps, scenario.transport, scenario.clock) == (99, 600, "zenoh", "lockstep")
    assert scenario.world.start == "spread" and 0.0 < hearing_fraction(scenario) < 0.2


def test_the_null_firmware_answers_every_tick_with_the_same_outputs_the_world_accepts() -> None:
    factory = load_factory(ENTRY, None)
    frame = RadioFrame(2, 50.0, 0.5, b"x")
    for robot_id, station in ((0, True), (3, False)):
        firmware = plugin_firmware(factory, ENTRY, robot_id, station, {"seed": 1}, max_speed_cm_s=25.0)
        for tick in range(3):
            assert firmware.tick(TickInputs(tick, (frame,) * tick, 0.5)) is NULL_OUTPUTS
        assert firmware.rejected == {}  # the world's output check passes every tick


class FakeRuns:
    """run_zenoh / bench_zenoh_barrier / run_inproc stand-ins: each firmware run in ``fail`` (by call number) raises."""

    def __init__(self, fail: set[int]) -> None:
        self.fail, self.firmware_calls = fail, 0

    def inproc(self, *_args: object, **_options: object) -> dict[str, object]:
        return {"trajectory_sha256": "h"}

    def zenoh(self, scenario: Any, *_args: object, **_options: object) -> dict[str, object]:
        if scenario.firmware_entry is not None:  # the null firmware
            return {"steps_per_s": 120.0, "trajectory_sha256": "n", "lagging_ticks": 0, "first_step_monotonic_s": 0.0}
        self.firmware_calls += 1
        if self.firmware_calls in self.fail:
            raise SwarmfwError(f"bus lost in run {self.firmware_calls}")
        first = time.monotonic() + 1.5
        return {
            "steps_per_s": 80.0 + self.firmware_calls,
            "trajectory_sha256": "h",
            "lagging_ticks": 0,
            "first_step_monotonic_s": first,
        }

    def bare(self, agents: int, steps: int) -> dict[str, object]:
        return {"steps_per_s": 150.0, "agents_exited_cleanly": True}


def wide_with(monkeypatch: pytest.MonkeyPatch, tmp_path: Path, fail: set[int]) -> dict[str, Any]:
    fake = FakeRuns(fail)
    monkeypatch.setattr(lockstep_wide, "run_inproc", fake.inproc)
    monkeypatch.setattr(lockstep_wide, "run_zenoh", fake.zenoh)
    monkeypatch.setattr(lockstep_wide, "bench_zenoh_barrier", fake.bare)
    return lockstep_wide.bench_lockstep_wide(tmp_path, agents=5, steps=10, repeats=3)


def test_a_failed_wide_run_is_recorded_and_the_rounds_go_on(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    result = wide_with(monkeypatch, tmp_path, fail={2})
    assert result["runs_steps_per_s"] == {
        "firmware": [81.0, 83.0],
        "null_firmware": [120.0] * 3,
        "bare_zenoh": [150.0] * 3,
    }
    assert [(row["round"], row["run"]) for row in result["failed"]] == [(2, "firmware")]
    assert "bus lost in run 2" in result["failed"][0]["why"]
    assert result["over_null_firmware"] == ratio(82.0, 120.0) and result["same_trajectory_sha256"] is True
    assert result["to_first_step_s"]["runs"] == 2 and result["to_first_step_s"]["median"] >= 1.5


def test_a_wide_variant_that_never_completed_has_no_figure(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    result = wide_with(monkeypatch, tmp_path, fail={1, 2, 3})
    assert "firmware" not in result["steps_per_s"] and len(result["failed"]) == 3
    assert result["over_null_firmware"] is None and result["over_bare_zenoh"] is None
    assert result["same_trajectory_sha256"] is False and result["to_first_step_s"] is None
    assert result["null_firmware_over_bare_zenoh"] == ratio(120.0, 150.0)
