"""Envelopes: the frames the world and the robot processes exchange over Zenoh (msgpack arrays).

In lockstep the world publishes one *sensor* envelope per robot and step (the robot's :class:`~base.hal.TickInputs`,
radio frames included) and waits for one *actuator* envelope back (its :class:`~base.hal.TickOutputs`). In real time the
radio frames the world delivers to one robot travel together, a few milliseconds' worth at a time, as one *radio rx
batch* envelope. A *telemetry* envelope holds one robot's pose, state, label and SoC after one step; the world's
telemetry for monitors is :mod:`protocol.telemetry`'s records. Key expressions live in :mod:`protocol.keys`; sessions
live in ``deploy``.

Every envelope is one msgpack array (positions, never names), with floats as float64 and bytes as bin. So every float
survives bit for bit (negative zero and subnormals included), and a run over Zenoh reproduces the in-process run
exactly. protocol/SPEC.md lists every array. Encoders coerce float fields with ``float()``, so an int or a numpy scalar
goes out as float64. They raise :class:`EnvelopeError` for a value msgpack cannot carry (an int beyond 64 bits).

Decoders trust nothing. They check the length of the bytes first (at most :data:`protocol.checks.MAX_ENVELOPE_BYTES`),
then each element's type, then its value. Floats must be finite and ints in their field's range: steps and ticks
0..2**31-1, robot ids 0..0xFFFF, states -1..6, labels -1..0xFFFF. Ranges are non-negative, radio payloads at most the
radio MTU, and there are at most ``MAX_FRAMES`` frames or ``MAX_BROADCASTS`` broadcasts. For bytes that are not a
well-formed envelope of the expected kind they raise :class:`EnvelopeError`, and only that. Its ``reason``
(:data:`protocol.checks.REASONS`) says why, in one word a receiver can count by. The raw frames of a radio tx key go
through :func:`decode_radio_tx`, which checks the length only: the world is a radio medium, and carries a corrupt frame
as the air would.
"""

from __future__ import annotations

from collections.abc import Iterable
from math import inf as _INF
from math import isfinite
from typing import Any, NamedTuple

import msgpack

from base.hal import RadioFrame, Telemetry, TickInputs, TickOutputs
from base.sensing import make_frame
from protocol.checks import (
    BAD_LENGTH,
    BAD_TYPE,
    LABEL_FIELD_MAX,
    LABEL_MIN,
    MAX_BROADCASTS,
    MAX_ENVELOPE_BYTES,
    MAX_FRAMES,
    NOT_FINITE,
    NOT_MSGPACK,
    OUT_OF_RANGE,
    STEP_MAX,
    TELEMETRY_STATE_MIN,
    TOO_LARGE,
    TOO_MANY_FRAMES,
    UNENCODABLE,
)
from protocol.radio import MTU_BYTES, PROXIMITY_RAYS_MAX, ROBOT_ID_MAX, STATE_MAX


class EnvelopeError(ValueError):
    """Bytes that are not a well-formed envelope, or a value an envelope cannot carry.

    ``reason`` is one short word from :data:`protocol.checks.REASONS` (``"not_finite"``, ``"bad_type"``, ...).
    """

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


class TelemetryRecord(NamedTuple):
    """One robot's telemetry at one world step: its true pose (world frame) and what its firmware reports."""

    step: int
    robot_id: int
    x_cm: float
    y_cm: float
    heading_rad: float
    state: int
    label: int
    soc: float


def pack(obj: list[Any], kind: str) -> bytes:
    """``obj`` as a msgpack array; a value msgpack cannot encode is an :class:`EnvelopeError` naming ``kind``."""
    try:
        data: bytes = msgpack.packb(obj, use_bin_type=True)
    except (OverflowError, TypeError, ValueError) as err:
        raise EnvelopeError(f"cannot encode {kind} envelope: {err}", UNENCODABLE) from None
    return data


