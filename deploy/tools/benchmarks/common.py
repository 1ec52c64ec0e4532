"""What the benchmarks of ``swarmfw bench`` share: how a figure is printed and written, a CPU share, a start layout,
and the statistics of repeated runs (median, min-max spread, ratio of medians)."""

from __future__ import annotations

import dataclasses
import json
import statistics
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from deploy.config.scenario import Scenario


def say(text: str) -> None:
    """Print one line of figures as soon as it is measured."""
    print(text, flush=True)


def write_figures(prog: str, path: Path, figures: dict[str, Any]) -> int:
    """Write a stand-alone benchmark's ``figures`` as JSON to ``path`` and say so: 0, or one line on stderr and 2."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(figures, indent=2) + "\n", encoding="utf-8")
    except OSError as err:
        print(f"{prog}: cannot write {path}: {err.strerror or err}", file=sys.stderr)
        return 2
    print(f"wrote {path}", flush=True)
    return 0


def cpu_share(cpu_s: Any, wall_s: Any) -> float:
    """CPU seconds per wall-clock second of the step loop (1.0 = one core busy)."""
    return round(float(cpu_s) / float(wall_s), 2) if float(wall_s) > 0 else 0.0


def with_start(scenario: Scenario, start: str) -> Scenario:
    """The scenario with the world's start layout ``start`` ("cluster" or "spread")."""
    return dataclasses.replace(scenario, world=dataclasses.replace(scenario.world, start=start))


def median_spread(values: Sequence[float]) -> dict[str, float | int]:
    """The median of repeated runs' figures, their spread (min and max) and how many there are (at least one)."""
    if not values:
        raise ValueError("median_spread of no values")
    return {
        "median": round(statistics.median(values), 1),
        "min": round(min(values), 1),
        "max": round(max(values), 1),
        "runs": len(values),
    }


def alternated(variants: tuple[str, ...], round_index: int) -> tuple[str, ...]:
    """The runs of round ``round_index`` (from 0), alternated so that none always follows the same one while the
    machine's load drifts: even rounds in the order of ``variants``, odd ones reversed."""
    return variants if round_index % 2 == 0 else variants[::-1]


def ratio(numerator: float | None, denominator: float | None) -> float | None:
    """``numerator / denominator`` to 3 decimals; None when either is missing or the denominator is not positive."""
    if numerator is None or denominator is None or denominator <= 0:
        return None
    return round(numerator / denominator, 3)


def spread_text(stats: dict[str, float | int]) -> str:
    """A median and its spread as printed: ``412.3 (398.1-430.0)``; one run: its figure alone."""
    if stats["runs"] == 1:
        return f"{stats['median']}"
    return f"{stats['median']} ({stats['min']}-{stats['max']})"
