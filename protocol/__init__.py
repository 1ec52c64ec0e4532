"""Bytes <-> messages, and every Zenoh key expression. Sans-IO: no transport lives here.

The two codecs every frame and envelope goes through (:data:`base.native.PROTOCOL_COMPILED`: the radio frames, the
sensor and actuator envelopes) run compiled with mypyc while the build is today's source (:mod:`base.native`), and
pure Python otherwise; the rest (keys, the contract, telemetry, checks) is always pure Python.
"""

from base.native import use_compiled as _use_compiled

_use_compiled("protocol", __path__)
