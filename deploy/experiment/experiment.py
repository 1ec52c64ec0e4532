"""An experiment: one scenario's world, what it measures (metrics, events) and what it writes. No firmware inside.

The experiment layer (ARGoS's loop functions). :class:`Experiment` builds a scenario's :class:`worldsim.world.World`,
its :class:`deploy.experiment.metrics.Metrics` and its :class:`deploy.experiment.events.EventLog`, and wraps the world's
step. :meth:`Experiment.sense` is the world's. :meth:`Experiment.advance` advances the world, then records the step's
metrics and events, appends its rows to trace.csv, and hands the step's telemetry record
(:mod:`deploy.experiment.records`) to its views: the Rerun view, the world's telemetry publisher. Whoever owns the
agents drives it through the one step driver (:mod:`deploy.experiment.stepper`), in process or over Zenoh alike.
:meth:`Experiment.deliver` routes one broadcast for a real-time radio proxy.

scene.json (the run's scene record, for ``swarmfw replay``) is written at the start. :meth:`Experiment.finish` closes
the trace, writes events.csv and the two plots, and returns the experiment's part of the summary
(:mod:`deploy.experiment.summary`); the runner completes it and :meth:`Experiment.write_summary` writes summary.json.
Faults that hit a robot's body (:meth:`Experiment.kill`, :meth:`Experiment.empty_battery`) go through here, so the
metrics tell a robot removed on purpose from one that ran empty (``depleted`` counts only the latter). With
``out_dir=None`` nothing is written. Errors writing outputs are one-line :class:`base.errors.SwarmfwError`.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import cast

from agent.exchange import policy_parameters
from agent.forest import Forest
from agent.tree import Tree
from base.errors import SwarmfwError
from base.hal import RadioFrame, TickInputs, TickOutputs
from deploy.config.groups import bodies, group_names
from deploy.config.scenario import Scenario, scenario_model, state_names
from deploy.experiment import outputs, run_files
from deploy.experiment.events import WARN, Event, EventLog
from deploy.experiment.metrics import Metrics
from deploy.experiment.records import View, scene_of, step_record, write_scene
from deploy.experiment.run_files import SCENE_FILE
from deploy.experiment.stats import DIGITS
from deploy.experiment.summary import ExperimentSummary, RadioCounts, RunSummary, SwarmMeasures
from protocol.telemetry import LoggedEvent, StepRecord
from worldsim.battery import SECONDS_PER_HOUR
from worldsim.links import Poses
from worldsim.physics import deal
from worldsim.radio import RadioMedium
from worldsim.world import World


def make_world(scenario: Scenario, model: Tree | Forest) -> World:
    """The world of a scenario: one station at the origin, or a forest's stations with every robot dealt to a
    tree in proportion to the tree's positions (each starts around its tree's station: the ``cluster`` start)."""
    body = bodies(scenario.world, scenario.groups)
    if not isinstance(model, Forest):
        return World(scenario.world, scenario.robots, scenario.seed, body)
    weights = [len(model.labels(k)) - 1 for k in range(model.n_stations)]
    homes = deal(weights, scenario.robots)
    return World(scenario.world, scenario.robots, scenario.seed, body, stations=model.stations_cm, homes=homes)


class Experiment:
    """The world of one scenario, its metrics and events, and the recorder of its outputs."""

    def __init__(self, scenario: Scenario, out_dir: Path | None, viz: View | None = None) -> None:
        self.scenario = scenario
        self.tree = scenario_model(scenario)
        # the pattern model the metrics and the views take: the forest, or the forest of the one tree
        self.forest = self.tree if isinstance(self.tree, Forest) else Forest.of_tree(self.tree)
        self.world = make_world(scenario, self.tree)
        self.metrics = Metrics(self.forest, scenario.world, scenario.robots)
        columns = self.world.columns()
        self.events = EventLog(self.world.robot_ids, columns.state, columns.alive, state_names(scenario))
        self.removed: frozenset[int] = frozenset()  # robots killed or emptied by a fault (replaced, never mutated)
        self.paused: frozenset[int] = frozenset()  # robots whose firmware a fault froze (likewise replaced)
        self.silent: frozenset[int] = frozenset()  # robots whose agent process the world has not heard (over Zenoh)
        self.ever_removed: set[int] = set()  # every robot removed at some step (revived ones too)
        self._views: list[View] = []
        if viz is not None:  # first: a viewer that is not there leaves no outputs behind
            self.add_view(viz)
        self.out_dir = None if out_dir is None else Path(out_dir)
        self._trace: outputs.TraceWriter | None = None
        if self.out_dir is not None:
            try:
                self.out_dir.mkdir(parents=True, exist_ok=True)
                self._trace = outputs.TraceWriter(self.out_dir / run_files.TRACE_FILE)
                write_scene(self.out_dir / SCENE_FILE, scene_of(scenario, self.forest))
            except OSError as err:
                self.close()
                raise SwarmfwError(f"cannot write outputs to {self.out_dir}: {err.strerror or err}") from None

    # --- the step ---------------------------------------------------------------------------------------------

    def sense(self) -> dict[int, TickInputs]:
        return self.world.sense()

    def advance(self, outputs: Mapping[int, TickOutputs]) -> None:
        world = self.world
        step = world.step
        world.advance(outputs)
        columns = world.columns()
        metrics = self.metrics
        removed = self.removed
        metrics.record(step, columns, removed)
        self.events.observe(step, columns.state, columns.label, columns.alive, metrics.formed_step, removed)
        if self._trace is not None:
            self._trace.write_step(step, *columns)
        views = self._views
        if views and any(view.wants() for view in views):
            record = self.record_of(step)
            for view in views:
                view.log(record)

    def record_of(self, step: int) -> StepRecord:
        """The telemetry record of ``step``, just done; it takes the events logged since the last record."""
        events = tuple(
            LoggedEvent(event.step, event.kind, event.robot, event.level, event.text) for event in self.events.since()
        )
        partitions = tuple(tuple(sorted(group)) for group in self.world.medium.faults.partitions)
        paused, silent = tuple(sorted(self.paused)), tuple(sorted(self.silent))
        return step_record(step, self.world.columns(), self.metrics, paused, partitions, events, silent=silent)

    def add_view(self, view: View) -> None:
        """Feed ``view`` this run's records from the next step on (it starts with the scene now)."""
        view.start(scene_of(self.scenario, self.forest))
        self._views.append(view)

    def deliver(self, sender: int, payload: bytes) -> list[tuple[int, RadioFrame]]:
        return self.world.deliver(sender, payload)

    def air(self) -> tuple[Poses, RadioMedium]:
        """The poses frames are stamped at now, and the radio medium (a real-time proxy that stamps them itself)."""
        return self.world.poses, self.world.medium

    # --- faults on bodies ---------------------------------------------------------------------------------------

    def kill(self, robot_id: int, why: str) -> None:
        """Stop a robot for good (its process was killed): it stays as an obstacle and is not counted depleted."""
        self._remove(robot_id, self.world.kill, f"R{robot_id} {why}")

    def empty_battery(self, robot_id: int) -> None:
        """Empty a robot's battery (an injected fault): it dies at once and is not counted depleted."""
        self._remove(robot_id, self.world.empty_battery, f"R{robot_id} dead: its battery was emptied")

    def _remove(self, robot_id: int, action: Callable[[int], None], text: str) -> None:
        """Take a live robot out on purpose: the world acts, the metrics know it was no depletion, the log says so."""
        if self.world.alive(robot_id):
            self.removed = self.removed | {robot_id}
            self.ever_removed.add(robot_id)
            action(robot_id)
            self.metrics.disrupted(self.world.step)
            self.note(robot_id, "fault", text, WARN)

    def revive(self, robot_id: int) -> bool:
        """A killed robot comes back (a fresh firmware boots on it), if its battery allows; True if it did."""
        if self.world.revive(robot_id):
            self.removed = self.removed - {robot_id}
            return True
        return False

    def is_station(self, agent_id: int) -> bool:
        """Agents 0..S-1 are the stations: no body, no battery."""
        return self.world.is_station(agent_id)

    def note(self, robot_id: int, kind: str, text: str, level: str = "INFO") -> None:
        """Add an event at the current step (a fault applied, an agent lost or rejoined)."""
        self.events.add(Event(self.world.step, kind, robot_id, text, level))

    # --- the end ------------------------------------------------------------------------------------------------

    def close(self) -> None:
        """Close the trace and the views (finish does it; call it when a run is abandoned)."""
        if self._trace is not None:
            self._trace.close()
            self._trace = None
        views, self._views = self._views, []
        for view in views:
            view.close()

    def finish(self, stepping_s: float) -> ExperimentSummary:
        """Close the trace and the views, write events.csv and the plots (with an output directory); return the
        experiment's part of the summary, which the runner completes and hands to :meth:`write_summary`.

        ``stepping_s`` is the wall time of the step loop alone (set-up, plotting and imports excluded).
        """
        self.close()
        scenario, world = self.scenario, self.world
        stats = world.medium.stats
        summary: ExperimentSummary = {
            "pattern": scenario.pattern,
            "robots": scenario.robots,
            "steps": world.step,
            "seed": scenario.seed,
            "transport": scenario.transport,
            "clock": scenario.clock,
            "exchange_policy": scenario.firmware.exchange_policy,
            "exchange_policy_parameters": policy_parameters(scenario.firmware),
            "exchange_policy_gauge": scenario.firmware.gauge,
            **self.metrics.summary(),
            "radio_max_frame_bytes": stats.max_frame_bytes,
            "radio_frames": stats.sent,
            "radio_oversize": stats.oversize,
            "radio": cast(RadioCounts, stats.as_dict()),  # RadioStats' fields, as tests/deploy/experiment checks
            "events": len(self.events.events),
            "firmware": scenario.firmware_entry or "paper",
            "pattern_firmware": self.pattern_firmware,
            "groups": group_names(scenario.groups),
            "swarm": self._swarm_measures(),
            "wall_s": round(stepping_s, 3),
            "steps_per_s": round(world.step / stepping_s, 1) if stepping_s > 0 else None,
        }
        if not self.pattern_firmware:  # a firmware that forms no pattern: its pattern measures mean nothing
            summary["formed_step"] = summary["healed_step"] = None
            summary["after_formation"] = summary["after_step_2000"] = None
        if self.out_dir is not None:
            self._write_events(self.out_dir / run_files.EVENTS_FILE)
            self._plot(self.out_dir)
        return summary

    @property
    def pattern_firmware(self) -> bool:
        """Every agent runs the paper's firmware (no plug-in, no group with one)."""
        scenario = self.scenario
        return scenario.firmware_entry is None and all(group.firmware_entry is None for group in scenario.groups)

    def _swarm_measures(self) -> SwarmMeasures:
        world, metrics = self.world, self.metrics
        stats = world.medium.stats
        return {
            "min_soc": None if math.isinf(metrics.min_soc) else round(metrics.min_soc, DIGITS),
            "depleted": metrics.depleted,
            "distance_m": round(metrics.distance_cm / 100.0, 3),
            "energy_used_mah": round(sum(world.energy_used_as) * 1000.0 / SECONDS_PER_HOUR, 3),
            "frames_sent": stats.sent,
            "frames_heard": stats.delivered,
            "agents_lost": len(self.ever_removed),
        }

    def write_summary(self, summary: RunSummary) -> None:
        """Write summary.json (with an output directory): the run's whole summary, written last."""
        if self.out_dir is not None:
            outputs.write_summary(self.out_dir / run_files.SUMMARY_FILE, summary)

    def _write_events(self, path: Path) -> None:
        with path.open("w", encoding="utf-8", newline="") as file:
            writer = csv.writer(file)
            writer.writerow(("step", "kind", "robot", "level", "text"))
            for event in self.events.events:
                writer.writerow((event.step, event.kind, event.robot, event.level, event.text))

    def _plot(self, out_dir: Path) -> None:
        scenario, metrics = self.scenario, self.metrics
        step_s = scenario.world.step_s
        title = f"pattern {scenario.pattern}, {scenario.robots} robots, seed {scenario.seed}"
        soc = dict(zip(self.world.robot_ids, metrics.soc, strict=True))
        outputs.plot_soc(out_dir / run_files.SOC_PLOT_FILE, step_s, soc, f"State of charge: {title}")
        outputs.plot_availability(
            out_dir / run_files.AVAILABILITY_PLOT_FILE,
            step_s,
            metrics.robots_at_position,
            metrics.labels_covered,
            metrics.all_labels_occupied,
            f"Pattern availability: {title}",
        )
