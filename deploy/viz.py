"""A run, live in Rerun: the tree's targets, the station, every robot by FSM state, SoC, metrics and events.

Theory of operation: a :class:`Viz` is made from a sink spec (:func:`parse_spec`) -- ``save:PATH.rrd`` writes a
recording, ``spawn`` starts the native viewer and streams to it, ``connect[:ADDR]`` streams to a viewer that is
already running (``ADDR`` is ``PORT``, ``HOST:PORT`` or a ``rerun+http://HOST:PORT/proxy`` URL). The
:class:`deploy.experiment.Experiment` that owns it calls :meth:`Viz.start` once (open the sink, log the static
scene), :meth:`Viz.log_step` after every world step, and :meth:`Viz.close` at the end. Entity paths::

    swarm                       static: one annotation class per FSM state (+ Depleted), a y-flip for the 2D view
    swarm/station               static: the charging station (label 0), drawn as the charger's spot
    swarm/targets               static: label 1..N at its position, drawn as its in-place tolerance disc
    swarm/tree                  static: a line from every label to its predecessor
    swarm/robots                one point per robot (instance k-1 is robot k), class = FSM state, "R3 Joined L5 72%"
    swarm/headings              one short line per robot, from its centre along its heading
    soc/R<k>                    robot k's battery gauge (Scalars, 0..1)
    metrics/robots_at_position  share of robots at their exact position (Fig. 6; Scalars)
    metrics/all_labels_occupied 1 when every pattern label is occupied, else 0 (Fig. 7's caption; Scalars)
    events                      TextLog: the experiment's events (FSM transitions, robots running empty, the
                                pattern forming, injected faults), each at the step it happened

Positions are the world's, in cm, station at the origin; the Transform3D on ``swarm`` flips y so that the 2D view
(whose y axis points down) shows them with y up. Every row is stamped on two timelines: ``step`` (a sequence)
and ``sim_time`` (a duration, step * step_s). What never changes (radii, draw order, colours, series names) is
logged once, as static data. The drawn steps are gathered in :class:`_Frames` and go out as columns, one
``send_columns`` per entity for all the steps of the last SEND_PERIOD_S of wall time: a viewer still sees the run
move ten times a second, at a small fraction of the cost of a dozen ``log`` calls a step. With ``every`` > 1 only
every ``every``-th step is drawn, but the events of every step are logged at once, so no event is
lost. rerun (and numpy) are imported only when a sink opens: building a spec or importing this module costs
nothing, and a run without ``--rerun`` never loads them.

Imports the standard library, ``base.errors``/``agent.fsm`` and (lazily) rerun and numpy; never the firmware,
pymunk or zenoh.
"""

from __future__ import annotations

import importlib.util
import shutil
import sys
import time
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from agent.fsm import NO_LABEL, STATE_NAMES, State
from base.errors import SwarmfwError

if TYPE_CHECKING:
    import rerun
    import rerun.blueprint

    from deploy.experiment import Experiment

APPLICATION_ID = "swarmfw"
SPEC_HELP = "save:PATH.rrd, spawn, or connect[:ADDR] (ADDR: PORT, HOST:PORT or rerun+http://HOST:PORT/proxy)"
DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 9876
URL_SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")
VIEWER_TIMEOUT_S = 10.0  # how long start() and close() wait for a viewer to take the data

DEPLETED_CLASS = len(State)  # a robot whose battery ran empty (it stays where it stopped)
STATE_COLORS: dict[int, tuple[int, int, int]] = {
    State.FREE: (150, 150, 150),
    State.ASKING: (255, 150, 0),
    State.JOINING: (230, 210, 0),
    State.JOINED: (40, 180, 70),
    State.UP_ASKING: (0, 180, 210),
    State.GO_UP: (60, 100, 240),
    State.GO_DOWN: (180, 70, 210),
    DEPLETED_CLASS: (110, 30, 30),
}
"""The colour of every annotation class: the FSM states, then Depleted."""
CLASS_NAMES: dict[int, str] = {**{int(state): name for state, name in STATE_NAMES.items()}, DEPLETED_CLASS: "Depleted"}

