"""The energy budget of one charging station: how many robots its charger keeps alive with a scenario's currents.

Theory of operation: the paper's stability condition (Section V-B: the charger must deliver what n robots draw,
``n * I_d + c``) with the two shares that decide what a real charger delivers and what a robot draws. The charger
puts I_c into the robot on its spot for a share D of the time (its duty cycle; the rest of the time the spot is
empty during a hand-over, or its robot is full and waits for a successor to ask). A robot draws I_J while Joined
and I_T while travelling (joining, going up or down), a share m of its time. N robots live while N times their
mean draw is at most what the charger delivers:

    N = floor(D * I_c / ((1 - m) * I_J + m * I_T)),   I_J = idle + processing,   I_T = idle + drive,

both draws scaled by the mean of ``current_jitter``. With the paper's currents (I_c = 15 A, I_J = 1.2 A,
I_T = 1.0 A) and D = 0.8, m = 0.1 that is floor(12 / 1.18) = 10 robots. D and m were measured: on one station
with 11 and 12 robots (reference battery, 12,000 steps) the charger took current 81 % of the time and the robots
travelled 9-10 % of theirs; 11 robots kept a min SoC of 0.49, 12 fell to 0.07. The budget counts energy only: a
deep tree keeps fewer (the paper's pattern a, depth 8, holds 6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from base.errors import SwarmfwError
from worldsim.params import WorldParams

DUTY_CYCLE = 0.8
"""D: the share of time a charger puts its current into a robot (measured 0.81 at one station's limit)."""
MOVING_SHARE = 0.1
"""m: the share of its time a robot travels instead of holding its position Joined (measured 0.09-0.10)."""
FORMULA = "N = floor(D * I_c / ((1 - m) * I_J + m * I_T))"


@dataclass(frozen=True, slots=True)
class EnergyBudget:
    """The robots one charger keeps alive, and the figures that give them."""

    charger_current_a: float  # I_c
    joined_current_a: float  # I_J: idle + processing, a Joined robot's draw
    travelling_current_a: float  # I_T: idle + drive, a travelling robot's draw
    duty_cycle: float = DUTY_CYCLE  # D
    moving_share: float = MOVING_SHARE  # m

    def __post_init__(self) -> None:
        for name in ("duty_cycle", "moving_share"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= 1.0):
                raise SwarmfwError(f"energy budget {name} = {value!r}: must be a share in [0, 1]")

    @classmethod
    def of_world(cls, world: WorldParams) -> EnergyBudget:
        """The budget with the world's currents (each robot's draw scaled by the mean of its jitter)."""
        scale = 1.0 if world.current_jitter is None else sum(world.current_jitter) / 2.0
        return cls(
            charger_current_a=world.charger_current_a,
            joined_current_a=(world.idle_current_a + world.processing_current_a) * scale,
            travelling_current_a=(world.idle_current_a + world.drive_current_a) * scale,
        )

    @property
    def mean_draw_a(self) -> float:
        """(1 - m) * I_J + m * I_T: what one robot draws on average."""
        return (1.0 - self.moving_share) * self.joined_current_a + self.moving_share * self.travelling_current_a

    @property
    def robots(self) -> int | None:
        """N, the robots the charger keeps alive; None when robots draw nothing (no limit)."""
        if self.mean_draw_a <= 0.0:
            return None
        return math.floor(self.duty_cycle * self.charger_current_a / self.mean_draw_a + 1e-9)

    def worked(self) -> str:
        """:data:`FORMULA`'s right-hand side with this budget's figures put in, and its result."""
        figures = (
            f"floor({self.duty_cycle:g} * {self.charger_current_a:g} A / "
            f"({1.0 - self.moving_share:g} * {self.joined_current_a:g} A + "
            f"{self.moving_share:g} * {self.travelling_current_a:g} A))"
        )
        robots = self.robots
        return f"{figures} = " + ("no limit" if robots is None else f"{robots} robots")
