"""The records every layer shares, at the bottom of the package graph: user errors and the HAL records.

:mod:`base.errors` holds :class:`base.errors.SwarmfwError`, a problem the user caused, reported as one line.
:mod:`base.hal` holds the frozen dataclasses the firmware senses and actuates through: radio frames, tick inputs and
outputs, telemetry. The input records live in :mod:`base.sensing`, which runs compiled with mypyc while the build is
today's source (:mod:`base.native`), and pure Python otherwise. The firmware, the codecs, the world and the shell all
import them; this package imports only the standard library (tests/test_layers.py).
"""

from base.native import use_compiled as _use_compiled

_use_compiled("base", __path__)
