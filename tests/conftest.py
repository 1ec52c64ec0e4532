"""Shared test settings: Rerun analytics off, a fixed hypothesis profile sized for a 2-core machine, markers."""

import os

import pytest
from hypothesis import settings

os.environ.setdefault("RERUN_ANALYTICS", "0")

settings.register_profile("swarmfw", max_examples=150, deadline=None, derandomize=True)
settings.load_profile("swarmfw")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Everything under tests/system starts real processes: mark it ``system`` (``make test-fast`` skips it)."""
    for item in items:
        if "tests/system/" in item.path.as_posix():
            item.add_marker(pytest.mark.system)
