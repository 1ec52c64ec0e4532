"""Faults on a schedule: the step driver's boundary hook that applies a run's :class:`deploy.config.faults.FaultPlan`.

:class:`FaultInjector` is called at every step boundary (:mod:`deploy.experiment.stepper`), before the step's sense, so
a faulted lockstep run is reproducible: the same scenario, seed and faults give the same trajectory in process and over
Zenoh. At boundary k it:

- switches the radio medium to the faults in force during step k whenever one starts or ends there
  (:meth:`FaultPlan.radio_at` over the scenario's own ``[world.radio]``), and logs it (``radio partition=... starts``);
- applies the robot events of boundary k. ``kill``: the body stops for good, falls silent and stays as an obstacle, and
  the robot's firmware is stopped. ``restart``: the body comes back if its battery allows, and a fresh firmware boots
  Free. ``pause`` and its end: the firmware is frozen and the motors stop, then it resumes where it was (at the end as
  scheduled, whatever happened to its process's lease meanwhile, unless a kill, a restart or ``dead`` ended the pause
  first). ``dead``: the battery is emptied. ``station_off`` and its end: the station's charger stops (the world's
  :meth:`worldsim.world.World.set_charger`), then powers again;
- watches every restarted or resumed robot until it is Joined again (``rejoined``).

What happens to the firmware is a :class:`RobotControl`'s business. :class:`InProcessControl` swaps firmware objects in
this process; the Zenoh world has its own, which signals agent processes through the launcher. Bodies and metrics go
through the :class:`deploy.experiment.experiment.Experiment`, so a robot removed on purpose is never counted depleted.
:meth:`FaultInjector.summary` is the ``faults`` object of summary.json.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, cast

from agent.fsm import State
from deploy.config.faults import FaultPlan, Pause, RobotEvent, StationOff, fault_spec
from deploy.experiment.stepper import ControllerFactory, InProcessAgents
from deploy.experiment.summary import (
    FAULT_OUTCOMES,
    AppliedFault,
    FaultCounts,
    FaultFrames,
    FaultPlanRecord,
    FaultRobots,
    FaultsSummary,
)

if TYPE_CHECKING:
    from deploy.experiment.experiment import Experiment

JOINED = int(State.JOINED)


class RobotControl(Protocol):
    """What a fault does to a robot's firmware (its body is the experiment's business)."""

    def kill(self, robot_id: int) -> None: ...

    def restart(self, robot_id: int) -> None: ...

    def pause(self, robot_id: int) -> None: ...

    def resume(self, robot_id: int) -> None: ...


class InProcessControl:
    """Firmware objects in this process: a kill drops one, a restart builds a fresh one, a pause skips its ticks."""

    def __init__(self, agents: InProcessAgents, build: ControllerFactory, stations: int = 1) -> None:
        self._agents = agents
        self._build = build
        self._stations = stations  # agents 0..stations-1 run the station firmware

    def kill(self, robot_id: int) -> None:
        self._agents.controllers.pop(robot_id, None)
        self._agents.paused.discard(robot_id)

    def restart(self, robot_id: int) -> None:
        self._agents.controllers[robot_id] = self._build(robot_id, robot_id < self._stations)
        self._agents.paused.discard(robot_id)

    def pause(self, robot_id: int) -> None:
        self._agents.paused.add(robot_id)

    def resume(self, robot_id: int) -> None:
        self._agents.paused.discard(robot_id)


class FaultInjector:
    """Applies a fault plan at the step boundaries of one experiment (see the module docstring)."""

    def __init__(self, plan: FaultPlan, exp: Experiment, control: RobotControl) -> None:
        self.plan = plan
        self._exp = exp
        self._control = control
        self._base = exp.world.medium.faults  # the scenario's own radio faults, under every scheduled one
        self.applied: list[AppliedFault] = []
        self.robots: dict[str, dict[int, list[int]]] = {name: {} for name in FAULT_OUTCOMES}
        self._watching: dict[int, int] = {}  # robot -> boundary it came back at, until it is Joined again

    @property
    def plan(self) -> FaultPlan:
        """The fault plan in force (it may be replaced between steps: faults injected as a run goes)."""
        return self._plan

    @plan.setter
    def plan(self, plan: FaultPlan) -> None:
        self._plan = plan
        self._boundaries = frozenset(  # the steps before which some fault starts or ends
            step for fault in plan.faults for step in (fault.start, fault.end) if step is not None
        )

    def __call__(self, step: int) -> None:
        """The boundary before ``step``."""
        self._watch(step)
        if step in self._boundaries:
            self._apply(step, self.plan)

    def catch_up(self, step: int, added: FaultPlan) -> None:
        """Apply the faults of ``added`` at boundary ``step``, which has run already (:meth:`plan` holds them now):
        a fault injected for the very step a run stopped before, whose boundary the run passed on its way out."""
        if any(step in (fault.start, fault.end) for fault in added.faults):
            self._apply(step, added)

    def _apply(self, step: int, events: FaultPlan) -> None:
        """Boundary ``step``: the radio as the whole plan has it from ``step`` on, and the events of ``events``."""
        plan = self.plan
        if plan.radio_changes_at(step):
            self._exp.world.medium.set_faults(plan.radio_at(step, self._base))
        for fault in events.events_at(step):
            if isinstance(fault, RobotEvent):
                self._robot_event(fault.name, fault.robot, step)
            elif isinstance(fault, Pause):
                self._pause(fault.robot, step, starting=fault.start == step)
            elif isinstance(fault, StationOff):
                self._station_off(fault.station, step, off=fault.start == step)
            else:  # a radio fault: the medium changed above; the log says so
                what = "ends" if fault.end == step else "starts"
                self._exp.note(
                    -1, "fault", f"radio {fault_spec(fault)} {what}", "INFO" if fault.end == step else "WARN"
                )
            self.applied.append({"step": step, "fault": fault_spec(fault), "ends": fault.end == step})

    def _robot_event(self, name: str, robot_id: int, step: int) -> None:
        exp = self._exp
        exp.paused = exp.paused - {robot_id}  # a kill, a restart or an emptied battery ends a pause
        if name == "kill":
            exp.kill(robot_id, "killed: its firmware process is gone")
            self._control.kill(robot_id)
            self._record("killed", robot_id, step)
        elif name == "restart":
            if not (exp.world.alive(robot_id) or exp.revive(robot_id)):
                exp.note(robot_id, "fault", f"R{robot_id} not restarted: its battery is empty", "WARN")
                return
            exp.world.reset_telemetry(robot_id)
            self._control.restart(robot_id)
            exp.note(robot_id, "fault", f"R{robot_id} restarted: a fresh firmware boots Free")
            self._record("restarted", robot_id, step)
            self._watching[robot_id] = step
        elif name == "dead":
            exp.empty_battery(robot_id)
            self._control.kill(robot_id)
            self._record("dead", robot_id, step)

    def _pause(self, robot_id: int, step: int, *, starting: bool) -> None:
        exp = self._exp
        if starting:
            if not exp.world.alive(robot_id):
                return
            self._control.pause(robot_id)
            exp.paused = exp.paused | {robot_id}
            exp.note(robot_id, "fault", f"R{robot_id} paused: its firmware is frozen, its motors stop", "WARN")
            self._record("paused", robot_id, step)
        elif robot_id in exp.paused:  # as scheduled, whatever the robot's lease did meanwhile; a kill ends it sooner
            self._control.resume(robot_id)
            exp.paused = exp.paused - {robot_id}
            exp.note(robot_id, "fault", f"R{robot_id} resumed")
            self._record("resumed", robot_id, step)
            self._watching[robot_id] = step

    def _station_off(self, station: int, step: int, *, off: bool) -> None:
        """The charger of ``station`` stops (``off``) or powers again; the world tells the station through its
        battery_soc input, in process and over Zenoh alike."""
        exp = self._exp
        exp.world.set_charger(station, not off)
        if off:
            exp.note(station, "fault", f"station {station} off: its charger stops", "WARN")
            self._record("station_off", station, step)
        else:
            exp.note(station, "fault", f"station {station} on: its charger powers again")
            self._record("station_on", station, step)

    def _watch(self, step: int) -> None:
        """Robots back from a restart or a pause that are Joined again after step ``step - 1``."""
        if not self._watching:
            return
        world = self._exp.world
        for robot_id, since in list(self._watching.items()):
            if step > since and world.alive(robot_id) and world.telemetry(robot_id).state == JOINED:
                del self._watching[robot_id]
                self._record("rejoined", robot_id, step - 1)
                self._exp.note(robot_id, "rejoined", f"R{robot_id} Joined again, {step - 1 - since} steps after")

    def _record(self, what: str, robot_id: int, step: int) -> None:
        self.robots[what].setdefault(robot_id, []).append(step)

    def summary(self) -> FaultsSummary:
        """The ``faults`` object of summary.json."""
        stats = self._exp.world.medium.stats
        frames = FaultFrames(
            lost=stats.lost,
            burst_lost=stats.burst_lost,
            duplicated=stats.duplicated,
            corrupted=stats.corrupted,
            delayed=stats.delayed,
            partitioned=stats.partitioned,
        )
        robots = {what: {str(k): v for k, v in sorted(by.items())} for what, by in self.robots.items()}
        counts = {what: sum(len(v) for v in by.values()) for what, by in self.robots.items()}
        return {
            **cast(FaultPlanRecord, self.plan.as_dict()),  # the config's plain data, in this shape (tests validate it)
            "applied": self.applied,
            "frames": frames,
            "robots": cast(FaultRobots, robots),  # keyed by FAULT_OUTCOMES, as both types are
            "counts": cast(FaultCounts, counts),
        }
