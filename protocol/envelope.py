"""Envelopes: the frames the world and the robot processes exchange over Zenoh (msgpack arrays).

Theory of operation: in lockstep mode the world publishes one *sensor* envelope per robot and step (the
robot's :class:`~base.hal.TickInputs`, radio frames included) and waits for one *actuator* envelope back (its
:class:`~base.hal.TickOutputs`). In real-time mode the radio frames the world delivers to one robot travel
together, a few milliseconds' worth at a time, as one *radio rx batch* envelope. The world also publishes one
*telemetry* envelope per robot and step for loggers and viewers.

Every envelope is one msgpack array (never a map: positions, not names), floats as float64 and bytes as bin,
so every float survives bit for bit (negative zero, infinities and NaN included) and a run over Zenoh
reproduces the in-process run exactly. protocol/SPEC.md lists every array. Encoders coerce float fields with
``float()`` (an int or a numpy scalar goes out as float64) and raise :class:`EnvelopeError` for a value
msgpack cannot carry (an int beyond 64 bits). Decoders check the type of every element and raise
:class:`EnvelopeError`, and only that, for bytes that are not a well-formed envelope of the expected kind.

No transport here: key expressions live in :mod:`protocol.keys`, sessions in deploy/. Imports msgpack and
the HAL dataclasses of :mod:`base.hal`; never zenoh, pymunk or numpy.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, NamedTuple

import msgpack

from base.hal import RadioFrame, Telemetry, TickInputs, TickOutputs


class EnvelopeError(ValueError):
    """Bytes that are not a well-formed envelope, or a value an envelope cannot carry."""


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


def _pack(obj: list[Any], kind: str) -> bytes:
    try:
        data: bytes = msgpack.packb(obj, use_bin_type=True)
    except (OverflowError, TypeError, ValueError) as err:
        raise EnvelopeError(f"cannot encode {kind} envelope: {err}") from None
    return data


def _unpack(data: bytes, kind: str, length: int | None) -> tuple[Any, ...]:
    """The msgpack array in ``data`` (of ``length`` elements, unless ``None``), as a tuple."""
    try:
        obj = msgpack.unpackb(data, raw=False, use_list=False)
    except Exception as err:  # msgpack raises several types for malformed input
        raise EnvelopeError(f"{kind} envelope is not msgpack: {err}") from None
    if type(obj) is not tuple:
        raise EnvelopeError(f"{kind} envelope is not an array")
    if length is not None and len(obj) != length:
        raise EnvelopeError(f"{kind} envelope is not an array of {length}")
    return obj


def _bad(kind: str) -> EnvelopeError:
    return EnvelopeError(f"{kind} envelope has an element of the wrong type")


def _frame_rows(frames: Iterable[RadioFrame]) -> list[list[Any]]:
    return [[frame.sender, float(frame.range_cm), float(frame.bearing_rad), frame.payload] for frame in frames]


def _frames_from_rows(rows: Any, kind: str) -> tuple[RadioFrame, ...]:
    """The frames of an array of ``[sender, range_cm, bearing_rad, payload]`` rows (one loop, checks inline)."""
    if type(rows) is not tuple:
        raise _bad(kind)
    frames: list[RadioFrame] = []
    append = frames.append
    for row in rows:
        if type(row) is not tuple or len(row) != 4:
            raise _bad(kind)
        sender, range_cm, bearing_rad, payload = row
        if type(sender) is not int or type(range_cm) is not float or type(bearing_rad) is not float:
            raise _bad(kind)
        if type(payload) is not bytes:
            raise _bad(kind)
        append(RadioFrame(sender, range_cm, bearing_rad, payload))
    return tuple(frames)


# --- sensor: world -> agent, once per step ------------------------------------------------------------------
# [step, tick, battery_soc, [[sender, range_cm, bearing_rad, payload], ...]]


def encode_sensor(step: int, inputs: TickInputs) -> bytes:
    return _pack([step, inputs.tick, float(inputs.battery_soc), _frame_rows(inputs.frames)], "sensor")


def decode_sensor(data: bytes) -> tuple[int, TickInputs]:
    step, tick, battery_soc, rows = _unpack(data, "sensor", 4)
    if type(step) is not int or type(tick) is not int or type(battery_soc) is not float:
        raise _bad("sensor")
    return step, TickInputs(tick, _frames_from_rows(rows, "sensor"), battery_soc)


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
    return _pack(obj, "actuator")


def decode_actuator(data: bytes) -> tuple[int, TickOutputs]:
    step, left, right, broadcasts, load, state, label = _unpack(data, "actuator", 7)
    if not (
        type(step) is int
        and type(left) is float
        and type(right) is float
        and type(broadcasts) is tuple
        and type(load) is bool
        and type(state) is int
        and type(label) is int
    ):
        raise _bad("actuator")
    for payload in broadcasts:
        if type(payload) is not bytes:
            raise _bad("actuator")
    return step, TickOutputs(left, right, broadcasts, load, Telemetry(state, label))


# --- radio rx batch: world -> agent, the frames delivered to one robot in the last few ms (real-time mode) -----
# [[sender, range_cm, bearing_rad, payload], ...]


def encode_radio_rx_batch(frames: Iterable[RadioFrame]) -> bytes:
    return _pack(_frame_rows(frames), "radio rx batch")


def decode_radio_rx_batch(data: bytes) -> tuple[RadioFrame, ...]:
    return _frames_from_rows(_unpack(data, "radio rx batch", None), "radio rx batch")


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
    return _pack(obj, "telemetry")


def decode_telemetry(data: bytes) -> TelemetryRecord:
    step, robot_id, x_cm, y_cm, heading_rad, state, label, soc = _unpack(data, "telemetry", 8)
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
        raise _bad("telemetry")
    return TelemetryRecord(step, robot_id, x_cm, y_cm, heading_rad, state, label, soc)
