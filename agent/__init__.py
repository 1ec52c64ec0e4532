"""swarmfw firmware core: one robot's brain.

Theory of operation: a robot is a :class:`agent.firmware.Firmware` object. Each control tick it receives
:class:`base.hal.TickInputs` (tick number, radio frames heard since the last tick, battery gauge) and returns
:class:`base.hal.TickOutputs` (wheel speeds, radio frames to broadcast, processing-load flag, telemetry).
Everything it remembers is one :class:`agent.state.FirmwareState` value; the tick's phases are modules of their
own (``sense``, ``estimate``, ``decide``, ``fsm``, ``entry``, ``act``), the rules that close the pattern around a
lost robot are ``healing``, all parameters live in ``params``.

This package imports only the Python standard library (and ``protocol.radio``, itself standard-library only), so
the same code can run many-per-process in the simulator, one-per-process over Zenoh, or be ported to hardware.
It must never import zenoh, pymunk, numpy, msgpack or rerun, read a clock, sleep, or keep module-level state.

The modules may run compiled (mypyc, built by ``make install``): :mod:`agent.native` decides, here, before any of
them is imported, and falls back to these pure-Python modules whenever the build is not exactly today's source.
"""

from agent.native import use_compiled as _use_compiled

_use_compiled(__path__)
