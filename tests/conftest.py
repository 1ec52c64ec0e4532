"""Shared test settings: Rerun analytics off, a fixed hypothesis profile sized for a 2-core machine, markers."""

import os
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import settings

from tests.helpers.summaries import problems_under

os.environ.setdefault("RERUN_ANALYTICS", "0")

settings.register_profile("swarmfw", max_examples=150, deadline=None, derandomize=True)
settings.load_profile("swarmfw")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Everything under tests/system starts real processes: mark it ``system`` (``make test-fast`` skips it)."""
    for item in items:
        if "tests/system/" in item.path.as_posix():
            item.add_marker(pytest.mark.system)


# --- every summary.json a test's run wrote matches the typed summary (tests/helpers/summaries.py) ---------------


@pytest.fixture(autouse=True)
def _summaries_match_their_schema(request: pytest.FixtureRequest) -> Iterator[None]:
    """After a test that has a ``tmp_path`` (its own or through a fixture such as ``swarm``): every summary.json
    swarmfw wrote under it is valid against :func:`deploy.experiment.summary.summary_schema`."""
    if "tmp_path" not in request.fixturenames:
        yield
        return
    tmp_path: Path = request.getfixturevalue("tmp_path")  # set up before the test's fixtures, torn down after
    yield
    problems = problems_under(tmp_path)
    if problems:
        pytest.fail("a summary swarmfw wrote breaks its schema:\n" + "\n".join(problems), pytrace=False)
