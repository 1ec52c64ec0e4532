"""The CRC-8 trailer of every radio frame: the catalogue parameters, and that corrupted frames are dropped.

The radio channel's fault (worldsim/radio_faults.py) flips bits of one byte of a frame. Every such frame must be a
RemoteProtocolError, and one naming the checksum whenever the type byte and the length still look right: shown
exhaustively (every golden frame, every byte, every xor mask), and for every 1-, 2- and 3-bit error and every burst
of up to 8 bits in one frame of each type.
"""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given
from hypothesis import strategies as st

from protocol import radio
from protocol.radio import RemoteProtocolError
from tests.protocol.golden import GOLDEN, reference_crc8
from tests.protocol.radio_strategies import WIRE_SIZES, messages, valid_frames

GOLDEN_WIRES = sorted({wire for _, wire, _ in GOLDEN})
ONE_FRAME_PER_TYPE = sorted({wire[0]: wire for wire in GOLDEN_WIRES}.values())


def assert_dropped(corrupted: bytes) -> None:
    """``corrupted`` is a RemoteProtocolError: the checksum's, unless its type byte or length already fail."""
    looks_right = WIRE_SIZES.get(corrupted[0]) == len(corrupted)
    with pytest.raises(RemoteProtocolError, match="checksum" if looks_right else "frame"):
        radio.decode(corrupted)


def test_crc_parameters_are_crc8_autosar() -> None:
    assert (radio.CRC8_POLY, radio.CRC8_INIT, radio.CRC8_XOROUT) == (0x2F, 0xFF, 0xFF)
    assert radio.CRC8_CHECK == 0xDF
    assert radio.crc8(b"123456789") == radio.CRC8_CHECK == reference_crc8(b"123456789")
    assert radio.CRC_BYTES == 1


def test_crc_table_agrees_with_the_bitwise_reference_on_every_byte() -> None:
    for byte in range(256):
        assert radio.crc8(bytes([byte])) == reference_crc8(bytes([byte]))
        assert radio.crc8(bytes([byte, 0xA5, byte])) == reference_crc8(bytes([byte, 0xA5, byte]))
    assert radio.crc8(b"") == reference_crc8(b"") == 0x00


@given(st.binary(max_size=32))
def test_crc_table_agrees_with_the_bitwise_reference(data: bytes) -> None:
    assert radio.crc8(data) == reference_crc8(data)


@given(messages)
def test_every_frame_ends_with_the_crc_of_the_bytes_before_it(message: radio.Message) -> None:
    wire = radio.encode(message)
    assert wire[-1] == reference_crc8(wire[:-1])


def _register_after(data: bytes) -> int:
    """The CRC register after ``data``, before the output xor (the reference CRC with its xorout undone)."""
    return reference_crc8(data) ^ 0xFF


@pytest.mark.parametrize("wire", GOLDEN_WIRES, ids=bytes.hex)
def test_every_golden_frame_leaves_the_catalogue_residue(wire: bytes) -> None:
    # CRC-8/AUTOSAR's residue: the register after a whole valid codeword, trailer included, is 0x42.
    assert _register_after(wire) == 0x42


@pytest.mark.parametrize("wire", GOLDEN_WIRES, ids=bytes.hex)
def test_every_single_byte_corruption_of_a_golden_frame_is_dropped(wire: bytes) -> None:
    for position in range(len(wire)):  # the type byte and the trailer included
        for mask in range(1, 256):
            corrupted = bytearray(wire)
            corrupted[position] ^= mask
            assert_dropped(bytes(corrupted))


@pytest.mark.parametrize("wire", ONE_FRAME_PER_TYPE, ids=bytes.hex)
def test_every_error_of_up_to_three_bits_is_dropped(wire: bytes) -> None:
    # CRC-8/AUTOSAR has Hamming distance 4 for frames up to 119 data bits: any 1, 2 or 3 flipped bits anywhere.
    size = len(wire)
    value = int.from_bytes(wire, "big")
    bits = [1 << i for i in range(8 * size)]
    for flips in (1, 2, 3):
        for chosen in itertools.combinations(bits, flips):
            error = sum(chosen)  # distinct powers of two: the sum is their xor
            assert_dropped((value ^ error).to_bytes(size, "big"))


@pytest.mark.parametrize("wire", ONE_FRAME_PER_TYPE, ids=bytes.hex)
def test_every_burst_of_up_to_eight_bits_is_dropped(wire: bytes) -> None:
    # a burst: its first and last flipped bits at most 8 bits apart, at any bit offset (not only within a byte)
    size = len(wire)
    value = int.from_bytes(wire, "big")
    for offset in range(8 * size):
        for burst in range(1, 256, 2):  # the lowest bit set: the burst starts at ``offset``
            error = burst << offset
            if error >> (8 * size):
                break
            assert_dropped((value ^ error).to_bytes(size, "big"))


@given(valid_frames(), st.data())
def test_every_odd_number_of_flipped_bits_is_dropped(frame: bytes, data: st.DataObject) -> None:
    size_bits = 8 * len(frame)
    count = data.draw(st.integers(min_value=0, max_value=(size_bits - 1) // 2)) * 2 + 1
    flipped = data.draw(st.lists(st.integers(0, size_bits - 1), min_size=count, max_size=count, unique=True))
    error = sum(1 << bit for bit in flipped)
    assert_dropped((int.from_bytes(frame, "big") ^ error).to_bytes(len(frame), "big"))


@given(valid_frames(), st.data())
def test_the_world_fault_model_never_gets_a_frame_believed(frame: bytes, data: st.DataObject) -> None:
    position = data.draw(st.integers(min_value=0, max_value=len(frame) - 1))
    mask = data.draw(st.integers(min_value=1, max_value=255))
    corrupted = bytearray(frame)
    corrupted[position] ^= mask
    assert_dropped(bytes(corrupted))


def test_the_crc_is_checked_after_the_length_and_before_the_fields() -> None:
    beacon = radio.encode(radio.Beacon(3, 7, 0.5))
    bad_crc = beacon[:-1] + bytes([beacon[-1] ^ 0x80])
    with pytest.raises(RemoteProtocolError, match="6 bytes, got 5"):
        radio.decode(bad_crc[:-1])  # too short: the length is named, whatever the last byte
    with pytest.raises(RemoteProtocolError, match="checksum"):
        radio.decode(bad_crc)
    bad_state = bytes([0x01, 0x09]) + beacon[2:-1]
    with pytest.raises(RemoteProtocolError, match="checksum"):
        radio.decode(bad_state + bytes([beacon[-1]]))  # a bad field behind a bad CRC: the CRC is named
    with pytest.raises(RemoteProtocolError, match="state byte 9"):
        radio.decode(bad_state + bytes([reference_crc8(bad_state)]))
