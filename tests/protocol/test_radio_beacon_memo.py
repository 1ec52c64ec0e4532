"""encode_beacon: the beacon's fast path gives what encode(Beacon(...)) gives, frame for frame and error for error."""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from protocol import radio

anything: st.SearchStrategy[Any] = st.one_of(
    st.integers(min_value=-3, max_value=70_000),
    st.booleans(),
    st.floats(allow_nan=True, allow_infinity=True),
    st.just("1"),
    st.none(),
)


def outcome(make: Any, *args: Any) -> tuple[str, object]:
    try:
        return ("frame", make(*args))
    except Exception as err:  # the kind and text of whatever is raised is what is compared
        return (type(err).__name__, str(err))


@given(st.integers(0, radio.STATE_MAX), st.integers(-1, 200), st.floats(-0.5, 1.5))
def test_a_valid_beacon_is_the_frame_encode_makes(state: int, label: int, soc: float) -> None:
    assert radio.encode_beacon(state, label, soc) == radio.encode(radio.Beacon(state, label, soc))
    assert radio.encode_beacon(state, label, soc) == radio.encode(radio.Beacon(state, label, soc))  # from the memo


@given(anything, anything, anything)
def test_any_value_gives_what_encode_gives(state: Any, label: Any, soc: Any) -> None:
    assert outcome(radio.encode_beacon, state, label, soc) == outcome(
        lambda *a: radio.encode(radio.Beacon(*a)), state, label, soc
    )


def test_the_memo_is_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(radio, "_BEACON_MEMO_SIZE", 3)
    monkeypatch.setattr(radio, "_BEACON_FRAMES", {})
    frames = [radio.encode_beacon(1, label, 0.5) for label in range(10)]
    assert frames == [radio.encode(radio.Beacon(1, label, 0.5)) for label in range(10)]
    assert 0 < len(radio._BEACON_FRAMES) <= 3
