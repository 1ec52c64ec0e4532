"""The radio error model: bad messages raise LocalProtocolError; bad bytes raise RemoteProtocolError, only that."""

from __future__ import annotations

import math
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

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
    LocalProtocolError,
    ProtocolError,
    RemoteProtocolError,
    VacancyNotice,
)
from tests.protocol.golden import GOLDEN, framed, reference_crc8
from tests.protocol.radio_strategies import WIRE_SIZES

NAN = math.nan
INF = math.inf

BAD_MESSAGES: list[Any] = [
    Beacon(0, 0xFFFF, 0.5),  # the no-label sentinel is not a label
    Beacon(0, -2, 0.5),
    Beacon(0, 0x10000, 0.5),
    Beacon(7, 0, 0.5),
    Beacon(-1, 0, 0.5),
    Beacon(0, 0, NAN),
    LabelApply(0xFFFF),
    GoDownApply(-2),
    VacancyNotice(1, -1),
    VacancyNotice(1, 0x100),
    VacancyNotice(0x10000, 1),
    LabelConfirm(1, -1),
    LabelReject(1, 0x10000),
    ExchangeApprove(1, 0x10000),
    ExchangeDeny(1, -1),
    ExchangeRequest(0x10000, 0.5),
    ExchangeRequest(0, NAN),
    Guidance(0, NAN, 1.0, 0.0),
    Guidance(0, 0.0, 1.0, INF),
    Guidance(0, -INF, 1.0, 0.0),
    Guidance(0, 0.0, NAN, 0.0),
    Guidance(0, 0.0, -0.1, 0.0),
    Guidance(0, 0.0, -INF, 0.0),
    Guidance(0xFFFF, 0.0, 1.0, 0.0),
    LabelApply(1.5),  # type: ignore[arg-type]
    LabelApply(None),  # type: ignore[arg-type]
    Beacon("3", 0, 0.5),  # type: ignore[arg-type]
    ExchangeRequest(0, "full"),  # type: ignore[arg-type]
    Guidance(0, "north", 1.0, 0.0),  # type: ignore[arg-type]
    pytest.param(object(), id="object()"),  # an id that is the same in every process (pytest-xdist)
    b"\x01\x00\x00\x00\x00",
]


@pytest.mark.parametrize("message", BAD_MESSAGES, ids=repr)
def test_encoding_a_bad_message_is_a_local_error(message: Any) -> None:
    with pytest.raises(LocalProtocolError):
        radio.encode(message)


def test_error_hierarchy() -> None:
    assert issubclass(LocalProtocolError, ProtocolError)
    assert issubclass(RemoteProtocolError, ProtocolError)
    assert issubclass(ProtocolError, ValueError)
    assert not issubclass(LocalProtocolError, RemoteProtocolError)
    assert not issubclass(RemoteProtocolError, LocalProtocolError)


# bad bytes, and what the error names: decode checks the type byte, the length, the CRC, then the fields
BAD_FRAMES = [
    (b"", "empty"),
    (b"\x00", "unknown frame type"),
    (framed(b"\x00\x00\x00"), "unknown frame type"),
    (framed(b"\x0b\x00\x00"), "unknown frame type"),
    (framed(b"\x0a\x00\x00"), "5 bytes, got 4"),  # a VacancyNotice without its hop count
    (framed(b"\xff" * 5), "unknown frame type"),
    (b"\x01\x00\x00\x00\x00", "6 bytes, got 5"),  # a beacon body without its trailer
    (framed(b"\x01\x00\x00\x00\x00")[:-1] + b"\x00", "checksum"),
    (b"\x01\x07\x00\x00\x00\x00", "checksum"),  # a bad state byte and a bad CRC: the CRC first
    (framed(b"\x01\x07\x00\x00\x00"), "state byte 7"),
    (framed(b"\x01\xff\x00\x00\x00"), "state byte 255"),
    (framed(b"\x05" + b"\x00" * 9), "10 bytes, got 11"),  # a good CRC does not excuse a wrong length
    (b"\x09\x00\x03\x00", "checksum"),  # a GoDownApply with a zero trailer
]


@pytest.mark.parametrize(("data", "named"), BAD_FRAMES, ids=[data.hex() for data, _ in BAD_FRAMES])
def test_decoding_bad_bytes_is_a_remote_error(data: bytes, named: str) -> None:
    with pytest.raises(RemoteProtocolError, match=named):
        radio.decode(data)


@pytest.mark.parametrize("state_byte", range(radio.STATE_MAX + 1, 256))
def test_every_out_of_range_state_byte_is_rejected(state_byte: int) -> None:
    with pytest.raises(RemoteProtocolError, match="state byte"):
        radio.decode(framed(bytes([0x01, state_byte, 0x00, 0x00, 0x00])))


@pytest.mark.parametrize("wire", sorted({w for _, w, _ in GOLDEN}), ids=bytes.hex)
def test_truncation_and_trailing_junk_are_rejected(wire: bytes) -> None:
    for cut in range(len(wire)):  # byte at a time: no prefix is a frame
        with pytest.raises(RemoteProtocolError):
            radio.decode(wire[:cut])
    # junk, a second copy, and a trailer that makes the longer frame's CRC check out: the length still decides
    for junk in (b"\x00", b"\xff", wire, bytes([reference_crc8(wire)])):
        with pytest.raises(RemoteProtocolError):
            radio.decode(wire + junk)


def test_only_known_type_bytes_at_their_exact_length_with_a_good_crc_decode() -> None:
    for frame_type in range(256):
        for length in range(17):
            for fill in (0x00, 0x05):  # 0x05: a valid state byte, so only type, length and CRC decide
                body = bytes([frame_type]) + bytes([fill]) * (length - 2)
                if length == 0:
                    candidates = [(b"", False)]
                elif length == 1:
                    candidates = [(bytes([frame_type]), False)]
                else:
                    good = framed(body)
                    candidates = [(good, True), (good[:-1] + bytes([good[-1] ^ 0x01]), False)]
                for data, crc_good in candidates:
                    if crc_good and WIRE_SIZES.get(frame_type) == length:
                        assert radio.encode(radio.decode(data)) == data
                    else:
                        with pytest.raises(RemoteProtocolError):
                            radio.decode(data)


@given(st.binary(max_size=16))
def test_any_bytes_decode_to_a_message_or_a_remote_error(data: bytes) -> None:
    try:
        message = radio.decode(data)
    except RemoteProtocolError:
        well_formed = bool(data) and WIRE_SIZES.get(data[0]) == len(data) and reference_crc8(data[:-1]) == data[-1]
        assert not well_formed or (data[0] == 0x01 and data[1] > radio.STATE_MAX)
        return
    assert radio.encode(message) == data


@given(st.sampled_from(sorted(WIRE_SIZES)), st.binary(max_size=14))
def test_any_fields_after_a_known_type_byte_with_a_good_crc_decode_or_are_a_remote_error(
    frame_type: int, fields: bytes
) -> None:
    data = framed(bytes([frame_type]) + fields)
    try:
        message = radio.decode(data)
    except RemoteProtocolError:
        assert len(data) != WIRE_SIZES[frame_type] or (frame_type == 0x01 and data[1] > radio.STATE_MAX)
        return
    assert len(data) == WIRE_SIZES[frame_type]
    assert radio.encode(message) == data
