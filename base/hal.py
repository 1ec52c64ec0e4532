"""The hardware abstraction layer: everything the firmware can sense and actuate, as plain frozen data.

The firmware never touches hardware. Once per control tick the host (the simulator, the Zenoh shell, or a real robot's
driver loop) builds a :class:`TickInputs`, calls ``Firmware.tick`` and applies the returned :class:`TickOutputs`. A
received radio frame is situated: the receiver's radio stamps it with the sender's id, range and bearing in the
*receiver's own* frame (bearing 0 = the robot's forward axis, counter-clockwise positive). Nothing here carries a global
position or heading.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from base.sensing import RadioFrame, TickInputs

__all__ = [
    "IDLE_OUTPUTS",
    "OFF_STATE",
    "OFF_TELEMETRY",
    "Controller",
    "RadioFrame",
    "Telemetry",
    "TickInputs",
    "TickOutputs",
]


@dataclass(frozen=True, slots=True)
class Telemetry:
    """What the robot reports about itself (for logs and metrics, never read by other robots)."""

    state: int  # agent.fsm.State value
    label: int  # agent.fsm.NO_LABEL when the robot holds no label


@dataclass(frozen=True, slots=True)
class TickOutputs:
    """What the robot commands at one control tick."""

    wheel_left_cm_s: float
    wheel_right_cm_s: float
    broadcasts: tuple[bytes, ...]
    processing_load: bool  # on while the robot performs its coverage task (Joined; GoDown until replaced)
    telemetry: Telemetry


IDLE_OUTPUTS = TickOutputs(0.0, 0.0, (), False, Telemetry(0, -1))
"""What the world applies for a robot that produced no outputs this tick (lagging, dead or not started)."""

OFF_STATE = -1
"""The state a robot reports when no firmware runs on it (its process was killed): never an FSM state."""

OFF_TELEMETRY = Telemetry(OFF_STATE, -1)


class Controller(Protocol):
    """Anything that can run as a robot's firmware (the real one, or a test double)."""

    def tick(self, inputs: TickInputs) -> TickOutputs: ...
