"""swarmfw reliability's real-time section: it replaces its own section of the report, and refuses too few steps."""

from __future__ import annotations

import pytest

from base.errors import SwarmfwError
from deploy.tools.reliability import REALTIME_HEADING, _replace_section, main

REPORT = "# Reliability\n\n| table |\n\n## Hostile input: the decoders under fuzzing\n\nfuzz\n\n## Rogue clients\n\nr\n"


def test_the_section_goes_before_the_fuzz_section_then_replaces_itself() -> None:
    once = _replace_section(REPORT, f"{REALTIME_HEADING}\n\nfirst\n")
    assert once.index(REALTIME_HEADING) < once.index("## Hostile input") and "first" in once
    twice = _replace_section(once, f"{REALTIME_HEADING}\n\nsecond\n")
    assert "first" not in twice and twice.count(REALTIME_HEADING) == 1
    assert twice.replace(f"{REALTIME_HEADING}\n\nsecond\n\n", "") == REPORT


@pytest.mark.parametrize("argv", [["--realtime-steps", "500"], ["--realtime-only", "--realtime-steps", "0"]])
def test_too_few_real_time_steps_are_refused(argv: list[str]) -> None:
    with pytest.raises(SwarmfwError, match="realtime"):
        main(argv)
