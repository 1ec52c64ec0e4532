"""Shared test settings: Rerun analytics off, the hypothesis profiles (fixed by default, deep on demand), markers."""

import os
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import settings
from hypothesis.database import DirectoryBasedExampleDatabase

from tests.helpers.examples import DEEP, DEEP_FACTOR, FIXED, FIXED_EXAMPLES
from tests.helpers.summaries import problems_under

os.environ.setdefault("RERUN_ANALYTICS", "0")

# --- hypothesis profiles (tests/helpers/examples.py) ----------------------------------------------------------------
# The default: the same examples every run (explicit @example ones first), nothing written to an example database.
# --hypothesis-profile=deep (make test-deep): fresh random examples, ten times as many; a failure prints its seed
# and a @reproduce_failure blob, and the example database keeps it for the next deep run.
settings.register_profile(FIXED, max_examples=FIXED_EXAMPLES, deadline=None, derandomize=True, database=None)
# Both name every setting they rely on: under CI=true Hypothesis loads its own "ci" profile (derandomized, no
# database) and a profile registered without a value inherits it from there.
settings.register_profile(
    DEEP,
    max_examples=DEEP_FACTOR * FIXED_EXAMPLES,
    deadline=None,
    derandomize=False,
    database=DirectoryBasedExampleDatabase(".hypothesis/examples"),
    print_blob=True,
)
settings.load_profile(FIXED)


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
