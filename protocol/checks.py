"""What a well-formed value on the bus is: the limits every decoder enforces, and the reasons it gives when not.

Nothing that arrives over Zenoh is trusted. :mod:`protocol.envelope`'s decoders check every element of an envelope
against the limits here: types, array lengths, finite floats, counts, int ranges. They reject a bad one with
:class:`protocol.envelope.EnvelopeError`, whose ``reason`` is one of :data:`REASONS`, so that a receiver can count
rejections by reason. Limits that depend on the receiver's own knowledge live with the receiver. Only the world knows a
robot's top wheel speed, so it calls :func:`check_outputs` on every :class:`~base.hal.TickOutputs` it is about to apply,
whatever its origin (an envelope or an in-process firmware).
"""

from __future__ import annotations

import math

from base.hal import TickOutputs
from protocol.radio import MTU_BYTES, NO_LABEL, STATE_MAX

TOO_LARGE = "too_large"
NOT_MSGPACK = "not_msgpack"
BAD_TYPE = "bad_type"
BAD_LENGTH = "bad_length"
TOO_MANY_FRAMES = "too_many_frames"
NOT_FINITE = "not_finite"
OUT_OF_RANGE = "out_of_range"
UNENCODABLE = "unencodable"
TOO_FAST = "too_fast"

REASONS: dict[str, str] = {
    TOO_LARGE: "the bytes are longer than any envelope can be (MAX_ENVELOPE_BYTES), checked before parsing",
    NOT_MSGPACK: "not exactly one well-formed msgpack value (malformed, truncated, trailing bytes, too deep)",
    BAD_TYPE: "the envelope or an element of it has the wrong type (a bool is not an int, an int not a float)",
    BAD_LENGTH: f"an array of the wrong number of elements, or a radio payload longer than {MTU_BYTES} bytes",
    TOO_MANY_FRAMES: "more radio frames (MAX_FRAMES) or broadcasts (MAX_BROADCASTS) than one envelope may carry",
    NOT_FINITE: "a float that is NaN or infinite",
    OUT_OF_RANGE: "an int or a float outside its field's range",
    UNENCODABLE: "(encoders) a value msgpack cannot carry, such as an int beyond 64 bits",
    TOO_FAST: "(check_outputs) a wheel speed above the robot's top speed",
}
"""Every reason an :class:`~protocol.envelope.EnvelopeError` or :func:`check_outputs` can give, and its meaning."""

STEP_MAX = 2**31 - 1
"""Steps and ticks lie in 0..STEP_MAX (a run of 10 Hz ticks would need 6.8 years to reach it)."""
MAX_FRAMES = 4096
"""Radio frames in one sensor envelope or one radio rx batch (an agent keeps no more between two ticks)."""
MAX_BROADCASTS = 64
"""Broadcasts in one actuator envelope (the firmware sends a handful per tick)."""
TELEMETRY_STATE_MIN = -1
"""Telemetry states lie in -1..STATE_MAX (-1: no state to report)."""
LABEL_MIN = NO_LABEL
LABEL_FIELD_MAX = 0xFFFF
"""Labels in envelopes lie in -1..0xFFFF (-1: no label)."""
SPEED_TOLERANCE = 1e-9
"""Relative slack on the top wheel speed: a speed scaled down to the limit may land one rounding step above it."""

_ROW_MAX_BYTES = 1 + 3 + 9 + 9 + 2 + MTU_BYTES  # fixarray(4), uint16 sender, 2 x float64, bin8 payload
_SENSOR_HEAD_MAX_BYTES = 1 + 5 + 5 + 9 + 3  # fixarray(4), uint32 step, uint32 tick, float64 soc, array16 header
MAX_ENVELOPE_BYTES = _SENSOR_HEAD_MAX_BYTES + MAX_FRAMES * _ROW_MAX_BYTES
"""No well-formed envelope is longer (the largest is a sensor envelope of MAX_FRAMES full frames): 139,287 bytes."""


def check_outputs(outputs: TickOutputs, max_speed_cm_s: float) -> str | None:
    """``None`` if the world may apply ``outputs`` to a robot whose top wheel speed is ``max_speed_cm_s``; else a
    reason from :data:`REASONS`.

    Checks the wheel speeds (real numbers, finite, at most ``max_speed_cm_s`` in magnitude, with
    :data:`SPEED_TOLERANCE`), the broadcasts (at most :data:`MAX_BROADCASTS`, bytes of at most the radio MTU), the
    processing flag (a bool) and the telemetry (state and label ints in range). Never raises, whatever
    ``outputs`` holds.
    """
    try:
        left, right = outputs.wheel_left_cm_s, outputs.wheel_right_cm_s
        broadcasts = outputs.broadcasts
        load = outputs.processing_load
        state, label = outputs.telemetry.state, outputs.telemetry.label
    except AttributeError:
        return BAD_TYPE
    limit = max_speed_cm_s * (1.0 + SPEED_TOLERANCE)
    for speed in (left, right):
        if type(speed) is float:
            if not math.isfinite(speed):
                return NOT_FINITE
        elif type(speed) is not int:  # an int may be beyond any float: compared exactly, never converted
            return BAD_TYPE
    if not (abs(left) <= limit and abs(right) <= limit):
        return TOO_FAST
    if type(broadcasts) is not tuple or type(load) is not bool or type(state) is not int or type(label) is not int:
        return BAD_TYPE
    if len(broadcasts) > MAX_BROADCASTS:
        return TOO_MANY_FRAMES
    for payload in broadcasts:
        if type(payload) is not bytes:
            return BAD_TYPE
        if len(payload) > MTU_BYTES:
            return BAD_LENGTH
    if not (TELEMETRY_STATE_MIN <= state <= STATE_MAX and LABEL_MIN <= label <= LABEL_FIELD_MAX):
        return OUT_OF_RANGE
    return None
