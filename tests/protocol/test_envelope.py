"""Envelopes: exact round trips (floats bit for bit), golden bytes, and EnvelopeError for every malformed input."""

from __future__ import annotations

import contextlib
import dataclasses
import struct
from collections.abc import Callable
from typing import Any

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st

from base.hal import RadioFrame, Telemetry, TickInputs, TickOutputs
from protocol import checks, envelope
from protocol.envelope import EnvelopeError, TelemetryRecord
from protocol.radio import MTU_BYTES, ROBOT_ID_MAX, STATE_MAX

# The valid domain of every field (protocol/checks.py); tests/protocol/test_envelope_checks.py covers the rest.
steps = st.integers(min_value=0, max_value=checks.STEP_MAX)
robot_ids = st.integers(min_value=0, max_value=ROBOT_ID_MAX)
states = st.integers(min_value=checks.TELEMETRY_STATE_MIN, max_value=STATE_MAX)
labels = st.integers(min_value=checks.LABEL_MIN, max_value=checks.LABEL_FIELD_MAX)
floats = st.floats(allow_nan=False, allow_infinity=False)  # negative zero, subnormals and the largest included
ranges = st.floats(min_value=-0.0, allow_infinity=False)
payloads = st.binary(max_size=MTU_BYTES)
radio_frames = st.builds(RadioFrame, robot_ids, ranges, floats, payloads)
tick_inputs = st.builds(TickInputs, steps, st.lists(radio_frames, max_size=20).map(tuple), floats)
tick_outputs = st.builds(
    TickOutputs,
    floats,
    floats,
    st.lists(payloads, max_size=8).map(tuple),
    st.booleans(),
    st.builds(Telemetry, states, labels),
)
telemetry_records = st.builds(TelemetryRecord, steps, robot_ids, floats, floats, floats, states, labels, floats)
ints64 = st.integers(min_value=-(2**63), max_value=2**64 - 1)  # everything msgpack carries


def exact(value: Any) -> Any:
    """``value`` with every float replaced by its bit pattern, so NaN and -0.0 compare exactly."""
    if type(value) is float:
        return ("float", struct.pack(">d", value))
    if isinstance(value, tuple):
        return (type(value).__name__, tuple(exact(v) for v in value))
    if dataclasses.is_dataclass(value):
        fields = dataclasses.fields(value)
        return (type(value).__name__, tuple(exact(getattr(value, f.name)) for f in fields))
    return (type(value).__name__, value)


# --- round trips ---------------------------------------------------------------------------------------------


@given(steps, tick_inputs)
def test_sensor_round_trips_exactly(step: int, inputs: TickInputs) -> None:
    assert exact(envelope.decode_sensor(envelope.encode_sensor(step, inputs))) == exact((step, inputs))


@given(steps, tick_outputs)
def test_actuator_round_trips_exactly(step: int, outputs: TickOutputs) -> None:
    assert exact(envelope.decode_actuator(envelope.encode_actuator(step, outputs))) == exact((step, outputs))


@given(st.lists(radio_frames, max_size=40).map(tuple))
def test_radio_rx_batch_round_trips_exactly(frames: tuple[RadioFrame, ...]) -> None:
    assert exact(envelope.decode_radio_rx_batch(envelope.encode_radio_rx_batch(frames))) == exact(frames)


def test_a_decoded_frame_is_the_one_radio_frame_makes_and_as_frozen() -> None:
    # the codec fills a frame's slots directly (base/hal.py); the result must be a RadioFrame like any other
    made = RadioFrame(7, 1.5, -0.5, b"ab")
    decoded = envelope.decode_radio_rx_batch(envelope.encode_radio_rx_batch([made]))[0]
    assert (
        type(decoded) is RadioFrame and decoded == made and hash(decoded) == hash(made) and repr(decoded) == repr(made)
    )
    with pytest.raises(dataclasses.FrozenInstanceError):
        decoded.sender = 1  # type: ignore[misc]


def test_a_radio_rx_batch_takes_any_iterable_of_frames() -> None:
    frames = [RadioFrame(1, 2, 3, b"\x01"), RadioFrame(4, 5.0, 6.0, b"")]
    assert envelope.encode_radio_rx_batch(iter(frames)) == envelope.encode_radio_rx_batch(tuple(frames))
    assert exact(envelope.decode_radio_rx_batch(envelope.encode_radio_rx_batch(frames))[0]) == exact(
        RadioFrame(1, 2.0, 3.0, b"\x01")
    )


@given(telemetry_records)
def test_telemetry_round_trips_exactly(record: TelemetryRecord) -> None:
    assert exact(envelope.decode_telemetry(envelope.encode_telemetry(*record))) == exact(record)


def test_int_valued_floats_go_out_as_floats() -> None:
    _step, inputs = envelope.decode_sensor(envelope.encode_sensor(1, TickInputs(1, (RadioFrame(2, 3, 0, b""),), 1)))
    assert type(inputs.battery_soc) is float
    assert type(inputs.frames[0].range_cm) is float
    assert exact(inputs) == exact(TickInputs(1, (RadioFrame(2, 3.0, 0.0, b""),), 1.0))


