"""The hypothesis profiles: the default one draws the same examples every run, the deep one ten times as many."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.helpers.examples import DEEP, FIXED, examples


@pytest.fixture
def restore_profile() -> Iterator[None]:
    loaded = settings.get_current_profile_name()
    yield
    settings.load_profile(loaded)


def drawn(parent: settings) -> list[int]:
    seen: list[int] = []

    @settings(parent, max_examples=20)
    @given(st.integers())
    def draw(value: int) -> None:
        seen.append(value)

    draw()
    return seen


def test_the_default_profile_draws_the_same_examples_every_run_and_keeps_none() -> None:
    fixed = settings.get_profile(FIXED)
    assert fixed.derandomize and fixed.database is None
    assert drawn(fixed) == drawn(fixed)


def test_the_deep_profile_draws_fresh_examples() -> None:
    deep = settings.get_profile(DEEP)
    assert not deep.derandomize
    assert drawn(deep) != drawn(deep)


@pytest.mark.usefixtures("restore_profile")
def test_a_count_set_on_a_test_scales_with_the_loaded_profile() -> None:
    settings.load_profile(FIXED)
    assert examples(60) == 60
    settings.load_profile(DEEP)
    assert examples(60) == 600 and settings().max_examples == 1500
