"""What a robot knows about the robots it hears: the neighbour table, one per firmware object.

The radio stamps every received frame with the sender's id, range and bearing; state beacons add the sender's state,
label and energy. The table keeps the latest of each per sender, and forgets a sender unheard for ``expiry`` ticks. Per
label it also keeps the last tick some neighbour was heard holding it (``held_tick``; sensing fills it in). A label's
holder is forgotten after ``expiry`` ticks, but the label's last sign of life is kept for good, so healing
(:mod:`agent.healing`) can tell how long a label has been unheard.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(slots=True)
class Neighbour:
    robot_id: int
    range_cm: float
    bearing_rad: float
    heard_tick: int
    state: int = -1  # -1 until a beacon has been heard
    label: int = -1
    soc: float = 0.0


class NeighbourTable:
    def __init__(self, expiry_ticks: int) -> None:
        self.expiry_ticks = expiry_ticks
        self.by_id: dict[int, Neighbour] = {}
        self.held_tick: dict[int, int] = {}  # label -> last tick a neighbour in a holding state announced it

    def heard(self, robot_id: int, range_cm: float, bearing_rad: float, tick: int) -> Neighbour:
        """Record a frame's stamp; return the neighbour's entry."""
        entry = self.by_id.get(robot_id)
        if entry is None:
            entry = Neighbour(robot_id, range_cm, bearing_rad, tick)
            self.by_id[robot_id] = entry
        else:
            entry.range_cm, entry.bearing_rad, entry.heard_tick = range_cm, bearing_rad, tick
        return entry

    def expire(self, tick: int) -> None:
        expiry = self.expiry_ticks  # the values alone: compiled, iterating items() makes a (key, value) tuple each
        stale = [n.robot_id for n in self.by_id.values() if tick - n.heard_tick > expiry]
        for rid in stale:
            del self.by_id[rid]

    def holders(self, label: int) -> list[Neighbour]:
        """Neighbours whose beacon announces ``label`` (any state but Free), lowest id first."""
        return sorted((n for n in self.by_id.values() if n.label == label and n.state > 0), key=_by_id)

    def get(self, robot_id: int) -> Neighbour | None:
        return self.by_id.get(robot_id)


def _by_id(n: Neighbour) -> int:
    return n.robot_id
