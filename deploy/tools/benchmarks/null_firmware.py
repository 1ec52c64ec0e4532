"""The null firmware: a plug-in that answers every tick at once with the same outputs, for ``swarmfw bench``.

It reads nothing and computes nothing: wheels 0, no broadcast, no processing load, state 0, no label. A lockstep run
of it over Zenoh moves the same processes and the same kinds of envelopes as the paper's firmware (one sensor
envelope to each agent and one actuator envelope back per step, on the same bus), with no firmware work and no
radio frames: the most steps a second swarmfw's transport can give on this machine, its ceiling. Named as
``[firmware] entry = "deploy.tools.benchmarks.null_firmware:make"`` (:data:`ENTRY`); it imports only
:mod:`base.hal`, so an agent process loads nothing more for it.
"""

from __future__ import annotations

from collections.abc import Mapping

from base.hal import Telemetry, TickInputs, TickOutputs

ENTRY = "deploy.tools.benchmarks.null_firmware:make"
"""The ``[firmware] entry`` of this plug-in."""

NULL_OUTPUTS = TickOutputs(0.0, 0.0, (), False, Telemetry(0, -1))
"""What every tick returns (one object: nothing is built per tick)."""


class NullFirmware:
    """A controller whose tick returns :data:`NULL_OUTPUTS` whatever it senses."""

    def tick(self, inputs: TickInputs) -> TickOutputs:
        del inputs  # read nothing: the point is to cost nothing
        return NULL_OUTPUTS


def make(robot_id: int, station: bool, params: Mapping[str, object]) -> NullFirmware:
    """The factory: the same null firmware for every agent, the station's too."""
    del robot_id, station, params
    return NullFirmware()
