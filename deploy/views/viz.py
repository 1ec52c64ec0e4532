"""A run in Rerun: the tree's targets, the stations, every robot by FSM state, faults, SoC, metrics and events.

A :class:`Viz` is made from a sink spec (:func:`parse_spec`): ``save:PATH.rrd`` writes a recording, ``spawn`` starts the
native viewer and streams to it, and ``connect[:ADDR]`` streams to a viewer that is already running (``ADDR`` is
``PORT``, ``HOST:PORT`` or a ``rerun+http://HOST:PORT/proxy`` URL). It is the one drawing code of every run, fed
telemetry records (:mod:`protocol.telemetry`) wherever they come from: the experiment in this process (``swarmfw run
--rerun``, and the world process), the bus (``swarmfw monitor``) or a finished run's files (``swarmfw replay``).
:meth:`Viz.start` opens the sink and logs the static scene from a :class:`~protocol.telemetry.SceneRecord`,
:meth:`Viz.log` takes a :class:`~protocol.telemetry.StepRecord` after each step, and :meth:`Viz.close` ends it. It is
the only module that imports rerun (and numpy), and only when a sink opens, so a run without ``--rerun`` never loads
them (tests/test_import_claims.py).

Entity paths::

    swarm                       static: one annotation class per FSM state, Depleted, Off and Paused; a y-flip
    swarm/station               static: every charging station (labels 0..S-1), drawn as the charger's spot
    swarm/station_label         static: its name, just below the pad (never on a robot's label)
    swarm/targets               static: label S..N at its position, a disc the size of its in-place tolerance
    swarm/target_labels         static: each label's name, just above its disc (robot labels hang below robots)
    swarm/target_rings          static: the rim of each disc, so an empty position stands out
    swarm/tree                  static: a line from every label to its predecessor
    swarm/walls                 static: every wall's side (a box's four), only in a scene with walls
    swarm/robots                one point per robot (instance k is the k-th robot id), class = state,
                                "R3 Joined L5 72%"
    swarm/serving               in a forest: a ring around every robot that serves a tree, in the tree's colour
    swarm/headings              one short arrow per robot, from its centre along its heading (no label)
    swarm/dead                  a cross over every robot whose body is dead (ran empty, killed, emptied)
    swarm/partitions            a ring around every robot of a radio partition, one colour per group
    swarm/exchanges             a line between the two robots of each exchange in flight (GoDown and GoUp)
    soc                         every robot's battery gauge (Scalars, one series per robot: R<k>, a fixed colour
                                each, neighbouring ids far apart)
    metrics                     the share of robots at their exact position (Fig. 6), and 1 while every pattern
                                label is occupied (Fig. 7's caption), else 0
    events                      TextLog: the run's events (FSM transitions, robots running empty, the pattern
                                forming, faults, agents lost and back), each at the step it happened

In a forest of several stations every tree has its own colour (:data:`TREE_COLORS`, by station): its positions,
their names and rims, its edges and the name of its station; a robot serves the tree of the label it reports, unless
it is Free (then it serves none, and has no ring). A pattern of one station is drawn in the colours of a tree, as
before forests.

Positions are the world's, in cm, station 0 at the origin; the Transform3D on ``swarm`` flips y, so the 2D view (whose y
axis points down) shows them with y up. Every row is stamped on two timelines: ``step`` (a sequence) and ``sim_time`` (a
duration, step * step_s). What never changes (radii, draw order, colours, series names) is logged once, as static data.
:func:`_blueprint` sets the layout: the swarm left; SoC, pattern metrics and events right; side panels collapsed.

Theory of operation. The drawn steps are gathered in :class:`_Frames` and go out as columns: one ``send_columns`` per
entity for all the steps of the last :data:`SEND_PERIOD_S` of wall time. A viewer still sees the run move ten times a
second, at a small fraction of the cost of a dozen ``log`` calls a step. The fault marks are sent only while there are
some (or to clear the last ones), and the SoC entity holds one series per robot. With ``every`` > 1 only every
``every``-th step is drawn, but the events of every record are logged at once, so no event is lost.
"""

from __future__ import annotations

import importlib.util
import math
import shutil
import sys
import time
import uuid
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from agent.fsm import NO_LABEL, STATE_NAMES, State
from base.errors import SwarmfwError
from protocol.telemetry import SceneRecord, StepRecord

if TYPE_CHECKING:
    import rerun
    import rerun.blueprint

