"""An experiment: one scenario's world plus the recorder of its outputs. No firmware inside.

Theory of operation: :class:`Experiment` builds the :class:`worldsim.world.World` of a scenario and wraps its
step loop: :meth:`Experiment.sense` and :meth:`Experiment.advance` are the world's, and every advance also
appends the step's rows to trace.csv. :meth:`Experiment.deliver` routes one broadcast for a real-time radio proxy.
:meth:`Experiment.finish` closes the trace, writes summary.json and the two plots, and returns the summary. The
in-process runner and the Zenoh world process both drive the same object: whoever owns the agents calls
sense -> (agents tick) -> advance, then finish.

The wall clock (for wall_s and steps_per_s) starts at the first sense or advance and stops at finish, so it
measures the step loop, not the set-up or the plotting. With ``out_dir=None`` nothing is written. An optional
:class:`deploy.viz.Viz` is started with the world, shown every step after the trace row, and closed with the trace.

Imports worldsim and deploy; never the firmware or zenoh.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from base.errors import SwarmfwError
from base.hal import RadioFrame, TickInputs, TickOutputs
from deploy import outputs
from deploy.scenario import Scenario, scenario_tree
from worldsim.world import World

if TYPE_CHECKING:
    from deploy.viz import Viz

SUMMARY_KEYS = (
    "pattern",
    "robots",
    "steps",
    "seed",
    "transport",
    "clock",
    "min_soc",
    "depleted",
    "formed_step",
    "joined_fraction_mean",
    "in_place_fraction_mean",
    "network_available_fraction",
    "exchanges",
    "radio_max_frame_bytes",
    "radio_frames",
    "radio_oversize",
    "wall_s",
    "steps_per_s",
    "trajectory_sha256",
)
"""Keys every summary has (extra ones may follow)."""


class Experiment:
    """The world of one scenario and the recorder of its trace, summary and plots."""

    def __init__(self, scenario: Scenario, out_dir: Path | None, viz: Viz | None = None) -> None:
        self.scenario = scenario
        self.tree = scenario_tree(scenario)
        self.world = World(self.tree, scenario.world, scenario.robots, scenario.seed)
        self._viz: Viz | None = None
        if viz is not None:  # first: a viewer that is not there leaves no outputs behind
            viz.start(
                self.tree, self.world, f"pattern {scenario.pattern}, {scenario.robots} robots, seed {scenario.seed}"
            )
            self._viz = viz
        self.out_dir = None if out_dir is None else Path(out_dir)
        self._trace: outputs.TraceWriter | None = None
        if self.out_dir is not None:
            try:
                self.out_dir.mkdir(parents=True, exist_ok=True)
                self._trace = outputs.TraceWriter(self.out_dir / outputs.TRACE_FILE)
            except OSError as err:
                self.close()
                raise SwarmfwError(f"cannot write outputs to {self.out_dir}: {err.strerror or err}") from None
        self._started_s: float | None = None
        self.summary: dict[str, object] | None = None

    def sense(self) -> dict[int, TickInputs]:
        if self._started_s is None:
            self._started_s = time.perf_counter()
        return self.world.sense()

    def advance(self, outputs: Mapping[int, TickOutputs]) -> None:
        if self._started_s is None:
            self._started_s = time.perf_counter()
        world = self.world
        step = world.step
        world.advance(outputs)
        if self._trace is not None:
            self._trace.write_step(step, *world.columns())
        if self._viz is not None:
            self._viz.log_step(step, world)

    def deliver(self, sender: int, payload: bytes) -> list[tuple[int, RadioFrame]]:
        return self.world.deliver(sender, payload)

    def close(self) -> None:
        """Close the trace and the viz (finish does it; call it when a run is abandoned)."""
        if self._trace is not None:
            self._trace.close()
            self._trace = None
        if self._viz is not None:
            self._viz.close()
            self._viz = None

    def finish(self, extra: Mapping[str, object]) -> dict[str, object]:
        """Write summary.json, trace.csv and the plots (when there is an output directory); return the summary."""
        wall_s = 0.0 if self._started_s is None else time.perf_counter() - self._started_s
        self.close()
        scenario, world = self.scenario, self.world
        stats = world.medium.stats
        summary: dict[str, object] = {
            "pattern": scenario.pattern,
            "robots": scenario.robots,
            "steps": world.step,
            "seed": scenario.seed,
            "transport": scenario.transport,
            "clock": scenario.clock,
            **world.metrics.summary(),
            "radio_max_frame_bytes": stats.max_frame_bytes,
            "radio_frames": stats.sent,
            "radio_oversize": stats.oversize,
            "radio": stats.as_dict(),
            "wall_s": round(wall_s, 3),
            "steps_per_s": round(world.step / wall_s, 1) if wall_s > 0 else None,
        }
        summary.update(extra)
        if self.out_dir is not None:
            outputs.write_summary(self.out_dir / outputs.SUMMARY_FILE, summary)
            self._plot(self.out_dir)
        self.summary = summary
        return summary

    def _plot(self, out_dir: Path) -> None:
        scenario, metrics = self.scenario, self.world.metrics
        step_s = scenario.world.step_s
        title = f"pattern {scenario.pattern}, {scenario.robots} robots, seed {scenario.seed}"
        soc = dict(zip(self.world.robot_ids, metrics.soc, strict=True))
        outputs.plot_soc(out_dir / outputs.SOC_PLOT_FILE, step_s, soc, f"State of charge: {title}")
        outputs.plot_availability(
            out_dir / outputs.AVAILABILITY_PLOT_FILE,
            step_s,
            metrics.in_place_fraction,
            metrics.covered_fraction,
            metrics.network_available,
            f"Pattern availability: {title}",
        )