def unpack(data: object, kind: str, length: int | None) -> tuple[Any, ...]:
    """The msgpack array in ``data`` (of ``length`` elements, unless ``None``), as a tuple. ``data`` is bytes, a
    bytearray or a memoryview; anything else is ``bad_type``, in the compiled build as in pure Python (so the
    decoders take any object, not a C-checked ``bytes``)."""
    if not isinstance(data, bytes | bytearray | memoryview):
        raise EnvelopeError(f"{kind} envelope is {type(data).__name__}, not bytes", BAD_TYPE)
    if len(data) > MAX_ENVELOPE_BYTES:
        raise EnvelopeError(f"{kind} envelope of {len(data)} bytes is over {MAX_ENVELOPE_BYTES}", TOO_LARGE)
    try:
        obj = msgpack.unpackb(data, raw=False, use_list=False)
    except Exception as err:  # msgpack raises several types for malformed input
        raise EnvelopeError(f"{kind} envelope is not msgpack: {err}", NOT_MSGPACK) from None
    if type(obj) is not tuple:
        raise EnvelopeError(f"{kind} envelope is not an array", BAD_TYPE)
    if length is not None and len(obj) != length:
        raise EnvelopeError(f"{kind} envelope is an array of {len(obj)}, not {length}", BAD_LENGTH)
    return obj


def _reject(kind: str, reason: str, what: str) -> EnvelopeError:
    return EnvelopeError(f"{kind} envelope: {what}", reason)


def _bad_type(kind: str) -> EnvelopeError:
    return _reject(kind, BAD_TYPE, "an element of the wrong type")


def _check_step(step: int, kind: str, name: str = "step") -> None:
    if not 0 <= step <= STEP_MAX:
        raise _reject(kind, OUT_OF_RANGE, f"{name} {step} is outside 0..{STEP_MAX}")


def _check_soc(soc: float, kind: str) -> None:
    if not isfinite(soc):  # any finite reading passes: a gauge may read outside [0, 1], the firmware copes
        raise _reject(kind, NOT_FINITE, f"soc {soc!r}")


def _check_state_label(state: int, label: int, kind: str) -> None:
    if not TELEMETRY_STATE_MIN <= state <= STATE_MAX:
        raise _reject(kind, OUT_OF_RANGE, f"state {state} is outside {TELEMETRY_STATE_MIN}..{STATE_MAX}")
    if not LABEL_MIN <= label <= LABEL_FIELD_MAX:
        raise _reject(kind, OUT_OF_RANGE, f"label {label} is outside {LABEL_MIN}..{LABEL_FIELD_MAX}")


def _frame_rows(frames: Iterable[RadioFrame]) -> list[list[Any]]:
    return [[frame.sender, float(frame.range_cm), float(frame.bearing_rad), frame.payload] for frame in frames]


def _frames_from_rows(rows: Any, kind: str) -> tuple[RadioFrame, ...]:
    """The frames of an array of ``[sender, range_cm, bearing_rad, payload]`` rows (one loop, checks inline: a
    valid row costs two type tests and one chain of comparisons; :func:`_bad_row` names what is wrong)."""
    if type(rows) is not tuple:
        raise _bad_type(kind)
    if len(rows) > MAX_FRAMES:
        raise _reject(kind, TOO_MANY_FRAMES, f"{len(rows)} frames, more than {MAX_FRAMES}")
    frames: list[RadioFrame] = []
    append = frames.append
    for row in rows:
        if type(row) is not tuple or len(row) != 4:
            raise _bad_row(row, kind)
        sender, range_cm, bearing_rad, payload = row
        if type(sender) is not int or type(range_cm) is not float or type(bearing_rad) is not float:
            raise _bad_row(row, kind)
        if type(payload) is not bytes:
            raise _bad_row(row, kind)
        # NaN fails every comparison; -0.0 passes 0.0 <= range_cm
        if (
            not (0 <= sender <= ROBOT_ID_MAX and 0.0 <= range_cm < _INF and -_INF < bearing_rad < _INF)
            or len(payload) > MTU_BYTES
        ):
            raise _bad_row(row, kind)
        append(make_frame(sender, range_cm, bearing_rad, payload))  # as RadioFrame(...) would, faster (base/sensing.py)
    return tuple(frames)


