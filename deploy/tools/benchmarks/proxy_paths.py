"""What the real-time radio proxy's work costs a step, frame by frame against as arrays (deploy/bus/radio_log.py).

``python -m deploy.tools.benchmarks.proxy_paths [--agents 50 100 200] [--steps N] [--start cluster] [--json FILE]``
builds, for each swarm size, the world of pattern c with that many agents (the station and robots) from the start
cluster (or ``--start spread``), and steps it with every robot driving a slow arc, so that every link changes every
step, as in a crowded start. After each step every agent broadcasts one 10-byte frame, and the proxy's two ways
hand every receiver its envelope: frame by frame (``World.deliver``: a frame per receiver, kept in its receiver's
list, encoded by ``protocol.envelope``) and as arrays (the step's ``Stamps``, one ``FrameLog`` entry a broadcast,
the rows gathered for the receivers ten at a time, as the outbox's rounds do). Only the proxy's work is timed, in
one process, the two ways alternated step by step; the physics is not. Each way's envelopes are decoded and
compared (the same senders and payloads for every receiver, ranges equal, bearings within 1e-12 rad). It prints
the figures and writes them as JSON (default ``out/bench-proxy-paths.json``); nothing asserts on time.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from base.hal import RadioFrame, Telemetry, TickOutputs
from deploy.bus.radio_log import FrameLog, Stamps, radio_rx_batch
from deploy.config.scenario import apply_overrides, default_scenario
from deploy.tools.benchmarks.common import say, with_start, write_figures
from protocol.envelope import decode_radio_rx_batch, encode_radio_rx_batch
from worldsim.world import World

WARM_UP_STEPS = 2
ROUND = 10  # receivers gathered at once, about what the outbox's rounds hold
DEFAULT_JSON = Path("out") / "bench-proxy-paths.json"
DRIVE = TickOutputs(10.0, 12.0, (), False, Telemetry(0, -1))


def frame_by_frame(world: World, payloads: dict[int, bytes]) -> dict[int, bytes]:
    """Every receiver's radio rx batch, the way the proxy goes for a quiet radio."""
    batches: dict[int, list[RadioFrame]] = {}
    for sender, payload in payloads.items():
        for receiver, frame in world.deliver(sender, payload):
            batches.setdefault(receiver, []).append(frame)
    return {receiver: encode_radio_rx_batch(frames) for receiver, frames in batches.items()}


def as_arrays(world: World, log: FrameLog, payloads: dict[int, bytes]) -> dict[int, bytes]:
    """Every receiver's radio rx batch, the way the proxy goes for a crowded radio."""
    stamps = Stamps(world.poses, log.slots, world.medium.params.range_cm, world.medium.ranges, world.ids)
    for sender, payload in payloads.items():
        log.add_broadcast(stamps, sender, payload)
    ids = log.ids
    out = {}
    for first in range(0, len(ids), ROUND):
        receivers = ids[first : first + ROUND]
        for receiver, (count, rows) in zip(receivers, log.take(receivers), strict=True):
            if count:
                out[receiver] = radio_rx_batch(count, rows)
    return out


def agree(frames: dict[int, bytes], arrays: dict[int, bytes]) -> bool:
    """Whether both ways hand every receiver the same frames (bearings to 1e-12 rad: numpy's arctan2)."""
    if frames.keys() != arrays.keys():
        return False
    for receiver, batch in frames.items():
        mine, theirs = decode_radio_rx_batch(batch), decode_radio_rx_batch(arrays[receiver])
        if len(mine) != len(theirs):
            return False
        for a, b in zip(mine, theirs, strict=True):
            if (a.sender, a.range_cm, a.payload) != (b.sender, b.range_cm, b.payload):
                return False
            if abs(a.bearing_rad - b.bearing_rad) > 1e-12:
                return False
    return True


def measure(agents: int, steps: int, start: str) -> dict[str, Any]:
    """Milliseconds of proxy work a step, each way, for one swarm size."""
    scenario = with_start(apply_overrides(default_scenario("c"), robots=agents - 1, steps=steps, seed=1), start)
    world = World(scenario.world, scenario.robots, scenario.seed)
    log = FrameLog(world.ids)
    outputs = dict.fromkeys(world.robot_ids, DRIVE)
    spent = {"frames": 0.0, "arrays": 0.0}
    frames_heard = 0
    same = True
    for step in range(WARM_UP_STEPS + steps):
        world.sense()
        world.advance(outputs)
        payloads = {agent: (step * 7919 + agent).to_bytes(10, "big") for agent in world.ids}
        ways = ("frames", "arrays") if step % 2 else ("arrays", "frames")
        sent: dict[str, dict[int, bytes]] = {}
        for way in ways:
            began = time.perf_counter()
            sent[way] = frame_by_frame(world, payloads) if way == "frames" else as_arrays(world, log, payloads)
            if step >= WARM_UP_STEPS:
                spent[way] += time.perf_counter() - began
        same = same and agree(sent["frames"], sent["arrays"])
        if step >= WARM_UP_STEPS:
            frames_heard += sum(len(decode_radio_rx_batch(batch)) for batch in sent["frames"].values())
    frames_ms = spent["frames"] / steps * 1000.0
    arrays_ms = spent["arrays"] / steps * 1000.0
    return {
        "agents": agents,
        "start": start,
        "steps": steps,
        "frames_per_step": round(frames_heard / steps),
        "frame_by_frame_ms_per_step": round(frames_ms, 2),
        "arrays_ms_per_step": round(arrays_ms, 2),
        "arrays_over_frame_by_frame": round(arrays_ms / frames_ms, 3) if frames_ms else None,
        "same_frames": same,
    }


def bench(sizes: list[int], steps: int, start: str) -> dict[str, Any]:
    rows = []
    for agents in sizes:
        row = measure(agents, steps, start)
        rows.append(row)
        say(
            f"{agents} agents, {start}: {row['frames_per_step']} frames a step; frame by frame "
            f"{row['frame_by_frame_ms_per_step']} ms a step, as arrays {row['arrays_ms_per_step']} ms "
            f"({row['arrays_over_frame_by_frame']} x); the same frames: {row['same_frames']}"
        )
    return {"benchmark": "proxy_paths", "python": sys.version.split()[0], "rows": rows}


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m deploy.tools.benchmarks.proxy_paths", description=__doc__)
    parser.add_argument("--agents", type=int, nargs="+", default=[50, 100, 200], help="swarm sizes (50 100 200)")
    parser.add_argument("--steps", type=int, default=20, help="timed steps per size (default 20)")
    parser.add_argument("--start", choices=("cluster", "spread"), default="cluster", help="start layout (cluster)")
    parser.add_argument("--json", type=Path, default=DEFAULT_JSON, help=f"write the figures here ({DEFAULT_JSON})")
    args = parser.parse_args(argv)
    if args.steps < 1:
        print(f"proxy_paths: --steps {args.steps}: must be at least 1", file=sys.stderr)
        return 2
    if any(agents < 2 for agents in args.agents):
        print(
            f"proxy_paths: --agents {args.agents}: every size must be at least 2 (a station and a robot)",
            file=sys.stderr,
        )
        return 2
    figures = bench(args.agents, args.steps, args.start)
    return write_figures("proxy_paths", args.json, figures)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
