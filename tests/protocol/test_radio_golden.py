"""Golden radio frames (tests/protocol/golden.py): (message, bytes, decoded message), checked in both directions,
plus whole frames written out by hand with their trailer and the reference CRC's catalogue check value."""

from __future__ import annotations

import math

import pytest

from agent.fsm import State
from protocol import radio
from protocol.radio import (
    Beacon,
    ExchangeApprove,
    ExchangeDeny,
    ExchangeRequest,
    GoDownApply,
    Guidance,
    LabelApply,
    LabelConfirm,
    LabelReject,
    Message,
    VacancyNotice,
)
from tests.protocol.golden import GOLDEN, GOLDEN_IDS, PI, framed, reference_crc8


def test_reference_crc_gives_the_catalogue_check_value() -> None:
    assert reference_crc8(b"123456789") == 0xDF  # CRC-8/AUTOSAR "check"
    assert reference_crc8(b"") == 0x00  # init 0xFF xor xorout 0xFF


# Whole frames written out by hand, trailer included (the examples in protocol/SPEC.md).
LITERAL_FRAMES: list[tuple[Message, bytes]] = [
    (Beacon(6, 0xFFFE, 0.5), b"\x01\x06\xff\xfe\x80\xf4"),
    (Guidance(3, PI, 100.0, PI / 2), b"\x05\x00\x03\x80\x00\x03\xe8\x40\x00\xe2"),
    (LabelConfirm(-1, 42), b"\x03\xff\xff\x00\x2a\x6b"),
    (LabelApply(0), b"\x02\x00\x00\x8a"),
    (VacancyNotice(8, 3), b"\x0a\x00\x08\x03\x98"),
]


@pytest.mark.parametrize(("message", "wire"), LITERAL_FRAMES, ids=[wire.hex() for _, wire in LITERAL_FRAMES])
def test_literal_frames_with_their_trailer(message: Message, wire: bytes) -> None:
    assert framed(wire[:-1]) == wire
    assert radio.encode(message) == wire
    assert radio.encode(radio.decode(wire)) == wire


@pytest.mark.parametrize(("message", "wire", "decoded"), GOLDEN, ids=GOLDEN_IDS)
def test_encode_gives_the_golden_bytes(message: Message, wire: bytes, decoded: Message) -> None:
    assert radio.encode(message) == wire
    assert radio.encode(decoded) == wire


@pytest.mark.parametrize(("message", "wire", "decoded"), GOLDEN, ids=GOLDEN_IDS)
def test_decode_gives_the_quantised_message(message: Message, wire: bytes, decoded: Message) -> None:
    assert radio.decode(wire) == decoded
    assert type(radio.decode(wire)) is type(message)


def test_golden_table_covers_every_frame_type() -> None:
    assert {type(m) for m, _, _ in GOLDEN} == set(radio.FRAME_SIZES)
    assert {wire[0] for _, wire, _ in GOLDEN} == {int(t) for t in radio.FrameType}


def test_frame_sizes_match_the_layouts_and_the_mtu() -> None:
    assert {
        Beacon: 6,
        LabelApply: 4,
        LabelConfirm: 6,
        LabelReject: 6,
        Guidance: 10,
        ExchangeRequest: 5,
        ExchangeApprove: 6,
        ExchangeDeny: 6,
        GoDownApply: 4,
        VacancyNotice: 5,
    } == radio.FRAME_SIZES
    assert radio.MTU_BYTES == 10
    assert max(radio.FRAME_SIZES.values()) <= radio.MTU_BYTES
    for message, wire, _ in GOLDEN:
        assert len(wire) == radio.FRAME_SIZES[type(message)]


def test_state_codes_are_the_firmware_states() -> None:
    assert tuple(State.__members__) == radio.STATE_NAMES
    assert [State[name].value for name in radio.STATE_NAMES] == list(range(7))
    assert max(State) == radio.STATE_MAX
    for state in State:
        wire = framed(bytes([0x01, state.value, 0x00, 0x01, 0x00]))
        assert radio.encode(Beacon(state, 1, 0.0)) == wire
        decoded = radio.decode(wire)
        assert isinstance(decoded, Beacon)
        assert decoded.state == state


def test_no_label_sentinel_matches_the_firmware() -> None:
    from agent.fsm import NO_LABEL

    assert radio.NO_LABEL == NO_LABEL == -1
    assert radio.NO_LABEL_WIRE == 0xFFFF
    assert radio.LABEL_MAX == 0xFFFE


def test_quantisation_constants() -> None:
    assert 2 * math.pi / 65536 == radio.ANGLE_STEP_RAD
    assert math.pi / 65536 == radio.ANGLE_MAX_ERROR_RAD
    assert radio.RANGE_STEP_CM == 0.1
    assert radio.RANGE_MAX_CM == 6553.5
    assert radio.RANGE_MAX_ERROR_CM == 0.05
    assert radio.SOC_STEP == 1 / 255
    assert radio.SOC_MAX_ERROR == 1 / 510
