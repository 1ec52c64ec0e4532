"""A bare Zenoh ping-pong barrier between Python processes: Zenoh's own ceiling for a lockstep step.

No swarmfw in the loop: no envelope codec, no world, no firmware, no access control. A **hub** process (in the
world's place) and ``agents`` **agent** processes open Zenoh peer sessions on 127.0.0.1 (the hub listens, each
agent connects to it and listens on a loopback port of its own; multicast scouting and gossip off, so nothing is
discovered and nothing but loopback is opened). One step: the hub puts one :data:`PING_BYTES` frame to each agent's
key, each agent's subscriber puts one :data:`PONG_BYTES` frame back at once, and the hub's step ends when every
agent has answered (:class:`deploy.bus.barrier.LockstepBarrier`, the world's own barrier). The frames are of the
order of swarmfw's envelopes (a sensor envelope is 17 B with no radio frame and about 32 B more per frame, an
actuator envelope 26 B with no broadcast). Callbacks run on the Zenoh thread and every process has the one-worker
Zenoh runtime (:mod:`deploy.bus.zenoh_config`), as swarmfw's do, so what a swarmfw run adds is swarmfw's work.

:func:`bench_zenoh_barrier` starts the processes (``python -m deploy.tools.benchmarks.zenoh_barrier hub|agent``) in a
:class:`deploy.processes.launcher.ProcessGroup`, which stops whatever still runs by pid. The hub warms up until every
agent answers (and says :data:`READY_LINE`), times ``steps`` steps, tells the agents to stop, and prints one
:data:`RESULT_PREFIX` line (steps, wall seconds, steps/s, its CPU seconds); it exits with 1 and one line on stderr
if an agent stops answering or a signal stops it first. Every process closes its session in a ``finally``, also on
SIGTERM and SIGINT (:class:`deploy.bus.zenoh_config.StopFlag`); an agent that hears nothing for :data:`IDLE_S`
gives up. Importing this module loads no Zenoh: only the processes it starts do.
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import threading
import time
from typing import TYPE_CHECKING, Any

from base.errors import SwarmfwError
from deploy.processes.launcher import GRACE_S, ProcessGroup, free_port, new_run_id, wait_listening

if TYPE_CHECKING:
    import zenoh

    from deploy.bus.zenoh_config import StopFlag

PING_BYTES = 60
"""The hub's frame to each agent a step: the step number, then zeros."""
PONG_BYTES = 20
"""Each agent's answer: the step number echoed, its id, then zeros."""
RESULT_PREFIX = "swarmfw-bench-barrier "
"""The start of the hub's one result line on stdout (JSON follows)."""
READY_LINE = "swarmfw-bench-barrier-ready"
"""The hub's stdout line once every agent has answered (the timed steps start)."""
WARMUP_S = 60.0
"""How long the hub waits for every agent to answer its first frame."""
STEP_TIMEOUT_S = 10.0
"""A step no agent may take longer to answer (a lost agent ends the benchmark with an error)."""
IDLE_S = 30.0
"""An agent that hears nothing for this long (the hub is gone) closes its session and exits."""
_STEP = struct.Struct("<i")


def _keys(run: str) -> tuple[str, str, str]:
    """The key prefixes of one run: hub -> agent (``/<id>`` follows), agent -> hub (likewise), and stop."""
    root = f"swarmfw-bench/{run}"
    return f"{root}/ping", f"{root}/pong", f"{root}/stop"


def _peer_config(listen: str, connect: list[str]) -> zenoh.Config:
    """A peer session on loopback only: listen on ``listen``, connect to ``connect``, discover nothing."""
    import zenoh

    config = zenoh.Config()
    for key, value in (
        ("mode", "peer"),
        ("listen/endpoints", [listen]),
        ("connect/endpoints", connect),
        ("scouting/multicast/enabled", False),
        ("scouting/gossip/enabled", False),
        ("transport/shared_memory/enabled", False),
        ("adminspace/enabled", False),
    ):
        config.insert_json5(key, json.dumps(value))
    return config


def _open(listen: str, connect: list[str]) -> tuple[zenoh.Session, StopFlag]:
    """A loopback peer session with swarmfw's Zenoh runtime, and a stop flag SIGTERM and SIGINT set."""
    from deploy.bus.zenoh_config import StopFlag, open_session, use_small_runtime

    stop = StopFlag()
    stop.install_signal_handlers()
    use_small_runtime()
    return open_session(_peer_config(listen, connect), "bare barrier"), stop


