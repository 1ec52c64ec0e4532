"""Lockstep over Zenoh: the world is the clock master, and each step waits for every live agent's answer.

:class:`LockstepShell` is the world's shell with the lockstep clock: its agents (:class:`LockstepAgents`) sit behind
a :class:`deploy.bus.barrier.LockstepBarrier`, and it waits at a restart's boundary for the fresh process.

Theory of operation: for step k the world publishes each live agent its sensor envelope and waits until every
live agent's actuator envelope for step k has arrived or ``deadline_s`` has passed. A robot that missed the
deadline is counted (``lagging_ticks``) and idles for that step; a robot whose liveliness token goes away is
dropped from the barrier; a bad envelope is dropped and counted, and the step goes on waiting for the robot's good
answer (or its deadline), so it can neither move a robot nor end its step early. The broadcasts of step k ride
inside the actuator envelopes and reach their receivers in the sensor envelopes of step k+1, exactly as in
process, so the trajectory hash equals the in-process run's. Actuator envelopes are decoded and counted in on the
Zenoh threads that receive them (:func:`deploy.bus.zenoh_config.direct_callback`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping

import zenoh

from base.hal import TickInputs, TickOutputs
from deploy.bus.barrier import LockstepBarrier
from deploy.bus.world_shell import ExperimentLike, WorldShell, log
from deploy.bus.zenoh_config import StopFlag
from deploy.experiment.stepper import BoundaryHook, StepDriver
from protocol.envelope import encode_sensor

DEFAULT_DEADLINE_S = 2.0
"""How long a step waits for a lagging agent."""
RESTART_TIMEOUT_S = 60.0
"""How long the world waits at a restart's boundary for the fresh agent process to come alive."""


class LockstepShell(WorldShell):
    """The world's shell in lockstep (module docstring)."""

    CLOCK = "lockstep"

    def __init__(
        self,
        session: zenoh.Session,
        run: str,
        exp: ExperimentLike,
        robot_ids: frozenset[int],
        stop: StopFlag,
        *,
        deadline_s: float = DEFAULT_DEADLINE_S,
        restart_timeout_s: float = RESTART_TIMEOUT_S,
        progress: bool = False,
        max_speed_cm_s: float = math.inf,
        gone_after_s: float | None = None,
    ) -> None:
        # a step waits for a slow link rather than lose a reading
        super().__init__(
            session,
            run,
            exp,
            robot_ids,
            stop,
            congestion=zenoh.CongestionControl.BLOCK,
            progress=progress,
            max_speed_cm_s=max_speed_cm_s,
            gone_after_s=gone_after_s,
        )
        self.deadline_s = deadline_s
        self._restart_timeout_s = restart_timeout_s
        self.barrier: LockstepBarrier | None = None  # the step waiting for its actuator envelopes, between steps none

    def _on_actuator(self, sample: zenoh.Sample) -> None:
        decoded = self._decoded_actuator(sample)
        if decoded is not None:
            with self.lock:
                if self.barrier is not None:
                    self.barrier.answer(*decoded)

    def _token_changed(self, rid: int) -> None:
        return None  # lockstep keeps nothing of an agent process between steps

    def _agent_left(self, rid: int) -> None:
        if self.barrier is not None:
            self.barrier.drop(rid)

    def await_restart(self, rid: int, before: int) -> None:
        """Wait until robot ``rid`` is alive in a later incarnation than ``before``, so that its first step is the
        same as in process (logged, and the run goes on, after ``restart_timeout_s``)."""
        if not self._wait_alive(rid, before, self._restart_timeout_s):
            log(f"agent {rid} did not come back within {self._restart_timeout_s:g} s of its restart")

    def _wait_alive(self, rid: int, after: int, timeout_s: float) -> bool:
        """Block until robot ``rid`` is alive in an incarnation later than ``after`` (or ``timeout_s`` passes)."""
        deadline = time.monotonic() + timeout_s
        while not self._stop.is_set():
            with self.lock:
                if rid in self.live and self._incarnations.get(rid, 0) > after:
                    return True
            if time.monotonic() >= deadline:
                return False
            self._stop.wait(0.005)
        return False

    def _drive(self, steps: int, hooks: list[BoundaryHook], progress: Callable[[int], None]) -> StepDriver:
        driver = StepDriver(self._exp, LockstepAgents(self), hooks=hooks, stop=self._stop.is_set, progress=progress)
        driver.run(steps)
        return driver


class LockstepAgents:
    """Agent processes behind a barrier: publish each live agent its sensor envelope, wait for its answer."""

    def __init__(self, shell: LockstepShell) -> None:
        self._shell = shell

    def answer(self, step: int, inputs: Mapping[int, TickInputs]) -> dict[int, TickOutputs]:
        shell = self._shell
        with shell.lock:
            live = shell.live
            paused = shell.paused
            barrier = shell.barrier = LockstepBarrier(
                step, [rid for rid in inputs if rid in live and rid not in paused]
            )
        publishers = shell.sensor_pubs
        for rid in barrier.waiting:
            publishers[rid].put(encode_sensor(step, inputs[rid]))
        barrier.wait(shell.deadline_s)
        with shell.lock:
            shell.barrier = None
            shell.stats.lagging_ticks += len(barrier.pending)
        return barrier.outputs

    def after(self, step: int, inputs: Mapping[int, TickInputs]) -> None:
        return None
