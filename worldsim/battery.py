"""One robot's battery: the currents of Table III, the charger's input, and the gauge the firmware reads.

A battery holds a charge in ampere-seconds (capacity 200 mAh = 720 A·s by default). Each step the world asks for the
robot's draw (:meth:`Battery.draw_a`): idle electronics always, driving while the commanded wheel speed is non-zero, and
processing while the firmware reports load. So a Joined robot at rest draws 0.2 + 1.0 = 1.2 A, and a robot driving
without processing load 0.2 + 0.8 = 1.0 A. The world adds the charger's current when the robot is on the station spot,
and :meth:`Battery.step` integrates the net current over the step; the charge never exceeds the capacity.
``current_jitter`` scales a robot's own draw (not the charger's current) by one seeded factor for the whole run.

There are two gauges:

- linear (default): SoC = charge / capacity, and the cell is empty when the charge reaches 0.
- ``battery_curve``: the reference parameters' voltage curves, as functions of the depth of discharge x = 1 - charge /
  capacity (the consumed share of C). While discharging or at rest, the cell's voltage follows the discharge knots x =
  (0, .25, .75, 1) -> (4.2, 3.7, 3.2, 2.2) V. While the net current flows into the cell it follows the charge knots x =
  (0, .1, .4, 1) -> (4.2, 4.15, 3.8, 2.2) V, so the gauge jumps up when charging starts and drops back when it stops.
  Both are linear between knots. The gauge reads SoC = (V - 2.7) / (4.2 - 2.7), clamped to [0, 1]. The cell is empty
  when the discharge voltage reaches 2.7 V, at x = 0.875: only 87.5 % of C is usable.

The gauge is read many times a step and changes only when the charge does, so :attr:`Battery.soc` is computed whenever
the charge changes, and then only read.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

from worldsim.params import WorldParams

SECONDS_PER_HOUR = 3600.0

DISCHARGE_KNOTS: tuple[tuple[float, float], ...] = ((0.0, 4.2), (0.25, 3.7), (0.75, 3.2), (1.0, 2.2))
"""(depth of discharge, volts) while the cell discharges or rests."""

CHARGE_KNOTS: tuple[tuple[float, float], ...] = ((0.0, 4.2), (0.1, 4.15), (0.4, 3.8), (1.0, 2.2))
"""(depth of discharge, volts) while current flows into the cell."""

FULL_V = 4.2
EMPTY_V = 2.7


def interpolate(knots: Sequence[tuple[float, float]], x: float) -> float:
    """Piecewise-linear y(x) through ``knots`` (sorted by x), held constant outside them."""
    if x <= knots[0][0]:
        return knots[0][1]
    for (x0, y0), (x1, y1) in pairwise(knots):
        if x <= x1:
            return y0 + (y1 - y0) * (x - x0) / (x1 - x0)
    return knots[-1][1]


def gauge_soc(volts: float) -> float:
    """The gauge reading of a cell voltage: 0 at EMPTY_V, 1 at FULL_V."""
    return _clamp((volts - EMPTY_V) / (FULL_V - EMPTY_V), 1.0)


def _clamp(value: float, high: float) -> float:
    """``min(high, max(0.0, value))`` (0.0 for -0.0 and NaN too), without the two calls: it runs every step."""
    return high if value >= high else value if value > 0.0 else 0.0


def _empty_depth() -> float:
    """The depth of discharge at which the discharge curve reaches EMPTY_V."""
    for (x0, y0), (x1, y1) in pairwise(DISCHARGE_KNOTS):
        if y1 <= EMPTY_V <= y0:
            return x0 + (x1 - x0) * (y0 - EMPTY_V) / (y0 - y1)
    return 1.0


EMPTY_DEPTH = _empty_depth()  # 0.875 for the reference knots


class Battery:
    """A single cell with a coulomb counter and a gauge."""

    __slots__ = (
        "_charging",
        "_curve",
        "_drive_a",
        "_idle_a",
        "_processing_a",
        "capacity_as",
        "charge_as",
        "empty_as",
        "soc",
    )

    def __init__(self, params: WorldParams, current_scale: float = 1.0) -> None:
        self.capacity_as = params.capacity_mah * SECONDS_PER_HOUR / 1000.0
        self.charge_as = params.initial_soc * self.capacity_as
        self._curve = params.battery_curve
        self.empty_as = (1.0 - EMPTY_DEPTH) * self.capacity_as if self._curve else 0.0
        self._idle_a = params.idle_current_a * current_scale
        self._drive_a = params.drive_current_a * current_scale
        self._processing_a = params.processing_current_a * current_scale
        self._charging = False
        self.soc = self._gauge()
        """The gauge reading the firmware sees, 0..1 (of the charge now)."""

    def draw_a(self, driving: bool, processing: bool) -> float:
        """The robot's own current draw for one step (Table III)."""
        current_a = self._idle_a
        if driving:
            current_a += self._drive_a
        if processing:
            current_a += self._processing_a
        return current_a

    def step(self, net_current_a: float, dt_s: float) -> None:
        """Integrate ``net_current_a`` (positive into the cell) over ``dt_s`` seconds."""
        self._charging = net_current_a > 0.0
        self.charge_as = _clamp(self.charge_as + net_current_a * dt_s, self.capacity_as)
        self.soc = self._gauge()

    def empty_now(self) -> None:
        """Drain the cell to its empty point at once (an injected fault)."""
        self._charging = False
        self.charge_as = min(self.charge_as, self.empty_as)
        self.soc = self._gauge()

    @property
    def empty(self) -> bool:
        return self.charge_as <= self.empty_as

    def _gauge(self) -> float:
        """The gauge reading of the charge now (linear, or through the voltage curve)."""
        if not self._curve:
            return self.charge_as / self.capacity_as
        depth = 1.0 - self.charge_as / self.capacity_as
        return gauge_soc(interpolate(CHARGE_KNOTS if self._charging else DISCHARGE_KNOTS, depth))