def run_hub(run: str, port: int, agents: int, steps: int) -> dict[str, Any]:
    """Warm up, time ``steps`` barrier steps with ``agents`` agents, tell them to stop; the figures."""
    import zenoh

    from base.hal import IDLE_OUTPUTS
    from deploy.bus.barrier import LockstepBarrier
    from deploy.bus.zenoh_config import close_session, direct_callback

    ping, pong, stop_key = _keys(run)
    session, stop = _open(f"tcp/127.0.0.1:{port}", [])
    lock = threading.Lock()
    barrier = LockstepBarrier(-1, [])

    def on_pong(sample: zenoh.Sample) -> None:
        data = sample.payload.to_bytes()
        rid = int(str(sample.key_expr).rpartition("/")[2])
        with lock:
            barrier.answer(rid, _STEP.unpack_from(data)[0], IDLE_OUTPUTS)

    def step(k: int, timeout_s: float, resend: bool) -> bool:
        """One barrier step k; True when every agent answered within ``timeout_s``. The timed steps send once, as
        the world does; the warm-up sends again every 50 ms until every agent's subscription is in place."""
        nonlocal barrier
        with lock:
            barrier = LockstepBarrier(k, list(range(agents)))
        frame = _STEP.pack(k) + bytes(PING_BYTES - _STEP.size)
        deadline = time.monotonic() + timeout_s
        for publisher in publishers:
            publisher.put(frame)
        while barrier.pending:
            if stop.is_set() or time.monotonic() > deadline:
                return False
            barrier.wait(0.05 if resend else 0.25)
            if resend and barrier.pending:
                for publisher in publishers:
                    publisher.put(frame)
        return True

    try:
        session.declare_subscriber(f"{pong}/*", direct_callback(on_pong))  # a callback's subscriber lives on
        block = zenoh.CongestionControl.BLOCK  # as swarmfw's lockstep: a frame is never dropped, it waits
        publishers = [session.declare_publisher(f"{ping}/{rid}", congestion_control=block) for rid in range(agents)]
        if not step(0, WARMUP_S, resend=True):
            raise SwarmfwError(_failed(stop, f"agents {sorted(barrier.pending)} did not answer in {WARMUP_S:g} s"))
        print(READY_LINE, flush=True)
        cpu0, wall0 = time.process_time(), time.perf_counter()
        for k in range(1, steps + 1):
            if not step(k, STEP_TIMEOUT_S, resend=False):
                raise SwarmfwError(_failed(stop, f"step {k}: agents {sorted(barrier.pending)} did not answer"))
        wall_s, cpu_s = time.perf_counter() - wall0, time.process_time() - cpu0
        session.put(stop_key, b"stop")
    finally:
        close_session(session)
    return {
        "agents": agents,
        "steps": steps,
        "wall_s": round(wall_s, 3),
        "hub_cpu_s": round(cpu_s, 3),
        "steps_per_s": round(steps / wall_s, 1) if wall_s > 0 else None,
    }


def _failed(stop: StopFlag, what: str) -> str:
    """Why the hub gave up: a signal, or the agents that did not answer."""
    return f"bare barrier: stopped by {stop.reason}" if stop.is_set() else f"bare barrier: {what}"


def run_agent(run: str, port: int, robot_id: int) -> None:
    """Answer every frame on this agent's key at once, until told to stop, signalled, or left alone."""
    import zenoh

    from deploy.bus.zenoh_config import close_session, direct_callback

    ping, pong, stop_key = _keys(run)
    session, stop = _open("tcp/127.0.0.1:0", [f"tcp/127.0.0.1:{port}"])
    heard = [time.monotonic()]
    answer = bytearray(PONG_BYTES)
    struct.pack_into("<xxxxH", answer, 0, robot_id)
    try:
        publisher = session.declare_publisher(f"{pong}/{robot_id}", congestion_control=zenoh.CongestionControl.BLOCK)

        def on_ping(sample: zenoh.Sample) -> None:
            answer[: _STEP.size] = sample.payload.to_bytes()[: _STEP.size]  # the step number, echoed
            publisher.put(bytes(answer))
            heard[0] = time.monotonic()

        session.declare_subscriber(f"{ping}/{robot_id}", direct_callback(on_ping))
        session.declare_subscriber(stop_key, lambda _sample: stop.set("stop"))
        while not stop.wait(1.0):
            if time.monotonic() - heard[0] > IDLE_S:
                stop.set("idle")
    finally:
        close_session(session)


def bench_zenoh_barrier(agents: int, steps: int) -> dict[str, Any]:
    """Run the hub and ``agents`` agent processes for ``steps`` timed steps; the hub's figures."""
    run, port = new_run_id(), free_port()
    command = [sys.executable, "-m", __name__]
    common = ["--run", run, "--port", str(port)]
    with ProcessGroup() as group:
        hub = group.spawn(
            "hub", [*command, "hub", *common, "--agents", str(agents), "--steps", str(steps)], capture_stdout=True
        )
        wait_listening(hub, port)
        for rid in range(agents):
            group.spawn(f"agent {rid}", [*command, "agent", *common, "--id", str(rid)])
        hub.popen.wait()
        clean = group.wait_all(GRACE_S) and group.first_failed() is None  # every agent stopped by itself, with 0
    if hub.reader is not None:
        hub.reader.join(timeout=1.0)
    if hub.popen.returncode != 0:
        raise SwarmfwError(f"the bare barrier's hub failed (exit status {hub.popen.returncode})")
    for line in hub.stdout_lines:
        if line.startswith(RESULT_PREFIX):
            result: dict[str, Any] = json.loads(line.removeprefix(RESULT_PREFIX))
            return result | {"agents_exited_cleanly": clean}
    raise SwarmfwError("the bare barrier's hub printed no result")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m deploy.tools.benchmarks.zenoh_barrier")
    parser.add_argument("role", choices=("hub", "agent"))
    parser.add_argument("--run", required=True)
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--agents", type=int, default=10)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--id", type=int, default=0)
    return parser


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.role == "hub":
            print(RESULT_PREFIX + json.dumps(run_hub(args.run, args.port, args.agents, args.steps)), flush=True)
        else:
            run_agent(args.run, args.port, args.id)
    except SwarmfwError as err:  # a lost agent, a signal: one line, and the session is closed already
        print(f"zenoh_barrier {args.role}: error: {err}", file=sys.stderr, flush=True)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
