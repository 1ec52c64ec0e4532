"""Bytes <-> messages, and every Zenoh key expression. Sans-IO: no transport lives here.

The envelope codec every agent's tick goes through (:data:`base.native.PROTOCOL_COMPILED`) runs compiled with mypyc
while the build is today's source (:mod:`base.native`), and pure Python otherwise; the rest (the radio frames, keys,
the contract, telemetry, checks) is always pure Python. The frames stay interpreted: compiled, their messages would
check field types when built, a ``TypeError`` where ``encode`` raises ``LocalProtocolError`` (docs/performance.md).
"""

from base.native import use_compiled as _use_compiled

_use_compiled("protocol", __path__)
