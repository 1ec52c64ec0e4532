"""Order statistics of a run's per-step values: the percentiles of summaries, box plots and sweep tables.

It imports only the standard library and the summary's types (standard library too), so a tool that needs a
percentile does not load the world (tests/test_import_claims.py).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from deploy.experiment.summary import Spread

DIGITS = 6
"""Decimal places of the figures in a summary."""


def percentile(ordered: Sequence[float], q: float) -> float:
    """The ``q`` quantile (0..1) of sorted values, interpolating linearly between order statistics."""
    if not ordered:
        raise ValueError("percentile of no values")
    position = q * (len(ordered) - 1)
    low = math.floor(position)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (position - low)


def spread(values: Sequence[float]) -> Spread:
    """Mean, p10, median and p90 of per-step values (at least one)."""
    ordered = sorted(values)
    return {
        "mean": round(math.fsum(ordered) / len(ordered), DIGITS),
        "p10": round(percentile(ordered, 0.1), DIGITS),
        "median": round(percentile(ordered, 0.5), DIGITS),
        "p90": round(percentile(ordered, 0.9), DIGITS),
    }
