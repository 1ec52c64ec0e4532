"""A run's trajectory as the digest sees it, stored compactly and compared step by step against a reference.

Every step, every robot's pose is quantised as ``trajectory_sha256`` quantises it (mm, mm, mrad), next to its
firmware state, label and liveness: an int32 array of shape (steps, robots, fields). :func:`first_difference` names
the first step and robot where two trajectories part. A reference is that array delta-coded along the steps, robot
by robot and field by field, zlib-compressed (a robot at rest codes as zeros).
"""

from __future__ import annotations

import hashlib
import struct
import zlib

import numpy as np
import numpy.typing as npt

from agent.fsm import State
from worldsim.world import RobotColumns

Trajectory = npt.NDArray[np.int32]
"""Quantised rows, shape (steps, robots, len(FIELDS)); robot i is robot id i + 1."""

FIELDS = ("x_cm", "y_cm", "heading_rad", "state", "label", "alive")
POSE_FIELDS = 3
"""The first three fields are what ``trajectory_sha256`` covers."""
_HEADER = struct.Struct("<4sBHI")  # magic, version, robots, steps
_MAGIC, _VERSION = b"SWFT", 1


def quantise(columns: RobotColumns) -> list[tuple[int, int, int, int, int, int]]:
    """One step's row of every robot, in id order (rounded exactly as the digest rounds)."""
    return [
        (round(x * 10.0), round(y * 10.0), round(h * 1000.0), state, label, int(alive))
        for x, y, h, state, label, alive in zip(
            columns.x_cm, columns.y_cm, columns.heading_rad, columns.state, columns.label, columns.alive, strict=True
        )
    ]


def trajectory_sha256(trajectory: Trajectory) -> str:
    """The run's ``trajectory_sha256``, computed from its quantised poses (int32 little-endian, step by step)."""
    return hashlib.sha256(np.ascontiguousarray(trajectory[:, :, :POSE_FIELDS], dtype="<i4").tobytes()).hexdigest()


def encode(trajectory: Trajectory) -> bytes:
    """The reference bytes of ``trajectory`` (see the module docstring)."""
    steps, robots, fields = trajectory.shape
    if fields != len(FIELDS):
        raise ValueError(f"a trajectory has {len(FIELDS)} fields per robot, not {fields}")
    deltas = np.diff(trajectory, axis=0, prepend=np.zeros((1, robots, fields), dtype=np.int32))
    body = np.ascontiguousarray(deltas.transpose(1, 2, 0), dtype="<i4").tobytes()
    return zlib.compress(_HEADER.pack(_MAGIC, _VERSION, robots, steps) + body, 9)


def decode(blob: bytes) -> Trajectory:
    """The trajectory :func:`encode` made ``blob`` of."""
    raw = zlib.decompress(blob)
    magic, version, robots, steps = _HEADER.unpack_from(raw)
    if (magic, version) != (_MAGIC, _VERSION):
        raise ValueError(f"not a trajectory reference (magic {magic!r}, version {version})")
    deltas = np.frombuffer(raw, dtype="<i4", offset=_HEADER.size).reshape(robots, len(FIELDS), steps)
    return np.cumsum(deltas.transpose(2, 0, 1), axis=0, dtype=np.int32)


def _shown(field: int, value: int) -> str:
    """A quantised value in the field's unit (cm to the mm, rad to the mrad; a state by its name)."""
    name = FIELDS[field]
    if name in ("x_cm", "y_cm"):
        return f"{value / 10:.1f}"
    if name == "heading_rad":
        return f"{value / 1000:.3f}"
    if name == "state":
        try:
            return State(value).name
        except ValueError:  # -1: no firmware runs on the robot
            return str(value)
    return str(bool(value)) if name == "alive" else str(value)


def first_difference(reference: Trajectory, run: Trajectory) -> str | None:
    """Where ``run`` first leaves ``reference`` (steps as the summary counts them, from 0), or None if nowhere.

    E.g. "step 1234, robot 5: x_cm 12.3 != 12.4 (run != reference)", with every field of that robot that differs
    and the other robots that differ at the same step.
    """
    if run.shape[1:] != reference.shape[1:]:
        return f"the run has {run.shape[1]} robots, the reference {reference.shape[1]}"
    steps = min(len(run), len(reference))
    differs = np.flatnonzero((run[:steps] != reference[:steps]).any(axis=(1, 2)))
    if differs.size == 0:
        if len(run) == len(reference):
            return None
        return f"the run has {len(run)} steps, the reference {len(reference)} (the first {steps} agree)"
    step = int(differs[0])
    robots = np.flatnonzero((run[step] != reference[step]).any(axis=1))
    robot = int(robots[0])
    fields = ", ".join(
        f"{FIELDS[f]} {_shown(f, int(run[step, robot, f]))} != {_shown(f, int(reference[step, robot, f]))}"
        for f in range(len(FIELDS))
        if run[step, robot, f] != reference[step, robot, f]
    )
    text = f"step {step}, robot {robot + 1}: {fields} (run != reference)"
    if robots.size > 1:
        text += "; robots " + ", ".join(str(int(r) + 1) for r in robots) + " differ at that step"
    return text
