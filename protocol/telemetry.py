"""Telemetry records: what a run looks like, step by step, for whoever draws it (world -> monitors, sans-IO).

One drawing code (:mod:`deploy.views.viz`) is fed *records*, whether they come from the experiment in the same process,
from the world over Zenoh (``keys.telemetry``), or from a finished run's files. There are two kinds:

- a :class:`SceneRecord` is what never changes during a run. It holds the run's title and length, the step period, the
  sizes to draw (robot, charger, in-place tolerance) and the coverage tolerance. It also holds the robot ids, every
  label's position and predecessor, and how many labels the pattern to form has. The world sends it again every second
  or so, so a monitor can attach at any step;
- a :class:`StepRecord` is the swarm after one step. It holds every robot's true pose, reported state and label, SoC and
  liveness (as columns, robot ids in order), the robots whose firmware is frozen (a pause fault), the radio partitions
  in force and the step's pattern metrics. It also holds the events logged since the last record (each with its own
  step), how many records the sender dropped since the last one it sent, and the robots whose agent process the world
  has not heard from (silent: no liveliness, the body still there).

On the wire each record is one msgpack array whose first element names its kind (``"scene"`` or ``"step"``), with the
conventions of :mod:`protocol.envelope` (floats as float64, positions not names). protocol/SPEC.md lists both arrays.
Decoders trust nothing and raise only :class:`protocol.envelope.EnvelopeError`, its ``reason`` one of
:data:`protocol.checks.REASONS`.
"""

from __future__ import annotations

from math import isfinite
from typing import Any, NamedTuple

from protocol.checks import (
    BAD_LENGTH,
    BAD_TYPE,
    LABEL_FIELD_MAX,
    LABEL_MIN,
    NOT_FINITE,
    OUT_OF_RANGE,
    STEP_MAX,
    TELEMETRY_STATE_MIN,
)
from protocol.envelope import EnvelopeError, pack, unpack
from protocol.radio import ROBOT_ID_MAX, STATE_MAX

SCENE = "scene"
STEP = "step"
TEXT_MAX = 400
"""Characters in a title, an event's kind, level or text."""


class Target(NamedTuple):
    """One label of the tree: where it is (world frame, cm) and its predecessor (-1 for the station's)."""

    label: int
    pred: int
    x_cm: float
    y_cm: float


class SceneRecord(NamedTuple):
    """What never changes during a run (module docstring)."""

    title: str
    steps: int  # the run's planned length
    step_s: float
    robot_radius_cm: float
    charger_radius_cm: float
    in_place_tolerance_cm: float
    network_tolerance_cm: float  # a label counts as covered with a robot this close (the network metric)
    pattern_labels: int  # labels S..S+pattern_labels-1 are the pattern to form (S stations); the others are spare
    robot_ids: tuple[int, ...]
    targets: tuple[Target, ...]  # labels S..N (one station: 1..N)
    stations: tuple[tuple[float, float], ...] = ((0.0, 0.0),)  # (x_cm, y_cm) of stations 0..S-1 (labels 0..S-1)
    walls: tuple[tuple[float, float, float, float], ...] = ()  # static wall sides (x0, y0, x1, y1), cm
    state_names: tuple[tuple[int, int, str], ...] = ()  # (robot id, state, name) a plug-in names; else the paper's


class LoggedEvent(NamedTuple):
    """One event of the run's event log (deploy/experiment/events.py), at the step it happened."""

    step: int
    kind: str
    robot: int  # -1: no single robot
    level: str
    text: str


class StepRecord(NamedTuple):
    """The swarm after one step (module docstring); robot columns indexed like ``robot_id``."""

    step: int
    robot_id: tuple[int, ...]
    x_cm: tuple[float, ...]
    y_cm: tuple[float, ...]
    heading_rad: tuple[float, ...]
    state: tuple[int, ...]  # -1: no firmware runs on the robot
    label: tuple[int, ...]  # -1: none
    soc: tuple[float, ...]
    alive: tuple[bool, ...]  # False: the body is dead (ran empty, killed, emptied)
    paused: tuple[int, ...]  # robots whose firmware is frozen
    partitions: tuple[tuple[int, ...], ...]  # each a group that hears nobody outside it (0 is the station)
    robots_at_position: float
    all_labels_occupied: bool
    events: tuple[LoggedEvent, ...]
    dropped: int = 0  # records the sender dropped just before this one
    silent: tuple[int, ...] = ()  # robots whose agent process the world has not heard (no liveliness), body alive


# --- encoding ---------------------------------------------------------------------------------------------------


