"""The input records' fast builders give the records their constructors give, compiled or not."""

from __future__ import annotations

import dataclasses
import math

import pytest

from base import sensing
from base.hal import RadioFrame, TickInputs
from base.sensing import make_frame, make_inputs


def test_make_frame_is_a_radio_frame() -> None:
    frame = make_frame(3, 12.5, -0.25, b"abc")
    made = RadioFrame(3, 12.5, -0.25, b"abc")
    assert type(frame) is RadioFrame
    assert frame == made and hash(frame) == hash(made) and repr(frame) == repr(made)
    assert (frame.sender, frame.range_cm, frame.bearing_rad, frame.payload) == (3, 12.5, -0.25, b"abc")


def test_make_inputs_is_tick_inputs() -> None:
    frames = (RadioFrame(3, 12.5, -0.25, b"abc"),)
    inputs = make_inputs(7, frames, 0.625)
    assert type(inputs) is TickInputs
    assert inputs == TickInputs(7, frames, 0.625) and repr(inputs) == repr(TickInputs(7, frames, 0.625))
    assert inputs.proximity_cm == ()
    assert make_inputs(7, frames, 0.625, (1.0, 2.5)) == TickInputs(7, frames, 0.625, (1.0, 2.5))


def test_built_records_are_frozen() -> None:
    frame = make_frame(3, 12.5, -0.25, b"abc")
    inputs = make_inputs(7, (frame,), 0.625)
    with pytest.raises(dataclasses.FrozenInstanceError):
        frame.sender = 1  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        inputs.tick = 8  # type: ignore[misc]
    assert frame.sender == 3 and inputs.tick == 7


def test_a_frame_keeps_every_float_bit_for_bit() -> None:
    for value in (-0.0, 0.0, 5e-324, 1e308, math.inf, -math.pi):
        frame = make_frame(1, value, value, b"")
        assert math.copysign(1.0, frame.range_cm) == math.copysign(1.0, value)
        assert frame.range_cm == value and frame.bearing_rad == value
    assert math.isnan(make_frame(1, math.nan, 0.0, b"").range_cm)


def test_native_says_whether_the_records_are_compiled() -> None:
    compiled = not str(sensing.__file__).endswith(".py")
    assert sensing.NATIVE is compiled
