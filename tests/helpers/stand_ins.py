"""Stand-ins for the world's and the runners' tests: a hand-made tree and controllers that need no firmware."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from agent.fsm import NO_LABEL, State
from base.hal import Telemetry, TickInputs, TickOutputs

FREE = Telemetry(int(State.FREE), NO_LABEL)


@dataclass(frozen=True)
class LineTree:
    """A tree-like object: label 1 on the station, labels 2..N every ``spacing_cm`` along +x."""

    n_labels: int = 3
    spacing_cm: float = 100.0

    def position_cm(self, label: int) -> tuple[float, float]:
        return (0.0, 0.0) if label <= 1 else ((label - 1) * self.spacing_cm, 0.0)


@dataclass
class Scripted:
    """Replays fixed outputs every tick and remembers every input it got."""

    left_cm_s: float = 0.0
    right_cm_s: float = 0.0
    broadcasts: tuple[bytes, ...] = ()
    processing_load: bool = False
    telemetry: Telemetry = FREE
    heard: list[TickInputs] = field(default_factory=list)

    def tick(self, inputs: TickInputs) -> TickOutputs:
        self.heard.append(inputs)
        return TickOutputs(self.left_cm_s, self.right_cm_s, self.broadcasts, self.processing_load, self.telemetry)


class Circler:
    """Drives in a circle, broadcasts a 5-byte frame and reacts to what it hears (so the radio matters)."""

    def __init__(self, robot_id: int) -> None:
        self.robot_id = robot_id

    def tick(self, inputs: TickInputs) -> TickOutputs:
        # turn toward the nearest robot heard, else circle: trajectories depend on the radio
        nearest = min(inputs.frames, key=lambda frame: frame.range_cm, default=None)
        turn = 5.0
        if nearest is not None and nearest.range_cm < 60.0:
            turn = math.copysign(5.0, -nearest.bearing_rad)  # steer away
        frame = bytes([self.robot_id & 0xFF, inputs.tick & 0xFF, 0, 0, 0])
        return TickOutputs(
            20.0 - turn,
            20.0 + turn,
            (frame,),
            self.robot_id % 2 == 0,
            FREE,
        )