APPLICATION_ID = "swarmfw"
SPEC_HELP = "save:PATH.rrd, spawn, or connect[:ADDR] (ADDR: PORT, HOST:PORT or rerun+http://HOST:PORT/proxy)"
DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 9876
URL_SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")
VIEWER_TIMEOUT_S = 10.0  # how long start() and close() wait for a viewer to take the data

DEPLETED_CLASS = len(State)  # a robot whose battery ran empty (it stays where it stopped)
OFF_CLASS = len(State) + 1  # no firmware runs on the robot: killed, lost, or its battery emptied by a fault
PAUSED_CLASS = len(State) + 2  # its firmware is frozen (a pause fault): it stands still, silent
SILENT_CLASS = len(State) + 3  # the world has not heard its agent process (no liveliness): its motors stop, body stays
DEAD_CLASSES = frozenset({DEPLETED_CLASS, OFF_CLASS})  # drawn with a cross
STATE_COLORS: dict[int, tuple[int, int, int]] = {
    State.FREE: (170, 170, 170),
    State.ASKING: (255, 150, 0),
    State.JOINING: (235, 215, 0),
    State.JOINED: (40, 190, 70),
    State.UP_ASKING: (0, 190, 220),
    State.GO_UP: (70, 110, 255),
    State.GO_DOWN: (200, 80, 230),
    DEPLETED_CLASS: (190, 70, 70),
    OFF_CLASS: (125, 125, 125),
    PAUSED_CLASS: (240, 240, 255),
    SILENT_CLASS: (120, 90, 160),
}
"""The colour of every annotation class: the FSM states, then Depleted, Off, Paused and Silent."""
CLASS_NAMES: dict[int, str] = {
    **{int(state): name for state, name in STATE_NAMES.items()},
    DEPLETED_CLASS: "Depleted",
    OFF_CLASS: "Off",
    PAUSED_CLASS: "Paused",
    SILENT_CLASS: "Silent",
}
ROBOT_COLORS: tuple[tuple[int, int, int], ...] = (
    (70, 140, 255),
    (255, 140, 0),
    (60, 200, 80),
    (240, 60, 60),
    (175, 115, 255),
    (255, 225, 50),
    (0, 215, 215),
    (255, 110, 185),
    (190, 190, 190),
    (165, 100, 45),
    (170, 255, 110),
    (255, 185, 150),
)
"""Each robot's SoC line: neighbouring ids get colours far apart (cycled past twelve robots)."""

STATION_COLOR = (250, 200, 60)
TARGET_COLOR = (90, 210, 130, 90)
TARGET_RING_COLOR = (120, 235, 160)
SPARE_TARGET_COLOR = (150, 150, 150, 50)  # a label beyond the robots there are: not part of the pattern to form
TREE_COLOR = (130, 130, 130)
TREE_COLORS: tuple[tuple[int, int, int], ...] = (
    (70, 140, 255),
    (255, 140, 0),
    (200, 90, 230),
    (0, 205, 205),
    (240, 70, 90),
    (190, 200, 40),
    (255, 120, 190),
    (160, 110, 60),
    (150, 150, 255),
    (255, 215, 150),
)
"""Each tree's colour in a forest, by station (cycled past ten); neighbouring stations' colours far apart, and no
green, which is Joined's."""
TARGET_ALPHA = 90
SERVING_RING_CM = 3.0  # a serving ring's gap outside the robot's disc (inside a partition ring)
DEAD_MARK_COLOR = (255, 70, 70)
PARTITION_COLORS = ((255, 90, 200), (90, 220, 255), (255, 230, 90), (160, 255, 120))
EXCHANGE_COLOR = (230, 120, 255)
HEADING_LENGTH = 1.6  # heading line length, in robot radii: it pokes out of the robot's disc
PARTITION_RING_CM = 6.0  # a partition ring's gap outside the robot's disc
RING_POINTS = 33
SWARM_MARGIN_CM = 60.0  # the swarm view shows the pattern's extent and this much around it
LINE_UI_POINTS = 1.0
SOC_PATH = "soc"
WALLS_PATH = "swarm/walls"
WALL_COLOR = (90, 70, 50)  # dark brown: apart from the grey tree edges and every state colour
WALL_UI_POINTS = 3.0  # thicker than a tree edge: a wall is what a robot cannot cross
METRICS_PATH = "metrics"
METRIC_NAMES = ("robots at their position", "all labels occupied")
ROBOTS_PATH = "swarm/robots"
HEADINGS_PATH = "swarm/headings"
DEAD_PATH = "swarm/dead"
PARTITIONS_PATH = "swarm/partitions"
SERVING_PATH = "swarm/serving"
EXCHANGES_PATH = "swarm/exchanges"
EVENTS_PATH = "events"
SEND_PERIOD_S = 0.1
SEND_MAX_STEPS = 1000
"""Drawn steps go out in batches: whatever gathered in SEND_PERIOD_S of wall time (at most SEND_MAX_STEPS)."""

