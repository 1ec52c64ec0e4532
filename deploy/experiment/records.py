"""The telemetry records of a run (:mod:`protocol.telemetry`), made from a live experiment or read from a run's files.

One drawing code (:class:`deploy.views.viz.Viz`) is fed records, wherever they come from. :func:`scene_of` makes the
scene of a scenario (of its forest: every station, every label's position and predecessor), and :func:`step_record` a
step's record from a :class:`deploy.experiment.experiment.Experiment` after the step; the experiment calls them for its
views. :func:`write_scene` keeps the scene next to the trace (``scene.json``), and :func:`read_scene` reads it back for
``swarmfw replay``; :class:`SceneForest` is the forest model again from a scene, as the metrics need it. A
:class:`View` is whatever takes the records: ``start`` once with the scene, ``log`` after every step it
:meth:`View.wants`, ``close`` at the end.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from agent.forest import Forest
from base.errors import SwarmfwError
from deploy.config.scenario import Scenario, scenario_model, state_names
from deploy.experiment.metrics import Metrics, pattern_labels
from protocol.telemetry import LoggedEvent, SceneRecord, StepRecord, Target
from worldsim.walls import wall_segments

if TYPE_CHECKING:
    from worldsim.world import RobotColumns


class View(Protocol):
    """Something the experiment feeds records to (the Rerun view, the world's telemetry publisher)."""

    def start(self, scene: SceneRecord) -> None: ...

    def wants(self) -> bool:
        """Whether the next step's record is wanted (a record not made costs nothing; events wait for the next)."""
        ...

    def log(self, record: StepRecord) -> None: ...

    def close(self) -> None: ...


def scene_of(scenario: Scenario, forest: Forest | None = None) -> SceneRecord:
    """The scene of a scenario's run: title, length, sizes, robots, the stations and the labels of its forest
    (default: the forest of the scenario's one tree). Robots are ids S..S+robots-1 (one station: 1..robots)."""
    if forest is None:
        model = scenario_model(scenario)
        forest = model if isinstance(model, Forest) else Forest.of_tree(model)
    params, first = scenario.world, forest.n_stations
    targets = tuple(
        Target(label, forest.pred(label), *forest.position_cm(label)) for label in range(first, forest.n_labels + 1)
    )
    title = f"pattern {scenario.pattern}, {scenario.robots} robots, seed {scenario.seed}"
    if scenario.firmware_entry is not None:  # the view's recording name says which firmware, which groups
        title += f"; firmware {scenario.firmware_entry}"
    if scenario.groups:
        title += "; groups " + ", ".join(f"{group.name} R{group.spec}" for group in scenario.groups)
    return SceneRecord(
        title=title,
        steps=scenario.steps,
        step_s=params.step_s,
        robot_radius_cm=params.robot_radius_cm,
        charger_radius_cm=params.charger_radius_cm,
        in_place_tolerance_cm=params.in_place_tolerance_cm,
        network_tolerance_cm=params.network_tolerance_cm,
        pattern_labels=len(pattern_labels(forest, scenario.robots)),
        robot_ids=tuple(range(first, first + scenario.robots)),
        targets=targets,
        stations=forest.stations_cm,
        walls=wall_segments(params.walls),
        state_names=tuple(
            (robot, state, name)
            for robot, names in sorted(state_names(scenario).items())
            for state, name in names.items()
        ),
    )


class SceneForest:
    """The forest model as the metrics need it (:class:`deploy.experiment.metrics.PatternForest`), from a scene's
    stations and targets: a replay measures a run again without its pattern file."""

    def __init__(self, scene: SceneRecord) -> None:
        self.stations_cm = scene.stations
        self.n_stations = len(scene.stations)
        self._positions = {**dict(enumerate(scene.stations)), **{t.label: (t.x_cm, t.y_cm) for t in scene.targets}}
        self._pred = {t.label: t.pred for t in scene.targets}
        self.n_labels = max(self._positions)

    def position_cm(self, label: int) -> tuple[float, float]:
        return self._positions[label]

    def tree_of(self, label: int) -> int:
        steps = 0
        while label >= self.n_stations and steps <= self.n_labels:  # (a broken scene must not loop for ever)
            label, steps = self._pred.get(label, 0), steps + 1
        return max(label, 0)


def step_record(
    step: int,
    columns: RobotColumns,
    metrics: Metrics,
    paused: tuple[int, ...],
    partitions: tuple[tuple[int, ...], ...],
    events: tuple[LoggedEvent, ...],
    dropped: int = 0,
    silent: tuple[int, ...] = (),
) -> StepRecord:
    """A step's record from the world's columns and the metrics just recorded for it (live, or from a trace)."""
    return StepRecord(
        step=step,
        robot_id=tuple(columns.robot_id),
        x_cm=tuple(columns.x_cm),
        y_cm=tuple(columns.y_cm),
        heading_rad=tuple(columns.heading_rad),
        state=tuple(columns.state),
        label=tuple(columns.label),
        soc=tuple(columns.soc),
        alive=tuple(columns.alive),
        paused=paused,
        partitions=partitions,
        robots_at_position=metrics.robots_at_position[-1],
        all_labels_occupied=bool(metrics.all_labels_occupied[-1]),
        events=events,
        dropped=dropped,
        silent=silent,
    )


def write_scene(path: Path, scene: SceneRecord) -> None:
    """``scene.json``: the scene as a JSON object (targets as ``[label, pred, x_cm, y_cm]`` rows)."""
    fields = scene._asdict()
    fields["targets"] = [list(target) for target in scene.targets]
    fields["robot_ids"] = list(scene.robot_ids)
    fields["stations"] = [list(station) for station in scene.stations]
    if scene.walls:  # a scene without walls writes the file it wrote before walls
        fields["walls"] = [list(side) for side in scene.walls]
    else:
        del fields["walls"]
    if scene.state_names:  # likewise a firmware that names no state
        fields["state_names"] = [list(row) for row in scene.state_names]
    else:
        del fields["state_names"]
    path.write_text(json.dumps(fields, indent=1) + "\n", encoding="utf-8")


def read_scene(path: Path) -> SceneRecord:
    """The scene :func:`write_scene` wrote; a one-line :class:`SwarmfwError` for a missing or broken file."""
    try:
        fields = json.loads(path.read_text(encoding="utf-8"))
        fields["targets"] = tuple(Target(int(lab), int(p), float(x), float(y)) for lab, p, x, y in fields["targets"])
        fields["robot_ids"] = tuple(int(rid) for rid in fields["robot_ids"])
        if "stations" in fields:  # (a scene from before forests has one station, at the origin)
            fields["stations"] = tuple((float(x), float(y)) for x, y in fields["stations"])
        if "walls" in fields:  # (a scene from before walls has none)
            fields["walls"] = tuple((float(a), float(b), float(c), float(d)) for a, b, c, d in fields["walls"])
        if "state_names" in fields:
            fields["state_names"] = tuple((int(r), int(k), str(name)) for r, k, name in fields["state_names"])
        return SceneRecord(**fields)
    except OSError as err:
        raise SwarmfwError(f"cannot read {path}: {err.strerror or err}") from None
    except (ValueError, TypeError, KeyError):
        raise SwarmfwError(f"{path} is not a swarmfw scene file") from None
