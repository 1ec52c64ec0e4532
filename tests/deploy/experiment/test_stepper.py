"""The one step driver and the pacer: the order of a step, the boundary hooks once each, stopping, late ticks."""

from __future__ import annotations

import gc
from collections.abc import Mapping

from base.hal import IDLE_OUTPUTS, TickInputs, TickOutputs
from deploy.experiment.pacing import Pacer
from deploy.experiment.stepper import LOOP_GC_THRESHOLD, StepDriver


class Recorder:
    """A stand-in experiment and agents that write down every call, in order."""

    def __init__(self) -> None:
        self.calls: list[str] = []
        self.step = 0

    def sense(self) -> dict[int, TickInputs]:
        self.calls.append(f"sense {self.step}")
        return {1: TickInputs(self.step, (), 1.0)}

    def advance(self, outputs: Mapping[int, TickOutputs]) -> None:
        self.calls.append(f"advance {self.step} {sorted(outputs)}")
        self.step += 1

    def answer(self, step: int, inputs: Mapping[int, TickInputs]) -> dict[int, TickOutputs]:
        self.calls.append(f"answer {step}")
        return {rid: IDLE_OUTPUTS for rid in inputs}

    def after(self, step: int, inputs: Mapping[int, TickInputs]) -> None:
        self.calls.append(f"after {step}")

    def hook(self, step: int) -> None:
        self.calls.append(f"boundary {step}")


def test_a_step_is_boundary_sense_answer_advance_after() -> None:
    rec = Recorder()
    driver = StepDriver(rec, rec, hooks=[rec.hook])
    assert driver.run(2) == 2
    assert rec.calls == [
        "boundary 0",
        "sense 0",
        "answer 0",
        "advance 0 [1]",
        "after 0",
        "boundary 1",
        "sense 1",
        "answer 1",
        "advance 1 [1]",
        "after 1",
        "boundary 2",  # the end: work that follows the last step
    ]
    assert set(driver.phase_s) == {"pace", "boundary", "sense", "answer", "advance", "after"}


def test_going_on_stepping_runs_each_boundary_once() -> None:
    rec = Recorder()
    driver = StepDriver(rec, rec, hooks=[rec.hook])
    driver.run(1)
    driver.run(3)
    boundaries = [call for call in rec.calls if call.startswith("boundary")]
    assert boundaries == ["boundary 0", "boundary 1", "boundary 2", "boundary 3"]
    assert driver.steps_done == 3


def test_stop_ends_the_loop_before_the_next_step() -> None:
    rec = Recorder()
    driver = StepDriver(rec, rec, stop=lambda: rec.step >= 2)
    assert driver.run(10) == 2
    assert rec.step == 2


def test_the_pacer_waits_until_each_tick_is_due_and_counts_late_ones() -> None:
    waited: list[float] = []

    def wait(seconds: float) -> bool:
        waited.append(seconds)
        return False

    pacer = Pacer(1000.0, wait=wait)  # a tick every 1000 s: tick 1 is due far ahead
    pacer.start()
    assert pacer.wait_for(0) is not None and pacer.late_ticks == 0
    late = pacer.wait_for(1)
    assert waited and 999.0 < waited[-1] <= 1000.0 and late is not None
    behind = Pacer(0.001, wait=wait)
    behind.start()
    behind._start_s -= 1.0  # a second behind: tick 0 is 1000 periods late
    assert (behind.wait_for(0) or 0.0) >= 0.99
    assert behind.late_ticks == 1 and behind.late_list == [0]
    behind.count_late(5, 3)
    assert behind.late_ticks == 4 and behind.late_list == [0, 5]


def test_a_wait_that_is_told_to_stop_ends_the_pacing() -> None:
    pacer = Pacer(1000.0, wait=lambda seconds: True)
    pacer.start()
    assert pacer.wait_for(1) is None


def thresholds_in_the_loop(steps: int) -> list[tuple[int, int, int]]:
    rec, seen = Recorder(), []
    StepDriver(rec, rec, hooks=[lambda step: seen.append(gc.get_threshold())]).run(steps)
    return seen


def test_the_loop_collects_garbage_less_often_and_restores_the_thresholds() -> None:
    before = gc.get_threshold()
    try:
        gc.set_threshold(700, 10, 10)
        assert thresholds_in_the_loop(2) == [(LOOP_GC_THRESHOLD, 10, 10)] * 3
        assert gc.get_threshold() == (700, 10, 10)
        gc.set_threshold(500_000, 5, 5)  # a process that collects less often already keeps its thresholds
        assert thresholds_in_the_loop(1) == [(500_000, 5, 5)] * 2
        assert gc.get_threshold() == (500_000, 5, 5)
    finally:
        gc.set_threshold(*before)