Point = tuple[float, float]
Strip = list[Point]


@dataclass(frozen=True, slots=True)
class VizSpec:
    """Where the data goes: ``sink`` is save, spawn or connect; ``target`` the .rrd path or the viewer's URL."""

    sink: str
    target: str = ""


def parse_spec(spec: str) -> VizSpec:
    """``save:PATH.rrd`` | ``spawn`` | ``connect`` | ``connect:ADDR``; anything else is a one-line SwarmfwError."""
    sink, _, rest = spec.strip().partition(":")
    if sink == "save":
        if not rest.endswith(".rrd") or rest == ".rrd":
            raise SwarmfwError(f"--rerun {spec!r}: save needs a file name ending in .rrd (save:PATH.rrd)")
        return VizSpec("save", rest)
    if sink == "spawn" and not rest:
        return VizSpec("spawn")
    if sink == "connect":
        return VizSpec("connect", _grpc_url(spec, rest))
    raise SwarmfwError(f"--rerun {spec!r}: expected {SPEC_HELP}")


def _grpc_url(spec: str, addr: str) -> str:
    """The viewer's gRPC URL from '', PORT, HOST:PORT or a full rerun URL."""
    if addr.startswith(URL_SCHEMES):
        if not addr.rstrip("/").endswith("/proxy"):
            raise SwarmfwError(f"--rerun {spec!r}: a viewer URL ends in /proxy (rerun+http://HOST:PORT/proxy)")
        return addr
    host, _, port = addr.rpartition(":")
    if not addr:
        host, port = DEFAULT_HOST, str(DEFAULT_PORT)
    elif not host:
        host = DEFAULT_HOST
    if not port.isdigit() or not 0 < int(port) < 65536:
        raise SwarmfwError(f"--rerun {spec!r}: expected {SPEC_HELP}")
    return f"rerun+http://{host}:{int(port)}/proxy"


class Viz:
    """One run's Rerun recording: opened by :meth:`start`, fed by :meth:`log`, ended by :meth:`close`."""

    def __init__(self, spec: VizSpec | str, every: int = 1) -> None:
        self.spec = parse_spec(spec) if isinstance(spec, str) else spec
        if every < 1:
            raise SwarmfwError(f"rerun every = {every}: draw at least every step (every >= 1)")
        self.every = every
        self.steps_logged = 0
        self._rec: rerun.RecordingStream | None = None
        self._frames: _Frames | None = None

    # --- the run ----------------------------------------------------------------------------------------------

    def start(self, scene: SceneRecord) -> None:
        """Open the sink and log the static scene: colours, y-flip, station, targets, tree, SoC series."""
        import numpy  # noqa: F401  (imported with rerun, so that the first step does not pay for it)
        import rerun as rr

        rec = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4())
        rec.set_log_time_enabled(False)  # the run's own timelines only: step and sim_time
        self._open(rec, scene)
        rec.send_recording_name(scene.title)
        self._frames = _Frames(scene)
        _log_scene(rec, scene)
        if self.spec.sink != "save":
            self._flush(rec, fatal=True)  # a viewer that is not there fails the run now, not at its end
        self._rec = rec

    def wants(self) -> bool:
        return self._rec is not None

    def log(self, record: StepRecord) -> None:
        """Take one step's record: its events now, its robots and scalars every ``every`` steps."""
        rec, frames = self._rec, self._frames
        if rec is None or frames is None:
            return
        if record.events:
            import rerun as rr

            for event in record.events:
                rec.set_time("step", sequence=event.step)
                rec.set_time("sim_time", duration=event.step * frames.step_s)
                rec.log(EVENTS_PATH, rr.TextLog(event_line(event.step, event.text), level=event.level))
        if record.step % self.every == 0:
            frames.append(record)
            self.steps_logged += 1
            if len(frames.steps) >= SEND_MAX_STEPS or time.monotonic() >= frames.due_s:
                frames.send(rec)

    def close(self) -> None:
        """Hand the last data to the sink and close it (a viewer that went away is a warning, not an error)."""
        rec, self._rec = self._rec, None
        if rec is not None:
            if self._frames is not None:
                self._frames.send(rec)
            self._flush(rec, fatal=False)
            rec.disconnect()

    # --- internals ----------------------------------------------------------------------------------------------

    def _open(self, rec: rerun.RecordingStream, scene: SceneRecord) -> None:
        import rerun as rr

        spec, blueprint = self.spec, _blueprint(scene)
        try:
            if spec.sink == "save":
                Path(spec.target).parent.mkdir(parents=True, exist_ok=True)
                rec.save(spec.target, default_blueprint=blueprint)
            elif spec.sink == "spawn":
                rr.spawn(executable_path=_viewer_executable(), default_blueprint=blueprint, recording=rec)
            else:
                rec.connect_grpc(spec.target, default_blueprint=blueprint)
        except (OSError, RuntimeError) as err:
            where = f" {spec.target}" if spec.target else ""
            raise SwarmfwError(f"rerun {spec.sink}{where}: {_first_line(err)}") from None

    def _flush(self, rec: rerun.RecordingStream, fatal: bool) -> None:
        try:
            rec.flush(timeout_sec=VIEWER_TIMEOUT_S)
        except RuntimeError as err:
            if self.spec.sink == "spawn":
                message = f"the spawned Rerun viewer took no data: {_first_line(err)}"
                hint = " (no display here? save a recording instead: --rerun save:run.rrd)"
            elif self.spec.sink == "connect":
                message = f"no Rerun viewer took the data at {self.spec.target}: {_first_line(err)}"
                hint = " (is one running? start one with `rerun`)"
            else:
                message, hint = f"the recording {self.spec.target} was not written: {_first_line(err)}", ""
            if fatal:
                rec.disconnect()
                raise SwarmfwError(message + hint) from None
            print(f"swarmfw: warning: {message}", file=sys.stderr)


