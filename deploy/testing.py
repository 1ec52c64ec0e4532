"""Fault-injection tests of a swarm, in pytest: the :class:`Swarm` context manager and the ``swarm`` fixture.

A :class:`Swarm` is one scenario under test. In process (``transport="inproc"``, the default) it builds the run once and
steps it as far as asked (:meth:`Swarm.run_to`). Faults can be injected between steps (:meth:`Swarm.inject`, the grammar
of ``--faults``, at steps not yet run), and the world, the metrics and the event log can be read at any step. Over Zenoh
(``transport="zenoh"``) the launcher starts every robot as its own process. Faults are then scheduled before the run,
:meth:`Swarm.run_to` runs the scenario to that step in one go, and the results are read from its outputs (summary.json,
trace.csv, events.csv) once the processes are gone. Either way the same scenario, seed and faults give the same
trajectory (lockstep).

Leaving the ``with`` block tears everything down. In process the outputs are closed; over Zenoh the launcher has already
stopped every process by pid, also when the run failed or was interrupted. The ``swarm`` fixture (registered as the
``swarmfw`` pytest plugin, where pytest is installed) makes swarms in the test's own temporary directory and closes them
after the test::

    def test_a_killed_robot_is_not_depleted(swarm: SwarmFactory) -> None:
        s = swarm("c", robots=9, seed=5, steps=4000, faults=["kill=3@2500"])
        assert s.finish()["depleted"] == 0
"""

from __future__ import annotations

import csv
import dataclasses
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from agent.fsm import State
from base.errors import SwarmfwError
from deploy.config.scenario import (
    Scenario,
    apply_overrides,
    default_scenario,
    fault_plan,
    load_scenario,
    scenario_model,
)
from deploy.experiment import run_files
from deploy.experiment.metrics import pattern_labels
from deploy.experiment.summary import RunSummary

if TYPE_CHECKING:
    from deploy.processes.run import InProcessRun

JOINED = int(State.JOINED)


@dataclasses.dataclass(frozen=True, slots=True)
class TraceRow:
    """One robot after one step, as trace.csv has it."""

    step: int
    robot: int
    x_cm: float
    y_cm: float
    heading_rad: float
    state: int
    label: int
    soc: float
    alive: bool