# --- golden bytes: compact arrays, float64, bin ---------------------------------------------------------------

F64_ZERO = b"\xcb" + bytes(8)
F64_ONE = b"\xcb\x3f\xf0" + bytes(6)
F64_ONE_AND_HALF = b"\xcb\x3f\xf8" + bytes(6)
F64_NEGATIVE_ZERO = b"\xcb\x80" + bytes(7)


def test_golden_radio_rx_batch() -> None:
    # fixarray(2) of frames, each a fixarray(4): sender, range_cm, bearing_rad, payload (bin 8)
    first = b"\x94\x03" + F64_ONE_AND_HALF + F64_NEGATIVE_ZERO + b"\xc4\x01\x01"
    second = b"\x94\xcd\x01\x00" + F64_ZERO + F64_ONE + b"\xc4\x00"
    frames = (RadioFrame(3, 1.5, -0.0, b"\x01"), RadioFrame(256, 0.0, 1.0, b""))
    wire = b"\x92" + first + second
    assert envelope.encode_radio_rx_batch(frames) == wire
    assert exact(envelope.decode_radio_rx_batch(wire)) == exact(frames)
    assert envelope.encode_radio_rx_batch(()) == b"\x90"
    assert envelope.decode_radio_rx_batch(b"\x90") == ()


def test_golden_sensor() -> None:
    # fixarray(4): step, tick, battery_soc, fixarray of frames
    frame = b"\x94\x02" + F64_ONE + F64_ZERO + b"\xc4\x00"
    wire = b"\x94\xcd\x01\x00\x07" + F64_ONE + b"\x91" + frame
    inputs = TickInputs(7, (RadioFrame(2, 1.0, 0.0, b""),), 1.0)
    assert envelope.encode_sensor(256, inputs) == wire
    assert envelope.decode_sensor(wire) == (256, inputs)


def test_golden_actuator() -> None:
    # fixarray(7): step, wheel_left, wheel_right, broadcasts, processing_load, state, label
    wire = b"\x97\x07" + F64_ZERO + F64_ONE + b"\x91\xc4\x03\x02\x00\x03" + b"\xc3\x03\xff"
    outputs = TickOutputs(0.0, 1.0, (b"\x02\x00\x03",), True, Telemetry(3, -1))
    assert envelope.encode_actuator(7, outputs) == wire
    assert envelope.decode_actuator(wire) == (7, outputs)


def test_golden_telemetry() -> None:
    # fixarray(8): step, robot_id, x_cm, y_cm, heading_rad, state, label, soc
    wire = b"\x98\x00\x05" + F64_ONE + F64_NEGATIVE_ZERO + F64_ZERO + b"\x00\xff" + F64_ONE_AND_HALF
    record = TelemetryRecord(0, 5, 1.0, -0.0, 0.0, 0, -1, 1.5)
    assert envelope.encode_telemetry(*record) == wire
    assert exact(envelope.decode_telemetry(wire)) == exact(record)


# --- errors ---------------------------------------------------------------------------------------------------

DECODERS: list[Callable[[bytes], object]] = [
    envelope.decode_sensor,
    envelope.decode_actuator,
    envelope.decode_radio_rx_batch,
    envelope.decode_telemetry,
]
DECODER_IDS = ["sensor", "actuator", "radio_rx_batch", "telemetry"]
REENCODERS: list[Callable[[Any], bytes]] = [
    lambda decoded: envelope.encode_sensor(*decoded),
    lambda decoded: envelope.encode_actuator(*decoded),
    envelope.encode_radio_rx_batch,
    lambda decoded: envelope.encode_telemetry(*decoded),
]

VALID = [
    envelope.encode_sensor(3, TickInputs(3, (RadioFrame(1, 2.0, 3.0, b"\x01\x02"),), 0.5)),
    envelope.encode_actuator(3, TickOutputs(1.0, -1.0, (b"\x01", b""), False, Telemetry(1, 2))),
    envelope.encode_radio_rx_batch([RadioFrame(1, 2.0, 3.0, b"\x01\x02"), RadioFrame(4, 5.0, 6.0, b"")]),
    envelope.encode_telemetry(3, 1, 0.0, 1.0, 2.0, 3, 4, 0.5),
]


@pytest.mark.parametrize(
    "encode",
    [
        lambda: envelope.encode_sensor(2**64, TickInputs(0, (), 1.0)),
        lambda: envelope.encode_sensor(0, TickInputs(-(2**63) - 1, (), 1.0)),
        lambda: envelope.encode_actuator(0, TickOutputs(0.0, 0.0, (), False, Telemetry(2**70, 0))),
        lambda: envelope.encode_radio_rx_batch([RadioFrame(1, 0.0, 0.0, b""), RadioFrame(2**64, 0.0, 0.0, b"")]),
        lambda: envelope.encode_telemetry(0, 0, 0.0, 0.0, 0.0, 0, -(2**64), 0.0),
        lambda: envelope.encode_actuator(0, TickOutputs(0.0, 0.0, (object(),), False, Telemetry(0, 0))),  # type: ignore[arg-type]
    ],
)
def test_values_an_envelope_cannot_carry_raise_envelope_error(encode: Callable[[], bytes]) -> None:
    with pytest.raises(EnvelopeError):
        encode()


