"""The golden radio frames and the independent reference they are framed with (shared by the radio tests).

:data:`GOLDEN` is the table ``(message, frame on the wire, decoded message)`` that the golden, CRC and error tests check
``protocol.radio`` against. The body literals (type byte and fields) are written by hand from the layouts in
protocol/SPEC.md. Each frame's CRC-8 trailer is appended by :func:`reference_crc8`, a bit-at-a-time CRC-8/AUTOSAR
written here from its catalogue parameters, independent of the table-driven code under test. Nothing here calls
``radio.encode`` or ``radio.crc8`` (tests/test_import_claims.py). A helper module: it holds no tests.
"""

from __future__ import annotations

import math

from protocol.radio import (
    ANGLE_STEP_RAD,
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

PI = math.pi
TAU = 2 * math.pi


def reference_crc8(data: bytes) -> int:
    """CRC-8/AUTOSAR one bit at a time: width 8, poly 0x2F, init 0xFF, MSB first, xorout 0xFF."""
    register = 0xFF
    for byte in data:
        for bit in range(7, -1, -1):
            feedback = (register >> 7) ^ (byte >> bit) & 1
            register = (register << 1) & 0xFF
            if feedback:
                register ^= 0x2F
    return register ^ 0xFF


def framed(body: bytes) -> bytes:
    """A frame on the wire: ``body`` (type byte and fields) and its CRC-8 trailer."""
    return body + bytes([reference_crc8(body)])


# message as built, frame body (the frame without its CRC trailer), message as decoded (the quantised message)
GOLDEN_BODIES: list[tuple[Message, bytes, Message]] = [
    # Beacon: 01 | state u8 | label u16 | soc u8 (round(soc * 255), clamped)
    (Beacon(0, -1, 0.0), b"\x01\x00\xff\xff\x00", Beacon(0, -1, 0.0)),
    (Beacon(3, 0, 1.0), b"\x01\x03\x00\x00\xff", Beacon(3, 0, 1.0)),
    (Beacon(6, 0xFFFE, 0.5), b"\x01\x06\xff\xfe\x80", Beacon(6, 0xFFFE, 128 / 255)),  # 127.5 -> 128 (to even)
    (Beacon(1, 258, 0.2), b"\x01\x01\x01\x02\x33", Beacon(1, 258, 51 / 255)),
    (Beacon(2, 7, -0.3), b"\x01\x02\x00\x07\x00", Beacon(2, 7, 0.0)),  # clamped to 0
    (Beacon(5, 7, 1.7), b"\x01\x05\x00\x07\xff", Beacon(5, 7, 1.0)),  # clamped to 1
    (Beacon(4, 0x1234, 0.999), b"\x01\x04\x12\x34\xff", Beacon(4, 0x1234, 1.0)),  # 254.745 -> 255
    # LabelApply: 02 | label u16
    (LabelApply(0), b"\x02\x00\x00", LabelApply(0)),
    (LabelApply(0xFFFE), b"\x02\xff\xfe", LabelApply(0xFFFE)),
    (LabelApply(-1), b"\x02\xff\xff", LabelApply(-1)),
    (LabelApply(0x1234), b"\x02\x12\x34", LabelApply(0x1234)),
    # LabelConfirm: 03 | label u16 | applicant u16
    (LabelConfirm(1, 0), b"\x03\x00\x01\x00\x00", LabelConfirm(1, 0)),
    (LabelConfirm(0xFFFE, 0xFFFF), b"\x03\xff\xfe\xff\xff", LabelConfirm(0xFFFE, 0xFFFF)),
    (LabelConfirm(-1, 42), b"\x03\xff\xff\x00\x2a", LabelConfirm(-1, 42)),
    # LabelReject: 04 | label u16 | applicant u16
    (LabelReject(5, 9), b"\x04\x00\x05\x00\x09", LabelReject(5, 9)),
    (LabelReject(0, 0xFFFF), b"\x04\x00\x00\xff\xff", LabelReject(0, 0xFFFF)),
    (LabelReject(0x0100, 0x0200), b"\x04\x01\x00\x02\x00", LabelReject(0x0100, 0x0200)),
    # Guidance: 05 | label u16 | bearing u16 | range u16 (0.1 cm) | error angle u16 (angles in 2π/65536)
    (Guidance(2, 0.0, 0.0, 0.0), b"\x05\x00\x02\x00\x00\x00\x00\x00\x00", Guidance(2, 0.0, 0.0, 0.0)),
    (Guidance(9, -0.0, -0.0, -0.0), b"\x05\x00\x09\x00\x00\x00\x00\x00\x00", Guidance(9, 0.0, 0.0, 0.0)),
    (Guidance(3, PI, 100.0, PI / 2), b"\x05\x00\x03\x80\x00\x03\xe8\x40\x00", Guidance(3, PI, 100.0, PI / 2)),
    (
        Guidance(0xFFFE, TAU - 1e-9, 6553.5, TAU - ANGLE_STEP_RAD),  # just under 2π wraps to 0
        b"\x05\xff\xfe\x00\x00\xff\xff\xff\xff",
        Guidance(0xFFFE, 0.0, 6553.5, 65535 * ANGLE_STEP_RAD),
    ),
    (
        Guidance(-1, -PI / 2, 10000.0, 1.0),  # 3π/2; range clamped; 1 rad = 10430.378 steps
        b"\x05\xff\xff\xc0\x00\xff\xff\x28\xbe",
        Guidance(-1, 49152 * ANGLE_STEP_RAD, 6553.5, 10430 * ANGLE_STEP_RAD),
    ),
    (
        Guidance(1, 7 * PI, 123.4, -1e-12),  # 7π wraps to π; a tiny negative angle wraps to 0
        b"\x05\x00\x01\x80\x00\x04\xd2\x00\x00",
        Guidance(1, PI, 123.4, 0.0),
    ),
    (Guidance(7, 0.0, 0.06, 0.0), b"\x05\x00\x07\x00\x00\x00\x01\x00\x00", Guidance(7, 0.0, 0.1, 0.0)),
    (Guidance(7, 0.0, 0.04, 0.0), b"\x05\x00\x07\x00\x00\x00\x00\x00\x00", Guidance(7, 0.0, 0.0, 0.0)),
    # ExchangeRequest: 06 | label u16 | soc u8
    (ExchangeRequest(4, 0.0), b"\x06\x00\x04\x00", ExchangeRequest(4, 0.0)),
    (ExchangeRequest(0xFFFE, 1.0), b"\x06\xff\xfe\xff", ExchangeRequest(0xFFFE, 1.0)),
    (ExchangeRequest(1, 0.49), b"\x06\x00\x01\x7d", ExchangeRequest(1, 125 / 255)),  # 124.95 -> 125
    (ExchangeRequest(-1, 0.5), b"\x06\xff\xff\x80", ExchangeRequest(-1, 128 / 255)),
    # ExchangeApprove: 07 | label u16 | requester u16
    (ExchangeApprove(1, 3), b"\x07\x00\x01\x00\x03", ExchangeApprove(1, 3)),
    (ExchangeApprove(0, 0xFFFF), b"\x07\x00\x00\xff\xff", ExchangeApprove(0, 0xFFFF)),
    # ExchangeDeny: 08 | label u16 | requester u16
    (ExchangeDeny(2, 7), b"\x08\x00\x02\x00\x07", ExchangeDeny(2, 7)),
    (ExchangeDeny(-1, 0), b"\x08\xff\xff\x00\x00", ExchangeDeny(-1, 0)),
    (ExchangeDeny(0xFFFE, 0x1234), b"\x08\xff\xfe\x12\x34", ExchangeDeny(0xFFFE, 0x1234)),
    # GoDownApply: 09 | label u16
    (GoDownApply(3), b"\x09\x00\x03", GoDownApply(3)),
    (GoDownApply(0xFFFE), b"\x09\xff\xfe", GoDownApply(0xFFFE)),
    (GoDownApply(0), b"\x09\x00\x00", GoDownApply(0)),
    (GoDownApply(-1), b"\x09\xff\xff", GoDownApply(-1)),
    # VacancyNotice: 0A | label u16 | hops u8
    (VacancyNotice(8, 3), b"\x0a\x00\x08\x03", VacancyNotice(8, 3)),
    (VacancyNotice(0xFFFE, 0xFF), b"\x0a\xff\xfe\xff", VacancyNotice(0xFFFE, 0xFF)),
    (VacancyNotice(1, 0), b"\x0a\x00\x01\x00", VacancyNotice(1, 0)),
    (VacancyNotice(-1, 1), b"\x0a\xff\xff\x01", VacancyNotice(-1, 1)),
]

# message as built, frame on the wire, message as decoded
GOLDEN: list[tuple[Message, bytes, Message]] = [(m, framed(body), d) for m, body, d in GOLDEN_BODIES]

GOLDEN_IDS = [f"{type(m).__name__}-{wire.hex()}" for m, wire, _ in GOLDEN]