class Swarm:
    """One scenario under test (see the module docstring)."""

    def __init__(
        self,
        scenario: Scenario | str | Path = "c",  # a Scenario, a scenario .toml file, or a pattern (name or CSV)
        *,
        out_dir: Path,
        transport: str = "inproc",
        clock: str = "lockstep",
        robots: int | None = None,
        steps: int | None = None,
        seed: int | None = None,
        faults: Sequence[str] = (),
        restart_lost: bool = False,
    ) -> None:
        if isinstance(scenario, Scenario):
            base = scenario
        elif str(scenario).endswith(".toml"):
            base = load_scenario(scenario)
        else:  # a pattern: a built-in name or a CSV file
            base = default_scenario(str(scenario))
        self.scenario = apply_overrides(
            base,
            robots=robots,
            steps=steps,
            seed=seed,
            transport=transport,
            clock=clock,
            faults=tuple(faults),
            restart_lost=restart_lost or None,
        )
        self.out_dir = Path(out_dir)
        self._summary: RunSummary | None = None
        self._run: InProcessRun | None = None
        self._done = False

    # --- context --------------------------------------------------------------------------------------------------

    def __enter__(self) -> Swarm:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close what the swarm holds (in process: finish its outputs). Safe to call twice."""
        if self._run is not None and not self._done:
            self._run.close()
            self._summary = self._run.finish()
            self._done = True

    # --- driving ----------------------------------------------------------------------------------------------------

    @property
    def step(self) -> int:
        """Steps done so far."""
        if self._run is not None:
            return self._run.step
        return 0 if self._summary is None else self._summary["steps"]

    def inject(self, *specs: str) -> None:
        """Add faults to the schedule (their steps must not have run yet; a fault at the step the swarm is at
        applies before that step runs, as a scheduled one would)."""
        if self._done or (self.scenario.transport == "zenoh" and self._summary is not None):
            raise SwarmfwError("the run is over: inject faults before it")
        for spec in specs:
            for item in spec.split(","):
                at = _first_step(item)
                if at is not None and at < self.step:
                    raise SwarmfwError(f"fault {item!r}: step {at} has already run (the swarm is at step {self.step})")
        added = fault_plan(dataclasses.replace(self.scenario, faults=tuple(specs)))
        self.scenario = dataclasses.replace(self.scenario, faults=(*self.scenario.faults, *specs))
        if self._run is not None:
            self._run.injector.plan = fault_plan(self.scenario)
            # run_to(n) ran the boundary before step n on its way out (faults at a run's last step apply there):
            # the faults just added for step n would never apply
            self._run.injector.catch_up(self.step, added)

    def run_to(self, step: int) -> None:
        """Run until ``step`` steps are done. Over Zenoh this runs the whole swarm once, to ``step``."""
        if self.scenario.transport == "zenoh":
            if self._summary is not None:
                raise SwarmfwError("over Zenoh a swarm runs once: schedule every fault before run_to")
            from deploy.processes.launcher import run_zenoh

            scenario = dataclasses.replace(self.scenario, steps=step)
            self.scenario = scenario
            self._summary = run_zenoh(scenario, self.out_dir)
            self._done = True
            return
        if self._run is None:
            from deploy.processes.run import InProcessRun

            self._run = InProcessRun(self.scenario, self.out_dir)
        self._run.run_to(step)

    def finish(self) -> RunSummary:
        """Run to the scenario's last step (if not there yet), write the outputs and return the summary."""
        if not self._done:
            if self.scenario.transport == "zenoh" or self._run is None:
                self.run_to(self.scenario.steps)
            if self._run is not None:
                self._run.run_to(self.scenario.steps)
            self.close()
        return self.summary

    @property
    def summary(self) -> RunSummary:
        """The summary of the finished run (a :class:`SwarmfwError` before it finished)."""
        if self._summary is None:
            raise SwarmfwError("the swarm has not finished: call finish() first")
        return self._summary

    # --- reading ----------------------------------------------------------------------------------------------------

    @property
    def run(self) -> InProcessRun:
        """The in-process run: its experiment (world, metrics, events), agents and injector."""
        if self._run is None:
            raise SwarmfwError("only an in-process swarm that has started has a live run to look at")
        return self._run

    def trace(self) -> list[TraceRow]:
        """Every row of trace.csv (in process: finishes the run's outputs first)."""
        self._flush()
        path = self.out_dir / run_files.TRACE_FILE
        with path.open(encoding="ascii", newline="") as file:
            rows = csv.reader(file)
            next(rows)
            return [
                TraceRow(
                    int(r[0]),
                    int(r[1]),
                    float(r[2]),
                    float(r[3]),
                    float(r[4]),
                    int(r[5]),
                    int(r[6]),
                    float(r[7]),
                    r[8] == "1",
                )
                for r in rows
            ]

    def events(self) -> list[dict[str, str]]:
        """Every row of events.csv (step, kind, robot, level, text)."""
        self._flush()
        with (self.out_dir / run_files.EVENTS_FILE).open(encoding="utf-8", newline="") as file:
            return list(csv.DictReader(file))

    def _flush(self) -> None:
        """In process the files are complete only once the run is finished."""
        if self._run is not None:
            self.close()

    def formed_again(self, from_step: int) -> int | None:
        """The first step from ``from_step`` on with every pattern label in place (from the trace), or None."""
        tree = scenario_model(self.scenario)  # a tree, or a forest measured as one pattern
        labels = pattern_labels(tree, self.scenario.robots)
        positions = {label: tree.position_cm(label) for label in labels}
        tolerance2 = self.scenario.world.in_place_tolerance_cm**2
        in_place: dict[int, set[int]] = {}
        for row in self.trace():
            if row.step < from_step or not row.alive or row.state != JOINED or row.label not in positions:
                continue
            x, y = positions[row.label]
            if (row.x_cm - x) ** 2 + (row.y_cm - y) ** 2 <= tolerance2:
                in_place.setdefault(row.step, set()).add(row.label)
        return next((step for step in sorted(in_place) if len(in_place[step]) == len(positions)), None)

    def joined_share(self, from_step: int) -> float:
        """The mean share of live robots in Joined over the steps from ``from_step`` on (from the trace)."""
        per_step: dict[int, list[int]] = {}
        for row in self.trace():
            if row.step >= from_step and row.alive:
                per_step.setdefault(row.step, []).append(row.state == JOINED)
        shares = [sum(flags) / len(flags) for flags in per_step.values() if flags]
        return sum(shares) / len(shares) if shares else 0.0


def _first_step(item: str) -> int | None:
    """The first step a fault item names (``kill=3@2500`` -> 2500, ``partition=2000-2600:1+2`` -> 2000)."""
    _, _, value = item.partition("=")
    text = value.partition("@")[2] if "@" in value else value
    digits = text.split("-")[0].split(":")[0]
    return int(digits) if digits.isdigit() else None


SwarmFactory = Callable[..., "Swarm"]
"""What the ``swarm`` fixture gives a test: ``swarm(scenario, transport=..., faults=[...], ...) -> Swarm``."""


def swarm_factory(tmp_path: Path) -> Iterator[SwarmFactory]:
    """Make swarms in ``tmp_path``; close them all afterwards."""
    made: list[Swarm] = []

    def make(scenario: Scenario | str | Path = "c", **options: Any) -> Swarm:
        made_swarm = Swarm(scenario, out_dir=tmp_path / f"swarm-{len(made)}", **options)
        made.append(made_swarm)
        return made_swarm

    try:
        yield make
    finally:
        for made_swarm in made:
            made_swarm.close()


try:  # the pytest plugin: only when pytest is there (it is a test dependency, not a runtime one)
    import pytest as _pytest

    @_pytest.fixture
    def swarm(tmp_path: Path) -> Iterator[SwarmFactory]:
        """``swarm(scenario, transport=..., robots=..., seed=..., faults=[...])`` -> a :class:`Swarm`."""
        yield from swarm_factory(tmp_path)

except ImportError:  # pragma: no cover
    pass
