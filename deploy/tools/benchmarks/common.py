"""What the benchmarks of ``swarmfw bench`` share: how a figure is printed, a CPU share, a start layout."""

from __future__ import annotations

import dataclasses
from typing import Any

from deploy.config.scenario import Scenario


def say(text: str) -> None:
    """Print one line of figures as soon as it is measured."""
    print(text, flush=True)


def cpu_share(cpu_s: Any, wall_s: Any) -> float:
    """CPU seconds per wall-clock second of the step loop (1.0 = one core busy)."""
    return round(float(cpu_s) / float(wall_s), 2) if float(wall_s) > 0 else 0.0


def with_start(scenario: Scenario, start: str) -> Scenario:
    """The scenario with the world's start layout ``start`` ("cluster" or "spread")."""
    return dataclasses.replace(scenario, world=dataclasses.replace(scenario.world, start=start))