def _bad_row(row: Any, kind: str) -> EnvelopeError:
    """Why ``row``, which failed the checks in :func:`_frames_from_rows`, is not a frame row."""
    if type(row) is not tuple:
        return _bad_type(kind)
    if len(row) != 4:
        return _reject(kind, BAD_LENGTH, f"a frame row of {len(row)} elements, not 4")
    sender, range_cm, bearing_rad, payload = row
    if type(sender) is not int or type(range_cm) is not float or type(bearing_rad) is not float:
        return _bad_type(kind)
    if type(payload) is not bytes:
        return _bad_type(kind)
    if not (isfinite(range_cm) and isfinite(bearing_rad)):
        return _reject(kind, NOT_FINITE, f"frame range {range_cm!r} cm, bearing {bearing_rad!r} rad")
    if not 0 <= sender <= ROBOT_ID_MAX:
        return _reject(kind, OUT_OF_RANGE, f"frame sender {sender} is outside 0..{ROBOT_ID_MAX}")
    if range_cm < 0.0:
        return _reject(kind, OUT_OF_RANGE, f"frame range {range_cm!r} cm is negative")
    return _reject(kind, BAD_LENGTH, f"a frame payload of {len(payload)} bytes, over the {MTU_BYTES}-byte MTU")


# --- sensor: world -> agent, once per step ------------------------------------------------------------------
# [step, tick, battery_soc, [[sender, range_cm, bearing_rad, payload], ...]{, [proximity_cm, ...]}]
# (the proximity readings only when there are some: without the sensor the envelope is the 4 elements it was)


def encode_sensor(step: int, inputs: TickInputs) -> bytes:
    obj = [step, inputs.tick, float(inputs.battery_soc), _frame_rows(inputs.frames)]
    if inputs.proximity_cm:
        obj.append([float(v) for v in inputs.proximity_cm])
    return pack(obj, "sensor")


def decode_sensor(data: object) -> tuple[int, TickInputs]:
    obj = unpack(data, "sensor", None)
    if len(obj) not in (4, 5):
        raise _reject("sensor", BAD_LENGTH, f"a sensor array of {len(obj)} elements, not 4 or 5")
    step, tick, battery_soc, rows = obj[:4]
    if type(step) is not int or type(tick) is not int or type(battery_soc) is not float:
        raise _bad_type("sensor")
    _check_step(step, "sensor")
    _check_step(tick, "sensor", "tick")
    _check_soc(battery_soc, "sensor")
    proximity = _proximity(obj[4]) if len(obj) == 5 else ()
    return step, TickInputs(tick, _frames_from_rows(rows, "sensor"), battery_soc, proximity)


def _proximity(value: Any) -> tuple[float, ...]:
    if type(value) is not tuple or not all(type(v) is float for v in value):
        raise _bad_type("sensor")
    if not 0 < len(value) <= PROXIMITY_RAYS_MAX:
        raise _reject("sensor", BAD_LENGTH, f"{len(value)} proximity readings, not 1..{PROXIMITY_RAYS_MAX}")
    if not all(isfinite(v) and v >= 0.0 for v in value):
        raise _reject("sensor", OUT_OF_RANGE, "a proximity reading that is not a finite distance >= 0")
    return value


# --- actuator: agent -> world, once per step ----------------------------------------------------------------
# [step, wheel_left_cm_s, wheel_right_cm_s, [broadcast, ...], processing_load, state, label]


def encode_actuator(step: int, outputs: TickOutputs) -> bytes:
    telemetry = outputs.telemetry
    obj = [
        step,
        float(outputs.wheel_left_cm_s),
        float(outputs.wheel_right_cm_s),
        outputs.broadcasts,
        bool(outputs.processing_load),
        telemetry.state,
        telemetry.label,
    ]
    return pack(obj, "actuator")