STATION_COLOR = (250, 200, 60)
TARGET_COLOR = (60, 160, 90, 70)
SPARE_TARGET_COLOR = (150, 150, 150, 40)  # a label beyond the robots there are: not part of the pattern to form
TREE_COLOR = (120, 120, 120)
HEADING_LENGTH = 1.6  # heading line length, in robot radii: it pokes out of the robot's disc
LINE_UI_POINTS = 1.0
AT_POSITION_PATH = "metrics/robots_at_position"
OCCUPIED_PATH = "metrics/all_labels_occupied"
ROBOTS_PATH = "swarm/robots"
HEADINGS_PATH = "swarm/headings"
EVENTS_PATH = "events"
SEND_PERIOD_S = 0.1
SEND_MAX_STEPS = 1000
"""Drawn steps go out in batches: whatever gathered in SEND_PERIOD_S of wall time (at most SEND_MAX_STEPS)."""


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
    """One run's Rerun recording: opened by :meth:`start`, fed by :meth:`log_step`, ended by :meth:`close`."""

    def __init__(self, spec: VizSpec | str, every: int = 1) -> None:
        self.spec = parse_spec(spec) if isinstance(spec, str) else spec
        if every < 1:
            raise SwarmfwError(f"rerun every = {every}: draw at least every step (every >= 1)")
        self.every = every
        self.steps_logged = 0
        self._rec: rerun.RecordingStream | None = None
        self._frames = _Frames((), 0.1, 1.0)

    # --- the run ----------------------------------------------------------------------------------------------

    def start(self, exp: Experiment, title: str) -> None:
        """Open the sink and log the static scene: colours, y-flip, station, targets, tree, SoC series names."""
        import numpy  # noqa: F401  (imported with rerun, so that the first step does not pay for it)
        import rerun as rr

        rec = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4())
        rec.set_log_time_enabled(False)  # the run's own timelines only: step and sim_time
        self._open(rec)
        rec.send_recording_name(title)
        world = exp.world
        params = world.params
        self._frames = _Frames(world.robot_ids, params.step_s, HEADING_LENGTH * params.robot_radius_cm)
        self._log_scene(rec, exp)
        if self.spec.sink != "save":
            self._flush(rec, fatal=True)  # a viewer that is not there fails the run now, not at its end
        self._rec = rec

    def log_step(self, step: int, exp: Experiment) -> None:
        """Take the experiment after ``step``: its events now, its robots and scalars every ``every`` steps."""
        rec = self._rec
        if rec is None:
            return
        events = exp.events.since()
        if events:
            import rerun as rr

            rec.set_time("step", sequence=step)
            rec.set_time("sim_time", duration=step * self._frames.step_s)
            for event in events:
                rec.log(EVENTS_PATH, rr.TextLog(event.text, level=event.level))
        if step % self.every == 0:
            frames = self._frames
            frames.append(step, exp)
            self.steps_logged += 1
            if len(frames.steps) >= SEND_MAX_STEPS or time.monotonic() >= frames.due_s:
                frames.send(rec)

    def close(self) -> None:
        """Hand the last data to the sink and close it (a viewer that went away is a warning, not an error)."""
        rec, self._rec = self._rec, None
        if rec is not None:
            self._frames.send(rec)
            self._flush(rec, fatal=False)
            rec.disconnect()

    # --- internals ----------------------------------------------------------------------------------------------

    def _open(self, rec: rerun.RecordingStream) -> None:
        import rerun as rr

        spec, blueprint = self.spec, _blueprint()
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

    def _log_scene(self, rec: rerun.RecordingStream, exp: Experiment) -> None:
        import rerun as rr

        tree, params = exp.tree, exp.world.params
        rec.log(
            "swarm",
            rr.AnnotationContext(
                [rr.AnnotationInfo(id=cls, label=CLASS_NAMES[cls], color=color) for cls, color in STATE_COLORS.items()]
            ),
            rr.Transform3D(scale=[1.0, -1.0, 1.0]),
            static=True,
        )
        rec.log(
            "swarm/station",
            rr.Points2D(
                [(0.0, 0.0)],
                radii=params.charger_radius_cm,
                colors=[STATION_COLOR],
                labels=["Station L0"],
                draw_order=2,
            ),
            static=True,
        )
        labels = range(1, tree.n_labels + 1)
        pattern = set(exp.metrics.labels)
        positions = [tree.position_cm(label) for label in labels]
        rec.log(
            "swarm/targets",
            rr.Points2D(
                positions,
                radii=params.in_place_tolerance_cm,
                colors=[TARGET_COLOR if label in pattern else SPARE_TARGET_COLOR for label in labels],
                labels=[f"L{label}" for label in labels],
                show_labels=True,
                draw_order=1,
            ),
            static=True,
        )
        rec.log(
            "swarm/tree",
            rr.LineStrips2D(
                [[tree.position_cm(tree.pred(label)), tree.position_cm(label)] for label in labels],
                radii=rr.Radius.ui_points(LINE_UI_POINTS),
                colors=[TREE_COLOR],
                draw_order=0,
            ),
            static=True,
        )
        for path in self._frames.soc_paths:
            rec.log(path, rr.SeriesLines(names=path.rpartition("/")[2]), static=True)
        # what never changes is logged once: the per-step rows carry positions, classes and texts only
        rec.log(
            ROBOTS_PATH,
            rr.Points2D.from_fields(radii=params.robot_radius_cm, show_labels=True, draw_order=3),
            static=True,
        )
        rec.log(
            HEADINGS_PATH,
            rr.LineStrips2D.from_fields(radii=rr.Radius.ui_points(LINE_UI_POINTS + 0.5), draw_order=4),
            static=True,
        )