def _log_scene(rec: rerun.RecordingStream, scene: SceneRecord) -> None:
    import rerun as rr

    names = legend_names(scene)
    rec.log(
        "swarm",
        rr.AnnotationContext(
            [rr.AnnotationInfo(id=cls, label=names[cls], color=color) for cls, color in STATE_COLORS.items()]
        ),
        rr.Transform3D(scale=[1.0, -1.0, 1.0]),
        static=True,
    )
    stations = list(scene.stations)
    forest = len(stations) > 1
    rec.log(
        "swarm/station",
        rr.Points2D(stations, radii=scene.charger_radius_cm, colors=[STATION_COLOR], draw_order=2),
        static=True,
    )
    below_cm = scene.charger_radius_cm + 2.5 * scene.robot_radius_cm
    rec.log(
        "swarm/station_label",
        rr.Points2D(
            [(x, y - below_cm) for x, y in stations],
            radii=0.0,
            labels=[f"station {k}" for k in range(len(stations))] if forest else ["station"],
            colors=[tree_color(k) for k in range(len(stations))] if forest else [STATION_COLOR],
            show_labels=True,
        ),
        static=True,
    )
    targets = scene.targets
    trees = target_trees(scene)
    positions = [(t.x_cm, t.y_cm) for t in targets]
    pattern = [t.label < len(stations) + scene.pattern_labels for t in targets]
    colors = [tree_color(trees[t.label]) if forest else TARGET_RING_COLOR for t in targets]  # per target, opaque
    tolerance = scene.in_place_tolerance_cm
    rec.log(
        "swarm/targets",
        rr.Points2D(
            positions,
            radii=tolerance,
            colors=[
                SPARE_TARGET_COLOR if not inside else (*color, TARGET_ALPHA) if forest else TARGET_COLOR
                for inside, color in zip(pattern, colors, strict=True)
            ],
            draw_order=1,
        ),
        static=True,
    )
    above_cm = tolerance + 0.9 * scene.robot_radius_cm  # a robot's label hangs below it: the label's name goes above
    rec.log(
        "swarm/target_labels",
        rr.Points2D(
            [(x, y + above_cm) for x, y in positions],
            radii=0.0,
            colors=[color if inside else SPARE_TARGET_COLOR[:3] for inside, color in zip(pattern, colors, strict=True)],
            labels=[f"L{t.label}" for t in targets],
            show_labels=True,
        ),
        static=True,
    )
    rec.log(
        "swarm/target_rings",
        rr.LineStrips2D(
            [_ring(x, y, tolerance) for (x, y), inside in zip(positions, pattern, strict=True) if inside],
            radii=rr.Radius.ui_points(LINE_UI_POINTS + 0.5),
            colors=[color for color, inside in zip(colors, pattern, strict=True) if inside] if forest else colors[:1],
            draw_order=1.5,
        ),
        static=True,
    )
    where = {**dict(enumerate(stations)), **{t.label: (t.x_cm, t.y_cm) for t in targets}}
    edges = [t for t in targets if t.pred in where]
    rec.log(
        "swarm/tree",
        rr.LineStrips2D(
            [[where[t.pred], where[t.label]] for t in edges],
            radii=rr.Radius.ui_points(LINE_UI_POINTS),
            colors=[tree_color(trees[t.label]) for t in edges] if forest else [TREE_COLOR],
            draw_order=0,
        ),
        static=True,
    )
    if scene.walls:
        rec.log(
            WALLS_PATH,
            rr.LineStrips2D(
                [[(x0, y0), (x1, y1)] for x0, y0, x1, y1 in scene.walls],
                radii=rr.Radius.ui_points(WALL_UI_POINTS),
                colors=[WALL_COLOR],
                draw_order=0.5,
            ),
            static=True,
        )
    robots = len(scene.robot_ids)
    rec.log(
        SOC_PATH,
        rr.SeriesLines(
            names=[f"R{robot_id}" for robot_id in scene.robot_ids],
            colors=[ROBOT_COLORS[index % len(ROBOT_COLORS)] for index in range(robots)],
            widths=[1.5] * robots,
        ),
        static=True,
    )
    rec.log(METRICS_PATH, rr.SeriesLines(names=list(METRIC_NAMES), colors=[(60, 200, 80), (70, 140, 255)]), static=True)
    # what never changes is logged once: the per-step rows carry positions, classes and texts only
    rec.log(
        ROBOTS_PATH, rr.Points2D.from_fields(radii=scene.robot_radius_cm, show_labels=True, draw_order=3), static=True
    )
    rec.log(
        HEADINGS_PATH,
        rr.Arrows2D.from_fields(radii=rr.Radius.ui_points(LINE_UI_POINTS + 0.5), show_labels=False, draw_order=4),
        static=True,
    )
    rec.log(
        DEAD_PATH,
        rr.LineStrips2D.from_fields(radii=rr.Radius.ui_points(2.0), colors=[DEAD_MARK_COLOR], draw_order=5),
        static=True,
    )
    rec.log(
        PARTITIONS_PATH,
        rr.LineStrips2D.from_fields(radii=rr.Radius.ui_points(2.0), draw_order=2.5),
        static=True,
    )
    if forest:
        rec.log(SERVING_PATH, rr.LineStrips2D.from_fields(radii=rr.Radius.ui_points(1.5), draw_order=2.6), static=True)
    rec.log(
        EXCHANGES_PATH,
        rr.LineStrips2D.from_fields(radii=rr.Radius.ui_points(2.5), colors=[EXCHANGE_COLOR], draw_order=2.8),
        static=True,
    )


