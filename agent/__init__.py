"""swarmfw firmware core: one robot's brain.

A robot is an :class:`agent.firmware.Firmware` object. Each control tick it takes :class:`base.hal.TickInputs` (tick
number, radio frames heard since the last tick, battery gauge) and returns :class:`base.hal.TickOutputs` (wheel speeds,
radio frames to broadcast, processing-load flag, telemetry). Everything it remembers is one
:class:`agent.state.FirmwareState` value, so many firmwares can share a process, or one can run per process. The package
imports only the standard library, ``base`` and ``protocol.radio``, and reads no clock
(tests/agent/test_stdlib_only.py). :mod:`agent.native` runs the mypyc build of these modules while it is exactly today's
source, and these pure-Python modules otherwise.
"""

from agent.native import use_compiled as _use_compiled

_use_compiled(__path__)
