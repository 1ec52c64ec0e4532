"""What the radio's line of sight costs a world step: occlusion none / walls / walls+bodies among random walls.

``python -m deploy.tools.benchmarks.occlusion [--robots 250 1000] [--walls 100] [--steps N] [--json FILE]`` builds,
for each swarm size, a world of robots spread at the default density (0.25 per square metre, so 1,000 robots cover
a square of about 63 m) and ``--walls`` random walls of 2 m over that square (seeded), and steps it with every
robot driving a slow arc and sending one frame every step, once per occlusion mode. Only the world runs (no
firmware); the figure is the wall time of :meth:`worldsim.world.World.advance` and ``sense`` per step, after a few
warm-up steps, with the frames heard a step (walls and bodies drop some). It prints figures and writes them as JSON
(default ``out/bench-occlusion.json``); nothing asserts on time.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import random
import sys
import time
from pathlib import Path
from typing import Any

from base.hal import Telemetry, TickOutputs
from deploy.tools.benchmarks.common import write_figures
from worldsim.params import RadioParams, WorldParams
from worldsim.walls import OCCLUSIONS, Wall
from worldsim.world import World

WALL_LENGTH_CM = 200.0
WARM_UP_STEPS = 3
DEFAULT_JSON = Path("out") / "bench-occlusion.json"
DRIVE = TickOutputs(10.0, 12.0, (b"bench",), False, Telemetry(0, -1))  # a slow arc, one frame: every robot alike


def random_walls(count: int, side_cm: float, seed: int) -> tuple[Wall, ...]:
    """``count`` segments of :data:`WALL_LENGTH_CM` at random places and angles over the square of ``side_cm``
    centred on the station."""
    rng = random.Random(f"{seed}/walls")
    walls = []
    half = side_cm / 2.0
    for _ in range(count):
        x, y, angle = rng.uniform(-half, half), rng.uniform(-half, half), rng.uniform(0.0, math.pi)
        dx, dy = math.cos(angle) * WALL_LENGTH_CM / 2.0, math.sin(angle) * WALL_LENGTH_CM / 2.0
        walls.append(Wall("segment", (x - dx, y - dy), (x + dx, y + dy)))
    return tuple(walls)


def measure(robots: int, walls: int, occlusion: str, steps: int, seed: int = 1) -> dict[str, Any]:
    """Milliseconds a world step, and frames heard a step, for one swarm size and occlusion."""
    base = WorldParams(start="spread")
    side_cm = math.sqrt(robots / base.spread_density_per_m2) * 100.0
    params = dataclasses.replace(base, walls=random_walls(walls, side_cm, seed), radio=RadioParams(occlusion=occlusion))
    world = World(params, robots, seed)
    outputs = dict.fromkeys(world.robot_ids, DRIVE)
    heard = 0
    for step in range(WARM_UP_STEPS + steps):
        if step == WARM_UP_STEPS:
            start, heard = time.perf_counter(), 0
        inputs = world.sense()
        heard += sum(len(tick.frames) for tick in inputs.values())
        world.advance(outputs)
    elapsed_s = time.perf_counter() - start
    return {
        "robots": robots,
        "walls": walls,
        "occlusion": occlusion,
        "side_m": round(side_cm / 100.0, 1),
        "steps": steps,
        "ms_per_step": round(elapsed_s / steps * 1000.0, 2),
        "frames_heard_per_step": round(heard / steps, 1),
    }


def bench(sizes: list[int], walls: int, steps: int) -> dict[str, Any]:
    rows = []
    for robots in sizes:
        for occlusion in OCCLUSIONS:
            row = measure(robots, walls, occlusion, steps)
            rows.append(row)
            print(
                f"{robots} spread robots ({row['side_m']} m square), {walls} walls of 2 m, occlusion {occlusion}: "
                f"{row['ms_per_step']} ms a step, {row['frames_heard_per_step']} frames heard a step",
                flush=True,
            )
    return {"benchmark": "occlusion", "python": sys.version.split()[0], "rows": rows}


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m deploy.tools.benchmarks.occlusion", description=__doc__)
    parser.add_argument("--robots", type=int, nargs="+", default=[250, 1000], help="swarm sizes (default 250 1000)")
    parser.add_argument("--walls", type=int, default=100, help="random walls of 2 m (default 100)")
    parser.add_argument("--steps", type=int, default=20, help="timed steps per measurement (default 20)")
    parser.add_argument("--json", type=Path, default=DEFAULT_JSON, help=f"write the figures here ({DEFAULT_JSON})")
    args = parser.parse_args(argv)
    for name, value, low in (("--steps", args.steps, 1), ("--walls", args.walls, 0)):
        if value < low:
            print(f"occlusion: {name} {value}: must be at least {low}", file=sys.stderr)
            return 2
    if any(robots < 1 for robots in args.robots):
        print(f"occlusion: --robots {args.robots}: every size must be at least 1", file=sys.stderr)
        return 2
    figures = bench(args.robots, args.walls, args.steps)
    return write_figures("occlusion", args.json, figures)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
