"""How many examples a property test tries: the default profile's fixed ones, or the deep profile's fresh ones.

The default profile (``make test``, ``make test-fast``) draws the same examples on every run (derandomized, no
example database); ``--hypothesis-profile=deep`` (``make test-deep``) draws fresh ones, :data:`DEEP_FACTOR` times
as many. A test that sets its own ``max_examples`` says it with :func:`examples`, so that the deep profile scales
it too (a count set on a test overrides the profile's).
"""

from __future__ import annotations

from hypothesis import settings

FIXED, DEEP = "swarmfw", "deep"
"""The profiles' names (tests/conftest.py registers them; ``--hypothesis-profile=deep`` loads the deep one)."""
FIXED_EXAMPLES = 150
DEEP_FACTOR = 10


def examples(fixed: int) -> int:
    """``fixed`` under the default profile; as many times more as the loaded profile tries (deep: ten times)."""
    return fixed * settings().max_examples // settings.get_profile(FIXED).max_examples
