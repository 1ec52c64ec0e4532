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


@dataclass(frozen=True, slots=True)
class RadioFrame:
    """One range-and-bearing radio frame as the receiver hears it."""

    sender: int
    range_cm: float
    bearing_rad: float
    payload: bytes


# RadioFrame is a frozen slotted dataclass: its generated __init__ sets each slot through object.__setattr__ (about
# 0.43 us a frame). The radio medium and the envelope codec make one per frame heard, so they fill the slots
# directly (about 0.26 us) with these; tests/worldsim/test_radio.py and tests/protocol/test_envelope.py pin that the
# result equals RadioFrame(...).
NEW_FRAME = object.__new__
SET_SENDER, SET_RANGE, SET_BEARING, SET_PAYLOAD = (
    vars(RadioFrame)[name].__set__ for name in ("sender", "range_cm", "bearing_rad", "payload")
)


@dataclass(frozen=True, slots=True)
class TickInputs:
    """What the robot senses at one control tick."""

    tick: int
    frames: tuple[RadioFrame, ...]
    battery_soc: float  # battery gauge reading, 0..1; a station's gauge reads its charger's supply (1 on, 0 off)
    # the proximity sensor's rays, cm from the rim to the nearest wall or body (ray 0 ahead, counter-clockwise);
    # empty when the scenario has none ([world] proximity_rays = 0, the default) and for a station
    proximity_cm: tuple[float, ...] = ()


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