class _Marks:
    """One entity's marks, a variable number a step, sent as one partitioned column.

    With a ``shape`` (strips of offsets from a centre, cm) each mark is that shape placed at a centre; without one,
    a mark is the segment between two points. Built with numpy when sent, so a step costs a few appends.
    """

    def __init__(self, shape: list[Strip] | None = None) -> None:
        self.shape = shape
        self.points: list[Point] = []  # a centre per mark (with a shape), else both ends of each segment
        self.colors: list[tuple[int, int, int]] = []  # one per mark
        self.per_step: list[int] = []  # marks per step
        self.showing = False  # the last row sent had marks (an empty batch after it must clear them)

    def columns(self) -> Any | None:
        """The marks as LineStrips2D columns, partitioned by step, then cleared; None when there is nothing to
        send (no marks now, and none shown: most of a run has no fault to mark)."""
        import numpy as np
        import rerun as rr

        if not self.showing and not any(self.per_step):
            self.per_step.clear()
            return None
        self.showing = self.per_step[-1] > 0

        points = np.asarray(self.points, dtype=np.float64).reshape(-1, 2)
        colors = np.asarray(self.colors, dtype=np.uint8).reshape(-1, 3)
        if self.shape is None:
            strips, per_mark = points.reshape(-1, 2, 2), 1
        else:
            shape = np.asarray(self.shape, dtype=np.float64)  # (strips, points, 2)
            per_mark = len(shape)
            strips = (points[:, None, None, :] + shape[None]).reshape(-1, shape.shape[1], 2)
        columns = rr.LineStrips2D.columns(strips=strips.astype(np.float32), colors=np.repeat(colors, per_mark, axis=0))
        partitioned = columns.partition([count * per_mark for count in self.per_step])
        for column in (self.points, self.colors, self.per_step):
            column.clear()
        return partitioned


