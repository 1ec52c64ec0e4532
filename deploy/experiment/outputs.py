"""The files a run leaves behind: summary.json, trace.csv, events.csv, soc.png and availability.png.

:class:`TraceWriter` streams one CSV row per robot per step through a large write buffer, so a long run never holds its
trace in memory. It hands the buffer to the operating system at least every :data:`TRACE_FLUSH_S` of wall time, so a
process killed outright loses at most the last second of rows. A row is the state after the step: pose, the telemetry
the robot last reported, and its battery gauge. The charging station is not in the trace (it never moves, is always
Joined with label 0 and has no battery), so a run of R robots and S steps has R * S rows.

:func:`write_summary` writes the summary as sorted, indented JSON; events.csv lists the experiment's events (step, kind,
robot, level, text). The two plots mirror the paper's figures: every robot's SoC over time (Fig. 5), and the pattern
measures of :mod:`deploy.experiment.metrics` over time (Fig. 6/7). matplotlib is imported only when plotting, with the
Agg backend (tests/test_import_claims.py).
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TextIO

from deploy.experiment.summary import RunSummary, dump_summary

TRACE_HEADER = "step,robot,x_cm,y_cm,heading_rad,state,label,soc,alive\n"
TRACE_ROW = "%d,%d,%.1f,%.1f,%.3f,%d,%d,%.5f,%d\n"
_POSE_TEXT = "%.1f,%.1f,%.3f,%d,%d"  # TRACE_ROW's pose and telemetry, x_cm to label
_ROW_AROUND_POSE = "%d,%d,%s,%.5f,%d\n"  # TRACE_ROW with that text in the middle: the same characters
TRACE_BUFFER_BYTES = 1 << 20
TRACE_FLUSH_S = 0.5
"""The trace's buffer goes to the operating system at least this often (checked after every step's rows)."""


class TraceWriter:
    """trace.csv, written as the run goes: ``step,robot,x_cm,y_cm,heading_rad,state,label,soc,alive``.

    ``state`` -1 means no firmware runs on the robot (killed, or its battery emptied by a fault); ``alive`` 0 means
    its body is dead (killed, emptied or run empty): it stands still and is silent."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.rows = 0
        # each robot's pose and telemetry as last written, with its text: a robot at rest (the same float objects,
        # as the world hands them on) with the same state and label is not formatted again
        self._pose_text: list[tuple[float, float, float, int, int, str] | None] = []
        self._file: TextIO = path.open("w", encoding="ascii", newline="", buffering=TRACE_BUFFER_BYTES)
        self._file.write(TRACE_HEADER)
        self._flush_due_s = time.monotonic() + TRACE_FLUSH_S

    def write_step(
        self,
        step: int,
        robot_ids: Sequence[int],
        x_cm: Sequence[float],
        y_cm: Sequence[float],
        heading_rad: Sequence[float],
        states: Sequence[int],
        labels: Sequence[int],
        soc: Sequence[float],
        alive: Sequence[bool],
    ) -> None:
        """One row per robot (sequences indexed like ``robot_ids``): mm, mrad and 1e-5 SoC resolution."""
        cache = self._pose_text
        if len(cache) != len(robot_ids):
            cache[:] = [None] * len(robot_ids)
        rows: list[str] = []
        for index, (robot, x, y, heading, state, label, level, alive_now) in enumerate(
            zip(robot_ids, x_cm, y_cm, heading_rad, states, labels, soc, alive, strict=True)
        ):
            last = cache[index]
            if last is None or not (
                last[0] is x and last[1] is y and last[2] is heading and last[3] == state and last[4] == label
            ):
                last = cache[index] = (x, y, heading, state, label, _POSE_TEXT % (x, y, heading, state, label))
            rows.append(_ROW_AROUND_POSE % (step, robot, last[5], level, alive_now))
        self._file.write("".join(rows))
        self.rows += len(robot_ids)
        if time.monotonic() >= self._flush_due_s:
            self.flush()

    def flush(self) -> None:
        """Hand every row written so far to the operating system."""
        self._file.flush()
        self._flush_due_s = time.monotonic() + TRACE_FLUSH_S

    def close(self) -> None:
        self._file.close()


def write_summary(path: Path, summary: RunSummary) -> None:
    """Sorted, indented JSON, written whole or not at all (a sweep takes an existing summary for a finished run)."""
    partial = path.with_name(path.name + ".partial")
    partial.write_text(dump_summary(summary), encoding="utf-8")
    os.replace(partial, path)


def plot_soc(path: Path, step_s: float, soc: Mapping[int, Sequence[float]], title: str) -> None:
    """Every robot's SoC over time, one line each (the paper's Fig. 5)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.5))
    for robot_id, series in soc.items():
        ax.plot([k * step_s for k in range(1, len(series) + 1)], series, linewidth=0.9, label=f"R{robot_id}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("state of charge")
    ax.set_ylim(0.0, 1.02)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(ncol=min(len(soc), 10), fontsize="small", loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_availability(
    path: Path,
    step_s: float,
    robots_at_position: Sequence[float],
    labels_covered: Sequence[float],
    all_labels_occupied: Sequence[int],
    title: str,
) -> None:
    """The pattern measures over time (deploy.experiment.metrics): robots at their exact position (Fig. 6), labels
    covered
    (Fig. 7's text) and, below, whether every label is occupied (Fig. 7's caption)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    times = [k * step_s for k in range(1, len(robots_at_position) + 1)]
    top.plot(times, robots_at_position, linewidth=0.9, label="robots at their exact position (Joined, within 10 cm)")
    top.plot(times, labels_covered, linewidth=0.9, alpha=0.8, label="labels covered (some robot within 30 cm)")
    top.set_ylabel("share")
    top.set_ylim(0.0, 1.05)
    top.set_title(title)
    top.grid(True, alpha=0.3)
    top.legend(fontsize="small", loc="lower right")
    bottom.fill_between(times, list(all_labels_occupied), step="post", linewidth=0.0, alpha=0.6)
    bottom.set_ylim(0.0, 1.05)
    bottom.set_yticks([0, 1], ["no", "yes"])
    bottom.set_ylabel("all occupied")
    bottom.set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
