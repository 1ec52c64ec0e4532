"""Errors that the user caused (bad files, bad parameters).

Every command-line entry point catches :class:`SwarmfwError` and prints its message as one line on stderr, exiting with
status 2.
"""


class SwarmfwError(Exception):
    """A problem with the user's input: a file, a flag, a scenario value. The message is one line."""