class _Frames:
    """The drawn steps not sent yet: every robot's columns and every scalar, appended per step, sent as columns.

    One ``send_columns`` per entity carries many steps: a few calls every SEND_PERIOD_S instead of a dozen per step.
    """

    def __init__(self, robot_ids: Sequence[int], step_s: float, heading_cm: float) -> None:
        self.robot_ids = robot_ids
        self.step_s = step_s
        self.heading_cm = heading_cm
        self.soc_paths = tuple(f"soc/R{robot_id}" for robot_id in robot_ids)
        self.steps: list[int] = []
        self.x_cm: list[float] = []
        self.y_cm: list[float] = []
        self.heading_rad: list[float] = []
        self.classes: list[int] = []
        self.texts: list[str] = []
        self.series: dict[str, list[float]] = {path: [] for path in (*self.soc_paths, AT_POSITION_PATH, OCCUPIED_PATH)}
        self.due_s = 0.0

    def append(self, step: int, exp: Experiment) -> None:
        columns = exp.world.columns()
        alive = columns.alive
        classes = [state if alive[i] else DEPLETED_CLASS for i, state in enumerate(columns.state)]
        self.steps.append(step)
        self.x_cm.extend(columns.x_cm)
        self.y_cm.extend(columns.y_cm)
        self.heading_rad.extend(columns.heading_rad)
        self.classes.extend(classes)
        self.texts.extend(
            _robot_text(robot_id, cls, label, soc)
            for robot_id, cls, label, soc in zip(columns.robot_id, classes, columns.label, columns.soc, strict=True)
        )
        series = self.series
        for path, soc in zip(self.soc_paths, columns.soc, strict=True):
            series[path].append(soc)
        metrics = exp.metrics
        series[AT_POSITION_PATH].append(metrics.robots_at_position[-1])
        series[OCCUPIED_PATH].append(float(metrics.all_labels_occupied[-1]))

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
        per_step = [len(self.robot_ids)] * len(steps)
        positions = np.column_stack((self.x_cm, self.y_cm))
        heading = np.asarray(self.heading_rad)
        tips = positions + self.heading_cm * np.column_stack((np.cos(heading), np.sin(heading)))
        classes = np.asarray(self.classes, dtype=np.uint16)
        rec.send_columns(
            ROBOTS_PATH,
            indexes=indexes,
            columns=rr.Points2D.columns(positions=positions, class_ids=classes, labels=self.texts).partition(per_step),
        )
        rec.send_columns(
            HEADINGS_PATH,
            indexes=indexes,
            columns=rr.LineStrips2D.columns(strips=np.stack((positions, tips), axis=1), class_ids=classes).partition(
                per_step
            ),
        )
        for path, values in self.series.items():
            rec.send_columns(path, indexes=indexes, columns=rr.Scalars.columns(scalars=values))
            values.clear()
        self.steps = []
        for column in (self.x_cm, self.y_cm, self.heading_rad, self.classes, self.texts):
            column.clear()


def _name(state: int) -> str:
    return CLASS_NAMES.get(state, f"state {state}")


def _robot_text(robot_id: int, cls: int, label: int, soc: float) -> str:
    """'R3 Joined L5 72%' (no label part when the robot holds none)."""
    held = "" if label == NO_LABEL else f" L{label}"
    return f"R{robot_id} {_name(cls)}{held} {soc:.0%}"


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


def _blueprint() -> rerun.blueprint.Blueprint:
    """The default layout: the swarm on the left; SoC, pattern metrics and events on the right."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(name="Swarm", origin="/", contents="/swarm/**"),
            rrb.Vertical(
                rrb.TimeSeriesView(name="State of charge", origin="/soc", axis_y=rrb.ScalarAxis(range=(0.0, 1.0))),
                rrb.TimeSeriesView(name="Pattern", origin="/metrics", axis_y=rrb.ScalarAxis(range=(0.0, 1.0))),
                rrb.TextLogView(name="Events", origin="/events"),
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="step"),
        collapse_panels=False,
    )
