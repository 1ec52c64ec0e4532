"""OS processes by pid, for the system tests: liveness and children read from /proc, waiting, killing.

Every process a test starts is tracked by its pid and stopped by that pid alone, never by a name. Linux /proc only.
Shared by the system tests' conftest (its ``reaper`` fixture) and the tests.
"""

from __future__ import annotations

import contextlib
import os
import signal
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from deploy.tools.proc_memory import children_of

__all__ = ["children_of", "kill_all", "pid_running", "wait_gone", "wait_until"]


def pid_running(pid: int) -> bool:
    """True while ``pid`` is a process that has not exited (a zombie counts as exited)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def wait_gone(pids: Iterable[int], timeout_s: float) -> list[int]:
    """Wait up to ``timeout_s`` for every pid to exit; return those still running."""
    deadline = time.monotonic() + timeout_s
    left = [pid for pid in pids if pid_running(pid)]
    while left and time.monotonic() < deadline:
        time.sleep(0.05)
        left = [pid for pid in left if pid_running(pid)]
    return left


def kill_all(pids: Iterable[int]) -> None:
    for pid in pids:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.kill(pid, signal.SIGKILL)


def wait_until(predicate: Callable[[], object], timeout_s: float, poll_s: float = 0.05) -> bool:
    """Poll ``predicate`` until it is truthy (True) or ``timeout_s`` has passed (False): wait on an event, with a
    generous timeout, instead of sleeping a fixed time."""
    deadline = time.monotonic() + timeout_s
    while True:
        if predicate():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(poll_s)
