"""Dispersion: every robot drives away from the neighbours it hears closer than ``spacing_cm``, until none is.

A small firmware of the swarmfw plug-in API (docs/firmware-api.md). Each tick a robot broadcasts a one-byte
beacon, so every robot in radio range hears it, stamped with its range and bearing. The robot sums a push away
from each neighbour closer than ``spacing_cm`` (the closer, the harder), turns towards that sum and drives along
it. With no neighbour that close it stands still: the swarm spreads until every robot keeps its distance (or
nobody is in earshot). The station only beacons. Telemetry: state 0 (spaced) or 1 (dispersing), no label.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping

from base.hal import Telemetry, TickInputs, TickOutputs

BEACON = b"D"
SPACED, DISPERSING = 0, 1
STATE_NAMES = {SPACED: "spaced", DISPERSING: "dispersing"}  # shown in the summary instead of numbers


class Dispersion:
    """One robot's dispersion firmware: no memory but its parameters and a seeded wobble."""

    def __init__(self, station: bool, spacing_cm: float, speed_cm_s: float, seed: int) -> None:
        self.station = station
        self.spacing_cm = spacing_cm
        self.speed_cm_s = speed_cm_s
        self.rng = random.Random(seed)  # the one source of randomness: the seed the factory got

    def tick(self, inputs: TickInputs) -> TickOutputs:
        if self.station:
            return TickOutputs(0.0, 0.0, (BEACON,), False, Telemetry(SPACED, -1))
        push_x = push_y = 0.0
        for frame in inputs.frames:
            if frame.payload == BEACON and frame.range_cm < self.spacing_cm:
                weight = (self.spacing_cm - frame.range_cm) / self.spacing_cm
                push_x -= weight * math.cos(frame.bearing_rad)  # away from the neighbour, in the robot's own frame
                push_y -= weight * math.sin(frame.bearing_rad)
        if math.hypot(push_x, push_y) < 1e-6:
            return TickOutputs(0.0, 0.0, (BEACON,), False, Telemetry(SPACED, -1))
        heading = math.atan2(push_y, push_x) + self.rng.uniform(-0.05, 0.05)  # a wobble breaks symmetric standoffs
        left, right = _steer(heading, self.speed_cm_s)
        return TickOutputs(left, right, (BEACON,), False, Telemetry(DISPERSING, -1))


def _steer(heading_rad: float, speed_cm_s: float) -> tuple[float, float]:
    """Wheel speeds that turn a differential drive towards ``heading_rad`` (robot frame) and drive when facing it."""
    turn = max(-1.0, min(1.0, heading_rad / (math.pi / 2)))
    forward = max(0.0, math.cos(heading_rad))
    left = speed_cm_s * (forward - turn) / 2
    right = speed_cm_s * (forward + turn) / 2
    return left, right


def make(robot_id: int, station: bool, params: Mapping[str, object]) -> Dispersion:
    """The factory swarmfw calls once per robot: ``[firmware] entry = "dispersion:make"``."""
    spacing = params.get("spacing_cm", 150.0)
    speed = params.get("speed_cm_s", 20.0)
    seed = params["seed"]
    if not isinstance(spacing, int | float) or not isinstance(speed, int | float) or not isinstance(seed, int):
        raise ValueError("spacing_cm and speed_cm_s must be numbers")
    return Dispersion(station, float(spacing), float(speed), seed)
