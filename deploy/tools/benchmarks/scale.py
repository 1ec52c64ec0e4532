"""The scale benchmark: the cost of one robot-step in process, from 10 to 1,000 robots.

:func:`bench_scale` measures the wall time of one robot-step (one robot's firmware tick and its share of the
world's step) with :data:`SCALE_ROBOTS` robots, from the cluster and on the spread layout, over a few steps each
(fewer the larger the swarm, :func:`scale_steps`: the cluster's cost grows with the square of its size), without
trace files.
"""

from __future__ import annotations

from typing import Any

from deploy.config.scenario import apply_overrides, default_scenario
from deploy.processes.run import run_inproc
from deploy.tools.benchmarks.common import say, with_start

SCALE_ROBOTS = (10, 100, 300, 1000)
SCALE_ROBOT_STEPS = {"spread": 30_000, "cluster": 3_000_000}  # per level: robots x steps, or robots^2 x steps


def scale_steps(start: str, robots: int, quick: bool) -> int:
    """Steps of one scale level: a fixed budget of robot-steps (spread) or robot-pair-steps (cluster)."""
    work = robots if start == "spread" else robots * robots
    return min(1000 if quick else 3000, max(3, SCALE_ROBOT_STEPS[start] // (work * (3 if quick else 1))))


def bench_scale(quick: bool) -> dict[str, Any]:
    """In process, pattern c: the wall time of one robot-step at every size, on both start layouts."""
    levels = []
    for start in ("spread", "cluster"):
        for robots in SCALE_ROBOTS:
            steps = scale_steps(start, robots, quick)
            scenario = with_start(apply_overrides(default_scenario("c"), robots=robots, steps=steps, seed=1), start)
            summary = run_inproc(scenario, None, progress=False)
            wall_s = float(summary["wall_s"])
            frames = summary["radio"]["delivered"]
            level: dict[str, Any] = {
                "start": start,
                "robots": robots,
                "steps": steps,
                "steps_per_s": summary["steps_per_s"],
                "us_per_robot_step": round(wall_s / (steps * robots) * 1e6, 1),
                "frames_heard_per_robot_step": round(int(frames) / (steps * robots), 1),
            }
            levels.append(level)
            say(
                f"scale, in process, {start:>7}, {robots:>4} robots, {steps:>4} steps: {level['steps_per_s']} steps/s, "
                f"{level['us_per_robot_step']} us a robot-step ({level['frames_heard_per_robot_step']} frames heard)"
            )
    per = {(level["start"], level["robots"]): level["us_per_robot_step"] for level in levels}
    growth = {
        start: round(per[(start, SCALE_ROBOTS[-1])] / per[(start, SCALE_ROBOTS[0])], 2)
        for start in ("spread", "cluster")
    }
    say(
        f"scale: a robot-step at {SCALE_ROBOTS[-1]} robots costs {growth['spread']} x that at {SCALE_ROBOTS[0]} "
        f"(spread), {growth['cluster']} x (cluster)"
    )
    return {"levels": levels, "cost_growth_largest_over_smallest": growth}
