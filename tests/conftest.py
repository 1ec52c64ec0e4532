"""Shared test settings: Rerun analytics off, the hypothesis profiles (fixed by default, deep on demand), markers."""

import os

import pytest
from hypothesis import settings

from tests.helpers.examples import DEEP, DEEP_FACTOR, FIXED, FIXED_EXAMPLES

os.environ.setdefault("RERUN_ANALYTICS", "0")

# --- hypothesis profiles (tests/helpers/examples.py) ----------------------------------------------------------------
# The default: the same examples every run (explicit @example ones first), nothing written to an example database.
# --hypothesis-profile=deep (make test-deep): fresh random examples, ten times as many; a failure prints its seed
# and a @reproduce_failure blob, and the example database keeps it for the next deep run.
settings.register_profile(FIXED, max_examples=FIXED_EXAMPLES, deadline=None, derandomize=True, database=None)
settings.register_profile(DEEP, max_examples=DEEP_FACTOR * FIXED_EXAMPLES, deadline=None, print_blob=True)
settings.load_profile(FIXED)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Everything under tests/system starts real processes: mark it ``system`` (``make test-fast`` skips it)."""
    for item in items:
        if "tests/system/" in item.path.as_posix():
            item.add_marker(pytest.mark.system)
