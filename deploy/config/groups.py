"""Heterogeneous swarms: ``[[robots]]`` groups of a scenario, each with its own firmware and body.

A group names robots by id (``ids = "1-5"``, ``"1-3,7"``), may have a ``[robots.firmware]`` table (the same meaning
as the scenario's ``[firmware]``: a plug-in's entry and params, or the paper's firmware's parameters) and a
``[robots.body]`` table of the body's parameters in :data:`BODY_KEYS` (battery capacity, currents, top speed, radio
range). Robots in no group, and the station, have the scenario's firmware and body. Groups never overlap and name
only robots of the run (1..robots); anything else is a one-line :class:`base.errors.SwarmfwError`.

The world takes a body per robot as a whole :class:`worldsim.params.WorldParams` (:func:`bodies`): the scenario's,
with the group's fields laid over it, so every value is checked as the scenario's own are.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from agent.params import FirmwareParams
from base.errors import SwarmfwError
from worldsim.params import WorldParams

WORLD_BODY_KEYS = (
    "capacity_mah",
    "initial_soc",
    "idle_current_a",
    "drive_current_a",
    "processing_current_a",
    "max_wheel_speed_cm_s",
)
RADIO_BODY_KEYS = ("range_cm",)
BODY_KEYS = (*WORLD_BODY_KEYS, *RADIO_BODY_KEYS)
"""What ``[robots.body]`` may set: fields of ``[world]`` and ``[world.radio]`` (``range_cm``: how far its frames go)."""
GROUP_KEYS = ("name", "ids", "firmware", "body")


@dataclass(frozen=True, slots=True)
class RobotGroup:
    """Robots ``ids`` with their own firmware (None: the scenario's) and body overrides."""

    name: str
    ids: tuple[int, ...]
    spec: str  # ids as written ("1-5")
    firmware_entry: str | None = None  # a plug-in of the group's own
    firmware_path: str | None = None
    firmware_params: dict[str, Any] = field(default_factory=dict)
    firmware: FirmwareParams | None = None  # the paper's firmware with the group's parameters
    body: dict[str, float] = field(default_factory=dict)

    @property
    def own_firmware(self) -> bool:
        return self.firmware_entry is not None or self.firmware is not None


def parse_ids(spec: str, where: str) -> tuple[int, ...]:
    """``"1-5"``, ``"1-3,7"``, ``"4"``: the ids, ascending, each once."""
    ids: list[int] = []
    for part in spec.split(","):
        low, dash, high = part.strip().partition("-")
        if not low.isdigit() or (dash and not high.isdigit()):
            raise SwarmfwError(f'{where} ids = {spec!r}: expected ids and ranges like "1-5" or "1-3,7"')
        first, last = int(low), int(high) if dash else int(low)
        if last < first:
            raise SwarmfwError(f"{where} ids = {spec!r}: {part.strip()} ends before it starts")
        ids.extend(range(first, last + 1))
    if len(set(ids)) != len(ids):
        raise SwarmfwError(f"{where} ids = {spec!r}: names a robot twice")
    return tuple(sorted(ids))


def check_groups(groups: tuple[RobotGroup, ...], robots: int) -> None:
    """Groups name robots 1..robots only, never one robot twice, and have distinct names."""
    owner: dict[int, str] = {}
    names: set[str] = set()
    for group in groups:
        where = f"[[robots]] {group.name!r}:"
        if group.name in names:
            raise SwarmfwError(f"{where} two groups have this name")
        names.add(group.name)
        for robot_id in group.ids:
            if not 1 <= robot_id <= robots:
                raise SwarmfwError(f"{where} robot {robot_id} is not in the run (robots 1..{robots}; the station is 0)")
            if robot_id in owner:
                raise SwarmfwError(f"{where} robot {robot_id} is in group {owner[robot_id]!r} too")
            owner[robot_id] = group.name


def group_of(groups: tuple[RobotGroup, ...], robot_id: int) -> RobotGroup | None:
    return next((group for group in groups if robot_id in group.ids), None)


def body_params(world: WorldParams, body: Mapping[str, float]) -> WorldParams:
    """The scenario's world parameters with a group's body laid over them (checked like the scenario's)."""
    radio: dict[str, Any] = {key: value for key, value in body.items() if key in RADIO_BODY_KEYS}
    own: dict[str, Any] = {key: value for key, value in body.items() if key in WORLD_BODY_KEYS}
    return dataclasses.replace(world, **own, radio=dataclasses.replace(world.radio, **radio))


def bodies(world: WorldParams, groups: tuple[RobotGroup, ...]) -> dict[int, WorldParams]:
    """The body of every robot in a group with a body of its own (robots not here have the scenario's)."""
    out: dict[int, WorldParams] = {}
    for group in groups:
        if group.body:
            params = body_params(world, group.body)
            out.update(dict.fromkeys(group.ids, params))
    return out


def group_names(groups: tuple[RobotGroup, ...]) -> dict[str, list[int]]:
    """Each group's robots, for the summary and the view."""
    return {group.name: list(group.ids) for group in groups}
