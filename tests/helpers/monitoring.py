"""A run watched by ``swarmfw monitor`` in the system tests: a child's stderr read on a thread, the monitor started
from the command the run prints, and how far the run's trace has got.

Every process started here is returned to the test, which stops it by its pid.
"""

from __future__ import annotations

import os
import subprocess
import threading
from pathlib import Path

from deploy.processes.launcher import swarmfw_command

WATCH = "swarmfw run: watch it live with: "


class Lines:
    """A child's stderr, read line by line on a thread (so that it never fills its pipe)."""

    def __init__(self, popen: subprocess.Popen[bytes]) -> None:
        self.lines: list[str] = []
        assert popen.stderr is not None
        stream = popen.stderr
        threading.Thread(target=lambda: self.lines.extend(line.decode() for line in stream), daemon=True).start()

    def text(self) -> str:
        return "".join(self.lines)


def env() -> dict[str, str]:
    return {**os.environ, "RERUN_ANALYTICS": "0"}


def start_monitor(watch: list[str], rrd: Path) -> subprocess.Popen[bytes]:
    argv = [*swarmfw_command(), *watch[1:-2], "--rerun", f"save:{rrd}"]  # the printed command, saving instead
    return subprocess.Popen(argv, env=env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)


def steps_done(trace: Path) -> int:
    """The steps in the trace so far (it is flushed at least twice a second)."""
    if not trace.exists():
        return 0
    lines = trace.read_text(encoding="ascii").splitlines()
    return int(lines[-1].split(",")[0]) + 1 if len(lines) > 1 and lines[-1][:1].isdigit() else 0
