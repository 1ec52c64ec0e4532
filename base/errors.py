"""Errors that the user caused (bad files, bad parameters).

Every command-line entry point catches :class:`SwarmfwError` and prints its message as one line on stderr, exiting with
status 2 (:func:`run_command` does it for each ``swarmfw`` command).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence


class SwarmfwError(Exception):
    """A problem with the user's input: a file, a flag, a scenario value. The message is one line."""


def run_command(name: str, main: Callable[[list[str]], int], argv: Sequence[str]) -> int:
    """``swarmfw NAME ARGV``'s exit status: a user error is one line and 2, an interrupt 130, a closed pipe 141."""
    try:
        return main(list(argv))
    except SwarmfwError as err:
        print(f"swarmfw {name}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"swarmfw {name}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `swarmfw tree c | head -3`: the reader has gone, nothing is lost
        sys.stderr.close()
        return 141