def encode_scene(scene: SceneRecord) -> bytes:
    targets = [[t.label, t.pred, float(t.x_cm), float(t.y_cm)] for t in scene.targets]
    obj = [
        SCENE,
        scene.title,
        scene.steps,
        float(scene.step_s),
        float(scene.robot_radius_cm),
        float(scene.charger_radius_cm),
        float(scene.in_place_tolerance_cm),
        float(scene.network_tolerance_cm),
        scene.pattern_labels,
        list(scene.robot_ids),
        targets,
        [[float(x_cm), float(y_cm)] for x_cm, y_cm in scene.stations],
    ]
    if scene.walls or scene.state_names:  # a scene without walls keeps the 12 elements it had before walls
        obj.append([[float(v) for v in side] for side in scene.walls])
    if scene.state_names:  # and one whose firmware names no state the 13 it had before names
        obj.append([[robot, state, name] for robot, state, name in scene.state_names])
    return pack(obj, f"telemetry {SCENE}")


def encode_step(record: StepRecord) -> bytes:
    obj = [
        STEP,
        record.step,
        list(record.robot_id),
        [float(v) for v in record.x_cm],
        [float(v) for v in record.y_cm],
        [float(v) for v in record.heading_rad],
        list(record.state),
        list(record.label),
        [float(v) for v in record.soc],
        [bool(v) for v in record.alive],
        list(record.paused),
        [list(group) for group in record.partitions],
        float(record.robots_at_position),
        bool(record.all_labels_occupied),
        [[e.step, e.kind, e.robot, e.level, e.text] for e in record.events],
        record.dropped,
        list(record.silent),
    ]
    return pack(obj, f"telemetry {STEP}")


# --- decoding ---------------------------------------------------------------------------------------------------


def decode(data: bytes) -> SceneRecord | StepRecord:
    """The record in ``data``, of either kind; :class:`EnvelopeError` for anything else."""
    obj = unpack(data, "telemetry", None)
    if not obj:
        raise EnvelopeError("telemetry record is an empty array", BAD_LENGTH)
    if obj[0] == SCENE:
        return _scene(obj)
    if obj[0] == STEP:
        return _step(obj)
    raise EnvelopeError(f"telemetry record of unknown kind {obj[0]!r}", BAD_TYPE)


def _fail(reason: str, what: str) -> EnvelopeError:
    return EnvelopeError(f"telemetry record: {what}", reason)


def _length(obj: tuple[Any, ...], length: int, kind: str) -> None:
    if len(obj) != length:
        raise _fail(BAD_LENGTH, f"a {kind} array of {len(obj)} elements, not {length}")


def _int(value: Any, low: int, high: int, name: str) -> int:
    if type(value) is not int:
        raise _fail(BAD_TYPE, f"{name} is not an int")
    if not low <= value <= high:
        raise _fail(OUT_OF_RANGE, f"{name} {value} is outside {low}..{high}")
    return value


def _float(value: Any, name: str, positive: bool = False) -> float:
    if type(value) is not float:
        raise _fail(BAD_TYPE, f"{name} is not a float")
    if not isfinite(value):
        raise _fail(NOT_FINITE, f"{name} {value!r}")
    if positive and not value > 0.0:
        raise _fail(OUT_OF_RANGE, f"{name} {value!r} is not positive")
    return value


def _text(value: Any, name: str) -> str:
    if type(value) is not str:
        raise _fail(BAD_TYPE, f"{name} is not a string")
    if len(value) > TEXT_MAX:
        raise _fail(BAD_LENGTH, f"{name} of {len(value)} characters, over {TEXT_MAX}")
    return value


def _array(value: Any, name: str, length: int | None = None) -> tuple[Any, ...]:
    if type(value) is not tuple:
        raise _fail(BAD_TYPE, f"{name} is not an array")
    if length is not None and len(value) != length:
        raise _fail(BAD_LENGTH, f"{name} has {len(value)} elements, not {length}")
    return value


def _ids(value: Any, name: str, length: int | None = None) -> tuple[int, ...]:
    return tuple(_int(v, 0, ROBOT_ID_MAX, name) for v in _array(value, name, length))


