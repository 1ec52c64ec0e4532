"""Hypothesis strategies for radio messages and frames (shared by the radio property and fuzz tests)."""

from __future__ import annotations

from hypothesis import strategies as st

from protocol import radio
from tests.protocol.golden import framed

WIRE_SIZES = {0x01: 6, 0x02: 4, 0x03: 6, 0x04: 6, 0x05: 10, 0x06: 5, 0x07: 6, 0x08: 6, 0x09: 4, 0x0A: 5}
"""Frame length by type byte, CRC trailer included, from protocol/SPEC.md."""

labels = st.integers(min_value=radio.NO_LABEL, max_value=radio.LABEL_MAX)
robot_ids = st.integers(min_value=0, max_value=radio.ROBOT_ID_MAX)
states = st.integers(min_value=0, max_value=radio.STATE_MAX)
socs = st.floats(allow_nan=False)  # outside [0, 1] is clamped
angles = st.floats(allow_nan=False, allow_infinity=False)
ranges = st.floats(min_value=0.0, allow_nan=False)  # +inf is clamped

messages: st.SearchStrategy[radio.Message] = st.one_of(
    st.builds(radio.Beacon, states, labels, socs),
    st.builds(radio.LabelApply, labels),
    st.builds(radio.LabelConfirm, labels, robot_ids),
    st.builds(radio.LabelReject, labels, robot_ids),
    st.builds(radio.Guidance, labels, angles, ranges, angles),
    st.builds(radio.ExchangeRequest, labels, socs),
    st.builds(radio.ExchangeApprove, labels, robot_ids),
    st.builds(radio.ExchangeDeny, labels, robot_ids),
    st.builds(radio.GoDownApply, labels),
    st.builds(radio.VacancyNotice, labels, st.integers(min_value=0, max_value=radio.HOPS_MAX)),
)


@st.composite
def valid_frames(draw: st.DrawFn) -> bytes:
    """Any valid frame: a known type byte, the exact length, (in a beacon) a state byte in 0..6, and the CRC-8
    trailer of the bytes before it (from the reference CRC, not the code under test)."""
    frame_type, size = draw(st.sampled_from(sorted(WIRE_SIZES.items())))
    fields = bytearray(draw(st.binary(min_size=size - 2, max_size=size - 2)))
    if frame_type == radio.FrameType.BEACON:
        fields[0] = draw(states)
    return framed(bytes([frame_type]) + bytes(fields))
