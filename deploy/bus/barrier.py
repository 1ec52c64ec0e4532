"""Lockstep: one world step waiting for the actuator envelopes of every live agent.

Theory of operation. The world opens a :class:`LockstepBarrier` for step k with the agents it waits for, publishes their
sensor envelopes, and blocks in :meth:`LockstepBarrier.wait`. Zenoh threads call :meth:`LockstepBarrier.answer` as
actuator envelopes come in; a late answer to an earlier step, or a duplicate, is ignored. They call
:meth:`LockstepBarrier.drop` when an agent's liveliness token goes. The call that empties ``pending`` releases the step
loop: one wake-up per step, whatever the number of agents. After the deadline, ``pending`` is who lagged.
"""

from __future__ import annotations

import threading

from base.hal import TickOutputs


class LockstepBarrier:
    """One lockstep step: the agents it waits for, and the outputs of those that have answered.

    :meth:`answer` and :meth:`drop` run under the shell's lock; the step loop blocks in :meth:`wait` on ``_done``,
    a plain lock held from the start and released once, by whichever call empties ``pending``: one wake-up of
    the step loop per step, whatever the number of agents.
    """

    __slots__ = ("_done", "outputs", "pending", "step", "waiting")

    def __init__(self, step: int, waiting: list[int]) -> None:
        self.step = step
        self.waiting = waiting
        self.pending = set(waiting)
        self.outputs: dict[int, TickOutputs] = {}
        self._done = threading.Lock()
        if self.pending:
            self._done.acquire()

    def answer(self, rid: int, step: int, outputs: TickOutputs) -> None:
        """Robot ``rid``'s outputs of ``step`` (a late answer to an earlier step, or a duplicate, is ignored)."""
        if step == self.step and rid in self.pending:
            self.outputs[rid] = outputs
            self._settle(rid)

    def drop(self, rid: int) -> None:
        """Robot ``rid`` is gone: stop waiting for it."""
        if rid in self.pending:
            self._settle(rid)

    def wait(self, timeout_s: float) -> None:
        """Until every agent has answered (or gone), or ``timeout_s`` has passed; ``pending`` is who lags."""
        if self._done.acquire(timeout=timeout_s):
            self._done.release()

    def _settle(self, rid: int) -> None:
        self.pending.discard(rid)
        if not self.pending:
            self._done.release()