class _Frames:
    """The drawn steps not sent yet: every robot's columns, the fault marks and every scalar, sent as columns.

    One ``send_columns`` per entity carries many steps: a few calls every SEND_PERIOD_S instead of a dozen per step.
    """

    def __init__(self, scene: SceneRecord) -> None:
        self.step_s = scene.step_s
        self.robot_radius_cm = scene.robot_radius_cm
        self.heading_cm = HEADING_LENGTH * scene.robot_radius_cm
        self.pred = {target.label: target.pred for target in scene.targets}
        self.stations = dict(enumerate(scene.stations))
        self.trees = target_trees(scene) if len(scene.stations) > 1 else None  # label -> tree, in a forest only
        self.names = robot_state_names(scene)
        self.steps: list[int] = []
        self.x_cm: list[float] = []
        self.y_cm: list[float] = []
        self.heading_rad: list[float] = []
        self.classes: list[int] = []
        self.texts: list[str] = []
        self.robots_per_step: list[int] = []
        cross = self.robot_radius_cm * 0.6  # the cross stays inside the disc, clear of the label
        self.dead = _Marks([[(-cross, -cross), (cross, cross)], [(-cross, cross), (cross, -cross)]])
        self.partitions = _Marks([_ring(0.0, 0.0, self.robot_radius_cm + PARTITION_RING_CM)])
        self.exchanges = _Marks()
        self.serving = _Marks([_ring(0.0, 0.0, self.robot_radius_cm + SERVING_RING_CM)])
        self.soc: list[float] = []  # every robot's, step after step (one series per robot, one entity)
        self.metrics: list[float] = []  # at position, all occupied; step after step
        self.due_s = 0.0

    def append(self, record: StepRecord) -> None:
        paused, silent = set(record.paused), set(record.silent)
        classes = [
            robot_class(state, alive, robot_id in paused, robot_id in silent)
            for robot_id, state, alive in zip(record.robot_id, record.state, record.alive, strict=True)
        ]
        self.steps.append(record.step)
        self.robots_per_step.append(len(record.robot_id))
        self.x_cm.extend(record.x_cm)
        self.y_cm.extend(record.y_cm)
        self.heading_rad.extend(record.heading_rad)
        self.classes.extend(classes)
        names = self.names
        self.texts.extend(
            robot_text(robot_id, cls, label, soc, names.get(robot_id))
            for robot_id, cls, label, soc in zip(record.robot_id, classes, record.label, record.soc, strict=True)
        )
        self.soc.extend(record.soc)
        self.metrics += (record.robots_at_position, float(record.all_labels_occupied))
        self._mark_dead(record, classes)
        self._mark_partitions(record)
        self._mark_exchanges(record)
        if self.trees is not None:
            self._mark_serving(record, self.trees)

    def _mark_dead(self, record: StepRecord, classes: list[int]) -> None:
        marks, count = self.dead, 0
        for x, y, cls in zip(record.x_cm, record.y_cm, classes, strict=True):
            if cls in DEAD_CLASSES:
                marks.points.append((x, y))
                marks.colors.append(DEAD_MARK_COLOR)
                count += 1
        marks.per_step.append(count)

    def _mark_partitions(self, record: StepRecord) -> None:
        marks, count = self.partitions, 0
        if record.partitions:
            poses = zip(record.robot_id, zip(record.x_cm, record.y_cm, strict=True), strict=True)
            where = {**self.stations, **dict(poses)}
            for index, group in enumerate(record.partitions):
                color = PARTITION_COLORS[index % len(PARTITION_COLORS)]
                for robot_id in group:
                    if robot_id in where:
                        marks.points.append(where[robot_id])
                        marks.colors.append(color)
                        count += 1
        marks.per_step.append(count)

    def _mark_exchanges(self, record: StepRecord) -> None:
        """A GoDown robot announces the label it gave up; its partner, in GoUp, holds that label's predecessor."""
        marks, count = self.exchanges, 0
        going_up = {
            label: (x, y)
            for state, label, x, y in zip(record.state, record.label, record.x_cm, record.y_cm, strict=True)
            if state == State.GO_UP and label != NO_LABEL
        }
        for state, label, x, y in zip(record.state, record.label, record.x_cm, record.y_cm, strict=True):
            partner = going_up.get(self.pred.get(label, NO_LABEL)) if state == State.GO_DOWN else None
            if partner is not None:
                marks.points += [(x, y), partner]
                marks.colors.append(EXCHANGE_COLOR)
                count += 1
        marks.per_step.append(count)

    def _mark_serving(self, record: StepRecord, trees: dict[int, int]) -> None:
        """A ring in its tree's colour around every live robot that serves a tree (a Free robot serves none)."""
        marks, count = self.serving, 0
        for x, y, state, label, alive in zip(
            record.x_cm, record.y_cm, record.state, record.label, record.alive, strict=True
        ):
            tree = trees.get(label)
            if tree is not None and alive and state > State.FREE:
                marks.points.append((x, y))
                marks.colors.append(tree_color(tree))
                count += 1
        marks.per_step.append(count)

    def send(self, rec: rerun.RecordingStream) -> None:
        """Send what is buffered (one row per step and entity) and start over."""
        self.due_s = time.monotonic() + SEND_PERIOD_S
        steps = self.steps
        if not steps:
            return
        import numpy as np
        import rerun as rr

        indexes = [
            rr.TimeColumn("step", sequence=steps),
            rr.TimeColumn("sim_time", duration=np.asarray(steps, dtype=np.float64) * self.step_s),
        ]
        positions = np.column_stack((self.x_cm, self.y_cm))
        heading = np.asarray(self.heading_rad)
        vectors = self.heading_cm * np.column_stack((np.cos(heading), np.sin(heading)))
        classes = np.asarray(self.classes, dtype=np.uint16)
        per_step = self.robots_per_step
        rec.send_columns(
            ROBOTS_PATH,
            indexes=indexes,
            columns=rr.Points2D.columns(positions=positions, class_ids=classes, labels=self.texts).partition(per_step),
        )
        rec.send_columns(
            HEADINGS_PATH,
            indexes=indexes,
            columns=rr.Arrows2D.columns(origins=positions, vectors=vectors, class_ids=classes).partition(per_step),
        )
        for path, marks in (
            (DEAD_PATH, self.dead),
            (PARTITIONS_PATH, self.partitions),
            (EXCHANGES_PATH, self.exchanges),
            (SERVING_PATH, self.serving),
        ):
            columns = marks.columns()
            if columns is not None:
                rec.send_columns(path, indexes=indexes, columns=columns)
        rec.send_columns(SOC_PATH, indexes=indexes, columns=rr.Scalars.columns(scalars=self.soc).partition(per_step))
        rec.send_columns(
            METRICS_PATH,
            indexes=indexes,
            columns=rr.Scalars.columns(scalars=self.metrics).partition([len(METRIC_NAMES)] * len(steps)),
        )
        self.steps = []
        self.robots_per_step = []
        for column in (self.x_cm, self.y_cm, self.heading_rad, self.classes, self.texts, self.soc, self.metrics):
            column.clear()


