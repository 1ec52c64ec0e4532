"""Telemetry records: golden bytes, exact round trips of both kinds, and EnvelopeError for malformed input."""

from __future__ import annotations

import contextlib
import math
from typing import Any

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st

from protocol import checks
from protocol.envelope import EnvelopeError
from protocol.radio import ROBOT_ID_MAX, STATE_MAX
from protocol.telemetry import (
    LoggedEvent,
    SceneRecord,
    StepRecord,
    Target,
    decode,
    encode_scene,
    encode_step,
)

floats = st.floats(allow_nan=False, allow_infinity=False)
positive = st.floats(min_value=1e-3, max_value=1e6)
texts = st.text(max_size=40)
steps = st.integers(min_value=0, max_value=checks.STEP_MAX)
ids = st.integers(min_value=0, max_value=ROBOT_ID_MAX)
labels = st.integers(min_value=checks.LABEL_MIN, max_value=checks.LABEL_FIELD_MAX)


@st.composite
def step_records(draw: st.DrawFn) -> StepRecord:
    n = draw(st.integers(min_value=0, max_value=12))

    def column(values: st.SearchStrategy[Any]) -> tuple[Any, ...]:
        return tuple(draw(st.lists(values, min_size=n, max_size=n)))

    events = st.builds(LoggedEvent, steps, texts, st.integers(min_value=-1, max_value=ROBOT_ID_MAX), texts, texts)
    return StepRecord(
        step=draw(steps),
        robot_id=column(ids),
        x_cm=column(floats),
        y_cm=column(floats),
        heading_rad=column(floats),
        state=column(st.integers(min_value=checks.TELEMETRY_STATE_MIN, max_value=STATE_MAX)),
        label=column(labels),
        soc=column(floats),
        alive=column(st.booleans()),
        paused=tuple(draw(st.lists(ids, max_size=4))),
        partitions=tuple(tuple(group) for group in draw(st.lists(st.lists(ids, max_size=4), max_size=3))),
        robots_at_position=draw(st.floats(min_value=0.0, max_value=1.0)),
        all_labels_occupied=draw(st.booleans()),
        events=tuple(draw(st.lists(events, max_size=4))),
        dropped=draw(steps),
        silent=tuple(draw(st.lists(ids, max_size=4))),
    )


scenes = st.builds(
    SceneRecord,
    texts,
    steps,
    positive,
    positive,
    positive,
    positive,
    positive,
    st.integers(min_value=0, max_value=checks.LABEL_FIELD_MAX),
    st.lists(ids, max_size=12).map(tuple),
    st.lists(
        st.builds(Target, st.integers(min_value=1, max_value=checks.LABEL_FIELD_MAX), labels, floats, floats),
        max_size=12,
    ).map(tuple),
    stations=st.lists(st.tuples(floats, floats), min_size=1, max_size=4).map(tuple),
    walls=st.lists(st.tuples(floats, floats, floats, floats), max_size=4).map(tuple),
    state_names=st.lists(st.tuples(ids, st.integers(0, STATE_MAX), st.text(max_size=40)), max_size=4).map(tuple),
)


@given(step_records())
def test_a_step_record_survives_the_wire_exactly(record: StepRecord) -> None:
    assert decode(encode_step(record)) == record


@given(scenes)
def test_a_scene_survives_the_wire_exactly(scene: SceneRecord) -> None:
    assert decode(encode_scene(scene)) == scene


SCENE = SceneRecord("c", 10, 0.1, 8.5, 8.0, 10.0, 30.0, 1, (1,), (Target(1, 0, 0.0, 0.0),))
STEP = StepRecord(
    7, (1,), (1.5,), (-2.0,), (0.0,), (3,), (1,), (0.5,), (True,), (), ((0, 1),), 1.0, False,
    (LoggedEvent(7, "fault", 1, "WARN", "R1 paused"),), 2,
)  # fmt: skip


def test_golden_bytes() -> None:
    assert encode_scene(SCENE).hex(" ") == (
        "9c a5 73 63 65 6e 65 a1 63 0a cb 3f b9 99 99 99 99 99 9a cb 40 21 00 00 00 00 00 00 cb 40 20 00 00 00 00 "
        "00 00 cb 40 24 00 00 00 00 00 00 cb 40 3e 00 00 00 00 00 00 01 91 01 91 94 01 00 cb 00 00 00 00 00 00 00 "
        "00 cb 00 00 00 00 00 00 00 00 91 92 cb 00 00 00 00 00 00 00 00 cb 00 00 00 00 00 00 00 00"
    )
    assert encode_step(STEP).hex(" ") == (
        "dc 00 11 a4 73 74 65 70 07 91 01 91 cb 3f f8 00 00 00 00 00 00 91 cb c0 00 00 00 00 00 00 00 91 cb 00 00 "
        "00 00 00 00 00 00 91 03 91 01 91 cb 3f e0 00 00 00 00 00 00 91 c3 90 91 92 00 01 cb 3f f0 00 00 00 00 00 "
        "00 c2 91 95 07 a5 66 61 75 6c 74 01 a4 57 41 52 4e a9 52 31 20 70 61 75 73 65 64 02 90"
    )


