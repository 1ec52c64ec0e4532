"""The records every layer shares, at the bottom of the package graph: user errors and the HAL records.

Theory of operation: ``base.errors`` holds :class:`base.errors.SwarmfwError` (a problem the user caused, reported
as one line); ``base.hal`` holds the frozen dataclasses the firmware senses and actuates through (radio frames,
tick inputs and outputs, telemetry). The firmware (``agent``), the codecs (``protocol``), the world (``worldsim``)
and the shell (``deploy``) all import them; this package imports only the standard library and nothing of ours.
"""
