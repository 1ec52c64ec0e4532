"""The HAL's input records: a received radio frame and what the robot senses at one tick (re-exported by
:mod:`base.hal`, where the firmware and every other layer take them from).

The world builds a :class:`TickInputs` for every robot at every step and a :class:`RadioFrame` for every frame heard,
the envelope codec one for every frame an agent process receives, and the firmware reads each frame's four fields. So
this module runs compiled with mypyc while the build is today's source (:mod:`base.native`, like the world's hot
modules): the records are then native classes, whose fields compiled code reads as C fields where it would otherwise
look each one up through the interpreter. The output records (:class:`base.hal.TickOutputs`, which a plug-in builds)
stay interpreted: they hold whatever a firmware puts in them, for the world's check to name what is wrong.

Both records are frozen: a frame or a tick's inputs never change once built. Their generated ``__init__`` sets each
field through ``object.__setattr__`` in the interpreter, so the world and the codec build them with
:func:`make_frame` and :func:`make_inputs`, which fill the fields directly: compiled as C stores, interpreted through
the slots' descriptors. Either way the result equals ``RadioFrame(...)`` (tests/base/test_sensing.py).
"""

from __future__ import annotations

import types
from dataclasses import dataclass
from typing import Final


@dataclass(frozen=True, slots=True)
class RadioFrame:
    """One range-and-bearing radio frame as the receiver hears it."""

    sender: int
    range_cm: float
    bearing_rad: float
    payload: bytes


@dataclass(frozen=True, slots=True)
class TickInputs:
    """What the robot senses at one control tick."""

    tick: int
    frames: tuple[RadioFrame, ...]
    battery_soc: float  # battery gauge reading, 0..1; a station's gauge reads its charger's supply (1 on, 0 off)
    # the proximity sensor's rays, cm from the rim to the nearest wall or body (ray 0 ahead, counter-clockwise);
    # empty when the scenario has none ([world] proximity_rays = 0, the default) and for a station
    proximity_cm: tuple[float, ...] = ()


NATIVE: Final = not isinstance(vars(RadioFrame)["sender"], types.MemberDescriptorType)
"""Whether the records are native (this module compiled): their fields are then C fields, not slots."""

# interpreted, a frozen record's fields are set through its slots' descriptors (its __setattr__ refuses)
_NEW_FRAME: Final = RadioFrame.__new__
_SET_SENDER: Final = vars(RadioFrame)["sender"].__set__
_SET_RANGE: Final = vars(RadioFrame)["range_cm"].__set__
_SET_BEARING: Final = vars(RadioFrame)["bearing_rad"].__set__
_SET_PAYLOAD: Final = vars(RadioFrame)["payload"].__set__
_NEW_INPUTS: Final = TickInputs.__new__
_SET_TICK: Final = vars(TickInputs)["tick"].__set__
_SET_FRAMES: Final = vars(TickInputs)["frames"].__set__
_SET_SOC: Final = vars(TickInputs)["battery_soc"].__set__
_SET_PROXIMITY: Final = vars(TickInputs)["proximity_cm"].__set__


def make_frame(sender: int, range_cm: float, bearing_rad: float, payload: bytes) -> RadioFrame:
    """``RadioFrame(sender, range_cm, bearing_rad, payload)``, faster."""
    frame: RadioFrame = _NEW_FRAME(RadioFrame)
    if NATIVE:  # compiled: C stores (a frozen field is read-only to the type checker, not to compiled code)
        frame.sender = sender  # type: ignore[misc]
        frame.range_cm = range_cm  # type: ignore[misc]
        frame.bearing_rad = bearing_rad  # type: ignore[misc]
        frame.payload = payload  # type: ignore[misc]
    else:
        _SET_SENDER(frame, sender)
        _SET_RANGE(frame, range_cm)
        _SET_BEARING(frame, bearing_rad)
        _SET_PAYLOAD(frame, payload)
    return frame


def make_inputs(
    tick: int, frames: tuple[RadioFrame, ...], battery_soc: float, proximity_cm: tuple[float, ...] = ()
) -> TickInputs:
    """``TickInputs(tick, frames, battery_soc, proximity_cm)``, faster."""
    inputs: TickInputs = _NEW_INPUTS(TickInputs)
    if NATIVE:
        inputs.tick = tick  # type: ignore[misc]
        inputs.frames = frames  # type: ignore[misc]
        inputs.battery_soc = battery_soc  # type: ignore[misc]
        inputs.proximity_cm = proximity_cm  # type: ignore[misc]
    else:
        _SET_TICK(inputs, tick)
        _SET_FRAMES(inputs, frames)
        _SET_SOC(inputs, battery_soc)
        _SET_PROXIMITY(inputs, proximity_cm)
    return inputs
