"""Every Zenoh key expression of a run: the only place that formats one.

One run of the swarm lives under ``swarmfw/<run>/``; the run id (letters, digits, ``_`` and ``-``) keeps concurrent runs
on one Zenoh network apart. Each robot has its own subtree ``swarmfw/<run>/robot/<id>/``: ``sensor``, ``actuator``,
``radio/tx``, ``radio/rx`` and the liveliness token ``alive``. The world has ``swarmfw/<run>/world/`` (``alive``,
``control``), and ``swarmfw/<run>/telemetry`` carries the telemetry records. The ``all_*`` functions give the wildcard
over every robot, and :func:`robot_id_from_key` reads the robot id back from a concrete per-robot key.

:data:`ROBOT_KEYS` and :data:`WORLD_KEYS` list every kind of key with who writes it and who reads it. Code that must
treat every key, such as the router's access control (:mod:`deploy.bus.bus_auth`), is generated from these tables, so a
new key cannot be forgotten; tests/protocol/test_keys.py checks that every builder here is in a table. This module
builds strings only: it opens no session.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

from base.errors import SwarmfwError
from protocol.radio import ROBOT_ID_MAX

ROOT = "swarmfw"


@dataclass(frozen=True)
class RobotKey:
    """One kind of per-robot key, ``swarmfw/<run>/robot/<id>/<suffix>``, and its direction.

    ``from_robot``: the robot writes it and the world reads it (else the world writes, the robot reads);
    ``token``: a liveliness token (declared, not put).
    """

    suffix: str
    from_robot: bool
    token: bool = False

    def key(self, run: str, robot_id: int) -> str:
        """This kind's key for robot ``robot_id``."""
        return _robot(run, robot_id, self.suffix)

    def every(self, run: str) -> str:
        """This kind's wildcard over every robot."""
        return _every_robot(run, self.suffix)


ROBOT_KEYS: tuple[RobotKey, ...] = (
    RobotKey("sensor", from_robot=False),
    RobotKey("actuator", from_robot=True),
    RobotKey("radio/tx", from_robot=True),
    RobotKey("radio/rx", from_robot=False),
    RobotKey("alive", from_robot=True, token=True),
)
"""Every kind of per-robot key (:func:`sensor`, :func:`actuator`, :func:`radio_tx`, :func:`radio_rx`,
:func:`alive`)."""

_RUN_ID = re.compile(r"[A-Za-z0-9_-]+")
_ROBOT_SUFFIXES = tuple(kind.suffix for kind in ROBOT_KEYS)
_ROBOT_KEY = re.compile(
    rf"{ROOT}/{_RUN_ID.pattern}/robot/(0|[1-9][0-9]*)/(?:{'|'.join(map(re.escape, _ROBOT_SUFFIXES))})"
)


def validate_run_id(run: str) -> str:
    """``run`` itself if it is a valid run id; otherwise :class:`base.errors.SwarmfwError` (user input)."""
    if _RUN_ID.fullmatch(run) is None:
        raise SwarmfwError(f"run id {run!r} must be one or more of A-Z, a-z, 0-9, '_' and '-'")
    return run


def _run(run: str) -> str:
    return f"{ROOT}/{validate_run_id(run)}"


def _robot(run: str, robot_id: int, suffix: str) -> str:
    if not 0 <= robot_id <= ROBOT_ID_MAX:
        raise ValueError(f"robot id {robot_id!r} is outside 0..{ROBOT_ID_MAX}")
    return f"{_run(run)}/robot/{robot_id:d}/{suffix}"


def _every_robot(run: str, suffix: str) -> str:
    return f"{_run(run)}/robot/*/{suffix}"


def sensor(run: str, robot_id: int) -> str:
    """World -> robot: sensor envelopes (lockstep)."""
    return _robot(run, robot_id, "sensor")


def actuator(run: str, robot_id: int) -> str:
    """Robot -> world: actuator envelopes (lockstep)."""
    return _robot(run, robot_id, "actuator")


def radio_tx(run: str, robot_id: int) -> str:
    """Robot -> world: raw radio frames the robot broadcasts (real-time mode)."""
    return _robot(run, robot_id, "radio/tx")


def radio_rx(run: str, robot_id: int) -> str:
    """World -> robot: radio rx batch envelopes, the frames delivered to the robot (real-time mode)."""
    return _robot(run, robot_id, "radio/rx")


def alive(run: str, robot_id: int) -> str:
    """The robot's liveliness token."""
    return _robot(run, robot_id, "alive")


def all_alive(run: str) -> str:
    return _every_robot(run, "alive")


def all_actuators(run: str) -> str:
    return _every_robot(run, "actuator")


def all_radio_tx(run: str) -> str:
    return _every_robot(run, "radio/tx")


def telemetry(run: str) -> str:
    """World -> loggers and viewers: telemetry envelopes of every robot."""
    return f"{_run(run)}/telemetry"


def world_alive(run: str) -> str:
    """The world's liveliness token."""
    return f"{_run(run)}/world/alive"


def control(run: str) -> str:
    """The world's announcement that the run is over (``b"stop"``)."""
    return f"{_run(run)}/world/control"


def robot_id_from_key(key: str) -> int:
    """The robot id in a concrete per-robot key of any run; ValueError for any other key."""
    match = _ROBOT_KEY.fullmatch(key)
    if match is None or int(match[1]) > ROBOT_ID_MAX:
        raise ValueError(f"{key!r} is not a per-robot swarmfw key")
    return int(match[1])


@dataclass(frozen=True)
class WorldKey:
    """One kind of key only the world writes, and who may read it: the robots, the telemetry readers, or both."""

    name: str
    build: Callable[[str], str]
    token: bool
    robots_read: bool
    monitors_read: bool


WORLD_KEYS: tuple[WorldKey, ...] = (
    WorldKey("control", control, token=False, robots_read=True, monitors_read=False),
    WorldKey("alive", world_alive, token=True, robots_read=True, monitors_read=True),
    WorldKey("telemetry", telemetry, token=False, robots_read=False, monitors_read=True),
)
"""Every key of the world's own (:func:`control`, :func:`world_alive`, :func:`telemetry`)."""