def _scene(obj: tuple[Any, ...]) -> SceneRecord:
    if len(obj) == 11:  # a scene from before forests: its one station at the origin
        obj = (*obj, ((0.0, 0.0),))
    if len(obj) == 12:  # a scene without walls
        obj = (*obj, ())
    if len(obj) == 13:  # a scene whose firmware names no state
        obj = (*obj, ())
    _length(obj, 14, SCENE)
    _, title, steps, step_s, robot_radius, charger_radius, tolerance, network, pattern_labels, robot_ids, rows, at = (
        obj[:12]
    )
    walls = tuple(
        (_float(x0, "wall x0_cm"), _float(y0, "wall y0_cm"), _float(x1, "wall x1_cm"), _float(y1, "wall y1_cm"))
        for x0, y0, x1, y1 in (_array(side, "a wall", 4) for side in _array(obj[12], "walls"))
    )
    names = tuple(
        (_int(robot, 0, ROBOT_ID_MAX, "named robot"), _int(state, 0, STATE_MAX, "named state"), _text(name, "name"))
        for robot, state, name in (_array(row, "a state name", 3) for row in _array(obj[13], "state names"))
    )
    stations = tuple(
        (_float(x_cm, "station x_cm"), _float(y_cm, "station y_cm"))
        for x_cm, y_cm in (_array(row, "a station", 2) for row in _array(at, "stations"))
    )
    if not stations:
        raise _fail(BAD_LENGTH, "a scene without a station")
    targets = []
    for row in _array(rows, "targets"):
        label, pred, x_cm, y_cm = _array(row, "a target", 4)
        targets.append(
            Target(
                _int(label, 1, LABEL_FIELD_MAX, "target label"),
                _int(pred, LABEL_MIN, LABEL_FIELD_MAX, "target predecessor"),
                _float(x_cm, "target x_cm"),
                _float(y_cm, "target y_cm"),
            )
        )
    return SceneRecord(
        _text(title, "title"),
        _int(steps, 0, STEP_MAX, "steps"),
        _float(step_s, "step_s", positive=True),
        _float(robot_radius, "robot_radius_cm", positive=True),
        _float(charger_radius, "charger_radius_cm", positive=True),
        _float(tolerance, "in_place_tolerance_cm", positive=True),
        _float(network, "network_tolerance_cm", positive=True),
        _int(pattern_labels, 0, LABEL_FIELD_MAX, "pattern_labels"),
        _ids(robot_ids, "robot id"),
        tuple(targets),
        stations,
        walls,
        names,
    )


def _step(obj: tuple[Any, ...]) -> StepRecord:
    _length(obj, 17, STEP)
    (
        _,
        step,
        ids,
        xs,
        ys,
        headings,
        states,
        labels,
        socs,
        alive,
        paused,
        partitions,
        in_place,
        network,
        events,
        dropped,
        silent,
    ) = obj
    robot_id = _ids(ids, "robot id")
    n = len(robot_id)
    flags = _array(alive, "alive", n)
    if any(type(flag) is not bool for flag in flags):
        raise _fail(BAD_TYPE, "an alive flag is not a bool")
    if type(network) is not bool:
        raise _fail(BAD_TYPE, "all_labels_occupied is not a bool")
    robots_at_position = _float(in_place, "robots_at_position")
    if not 0.0 <= robots_at_position <= 1.0:
        raise _fail(OUT_OF_RANGE, f"robots_at_position {robots_at_position!r} is outside 0..1")
    logged = []
    for row in _array(events, "events"):
        at, kind, robot, level, text = _array(row, "an event", 5)
        logged.append(
            LoggedEvent(
                _int(at, 0, STEP_MAX, "event step"),
                _text(kind, "event kind"),
                _int(robot, -1, ROBOT_ID_MAX, "event robot"),
                _text(level, "event level"),
                _text(text, "event text"),
            )
        )
    return StepRecord(
        _int(step, 0, STEP_MAX, "step"),
        robot_id,
        tuple(_float(v, "x_cm") for v in _array(xs, "x_cm", n)),
        tuple(_float(v, "y_cm") for v in _array(ys, "y_cm", n)),
        tuple(_float(v, "heading_rad") for v in _array(headings, "heading_rad", n)),
        tuple(_int(v, TELEMETRY_STATE_MIN, STATE_MAX, "state") for v in _array(states, "state", n)),
        tuple(_int(v, LABEL_MIN, LABEL_FIELD_MAX, "label") for v in _array(labels, "label", n)),
        tuple(_float(v, "soc") for v in _array(socs, "soc", n)),
        flags,
        _ids(paused, "paused robot"),
        tuple(_ids(group, "partitioned robot") for group in _array(partitions, "partitions")),
        robots_at_position,
        network,
        tuple(logged),
        _int(dropped, 0, STEP_MAX, "dropped"),
        _ids(silent, "silent robot"),
    )
