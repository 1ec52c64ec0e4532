"""The memory of running processes, sampled from ``/proc`` while they run: the largest of each figure per pid.

Three figures: resident (``VmRSS`` of ``/proc/PID/status``: every page the process maps, the shared libraries'
too), proportional (``Pss`` of ``/proc/PID/smaps_rollup``: each shared page divided among the processes mapping
it, what one more process really adds when many run) and private (``Private_*``: what would be freed if it
exited). ``smaps_rollup`` is costly to read (the kernel walks the process's page tables), so it is read only every
:data:`ROLLUP_EVERY` samples. A process that is gone (or not readable) is skipped.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from pathlib import Path

MIB = 1024 * 1024
FIGURES = ("rss", "pss", "private")

ROLLUP_FIELDS = {"Pss:": "pss", "Private_Clean:": "private", "Private_Dirty:": "private"}
"""The lines of ``/proc/PID/smaps_rollup`` sampled, and the figure each adds to."""
ROLLUP_EVERY = 20
"""``smaps_rollup`` is read every this many samples (at 200 agents, reading it 4 times a second took a core)."""


def children_of(pid: int) -> list[int]:
    """The pids whose parent is ``pid`` (read from /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
            found.append(int(entry.name))
    return found


def status_bytes(text: str) -> dict[str, int]:
    """The resident memory (``rss``) in a ``/proc/PID/status`` text, in bytes (none if it has no ``VmRSS``)."""
    sample: dict[str, int] = {}
    for line in text.splitlines():
        if line.startswith("VmRSS:"):
            sample["rss"] = int(line.split()[1]) * 1024
    return sample


def rollup_bytes(text: str) -> dict[str, int]:
    """The proportional (``pss``) and private (``private``) memory in a ``/proc/PID/smaps_rollup`` text, in bytes."""
    sample: dict[str, int] = {}
    for line in text.splitlines():
        name, _, rest = line.partition(" ")
        if name in ROLLUP_FIELDS:
            figure = ROLLUP_FIELDS[name]
            sample[figure] = sample.get(figure, 0) + int(rest.split()[0]) * 1024
    return sample


class MemorySampler:
    """Samples the memory of a set of pids from /proc until stopped and keeps each one's largest of each figure."""

    def __init__(self, period_s: float = 0.25) -> None:
        self._period_s = period_s
        self._pids: list[int] = []
        self.max_bytes: dict[str, dict[int, int]] = {figure: {} for figure in FIGURES}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="bench-monitor", daemon=True)

    @property
    def pids(self) -> list[int]:
        return list(self._pids)

    def watch(self, pids: Sequence[int]) -> None:
        """Start sampling ``pids`` (the world first, then the agents)."""
        self._pids = list(pids)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()

    def _loop(self) -> None:
        samples = 0
        while not self._stop.wait(self._period_s):
            samples += 1
            for pid in self._pids:
                self._sample(pid, rollup=samples % ROLLUP_EVERY == 1)

    def _sample(self, pid: int, rollup: bool) -> None:
        try:
            sample = status_bytes(Path(f"/proc/{pid}/status").read_text())
            if rollup:
                sample |= rollup_bytes(Path(f"/proc/{pid}/smaps_rollup").read_text())
        except OSError:
            return
        for figure, value in sample.items():
            largest = self.max_bytes[figure]
            largest[pid] = max(value, largest.get(pid, 0))

    def mib(self, pids: Sequence[int], figure: str = "rss") -> list[float]:
        """The largest ``figure`` (rss, pss, private) of each of ``pids`` that was sampled, in MiB."""
        largest = self.max_bytes[figure]
        return [largest[pid] / MIB for pid in pids if pid in largest]
