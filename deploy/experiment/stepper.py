"""The one step driver: sense -> the agents answer -> advance, whoever the agents are and whatever paces them.

A run is a loop over world steps, and it is written once, here. Who the agents are is a :class:`StepAgents`: firmware
objects in this process (:class:`InProcessAgents`), agent processes behind a lockstep barrier, or the latest commands of
free-running agent processes in real time (both in :mod:`deploy.bus.world_shell`).

Theory of operation. :meth:`StepDriver.run` does, for step k = 0, 1, ...::

    [pacer.wait_for(k)]                 real time only: the step is due (late steps are counted)
    boundary hooks(k)                   the one point between steps: scheduled faults, restarts, telemetry
    with lock:
        inputs  = experiment.sense()    every live agent's TickInputs of step k
        outputs = agents.answer(k, inputs)
        experiment.advance(outputs)     actuation, physics, battery, radio; metrics, events, trace
    agents.after(k, inputs)             hand the world's news out (real time: sensor readings, radio batches)

When the loop ends (all steps done, or stopped) it calls the boundary hooks of the next step, so work that follows a
step (the telemetry of the last step, say) also runs after the last one. Each boundary's hooks run once, however often
:meth:`StepDriver.run` is called to go on stepping. Who the agents are is a :class:`StepAgents`: firmware objects in
this process (:class:`InProcessAgents`), agent processes behind a lockstep barrier (:mod:`deploy.bus.lockstep`), or
the latest commands of free-running agent processes in real time (:mod:`deploy.bus.realtime`). ``lock`` guards the
experiment against other threads (the real-time radio proxy), and ``stop`` ends the loop before the next step.
``phase_s`` adds up the loop's wall time per phase.

While the loop runs, the cyclic garbage collector's first threshold is :data:`LOOP_GC_THRESHOLD` instead of
CPython's 700 (:func:`fewer_collections`; the thresholds before are restored after). A step makes and drops
thousands of objects (inputs, outputs, frames, link tuples), nearly none of them in a cycle, and at 700 the collector
ran about nine times a step with 1,000 robots, its older generations over every firmware and body, a quarter of the
CPU time. In real time the radio proxy holds a tick's frames until they are sent (20,000 and more from the cluster
at 150 agents), so at 10,000 a collection came every few milliseconds and walked them all: 3.9-7.1 s of collections
in a 150-agent run, 0.2-0.36 s at 200,000 (docs/performance.md). Collections do not touch what a run computes, so no
trajectory depends on them.
"""

from __future__ import annotations

import contextlib
import gc
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Protocol

from base.hal import Controller, TickInputs, TickOutputs
from deploy.experiment.pacing import Pacer

BoundaryHook = Callable[[int], None]
"""Called with the number of the step about to run (or, once at the end, the number of steps done)."""

ControllerFactory = Callable[[int, bool], Controller]
"""Builds the controller of an agent: (robot_id, station) -> controller."""

PHASES = ("pace", "boundary", "sense", "answer", "advance", "after")

LOOP_GC_THRESHOLD = 200_000
"""The garbage collector's first threshold (net allocations of tracked objects) while the step loop runs."""


@contextlib.contextmanager
def fewer_collections(threshold: int = LOOP_GC_THRESHOLD) -> Iterator[None]:
    """Collect the youngest generation every ``threshold`` net allocations (not fewer than now), and restore the
    thresholds after."""
    before = gc.get_threshold()
    gc.set_threshold(max(threshold, before[0]), *before[1:])
    try:
        yield
    finally:
        gc.set_threshold(*before)


class Stepped(Protocol):
    """What the driver needs of :class:`deploy.experiment.experiment.Experiment`."""

    def sense(self) -> dict[int, TickInputs]: ...

    def advance(self, outputs: Mapping[int, TickOutputs]) -> None: ...


class StepAgents(Protocol):
    """Whoever answers the world's steps."""

    def answer(self, step: int, inputs: Mapping[int, TickInputs]) -> Mapping[int, TickOutputs]:
        """The outputs of every agent that answers step ``step`` (a missing agent idles)."""
        ...

    def after(self, step: int, inputs: Mapping[int, TickInputs]) -> None:
        """Called after the world advanced past ``step``, outside the lock."""
        ...


class InProcessAgents:
    """Firmware objects in this process: each live agent's controller ticks on its inputs (a paused one does not,
    and idles: its firmware is frozen)."""

    def __init__(self, controllers: dict[int, Controller]) -> None:
        self.controllers = controllers
        self.paused: set[int] = set()

    def answer(self, step: int, inputs: Mapping[int, TickInputs]) -> dict[int, TickOutputs]:
        controllers = self.controllers
        if self.paused:
            paused = self.paused
            return {
                agent_id: controllers[agent_id].tick(reading)
                for agent_id, reading in inputs.items()
                if agent_id not in paused
            }
        return {agent_id: controllers[agent_id].tick(reading) for agent_id, reading in inputs.items()}

    def after(self, step: int, inputs: Mapping[int, TickInputs]) -> None:
        return None


class StepDriver:
    """Steps one experiment with one set of agents (see the module docstring)."""

    def __init__(
        self,
        experiment: Stepped,
        agents: StepAgents,
        *,
        pacer: Pacer | None = None,
        hooks: Sequence[BoundaryHook] = (),
        lock: contextlib.AbstractContextManager[object] | None = None,
        stop: Callable[[], bool] | None = None,
        progress: Callable[[int], None] | None = None,
    ) -> None:
        self.experiment = experiment
        self.agents = agents
        self.pacer = pacer
        self.hooks = list(hooks)
        self._lock = lock if lock is not None else contextlib.nullcontext()
        self._stop = stop
        self._progress = progress
        self.steps_done = 0
        self._last_boundary = -1
        self.stepping_s = 0.0  # wall time of the loop itself (no set-up, no plotting)
        self.phase_s = dict.fromkeys(PHASES, 0.0)

    def run(self, steps: int) -> int:
        """Step until ``steps`` steps are done or ``stop`` says so; return the number of steps done."""
        with fewer_collections():
            return self._run(steps)

    def _run(self, steps: int) -> int:
        exp, agents, pacer, lock = self.experiment, self.agents, self.pacer, self._lock
        stop, progress, phase = self._stop, self._progress, self.phase_s
        clock = time.perf_counter
        loop_start = clock()
        if pacer is not None:
            pacer.start()
        step = self.steps_done
        while step < steps:
            if stop is not None and stop():
                break
            started = clock()
            if pacer is not None and pacer.wait_for(step) is None:
                break
            paced = clock()
            self._boundary(step)
            bounded = clock()
            with lock:
                inputs = exp.sense()
                sensed = clock()
                outputs = agents.answer(step, inputs)
                answered = clock()
                exp.advance(outputs)
            advanced = clock()
            agents.after(step, inputs)
            done = clock()
            phase["pace"] += paced - started
            phase["boundary"] += bounded - paced
            phase["sense"] += sensed - bounded
            phase["answer"] += answered - sensed
            phase["advance"] += advanced - answered
            phase["after"] += done - advanced
            step += 1
            self.steps_done = step
            if progress is not None:
                progress(step)
        self._boundary(step)
        self.stepping_s += clock() - loop_start
        return step

    def _boundary(self, step: int) -> None:
        """The hooks of boundary ``step``, once, however often :meth:`run` is called."""
        if step != self._last_boundary:
            self._last_boundary = step
            for hook in self.hooks:
                hook(step)
