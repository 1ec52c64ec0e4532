"""The radio wire protocol: the compact frames robots broadcast over the range-and-bearing radio.

A message is a frozen dataclass. :func:`encode` turns it into one frame of at most :data:`MTU_BYTES` bytes, and
:func:`decode` turns a frame back into a message; there is no I/O here. The sender's id is not in the frame: the
receiving radio stamps every delivered frame with the sender's id, range and bearing (:class:`base.hal.RadioFrame`).

A frame is big-endian. Its first byte is the frame type (:class:`FrameType`), and the body has a fixed layout per type,
so the first byte fixes the length and the length must match exactly. The last byte is a CRC-8 trailer (CRC-8/AUTOSAR,
:func:`crc8`) over every byte before it, type byte included. The radio channel flips bytes, and a frame whose trailer
does not match is dropped, never believed. The CRC detects every error confined to one byte (any burst of up to 8 bits)
and any 1, 2 or 3 flipped bits anywhere in a frame. Real numbers are quantised: SoC to 1/255, angles to 2π/65536, ranges
to 0.1 cm. ``decode(encode(m))`` is ``m`` quantised, and ``encode(decode(b)) == b`` for every valid frame ``b``.
protocol/SPEC.md gives every layout byte by byte.

Errors are split as in a sans-IO protocol library. Encoding a message whose values do not fit the wire raises
:class:`LocalProtocolError`: the caller built a bad message. Bytes that are not a valid frame raise
:class:`RemoteProtocolError` and nothing else: the peer sent garbage, and a receiver drops it with one ``except``.

This module imports only the standard library, nothing else of this project (tests/agent/test_stdlib_only.py): the
firmware imports it, never the other way round. State codes are therefore plain ints here; they are the values of
``agent.fsm.State``.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, TypeAlias

MTU_BYTES = 10
"""No frame is longer than this: the range-and-bearing radio carries 10 payload bytes."""

NO_LABEL = -1
"""A label field holding no label (a Free robot's beacon). On the wire it is :data:`NO_LABEL_WIRE`."""
NO_LABEL_WIRE = 0xFFFF
LABEL_MAX = 0xFFFE
ROBOT_ID_MAX = 0xFFFF

HOPS_MAX = 0xFF

STATE_NAMES = ("FREE", "ASKING", "JOINING", "JOINED", "UP_ASKING", "GO_UP", "GO_DOWN")
"""The behaviour states by wire code: ``STATE_NAMES[code]`` (the members of ``agent.fsm.State``, in order)."""
STATE_MAX = len(STATE_NAMES) - 1
PROXIMITY_RAYS_MAX = 32
"""The most proximity readings a robot's tick inputs carry (``[world] proximity_rays``)."""

SOC_STEP = 1 / 255
SOC_MAX_ERROR = SOC_STEP / 2
ANGLE_STEP_RAD = 2 * math.pi / 65536
ANGLE_MAX_ERROR_RAD = ANGLE_STEP_RAD / 2
RANGE_STEP_CM = 0.1
RANGE_MAX_CM = 6553.5
"""Longer ranges are sent as this (the largest u16 in 0.1 cm units)."""
RANGE_MAX_ERROR_CM = RANGE_STEP_CM / 2

_TAU = 2 * math.pi

CRC8_POLY = 0x2F
"""CRC-8/AUTOSAR: polynomial x^8 + x^5 + x^3 + x^2 + x + 1, not reflected, register preset and output inverted."""
CRC8_INIT = 0xFF
CRC8_XOROUT = 0xFF
CRC8_CHECK = 0xDF
"""``crc8(b"123456789")``, the catalogue check value of CRC-8/AUTOSAR."""
CRC_BYTES = 1
"""The trailer every frame ends with: ``crc8`` of all the bytes before it."""


def _crc8_table() -> bytes:
    """``table[i]``: the register after shifting byte ``i`` through it MSB first (CRC-8/AUTOSAR polynomial)."""
    table = bytearray(256)
    for i in range(256):
        reg = i
        for _ in range(8):
            reg = (reg << 1) ^ CRC8_POLY if reg & 0x80 else reg << 1
        table[i] = reg & 0xFF
    return bytes(table)


_CRC8_TABLE = _crc8_table()
_TRAILERS = tuple(bytes((crc,)) for crc in range(256))  # the trailer for each CRC value, built once


def crc8(data: bytes) -> int:
    """The CRC-8/AUTOSAR of ``data`` (width 8, poly 0x2F, init 0xFF, no reflection, xorout 0xFF; check 0xDF)."""
    table = _CRC8_TABLE
    reg = CRC8_INIT
    for byte in data:
        reg = table[reg ^ byte]
    return reg ^ CRC8_XOROUT


class ProtocolError(ValueError):
    """A radio frame could not be built or parsed."""


class LocalProtocolError(ProtocolError):
    """The message being encoded does not fit the wire (a bug on this side)."""


class RemoteProtocolError(ProtocolError):
    """The received bytes are not a valid frame (the peer, or the channel, is at fault).

    ``reason`` says why in one word a receiver can count by: ``"empty"``, ``"unknown_type"``, ``"bad_length"``,
    ``"bad_crc"`` or ``"out_of_range"`` (a beacon's state byte).
    """

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


class FrameType(IntEnum):
    """The first byte of every frame."""

    BEACON = 0x01
    LABEL_APPLY = 0x02
    LABEL_CONFIRM = 0x03
    LABEL_REJECT = 0x04
    GUIDANCE = 0x05
    EXCHANGE_REQUEST = 0x06
    EXCHANGE_APPROVE = 0x07
    EXCHANGE_DENY = 0x08
    GO_DOWN_APPLY = 0x09
    VACANCY_NOTICE = 0x0A


# --- messages ------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Beacon:
    """Every robot, every beacon period: its behaviour state, its label (or NO_LABEL) and its SoC."""

    state: int
    label: int
    soc: float


@dataclass(frozen=True, slots=True)
class LabelApply:
    """An Asking robot applies for ``label`` (to that label's predecessor)."""

    label: int


@dataclass(frozen=True, slots=True)
class LabelConfirm:
    """The predecessor of ``label`` accepts robot ``applicant`` (an Asking or GoDown robot) for it."""

    label: int
    applicant: int


@dataclass(frozen=True, slots=True)
class LabelReject:
    """The predecessor of ``label`` rejects robot ``applicant``."""

    label: int
    applicant: int


@dataclass(frozen=True, slots=True)
class Guidance:
    """Predecessor -> its successor holding ``label``: where the predecessor sees the successor, and the
    predecessor's own error angle (its local frame against the shared reference direction)."""

    label: int
    bearing_rad: float
    range_cm: float
    error_angle_rad: float


@dataclass(frozen=True, slots=True)
class ExchangeRequest:
    """An UpAsking successor holding ``label`` asks its predecessor to exchange positions, sending its SoC."""

    label: int
    soc: float


@dataclass(frozen=True, slots=True)
class ExchangeApprove:
    """The predecessor approves the exchange asked by robot ``requester``, its successor holding ``label``."""

    label: int
    requester: int


@dataclass(frozen=True, slots=True)
class ExchangeDeny:
    """The predecessor denies the exchange asked by robot ``requester``, its successor holding ``label``."""

    label: int
    requester: int


@dataclass(frozen=True, slots=True)
class GoDownApply:
    """A GoDown robot applies for ``label``, the label of its old successor (now going up)."""

    label: int


@dataclass(frozen=True, slots=True)
class VacancyNotice:
    """A Joined robot tells every robot in earshot that ``label`` has been vacant for long; ``hops``: how many more
    times the notice may be relayed (each relay sends it on with one hop less)."""

    label: int
    hops: int


Message: TypeAlias = (
    Beacon
    | LabelApply
    | LabelConfirm
    | LabelReject
    | Guidance
    | ExchangeRequest
    | ExchangeApprove
    | ExchangeDeny
    | GoDownApply
    | VacancyNotice
)


# --- fields: Python value <-> wire integer --------------------------------------------------------------


def _label_out(label: int) -> int:
    if 0 <= label <= LABEL_MAX:
        return label
    if label == NO_LABEL:
        return NO_LABEL_WIRE
    raise LocalProtocolError(f"label {label!r} is outside {NO_LABEL}..{LABEL_MAX}")


def _label_in(wire: int) -> int:
    return NO_LABEL if wire == NO_LABEL_WIRE else wire


def _robot_out(robot_id: int) -> int:
    if 0 <= robot_id <= ROBOT_ID_MAX:
        return robot_id
    raise LocalProtocolError(f"robot id {robot_id!r} is outside 0..{ROBOT_ID_MAX}")


def _hops_out(hops: int) -> int:
    if 0 <= hops <= HOPS_MAX:
        return hops
    raise LocalProtocolError(f"hop count {hops!r} is outside 0..{HOPS_MAX}")


def _state_out(state: int) -> int:
    if 0 <= state <= STATE_MAX:
        return state
    raise LocalProtocolError(f"state {state!r} is outside 0..{STATE_MAX}")


def _soc_out(soc: float) -> int:
    # Clamped to [0, 1]; NaN fails every comparison and falls through.
    if soc >= 1.0:
        return 255
    if soc > 0.0:
        return round(soc * 255.0)
    if soc <= 0.0:
        return 0
    raise LocalProtocolError("soc is NaN")


def _angle_out(angle_rad: float) -> int:
    if not math.isfinite(angle_rad):
        raise LocalProtocolError(f"angle {angle_rad!r} is not finite")
    return round(angle_rad % _TAU / _TAU * 65536.0) & 0xFFFF


def _range_out(range_cm: float) -> int:
    if range_cm >= RANGE_MAX_CM:
        return 0xFFFF
    if range_cm >= 0.0:
        return round(range_cm * 10.0)
    raise LocalProtocolError(f"range {range_cm!r} cm is negative or NaN")


# --- frames --------------------------------------------------------------------------------------------
# Each layout is a frame's body: the type byte and the fields, without the CRC trailer (encode appends it,
# decode checks it before a decoder sees the frame). A codec per shape: frames of one shape share their layout
# and decoder (messages are built positionally); encoders differ only where the field names do. Decoders read
# the body with unpack_from, so the trailer after it is ignored.

_BEACON = struct.Struct(">BBHB")  # type, state u8, label u16, soc u8
_LABEL = struct.Struct(">BH")  # type, label u16
_LABEL_ROBOT = struct.Struct(">BHH")  # type, label u16, robot id u16
_GUIDANCE = struct.Struct(">BHHHH")  # type, label u16, bearing u16, range u16, error angle u16
_LABEL_SOC = struct.Struct(">BHB")  # type, label u16, soc u8
_LABEL_HOPS = struct.Struct(">BHB")  # type, label u16, hops u8


def _encode_beacon(frame_type: int, m: Beacon) -> bytes:
    return _BEACON.pack(frame_type, _state_out(m.state), _label_out(m.label), _soc_out(m.soc))


def _decode_beacon(cls: type[Beacon], data: bytes) -> Beacon:
    _, state, label, soc = _BEACON.unpack_from(data)
    if state > STATE_MAX:
        raise RemoteProtocolError(f"beacon state byte {state} is outside 0..{STATE_MAX}", "out_of_range")
    return cls(state, _label_in(label), soc / 255.0)


def _encode_label(frame_type: int, m: LabelApply | GoDownApply) -> bytes:
    return _LABEL.pack(frame_type, _label_out(m.label))


def _decode_label(cls: type[LabelApply | GoDownApply], data: bytes) -> LabelApply | GoDownApply:
    _, label = _LABEL.unpack_from(data)
    return cls(_label_in(label))


def _encode_label_applicant(frame_type: int, m: LabelConfirm | LabelReject) -> bytes:
    return _LABEL_ROBOT.pack(frame_type, _label_out(m.label), _robot_out(m.applicant))


def _encode_label_requester(frame_type: int, m: ExchangeApprove | ExchangeDeny) -> bytes:
    return _LABEL_ROBOT.pack(frame_type, _label_out(m.label), _robot_out(m.requester))


def _decode_label_robot(
    cls: type[LabelConfirm | LabelReject | ExchangeApprove | ExchangeDeny], data: bytes
) -> LabelConfirm | LabelReject | ExchangeApprove | ExchangeDeny:
    _, label, robot = _LABEL_ROBOT.unpack_from(data)
    return cls(_label_in(label), robot)


def _encode_guidance(frame_type: int, m: Guidance) -> bytes:
    return _GUIDANCE.pack(
        frame_type,
        _label_out(m.label),
        _angle_out(m.bearing_rad),
        _range_out(m.range_cm),
        _angle_out(m.error_angle_rad),
    )


def _decode_guidance(cls: type[Guidance], data: bytes) -> Guidance:
    _, label, bearing, range_mm, error_angle = _GUIDANCE.unpack_from(data)
    return cls(_label_in(label), bearing * ANGLE_STEP_RAD, range_mm / 10.0, error_angle * ANGLE_STEP_RAD)


def _encode_label_soc(frame_type: int, m: ExchangeRequest) -> bytes:
    return _LABEL_SOC.pack(frame_type, _label_out(m.label), _soc_out(m.soc))


def _decode_label_soc(cls: type[ExchangeRequest], data: bytes) -> ExchangeRequest:
    _, label, soc = _LABEL_SOC.unpack_from(data)
    return cls(_label_in(label), soc / 255.0)


def _encode_label_hops(frame_type: int, m: VacancyNotice) -> bytes:
    return _LABEL_HOPS.pack(frame_type, _label_out(m.label), _hops_out(m.hops))


def _decode_label_hops(cls: type[VacancyNotice], data: bytes) -> VacancyNotice:
    _, label, hops = _LABEL_HOPS.unpack_from(data)
    return cls(_label_in(label), hops)


_Encoder: TypeAlias = Callable[[int, Any], bytes]
_Decoder: TypeAlias = Callable[[Any, bytes], Message]

# frame type, message, layout, encoder, decoder
_FRAMES: tuple[tuple[FrameType, type[Message], struct.Struct, _Encoder, _Decoder], ...] = (
    (FrameType.BEACON, Beacon, _BEACON, _encode_beacon, _decode_beacon),
    (FrameType.LABEL_APPLY, LabelApply, _LABEL, _encode_label, _decode_label),
    (FrameType.LABEL_CONFIRM, LabelConfirm, _LABEL_ROBOT, _encode_label_applicant, _decode_label_robot),
    (FrameType.LABEL_REJECT, LabelReject, _LABEL_ROBOT, _encode_label_applicant, _decode_label_robot),
    (FrameType.GUIDANCE, Guidance, _GUIDANCE, _encode_guidance, _decode_guidance),
    (FrameType.EXCHANGE_REQUEST, ExchangeRequest, _LABEL_SOC, _encode_label_soc, _decode_label_soc),
    (FrameType.EXCHANGE_APPROVE, ExchangeApprove, _LABEL_ROBOT, _encode_label_requester, _decode_label_robot),
    (FrameType.EXCHANGE_DENY, ExchangeDeny, _LABEL_ROBOT, _encode_label_requester, _decode_label_robot),
    (FrameType.GO_DOWN_APPLY, GoDownApply, _LABEL, _encode_label, _decode_label),
    (FrameType.VACANCY_NOTICE, VacancyNotice, _LABEL_HOPS, _encode_label_hops, _decode_label_hops),
)

FRAME_SIZES: dict[type[Message], int] = {cls: layout.size + CRC_BYTES for _, cls, layout, _, _ in _FRAMES}
"""The exact length in bytes of each message's frame, CRC trailer included (read-only)."""

_ENCODERS: dict[type, tuple[int, _Encoder]] = {cls: (int(t), enc) for t, cls, _, enc, _ in _FRAMES}
_DECODERS: dict[int, tuple[int, type, _Decoder]] = {
    int(t): (layout.size + CRC_BYTES, cls, dec) for t, cls, layout, _, dec in _FRAMES
}


def encode(msg: Message) -> bytes:
    """The frame for ``msg``. Raises :class:`LocalProtocolError` if a value does not fit its field."""
    try:
        frame_type, encoder = _ENCODERS[type(msg)]
    except KeyError:
        raise LocalProtocolError(f"{type(msg).__name__} is not a radio message") from None
    try:
        body = encoder(frame_type, msg)
    except (struct.error, TypeError) as err:  # a field of the wrong type
        raise LocalProtocolError(f"cannot encode {msg!r}: {err}") from None
    return body + _TRAILERS[crc8(body)]


_BEACON_TYPE = int(FrameType.BEACON)
_BEACON_FRAMES: dict[tuple[int, int, int], bytes] = {}  # encode_beacon's memo: wire (state, label, soc) -> frame
_BEACON_MEMO_SIZE = 4096  # entries; emptied when full (a swarm beacons a few hundred distinct frames)


def encode_beacon(state: int, label: int, soc: float) -> bytes:
    """``encode(Beacon(state, label, soc))``, the frame every robot sends every beacon period, without building the
    message: each frame is made once per wire value (state, label, SoC byte), as a robot repeats its beacon while its
    gauge moves within one of the 256 SoC levels. The same checks in the same order, the same errors."""
    if type(state) is not int or type(label) is not int or type(soc) is not float:
        return encode(Beacon(state, label, soc))  # what encode makes of other types (bool, a float label, ...)
    key = (_state_out(state), _label_out(label), _soc_out(soc))
    frame = _BEACON_FRAMES.get(key)
    if frame is None:
        if len(_BEACON_FRAMES) >= _BEACON_MEMO_SIZE:
            _BEACON_FRAMES.clear()
        body = _BEACON.pack(_BEACON_TYPE, *key)
        frame = _BEACON_FRAMES[key] = body + _TRAILERS[crc8(body)]
    return frame


def decode(data: bytes) -> Message:
    """The message in frame ``data``. Raises :class:`RemoteProtocolError`, and only that, for a bad frame.

    Checked in order: the type byte, the exact length, the CRC trailer, then the fields."""
    try:
        size, cls, decoder = _DECODERS[data[0]]
    except IndexError:
        raise RemoteProtocolError("empty frame", "empty") from None
    except KeyError:
        raise RemoteProtocolError(f"unknown frame type {data[0]!r}", "unknown_type") from None
    if len(data) != size:
        raise RemoteProtocolError(f"{cls.__name__} frame is {size} bytes, got {len(data)}", "bad_length")
    crc = crc8(data[:-1])
    if crc != data[-1]:
        message = f"{cls.__name__} frame checksum {data[-1]:#04x} does not match its CRC-8 {crc:#04x}"
        raise RemoteProtocolError(message, "bad_crc")
    return decoder(cls, data)
