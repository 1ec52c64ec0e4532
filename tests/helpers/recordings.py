"""Recordings read back for the tests: a Rerun .rrd file as columns, and a run's trace.csv as rows per robot.

:func:`read_rrd` reads every chunk of a recording (saved by ``--rerun save:`` or written by a receiver) into entity path
-> column -> values, static and temporal apart. :func:`read_trace` reads the trace a run writes, and :func:`latest_at`
resolves a column at given steps as the viewer does. Shared by tests/deploy and tests/system.
"""

from __future__ import annotations

import csv
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Any

Columns = dict[str, list[Any]]


def read_rrd(path: Path) -> tuple[dict[str, Columns], dict[str, Columns]]:
    """(static, temporal): entity path -> column name -> values, every chunk of the file's recording in turn."""
    from rerun.chunk import RrdReader

    static: dict[str, Columns] = defaultdict(lambda: defaultdict(list))
    temporal: dict[str, Columns] = defaultdict(lambda: defaultdict(list))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a receiver's file has no footer: read by a whole-file scan
        for chunk in RrdReader(path).stream():
            batch = chunk.to_record_batch()
            into = static if chunk.is_static else temporal
            for name in batch.schema.names:
                if not name.startswith("rerun.controls"):
                    into[chunk.entity_path][name].extend(batch.column(name).to_pylist())
    return static, temporal


def latest_at(columns: Columns, component: str, steps: range) -> list[Any]:
    """The value of ``component`` at each of ``steps`` as a viewer shows it: the last row at or before the step
    (an empty batch before the first row; rows are sorted by step)."""
    rows = sorted(zip(columns.get("step", []), columns.get(component, []), strict=True), key=lambda row: row[0])
    out, value, index = [], [], 0
    for step in steps:
        while index < len(rows) and rows[index][0] <= step:
            value = rows[index][1]
            index += 1
        out.append(value)
    return out


def read_trace(path: Path) -> dict[int, list[tuple[int, float, float, float, int, int, float]]]:
    """robot -> its rows (step, x_cm, y_cm, heading_rad, state, label, soc) in step order."""
    rows: dict[int, list[tuple[int, float, float, float, int, int, float]]] = defaultdict(list)
    with path.open() as file:
        for row in csv.DictReader(file):
            rows[int(row["robot"])].append(
                (
                    int(row["step"]),
                    float(row["x_cm"]),
                    float(row["y_cm"]),
                    float(row["heading_rad"]),
                    int(row["state"]),
                    int(row["label"]),
                    float(row["soc"]),
                )
            )
    return rows
