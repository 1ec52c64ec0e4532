"""The telemetry records of a run (:mod:`protocol.telemetry`), made from a live experiment or read from a run's files.

One drawing code (:class:`deploy.views.viz.Viz`) is fed records, wherever they come from. :func:`scene_of` makes the
scene of a scenario, and :func:`step_record` a step's record from a :class:`deploy.experiment.experiment.Experiment`
after the step; the experiment calls them for its views. :func:`write_scene` keeps the scene next to the trace
(``scene.json``), and :func:`read_scene` reads it back for ``swarmfw replay``. A :class:`View` is whatever takes the
records: ``start`` once with the scene, ``log`` after every step it :meth:`View.wants`, ``close`` at the end.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from base.errors import SwarmfwError
from deploy.config.scenario import Scenario, scenario_tree
from deploy.experiment.metrics import Metrics, pattern_labels
from protocol.telemetry import LoggedEvent, SceneRecord, StepRecord, Target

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


def scene_of(scenario: Scenario) -> SceneRecord:
    """The scene of a scenario's run: title, length, sizes, robots and the tree's labels."""
    tree, params = scenario_tree(scenario), scenario.world
    targets = tuple(Target(label, tree.pred(label), *tree.position_cm(label)) for label in range(1, tree.n_labels + 1))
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
        pattern_labels=len(pattern_labels(tree, scenario.robots)),
        robot_ids=tuple(range(1, scenario.robots + 1)),
        targets=targets,
    )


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
    path.write_text(json.dumps(fields, indent=1) + "\n", encoding="utf-8")


def read_scene(path: Path) -> SceneRecord:
    """The scene :func:`write_scene` wrote; a one-line :class:`SwarmfwError` for a missing or broken file."""
    try:
        fields = json.loads(path.read_text(encoding="utf-8"))
        fields["targets"] = tuple(Target(int(lab), int(p), float(x), float(y)) for lab, p, x, y in fields["targets"])
        fields["robot_ids"] = tuple(int(rid) for rid in fields["robot_ids"])
        return SceneRecord(**fields)
    except OSError as err:
        raise SwarmfwError(f"cannot read {path}: {err.strerror or err}") from None
    except (ValueError, TypeError, KeyError):
        raise SwarmfwError(f"{path} is not a swarmfw scene file") from None
