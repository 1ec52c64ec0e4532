"""Decoders trust nothing: every rejection reason reachable, the limits exact, any input decoded or rejected by reason.

Also the world's acceptance check of a robot's outputs (``check_outputs``) and the reasons of a bad radio frame.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import Any

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st

from base.hal import RadioFrame, Telemetry, TickInputs, TickOutputs
from protocol import checks, envelope, radio
from protocol.checks import MAX_BROADCASTS, MAX_ENVELOPE_BYTES, MAX_FRAMES, REASONS, STEP_MAX, check_outputs
from protocol.envelope import EnvelopeError
from protocol.radio import MTU_BYTES, ROBOT_ID_MAX, RemoteProtocolError

NAN, INF = math.nan, math.inf
DECODERS: dict[str, Callable[[object], object]] = {
    "sensor": envelope.decode_sensor,
    "actuator": envelope.decode_actuator,
    "radio_rx_batch": envelope.decode_radio_rx_batch,
    "telemetry": envelope.decode_telemetry,
    "radio_tx": envelope.decode_radio_tx,
}


def packed(obj: object) -> bytes:
    return bytes(msgpack.packb(obj, use_bin_type=True))


ROW = [1, 2.0, 3.0, b"\x01"]
SENSOR = [3, 3, 0.5, [ROW]]
ACTUATOR = [3, 1.0, -1.0, [b"\x01"], False, 1, 2]
TELEMETRY = [3, 1, 0.0, 1.0, 2.0, 3, 4, 0.5]


def with_(base: list[Any], index: int, value: Any) -> bytes:
    copy = list(base)
    copy[index] = value
    return packed(copy)


def row_with(index: int, value: Any) -> list[Any]:
    row = list(ROW)
    row[index] = value
    return row


# (decoder, bytes, reason): at least one line for every reason each decoder can give
REJECTIONS: list[tuple[str, bytes, str]] = [
    # before parsing, and parsing
    ("sensor", bytes(MAX_ENVELOPE_BYTES + 1), "too_large"),
    ("sensor", b"\xc1", "not_msgpack"),
    ("sensor", packed(SENSOR) + b"\x00", "not_msgpack"),
    ("actuator", packed(ACTUATOR)[:-1], "not_msgpack"),
    ("telemetry", b"\x91" * 100_000 + b"\xc0", "not_msgpack"),
    ("radio_rx_batch", b"\xa1\xff", "not_msgpack"),
    # the envelope's shape
    ("sensor", packed({"step": 3}), "bad_type"),
    ("telemetry", packed(7), "bad_type"),
    ("sensor", packed(SENSOR[:3]), "bad_length"),
    ("actuator", packed([*ACTUATOR, 0]), "bad_length"),
    ("telemetry", packed(TELEMETRY[:7]), "bad_length"),
    # element types
    ("sensor", with_(SENSOR, 0, True), "bad_type"),
    ("sensor", with_(SENSOR, 2, 1), "bad_type"),
    ("actuator", with_(ACTUATOR, 1, 1), "bad_type"),
    ("actuator", with_(ACTUATOR, 3, ["not bin"]), "bad_type"),
    ("actuator", with_(ACTUATOR, 4, 0), "bad_type"),
    ("telemetry", with_(TELEMETRY, 7, None), "bad_type"),
    ("radio_rx_batch", packed([[1, 2.0, 3.0, "not bin"]]), "bad_type"),
    ("radio_rx_batch", packed([7]), "bad_type"),
    ("radio_rx_batch", packed([[1, 2.0, 3.0]]), "bad_length"),
    # floats
    ("sensor", with_(SENSOR, 2, NAN), "not_finite"),
    ("sensor", with_(SENSOR, 3, [row_with(1, INF)]), "not_finite"),
    ("radio_rx_batch", packed([row_with(2, -INF)]), "not_finite"),
    ("actuator", with_(ACTUATOR, 1, NAN), "not_finite"),
    ("actuator", with_(ACTUATOR, 2, -INF), "not_finite"),
    ("telemetry", with_(TELEMETRY, 2, INF), "not_finite"),
    ("telemetry", with_(TELEMETRY, 4, NAN), "not_finite"),
    ("telemetry", with_(TELEMETRY, 7, NAN), "not_finite"),
    # ranges
    ("sensor", with_(SENSOR, 0, -1), "out_of_range"),
    ("sensor", with_(SENSOR, 0, STEP_MAX + 1), "out_of_range"),
    ("sensor", with_(SENSOR, 1, -1), "out_of_range"),
    ("sensor", with_(SENSOR, 3, [row_with(0, ROBOT_ID_MAX + 1)]), "out_of_range"),
    ("radio_rx_batch", packed([row_with(0, -1)]), "out_of_range"),
    ("radio_rx_batch", packed([row_with(1, -1.0)]), "out_of_range"),
    ("actuator", with_(ACTUATOR, 0, 2**63), "out_of_range"),
    ("actuator", with_(ACTUATOR, 5, 7), "out_of_range"),
    ("actuator", with_(ACTUATOR, 5, -2), "out_of_range"),
    ("actuator", with_(ACTUATOR, 6, 0x10000), "out_of_range"),
    ("actuator", with_(ACTUATOR, 6, -2), "out_of_range"),
    ("telemetry", with_(TELEMETRY, 0, -(2**63)), "out_of_range"),
    ("telemetry", with_(TELEMETRY, 1, ROBOT_ID_MAX + 1), "out_of_range"),
    ("telemetry", with_(TELEMETRY, 5, 7), "out_of_range"),
    ("telemetry", with_(TELEMETRY, 6, -2), "out_of_range"),
    # payloads and counts
    ("sensor", with_(SENSOR, 3, [row_with(3, bytes(MTU_BYTES + 1))]), "bad_length"),
    ("actuator", with_(ACTUATOR, 3, [bytes(MTU_BYTES + 1)]), "bad_length"),
    ("actuator", with_(ACTUATOR, 3, [b""] * (MAX_BROADCASTS + 1)), "too_many_frames"),
    ("sensor", with_(SENSOR, 3, [[0, 0.0, 0.0, b""]] * (MAX_FRAMES + 1)), "too_many_frames"),
    ("radio_rx_batch", packed([[0, 0.0, 0.0, b""]] * (MAX_FRAMES + 1)), "too_many_frames"),
    # radio tx: raw frames
    ("radio_tx", bytes(MTU_BYTES + 1), "bad_length"),
]


@pytest.mark.parametrize(("kind", "data", "reason"), REJECTIONS, ids=[f"{k}-{r}" for k, _, r in REJECTIONS])
def test_each_rejection_names_its_reason(kind: str, data: bytes, reason: str) -> None:
    with pytest.raises(EnvelopeError) as caught:
        DECODERS[kind](data)
    assert caught.value.reason == reason


def test_every_decoding_reason_is_reachable_and_documented() -> None:
    reached = {reason for _, _, reason in REJECTIONS}
    assert reached == set(REASONS) - {"unencodable", "too_fast"}  # those two come from encoders / check_outputs
    with pytest.raises(EnvelopeError) as caught:
        envelope.decode_radio_tx("text")
    assert caught.value.reason == "bad_type"
    with pytest.raises(EnvelopeError) as caught:
        envelope.encode_sensor(2**64, TickInputs(0, (), 1.0))
    assert caught.value.reason == "unencodable"


GOOD = {
    "sensor": packed(SENSOR),
    "actuator": packed(ACTUATOR),
    "radio_rx_batch": packed([ROW]),
    "telemetry": packed(TELEMETRY),
    "radio_tx": b"\x01",
}


@pytest.mark.parametrize("kind", sorted(DECODERS))
def test_every_decoder_takes_any_buffer_and_names_anything_else_bad_type(kind: str) -> None:
    """The same in the compiled build (protocol/envelope.py is compiled by make install) as in pure Python: a
    bytearray or memoryview decodes as its bytes do, a str is an EnvelopeError, never a TypeError."""
    decode = DECODERS[kind]
    good = GOOD[kind]
    assert decode(bytearray(good)) == decode(good) == decode(memoryview(good))
    for bad in ("text", None, 3):
        with pytest.raises(EnvelopeError) as caught:
            decode(bad)
        assert caught.value.reason == "bad_type"


def test_the_valid_neighbours_of_every_limit_decode() -> None:
    assert envelope.decode_sensor(with_(SENSOR, 0, STEP_MAX))[0] == STEP_MAX
    assert envelope.decode_sensor(with_(SENSOR, 3, [row_with(0, ROBOT_ID_MAX)]))[1].frames[0].sender == ROBOT_ID_MAX
    assert envelope.decode_sensor(with_(SENSOR, 3, [row_with(3, bytes(MTU_BYTES))]))[1].frames[0].payload == bytes(
        MTU_BYTES
    )
    assert envelope.decode_radio_rx_batch(packed([row_with(1, -0.0)]))[0].range_cm == 0.0
    _, outputs = envelope.decode_actuator(packed([0, -0.0, 5e-324, [b""] * MAX_BROADCASTS, True, -1, -1]))
    assert outputs.telemetry == Telemetry(-1, -1)
    assert len(outputs.broadcasts) == MAX_BROADCASTS
    assert envelope.decode_actuator(with_(ACTUATOR, 5, 6))[1].telemetry.state == 6
    assert envelope.decode_actuator(with_(ACTUATOR, 6, 0xFFFF))[1].telemetry.label == 0xFFFF
    assert envelope.decode_telemetry(with_(TELEMETRY, 7, 1.5)).soc == 1.5  # any finite reading (golden telemetry)
    assert envelope.decode_radio_tx(bytes(MTU_BYTES)) == bytes(MTU_BYTES)
    assert envelope.decode_radio_tx(b"") == b""


@pytest.mark.parametrize("side", [1, 2])
@pytest.mark.parametrize("speed", [NAN, INF, -INF, -NAN])
def test_nan_and_infinite_wheel_speeds_are_rejected(side: int, speed: float) -> None:
    outputs = TickOutputs(0.0, 0.0, (), False, Telemetry(0, -1))
    wire = envelope.encode_actuator(1, outputs)
    bad = msgpack.unpackb(wire, use_list=True)
    bad[side] = speed
    with pytest.raises(EnvelopeError) as caught:
        envelope.decode_actuator(packed(bad))
    assert caught.value.reason == "not_finite"
    left, right = (speed, 0.0) if side == 1 else (0.0, speed)
    assert check_outputs(TickOutputs(left, right, (), False, Telemetry(0, -1)), 25.0) == "not_finite"


def test_the_largest_envelope_fits_the_size_limit() -> None:
    frame = RadioFrame(ROBOT_ID_MAX, 1e300, -1e300, bytes(MTU_BYTES))
    wire = envelope.encode_sensor(STEP_MAX, TickInputs(STEP_MAX, (frame,) * MAX_FRAMES, 1.0))
    assert len(wire) == MAX_ENVELOPE_BYTES
    assert len(envelope.decode_sensor(wire)[1].frames) == MAX_FRAMES


# --- properties -----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", list(DECODERS))
@given(data=st.binary(max_size=80))
def test_any_bytes_decode_or_raise_with_a_known_reason(kind: str, data: bytes) -> None:
    try:
        DECODERS[kind](data)
    except EnvelopeError as err:
        assert err.reason in REASONS


VALID = {
    "sensor": packed(SENSOR),
    "actuator": packed(ACTUATOR),
    "radio_rx_batch": packed([ROW, [4, 5.0, 6.0, b""]]),
    "telemetry": packed(TELEMETRY),
}
SPECIALS: st.SearchStrategy[Any] = st.sampled_from(
    [NAN, INF, -INF, -0.0, 5e-324, 1.7976931348623157e308, -1, 2**31, 2**64 - 1, True, None, "s", b"x" * 11, [], {}]
)


def mutate(obj: Any, data: st.DataObject) -> Any:
    """``obj`` with one element somewhere replaced by a special value (or, for an array, grown or shrunk)."""
    if isinstance(obj, list) and obj and data.draw(st.booleans()):
        i = data.draw(st.integers(0, len(obj) - 1))
        return [*obj[:i], mutate(obj[i], data), *obj[i + 1 :]]
    if isinstance(obj, list) and data.draw(st.booleans()):
        shrink: bool = bool(obj) and data.draw(st.booleans())
        return obj[:-1] if shrink else [*obj, data.draw(SPECIALS)]
    return data.draw(SPECIALS)


@pytest.mark.parametrize("kind", list(VALID))
@given(data=st.data())
def test_mutated_envelopes_decode_or_raise_with_a_known_reason(kind: str, data: st.DataObject) -> None:
    wire = packed(mutate(msgpack.unpackb(VALID[kind], use_list=True), data))
    try:
        DECODERS[kind](wire)
    except EnvelopeError as err:
        assert err.reason in REASONS


# The whole domain of each field, valid or not; ``violations`` says which reasons a value may be rejected for.
any_ints = st.integers(min_value=-(2**63), max_value=2**64 - 1)
any_floats = st.floats()


def bits(value: float) -> bytes:
    return struct.pack(">d", value)


def int_reasons(value: int, low: int, high: int) -> set[str]:
    return set() if low <= value <= high else {"out_of_range"}


def float_reasons(*values: float) -> set[str]:
    return set() if all(math.isfinite(v) for v in values) else {"not_finite"}


@given(any_ints, any_floats, any_floats, st.lists(st.binary(max_size=12), max_size=3), any_ints, any_ints)
def test_an_actuator_envelope_round_trips_exactly_or_is_rejected_for_what_is_wrong(
    step: int, left: float, right: float, broadcasts: list[bytes], state: int, label: int
) -> None:
    outputs = TickOutputs(left, right, tuple(broadcasts), False, Telemetry(state, label))
    wrong = int_reasons(step, 0, STEP_MAX) | float_reasons(left, right)
    wrong |= int_reasons(state, -1, 6) | int_reasons(label, -1, 0xFFFF)
    wrong |= {"bad_length"} if any(len(b) > MTU_BYTES for b in broadcasts) else set()
    wire = envelope.encode_actuator(step, outputs)
    try:
        got_step, got = envelope.decode_actuator(wire)
    except EnvelopeError as err:
        assert err.reason in wrong
        return
    assert not wrong
    assert got_step == step
    assert (bits(got.wheel_left_cm_s), bits(got.wheel_right_cm_s)) == (bits(left), bits(right))
    assert got == outputs


@given(any_ints, any_ints, any_floats, any_floats, any_floats, any_ints, any_ints, any_floats)
def test_a_telemetry_envelope_round_trips_exactly_or_is_rejected_for_what_is_wrong(
    step: int, robot_id: int, x: float, y: float, heading: float, state: int, label: int, soc: float
) -> None:
    wrong = int_reasons(step, 0, STEP_MAX) | int_reasons(robot_id, 0, ROBOT_ID_MAX)
    wrong |= float_reasons(x, y, heading, soc) | int_reasons(state, -1, 6) | int_reasons(label, -1, 0xFFFF)
    try:
        got = envelope.decode_telemetry(envelope.encode_telemetry(step, robot_id, x, y, heading, state, label, soc))
    except EnvelopeError as err:
        assert err.reason in wrong
        return
    assert not wrong
    assert [bits(v) for v in (got.x_cm, got.y_cm, got.heading_rad, got.soc)] == [bits(v) for v in (x, y, heading, soc)]


@given(
    any_ints,
    any_ints,
    any_floats,
    st.lists(st.tuples(any_ints, any_floats, any_floats, st.binary(max_size=12)), max_size=4),
)
def test_a_sensor_envelope_round_trips_exactly_or_is_rejected_for_what_is_wrong(
    step: int, tick: int, soc: float, rows: list[tuple[int, float, float, bytes]]
) -> None:
    frames = tuple(RadioFrame(*row) for row in rows)
    wrong = int_reasons(step, 0, STEP_MAX) | int_reasons(tick, 0, STEP_MAX) | float_reasons(soc)
    for sender, range_cm, bearing_rad, payload in rows:
        wrong |= int_reasons(sender, 0, ROBOT_ID_MAX) | float_reasons(range_cm, bearing_rad)
        wrong |= {"out_of_range"} if range_cm < 0.0 else set()
        wrong |= {"bad_length"} if len(payload) > MTU_BYTES else set()
    try:
        got_step, got = envelope.decode_sensor(envelope.encode_sensor(step, TickInputs(tick, frames, soc)))
    except EnvelopeError as err:
        assert err.reason in wrong
        return
    assert not wrong
    assert (got_step, got.tick, bits(got.battery_soc)) == (step, tick, bits(soc))
    assert [(f.sender, bits(f.range_cm), bits(f.bearing_rad), f.payload) for f in got.frames] == [
        (s, bits(r), bits(b), p) for s, r, b, p in rows
    ]


# --- check_outputs: the world's limits ---------------------------------------------------------------------------


def outputs_of(left: Any = 0.0, right: Any = 0.0, broadcasts: Any = (), load: Any = False, state: Any = 0) -> Any:
    return TickOutputs(left, right, broadcasts, load, Telemetry(state, -1))


@pytest.mark.parametrize(
    ("outputs", "reason"),
    [
        (outputs_of(25.0, -25.0), None),
        (outputs_of(25.0 * (1 + 1e-12), 0), None),  # a speed scaled down to the limit, one rounding step above
        (outputs_of(3, -3, (b"\x01" * MTU_BYTES,) * MAX_BROADCASTS, True), None),  # an int speed is a number
        (outputs_of(25.01, 0.0), "too_fast"),
        (outputs_of(0.0, -26.0), "too_fast"),
        (outputs_of(10**400, 0.0), "too_fast"),  # beyond every float: compared, never converted
        (outputs_of(NAN, 0.0), "not_finite"),
        (outputs_of(0.0, -INF), "not_finite"),
        (outputs_of(True, 0.0), "bad_type"),
        (outputs_of("1", 0.0), "bad_type"),
        (outputs_of(broadcasts=[b"\x01"]), "bad_type"),
        (outputs_of(broadcasts=("x",)), "bad_type"),
        (outputs_of(load=1), "bad_type"),
        (outputs_of(state=1.0), "bad_type"),
        (outputs_of(broadcasts=(bytes(MTU_BYTES + 1),)), "bad_length"),
        (outputs_of(broadcasts=(b"",) * (MAX_BROADCASTS + 1)), "too_many_frames"),
        (outputs_of(state=7), "out_of_range"),
        (TickOutputs(0.0, 0.0, (), False, Telemetry(0, 0x10000)), "out_of_range"),
        pytest.param(object(), "bad_type", id="object()"),  # an id that is the same in every process (pytest-xdist)
    ],
    ids=repr,
)
def test_check_outputs_gives_the_reason_or_none(outputs: Any, reason: str | None) -> None:
    assert check_outputs(outputs, 25.0) == reason
    assert reason is None or reason in REASONS


anything = st.one_of(st.floats(), st.integers(), st.booleans(), st.none(), st.text(max_size=2), st.binary(max_size=12))


@given(
    st.builds(
        TickOutputs,
        anything,
        anything,
        st.one_of(st.lists(anything, max_size=3).map(tuple), anything),
        anything,
        st.builds(Telemetry, anything, anything),
    ),
    st.floats(),
)
def test_check_outputs_never_raises(outputs: TickOutputs, max_speed_cm_s: float) -> None:
    reason = check_outputs(outputs, max_speed_cm_s)
    assert reason is None or reason in REASONS


# --- radio frames: reasons too --------------------------------------------------------------------------------


def with_crc(body: bytes) -> bytes:
    return body + bytes((radio.crc8(body),))


@pytest.mark.parametrize(
    ("data", "reason"),
    [
        (b"", "empty"),
        (with_crc(b"\x7f\x00"), "unknown_type"),
        (with_crc(b"\x02\x00\x00\x00"), "bad_length"),
        (b"\x02\x00\x00\x00", "bad_crc"),
        (with_crc(b"\x01\x07\x00\x00\x80"), "out_of_range"),
    ],
)
def test_a_bad_radio_frame_names_its_reason(data: bytes, reason: str) -> None:
    with pytest.raises(RemoteProtocolError) as caught:
        radio.decode(data)
    assert caught.value.reason == reason


def test_limits_are_the_documented_ones() -> None:
    assert checks.STEP_MAX == 2**31 - 1
    assert checks.TELEMETRY_STATE_MIN == -1 and radio.STATE_MAX == 6
    assert (checks.LABEL_MIN, checks.LABEL_FIELD_MAX) == (-1, 0xFFFF)