def target_trees(scene: SceneRecord) -> dict[int, int]:
    """label -> the station whose tree it belongs to, by following the targets' predecessors down to a station."""
    n_stations, pred = len(scene.stations), {t.label: t.pred for t in scene.targets}
    trees: dict[int, int] = {}
    for label in pred:
        node, steps = label, 0
        while node >= n_stations and node in pred and steps <= len(pred):  # (a broken scene must not loop)
            node, steps = pred[node], steps + 1
        trees[label] = node if 0 <= node < n_stations else 0
    return trees


def tree_color(station: int) -> tuple[int, int, int]:
    """The colour of the tree of ``station`` in a forest."""
    return TREE_COLORS[station % len(TREE_COLORS)]


def robot_class(state: int, alive: bool, paused: bool, silent: bool = False) -> int:
    """The annotation class a robot is drawn in: Depleted or Off when its body is dead, Silent (its process not
    heard, whether paused or not), Paused, else its state."""
    if not alive:
        return OFF_CLASS if state < 0 else DEPLETED_CLASS
    if state < 0:
        return OFF_CLASS
    if silent:
        return SILENT_CLASS
    return PAUSED_CLASS if paused else state


def robot_text(robot_id: int, cls: int, label: int, soc: float, names: Mapping[int, str] | None = None) -> str:
    """'R3 Joined L5 72%' (no label part when the robot holds none; 'R3 Off' when no firmware runs on it), the
    state named as ``names`` (the robot's plug-in's) names it, else as the paper does. The SoC is taken at the
    trace's 1e-5 resolution first, so that a replay of the trace writes the same text."""
    if cls == OFF_CLASS:
        return f"R{robot_id} Off"
    held = "" if label == NO_LABEL else f" L{label}"
    name = names[cls] if names is not None and cls in names else CLASS_NAMES.get(cls, f"state {cls}")
    return f"R{robot_id} {name}{held} {round(soc, 5):.0%}"