def test_a_scene_from_before_forests_has_one_station_at_the_origin() -> None:
    fields = list(msgpack.unpackb(encode_scene(SCENE._replace(stations=((5.0, 6.0),)))))
    assert decode(msgpack.packb(fields[:-1])) == SCENE


def test_a_scene_without_walls_keeps_its_12_elements_and_bad_walls_are_refused() -> None:
    assert len(msgpack.unpackb(encode_scene(SCENE))) == 12
    walled = SCENE._replace(walls=((0.0, 1.0, 2.0, 3.0),))
    fields = list(msgpack.unpackb(encode_scene(walled)))
    assert len(fields) == 13 and decode(msgpack.packb(fields)) == walled
    for bad, reason in (([[0.0, 1.0, 2.0]], checks.BAD_LENGTH), ([[0.0, 1.0, 2.0, math.nan]], checks.NOT_FINITE)):
        with pytest.raises(EnvelopeError) as failed:
            decode(msgpack.packb([*fields[:-1], bad]))
        assert failed.value.reason == reason


def test_a_scene_with_state_names_has_14_elements_and_bad_names_are_refused() -> None:
    named = SCENE._replace(state_names=((1, 0, "unreached"), (1, 1, "reached")))
    fields = list(msgpack.unpackb(encode_scene(named)))
    assert len(fields) == 14 and fields[12] == [] and decode(msgpack.packb(fields)) == named
    for bad, reason in (
        ([[1, 7, "x"]], checks.OUT_OF_RANGE),
        ([[1, 0]], checks.BAD_LENGTH),
        ([[1, 0, 3]], checks.BAD_TYPE),
    ):
        with pytest.raises(EnvelopeError) as failed:
            decode(msgpack.packb([*fields[:-1], bad]))
        assert failed.value.reason == reason


def test_a_scene_needs_a_station() -> None:
    fields = list(msgpack.unpackb(encode_scene(SCENE)))
    with pytest.raises(EnvelopeError) as failed:
        decode(msgpack.packb([*fields[:-1], []]))
    assert failed.value.reason == checks.BAD_LENGTH
    with pytest.raises(EnvelopeError) as failed:
        decode(msgpack.packb([*fields[:-1], [[0.0, math.inf]]]))
    assert failed.value.reason == checks.NOT_FINITE


def _step_array(**changes: Any) -> list[Any]:
    fields = list(msgpack.unpackb(encode_step(STEP)))
    names = ["kind", *StepRecord._fields]
    for name, value in changes.items():
        fields[names.index(name)] = value
    return fields


@pytest.mark.parametrize(
    ("data", "reason"),
    [
        (b"\xc1", checks.NOT_MSGPACK),
        (msgpack.packb({"kind": "step"}), checks.BAD_TYPE),
        (msgpack.packb([]), checks.BAD_LENGTH),
        (msgpack.packb(["stop"]), checks.BAD_TYPE),
        (msgpack.packb(["step", 1]), checks.BAD_LENGTH),
        (msgpack.packb(_step_array(x_cm=[math.nan])), checks.NOT_FINITE),
        (msgpack.packb(_step_array(y_cm=[1.0, 2.0])), checks.BAD_LENGTH),
        (msgpack.packb(_step_array(alive=[1])), checks.BAD_TYPE),
        (msgpack.packb(_step_array(state=[STATE_MAX + 1])), checks.OUT_OF_RANGE),
        (msgpack.packb(_step_array(robots_at_position=1.5)), checks.OUT_OF_RANGE),
        (msgpack.packb(_step_array(robot_id=[ROBOT_ID_MAX + 1])), checks.OUT_OF_RANGE),
        (msgpack.packb(_step_array(events=[[7, "fault", 1, "WARN", "x" * 401]])), checks.BAD_LENGTH),
        (msgpack.packb(_step_array(step=-1)), checks.OUT_OF_RANGE),
        (b"\x00" * (checks.MAX_ENVELOPE_BYTES + 1), checks.TOO_LARGE),
    ],
)
def test_a_malformed_record_is_an_envelope_error(data: bytes, reason: str) -> None:
    with pytest.raises(EnvelopeError) as caught:
        decode(data)
    assert caught.value.reason == reason


@given(st.binary(max_size=200))
def test_any_bytes_decode_or_raise_envelope_error_only(data: bytes) -> None:
    with contextlib.suppress(EnvelopeError):
        decode(data)
