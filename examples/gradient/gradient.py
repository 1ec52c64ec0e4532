"""Hop-count gradient: every robot learns how many radio hops it is from the charging station (Kilobot demo).

A small firmware of the swarmfw plug-in API (docs/firmware-api.md). The station broadcasts hop count 0 every
tick. A robot remembers, for each neighbour it hears, the hop count the neighbour last sent and when; its own
hop count is one more than the least fresh one (heard within ``forget_ticks``), and it broadcasts that. A robot
that hears no fresh hop count is unreached. When a relay falls silent, its neighbours forget it after
``forget_ticks`` and the gradient heals around the hole; a hop count is capped at ``max_hops`` so a route lost
for good never counts to infinity. Robots do not move. Telemetry: state 0 (unreached) or 1 (reached), and the
hop count as the label (-1 when unreached), so the Rerun view and trace.csv show the gradient.
"""

from __future__ import annotations

from collections.abc import Mapping

from base.hal import Telemetry, TickInputs, TickOutputs

KIND = 0x47  # "G": the first byte of every gradient frame; the second is the sender's hop count
UNREACHED, REACHED = 0, 1
STATE_NAMES = {UNREACHED: "unreached", REACHED: "reached"}


def frame(hops: int) -> bytes:
    """A gradient frame: 2 bytes of the radio's 10."""
    return bytes((KIND, hops))


class Gradient:
    """One robot's gradient firmware."""

    def __init__(self, station: bool, forget_ticks: int, max_hops: int) -> None:
        self.station = station
        self.forget_ticks = forget_ticks
        self.max_hops = max_hops
        self.heard: dict[int, tuple[int, int]] = {}  # neighbour -> (its hop count, tick last heard)

    @property
    def hops(self) -> int | None:
        """This robot's hop count from what it heard (None: unreached); the station's is 0."""
        if self.station:
            return 0
        fresh = [hops for hops, _ in self.heard.values()]
        best = min(fresh, default=None)
        return None if best is None or best + 1 > self.max_hops else best + 1

    def tick(self, inputs: TickInputs) -> TickOutputs:
        for heard in inputs.frames:
            if len(heard.payload) == 2 and heard.payload[0] == KIND:
                self.heard[heard.sender] = (heard.payload[1], inputs.tick)
        stale = [sender for sender, (_, at) in self.heard.items() if inputs.tick - at > self.forget_ticks]
        for sender in stale:
            del self.heard[sender]
        hops = self.hops
        if hops is None:
            return TickOutputs(0.0, 0.0, (), False, Telemetry(UNREACHED, -1))
        return TickOutputs(0.0, 0.0, (frame(hops),), False, Telemetry(REACHED, hops))


def make(robot_id: int, station: bool, params: Mapping[str, object]) -> Gradient:
    """The factory swarmfw calls once per robot: ``[firmware] entry = "gradient:make"``."""
    forget = params.get("forget_ticks", 10)
    max_hops = params.get("max_hops", 30)
    if not isinstance(forget, int) or not isinstance(max_hops, int) or not 1 <= max_hops <= 255:
        raise ValueError("forget_ticks must be an integer, max_hops an integer in 1..255")
    return Gradient(station, forget, max_hops)