def decode_actuator(data: object) -> tuple[int, TickOutputs]:
    step, left, right, broadcasts, load, state, label = unpack(data, "actuator", 7)
    if not (
        type(step) is int
        and type(left) is float
        and type(right) is float
        and type(broadcasts) is tuple
        and type(load) is bool
        and type(state) is int
        and type(label) is int
    ):
        raise _bad_type("actuator")
    _check_step(step, "actuator")
    if not (isfinite(left) and isfinite(right)):
        raise _reject("actuator", NOT_FINITE, f"wheel speeds {left!r}, {right!r} cm/s")
    if len(broadcasts) > MAX_BROADCASTS:
        raise _reject("actuator", TOO_MANY_FRAMES, f"{len(broadcasts)} broadcasts, more than {MAX_BROADCASTS}")
    for payload in broadcasts:
        if type(payload) is not bytes:
            raise _bad_type("actuator")
        if len(payload) > MTU_BYTES:
            raise _reject("actuator", BAD_LENGTH, f"a broadcast of {len(payload)} bytes, over the MTU")
    _check_state_label(state, label, "actuator")
    return step, TickOutputs(left, right, broadcasts, load, Telemetry(state, label))


# --- radio rx batch: world -> agent, the frames delivered to one robot in the last few ms (real-time mode) -----
# [[sender, range_cm, bearing_rad, payload], ...]


def encode_radio_rx_batch(frames: Iterable[RadioFrame]) -> bytes:
    return pack(_frame_rows(frames), "radio rx batch")


def decode_radio_rx_batch(data: object) -> tuple[RadioFrame, ...]:
    return _frames_from_rows(unpack(data, "radio rx batch", None), "radio rx batch")


# --- radio tx: agent -> world, one raw radio frame (real-time mode) ------------------------------------------
# the frame's bytes themselves (protocol.radio), not msgpack: the world checks only what the radio could send


def decode_radio_tx(data: object) -> bytes:
    """The frame a robot broadcasts on its radio tx key: ``data`` as bytes, if it is bytes, a bytearray or a
    memoryview (anything else is ``bad_type``) no longer than the radio MTU.

    The world does not parse it (a medium carries a corrupt frame as the air would; receivers check the CRC).
    """
    if not isinstance(data, bytes | bytearray | memoryview):
        raise EnvelopeError(f"radio tx frame is {type(data).__name__}, not bytes", BAD_TYPE)
    if len(data) > MTU_BYTES:
        raise EnvelopeError(f"radio tx frame of {len(data)} bytes is over the {MTU_BYTES}-byte MTU", BAD_LENGTH)
    return bytes(data)


# --- telemetry: world -> loggers and viewers, per robot and step --------------------------------------------
# [step, robot_id, x_cm, y_cm, heading_rad, state, label, soc]


def encode_telemetry(
    step: int,
    robot_id: int,
    x_cm: float,
    y_cm: float,
    heading_rad: float,
    state: int,
    label: int,
    soc: float,
) -> bytes:
    obj = [step, robot_id, float(x_cm), float(y_cm), float(heading_rad), state, label, float(soc)]
    return pack(obj, "telemetry")


def decode_telemetry(data: object) -> TelemetryRecord:
    step, robot_id, x_cm, y_cm, heading_rad, state, label, soc = unpack(data, "telemetry", 8)
    if not (
        type(step) is int
        and type(robot_id) is int
        and type(x_cm) is float
        and type(y_cm) is float
        and type(heading_rad) is float
        and type(state) is int
        and type(label) is int
        and type(soc) is float
    ):
        raise _bad_type("telemetry")
    _check_step(step, "telemetry")
    if not 0 <= robot_id <= ROBOT_ID_MAX:
        raise _reject("telemetry", OUT_OF_RANGE, f"robot id {robot_id} is outside 0..{ROBOT_ID_MAX}")
    if not (isfinite(x_cm) and isfinite(y_cm) and isfinite(heading_rad)):
        raise _reject("telemetry", NOT_FINITE, f"pose {x_cm!r}, {y_cm!r}, {heading_rad!r}")
    _check_state_label(state, label, "telemetry")
    _check_soc(soc, "telemetry")
    return TelemetryRecord(step, robot_id, x_cm, y_cm, heading_rad, state, label, soc)