@pytest.mark.parametrize("decode", DECODERS, ids=DECODER_IDS)
@given(data=st.binary(max_size=64))
def test_any_bytes_decode_or_raise_envelope_error(decode: Callable[[bytes], object], data: bytes) -> None:
    with contextlib.suppress(EnvelopeError):
        decode(data)


msgpack_values = st.recursive(
    st.none() | st.booleans() | ints64 | st.floats() | st.text(max_size=4) | st.binary(max_size=4),
    lambda inner: st.lists(inner, max_size=9) | st.dictionaries(st.text(max_size=3), inner, max_size=3),
    max_leaves=24,
)


@pytest.mark.parametrize(("decode", "reencode"), list(zip(DECODERS, REENCODERS, strict=True)), ids=DECODER_IDS)
@given(value=msgpack_values)
def test_any_msgpack_value_decodes_or_raises_envelope_error(
    decode: Callable[[bytes], object], reencode: Callable[[Any], bytes], value: object
) -> None:
    data = msgpack.packb(value, use_bin_type=True)
    try:
        decoded = decode(data)
    except EnvelopeError:
        return
    assert reencode(decoded) == data


@pytest.mark.parametrize(("decode", "wire"), list(zip(DECODERS, VALID, strict=True)), ids=DECODER_IDS)
def test_truncation_and_trailing_junk_raise_envelope_error(decode: Callable[[bytes], object], wire: bytes) -> None:
    decode(wire)
    for cut in range(len(wire)):
        with pytest.raises(EnvelopeError):
            decode(wire[:cut])
    for junk in (b"\x00", b"\xc0", wire):
        with pytest.raises(EnvelopeError):
            decode(wire + junk)


@pytest.mark.parametrize(("decode", "name"), list(zip(DECODERS, DECODER_IDS, strict=True)), ids=DECODER_IDS)
def test_another_kind_of_envelope_raises_envelope_error(decode: Callable[[bytes], object], name: str) -> None:
    for other_name, wire in zip(DECODER_IDS, VALID, strict=True):
        if other_name != name:
            with pytest.raises(EnvelopeError):
                decode(wire)


@pytest.mark.parametrize("decode", DECODERS, ids=DECODER_IDS)
@pytest.mark.parametrize(
    "data",
    [
        b"\x91" * 100_000 + b"\xc0",  # nested too deep
        b"\xc1",  # never used in msgpack
        b"\xd4\x01\x00",  # an ext type
        b"\xa1\xff",  # invalid UTF-8 in a str
        b"\x81\x01\x02",  # a map with an int key
        msgpack.packb([1, 2, 1.0, [[1, 2.0, 3.0, "not bin"]]], use_bin_type=True),
        msgpack.packb([1, True, 1.0, []], use_bin_type=True),  # a bool is not an int
        msgpack.packb([1, 2, 1, []], use_bin_type=True),  # an int is not a float
        msgpack.packb([1, 0.0, 0.0, [1], False, 0, 0], use_bin_type=True),
        msgpack.packb([1, 0.0, 0.0, [], 0, 0, 0], use_bin_type=True),  # an int is not a bool
    ],
    ids=lambda data: data[:12].hex(),
)
def test_malformed_envelopes_raise_envelope_error(decode: Callable[[bytes], object], data: bytes) -> None:
    with pytest.raises(EnvelopeError):
        decode(data)


@pytest.mark.parametrize(
    "rows",
    [
        {},  # a map, not an array
        7,  # not an array at all
        [[1, 2.0, 3.0]],  # a row of three
        [[1, 2.0, 3.0, b"", 5]],  # a row of five
        [[1, 2.0, 3.0, b""], [1, 2.0, 3.0, "not bin"]],  # the second row is bad
        [[True, 2.0, 3.0, b""]],  # a bool is not an int
        [[1, 2, 3.0, b""]],  # an int is not a float
        [[1, 2.0, None, b""]],
        [1],  # a bare int where a row belongs
    ],
    ids=repr,
)
def test_malformed_radio_rx_batches_raise_envelope_error(rows: object) -> None:
    with pytest.raises(EnvelopeError):
        envelope.decode_radio_rx_batch(msgpack.packb(rows, use_bin_type=True))


def test_envelope_error_is_a_value_error() -> None:
    assert issubclass(EnvelopeError, ValueError)


@pytest.mark.parametrize(("decode", "wire"), list(zip(DECODERS, VALID, strict=True)), ids=DECODER_IDS)
@given(data=st.data())
def test_corrupted_envelopes_decode_or_raise_envelope_error(
    decode: Callable[[bytes], object], wire: bytes, data: st.DataObject
) -> None:
    corrupted = bytearray(wire)
    for _ in range(data.draw(st.integers(min_value=1, max_value=3))):
        corrupted[data.draw(st.integers(min_value=0, max_value=len(wire) - 1))] = data.draw(
            st.integers(min_value=0, max_value=255)
        )
    with contextlib.suppress(EnvelopeError):
        decode(bytes(corrupted))