def robot_state_names(scene: SceneRecord) -> dict[int, dict[int, str]]:
    """Robot id -> the names its firmware gives its states (the scene's ``state_names``)."""
    names: dict[int, dict[int, str]] = {}
    for robot, state, name in scene.state_names:
        names.setdefault(robot, {})[state] = name
    return names


def legend_names(scene: SceneRecord) -> dict[int, str]:
    """The name of every annotation class in the legend: a state's names joined by " / " where robots name it
    differently (a plug-in's and the paper's in a mixed swarm), else its one name."""
    named = robot_state_names(scene)
    legend = dict(CLASS_NAMES)
    if not named:
        return legend
    paper_too = any(robot not in named for robot in scene.robot_ids)
    for state in range(len(State)):
        seen = [names.get(state, CLASS_NAMES[state]) for names in named.values()]
        if paper_too:
            seen.append(CLASS_NAMES[state])
        legend[state] = " / ".join(dict.fromkeys(seen))
    return legend


def event_line(step: int, text: str) -> str:
    """An event as the log shows it: its step first, so that its time can always be read (``#1499  R3 ...``)."""
    return f"#{step:<6d}{text}"


def _ring(x_cm: float, y_cm: float, radius_cm: float) -> Strip:
    return [
        (x_cm + radius_cm * math.cos(a), y_cm + radius_cm * math.sin(a))
        for a in (math.tau * k / (RING_POINTS - 1) for k in range(RING_POINTS))
    ]


def _first_line(err: BaseException) -> str:
    return str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__


def _viewer_executable() -> str | None:
    """The ``rerun`` viewer: on PATH, else the one bundled with rerun-sdk next to this interpreter's packages."""
    on_path = shutil.which("rerun")
    if on_path is not None:
        return on_path
    found = importlib.util.find_spec("rerun_cli")
    if found is None or found.origin is None:
        return None
    bundled = Path(found.origin).with_name("rerun")
    return str(bundled) if bundled.exists() else None


def _blueprint(scene: SceneRecord) -> rerun.blueprint.Blueprint:
    """The default layout: the swarm on the left; SoC, pattern metrics and events on the right; panels collapsed.

    The SoC axis fits the data (robots spend most of a run between 50 % and 100 %), with its legend in the lower
    left, where the lines rarely go; the event log shows the level and the text, which starts with the step (the
    log's own time column is too narrow to read), and no entity column (every event is on ``events``). The time
    panel follows the latest step.
    """
    import rerun.blueprint as rrb

    xs = [*(x for x, _ in scene.stations), *(t.x_cm for t in scene.targets)]
    ys = [*(y for _, y in scene.stations), *(t.y_cm for t in scene.targets)]
    pad = SWARM_MARGIN_CM
    bounds = rrb.VisualBounds2D(  # the pattern and a margin; y flipped as the swarm is
        x_range=(min(xs) - pad, max(xs) + pad), y_range=(-max(ys) - pad, -min(ys) + pad)
    )
    hidden = [rrb.encodings.TimelineColumn(name, visible=False) for name in ("step", "sim_time")]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(name="Swarm", origin="/", contents="/swarm/**", visual_bounds=bounds),
            rrb.Vertical(
                rrb.TimeSeriesView(
                    name="State of charge",
                    origin="/soc",
                    plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.LeftBottom, visible=True),
                ),
                rrb.TimeSeriesView(
                    name="Pattern",
                    origin="/metrics",
                    axis_y=rrb.ScalarAxis(range=(-0.02, 1.05), zoom_lock=True),
                    plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.LeftTop, visible=True),
                ),
                rrb.TextLogView(
                    name="Events",
                    origin="/events",
                    columns=rrb.TextLogColumns(timeline_columns=hidden, text_log_columns=["loglevel", "body"]),
                    format_options=rrb.TextLogFormat(monospace_body=True),
                ),
                row_shares=[5, 3, 4],
            ),
            column_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline="step", play_state="following"),
    )
