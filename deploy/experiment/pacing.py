"""Real-time pacing: one tick every ``period_s`` of ``time.monotonic``, with late ticks counted.

A :class:`Pacer` is started once; :meth:`Pacer.wait_for` then blocks until tick ``k`` is due (``start + k * period_s``)
and returns how late it is. A tick that starts more than half a period late is counted in ``late_ticks``, and the first
:data:`LATE_TICKS_KEPT` of them are listed in ``late_list``. The wait goes through a callable that may return True early
to stop the loop (:meth:`threading.Event.wait` of a stop flag, say); the default simply sleeps. Every paced loop uses
this one class: the in-process runner's ``--clock realtime``, the world process's real-time loop and each agent
process's tick timer.
"""

from __future__ import annotations

import time
from collections.abc import Callable

LATE_TICKS_KEPT = 20


def _sleep(seconds: float) -> bool:
    time.sleep(seconds)
    return False


class Pacer:
    """Ticks ``period_s`` apart on the monotonic clock."""

    def __init__(self, period_s: float, wait: Callable[[float], bool] = _sleep) -> None:
        if not period_s > 0:
            raise ValueError(f"period_s = {period_s!r}: must be > 0")
        self.period_s = period_s
        self._wait = wait
        self._start_s = time.monotonic()
        self.late_ticks = 0
        self.late_list: list[int] = []

    def start(self) -> None:
        """Tick 0 is due now."""
        self._start_s = time.monotonic()

    def wait_for(self, tick: int) -> float | None:
        """Block until ``tick`` is due; how many seconds late it starts, or None if the wait was told to stop."""
        due_s = self._start_s + tick * self.period_s
        wait_s = due_s - time.monotonic()
        if wait_s > 0.0 and self._wait(wait_s):
            return None
        late_s = max(0.0, time.monotonic() - due_s)
        if late_s > self.period_s / 2:
            self.count_late(tick)
        return late_s

    def count_late(self, tick: int, ticks: int = 1) -> None:
        """Count ``ticks`` late ticks from ``tick`` on (an agent that skips whole periods counts each)."""
        if ticks <= 0:
            return
        self.late_ticks += ticks
        if len(self.late_list) < LATE_TICKS_KEPT:
            self.late_list.append(tick)
