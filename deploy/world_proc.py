"""``swarmfw world``: the world process — physics, battery, charger, metrics and the radio proxy — over Zenoh.

Theory of operation: the process runs one :class:`deploy.experiment.Experiment` (the very object the in-process
runner drives) and opens the Zenoh **router** session every agent connects to. It declares its liveliness token,
subscribes to every robot's actuator and radio tx keys and to every robot's liveliness (with history), waits until
the station and every robot are alive, then steps with one of two clocks:

- **lockstep** (the world is the clock master): for step k it senses (``exp.sense()``: the inputs of every live
  robot, radio frames included), publishes each live agent its sensor envelope, and waits until every live agent's
  actuator envelope for step k has arrived or ``--deadline-s`` has passed. A robot that missed the deadline is
  counted (``lagging_ticks``) and idles for that step; a robot whose liveliness token goes away is dropped from the
  barrier for good (``agents_lost``). Then ``exp.advance(outputs)``. The broadcasts of step k ride inside the
  actuator envelopes and reach their receivers in the sensor envelopes of step k+1, exactly as in process, so the
  trajectory hash equals the in-process run's. The actuator envelopes are decoded and counted in on the Zenoh
  threads that receive them (:func:`deploy.zenoh_config.direct_callback`); the step loop wakes once per step, when
  the last one is in (:class:`_Barrier`). With ``--telemetry``, step k's telemetry goes out while the agents
  compute step k+1. ``phase_s`` in the summary splits the loop's wall time into sense, publish, wait and advance.
- **realtime**: a world step every 0.1 s of ``time.monotonic`` (a step that starts more than half a period late is
  counted in ``late_ticks``, the first of them listed in ``late_steps``), applying each agent's latest actuator
  envelope; the sensor envelope carries only the tick and the battery reading. The radio proxy routes each radio
  tx frame the moment it arrives: the medium (``exp.deliver``) decides who hears it, stamped in the receiver's
  frame, and the frame joins its receiver's batch (:class:`RadioBatcher`). A flusher thread sends each waiting
  batch as one radio rx batch envelope once the oldest frame in it is ``--radio-flush-ms`` old (default 5 ms), and
  at once after every world step, so a frame waits at most that long in the proxy (plus one round of sends;
  ``radio_rx_wait_max_ms`` in the summary is the longest measured). One lock keeps the proxy (Zenoh threads) and
  the stepping loop off the world at once.

When the steps are done the world announces stop on ``keys.control`` and writes summary, trace and plots through
``exp.finish(extra)``. SIGTERM/SIGINT end the run early (no summary, exit status 130); the session is always
closed. With ``--exit-with-parent`` (the launcher passes it) the world also stops if its parent disappears, so
that no run outlives the command that started it.

With ``--telemetry`` the world also publishes, after every step, one telemetry envelope per agent on
``keys.telemetry`` (true pose, reported state and label, SoC) for loggers and viewers; off by default, since it
costs one more message per agent and step. With ``--rerun SPEC`` (``--rerun-every N``) the experiment draws the run
in Rerun (:class:`deploy.viz.Viz`), exactly as an in-process run does.

Every lost agent is logged on stderr as ``agent K lost at T=<time.monotonic()>``, so that the moment liveliness
noticed can be compared with the moment of a kill.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import gc
import os
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, Protocol

import zenoh

from base.errors import SwarmfwError
from base.hal import RadioFrame, TickInputs, TickOutputs
from deploy.agent_proc import PERIOD_S, STOP_PAYLOAD
from deploy.experiment import Experiment
from deploy.scenario import CLOCKS, load_scenario
from deploy.viz import SPEC_HELP, Viz, parse_spec
from deploy.zenoh_config import StopFlag, close_session, direct_callback, open_session, session_config
from protocol import keys
from protocol.envelope import (
    EnvelopeError,
    decode_actuator,
    encode_radio_rx_batch,
    encode_sensor,
    encode_telemetry,
)
from worldsim.world import World

DEFAULT_DEADLINE_S = 2.0
DEFAULT_RADIO_FLUSH_S = 0.005
"""Real time: a frame waits at most this long in the proxy before its receiver's batch is sent."""
DEFAULT_START_TIMEOUT_S = 60.0
PROGRESS_EVERY_S = 1.0
LATE_STEPS_KEPT = 20
POLL_S = 0.05


class Publishing(Protocol):
    """What the radio batcher needs of a publisher (a :class:`zenoh.Publisher`)."""

    def put(self, payload: bytes) -> object: ...


class ExperimentLike(Protocol):
    """What the world process needs of :class:`deploy.experiment.Experiment`."""

    def sense(self) -> dict[int, TickInputs]: ...

    def advance(self, outputs: Mapping[int, TickOutputs]) -> None: ...

    def deliver(self, sender: int, payload: bytes) -> list[tuple[int, RadioFrame]]: ...

    def finish(self, extra: Mapping[str, Any]) -> dict[str, Any]: ...


@dataclasses.dataclass
class WorldStats:
    """The transport's own counters, added to the summary."""

    transport: str = "zenoh"
    clock: str = "lockstep"
    steps_done: int = 0
    lagging_ticks: int = 0
    agents_lost: int = 0
    late_ticks: int = 0
    late_steps: list[int] = dataclasses.field(default_factory=list)  # real time: the first late steps
    decode_errors: int = 0
    radio_rx_sent: int = 0  # radio frames delivered to agents (real time)
    radio_rx_batches: int = 0  # radio rx batch envelopes they travelled in
    radio_rx_wait_max_ms: float = 0.0  # the longest a delivered frame stayed in the proxy before it was sent
    start_wait_s: float = 0.0
    loop_cpu_s: float = 0.0  # process CPU time of the step loop (all threads: barrier, proxy, physics)
    phase_s: dict[str, float] = dataclasses.field(  # wall time of the step loop, phase by phase
        default_factory=lambda: dict.fromkeys(("sense", "publish", "wait", "advance"), 0.0)  # (real time: others)
    )


def _log(message: str) -> None:
    print(f"swarmfw world: {message}", file=sys.stderr, flush=True)


class RadioBatcher:
    """Real time: per receiver, the radio frames the proxy delivered and has not sent yet.

    :meth:`add` (the proxy's callback) appends each delivery to its receiver's batch; one flusher thread sends every
    waiting batch, one radio rx batch envelope per receiver, once the oldest frame waiting is ``flush_s`` old, or
    at once after :meth:`flush_now` (each world step). One thread sends, so a receiver gets its frames in the order
    the proxy delivered them.
    """

    def __init__(self, publishers: Mapping[int, Publishing], flush_s: float) -> None:
        self._publishers = publishers
        self._flush_s = flush_s
        self._lock = threading.Lock()
        self._batches: dict[int, list[RadioFrame]] = {}
        self._oldest_s = 0.0  # when the oldest frame waiting was added
        self._waiting = threading.Event()  # some frame waits
        self._now = threading.Event()  # send without waiting out flush_s
        self._closed = threading.Event()
        self.frames_sent = 0
        self.batches_sent = 0
        self.max_wait_s = 0.0  # the longest a frame stayed in the batcher: added to the end of its round of sends
        self._thread = threading.Thread(target=self._run, name="radio-flusher", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def add(self, deliveries: Iterable[tuple[int, RadioFrame]]) -> None:
        with self._lock:
            batches = self._batches
            if not batches:
                self._oldest_s = time.monotonic()
            for rid, frame in deliveries:
                batch = batches.get(rid)
                if batch is None:
                    batches[rid] = [frame]
                else:
                    batch.append(frame)
            if batches:
                self._waiting.set()

    def flush_now(self) -> None:
        if self._waiting.is_set():
            self._now.set()

    def close(self) -> None:
        self._closed.set()
        if self._thread.is_alive():
            self._thread.join()

    def _run(self) -> None:
        while not self._closed.is_set():
            if not self._waiting.wait(POLL_S):
                continue
            wait_s = self._oldest_s + self._flush_s - time.monotonic()
            if wait_s > 0.0:
                self._now.wait(wait_s)
            self._now.clear()
            self._send()

    def _send(self) -> None:
        with self._lock:
            batches, self._batches = self._batches, {}
            oldest_s = self._oldest_s
            self._waiting.clear()
        publishers = self._publishers
        for rid, frames in batches.items():
            publishers[rid].put(encode_radio_rx_batch(frames))
            self.frames_sent += len(frames)
        self.batches_sent += len(batches)
        if batches:
            self.max_wait_s = max(self.max_wait_s, time.monotonic() - oldest_s)


class _Barrier:
    """One lockstep step: the agents it waits for, and the outputs of those that have answered.

    :meth:`answer` and :meth:`drop` run under the shell's lock; the step loop blocks in :meth:`wait` on ``_done``,
    a plain lock held from the start and released once, by whichever call empties ``pending``: one wake-up of
    the step loop per step, whatever the number of agents.
    """

    __slots__ = ("_done", "outputs", "pending", "step", "waiting")

    def __init__(self, step: int, waiting: list[int]) -> None:
        self.step = step
        self.waiting = waiting
        self.pending = set(waiting)
        self.outputs: dict[int, TickOutputs] = {}
        self._done = threading.Lock()
        if self.pending:
            self._done.acquire()

    def answer(self, rid: int, step: int, outputs: TickOutputs) -> None:
        """Robot ``rid``'s outputs of ``step`` (a late answer to an earlier step, or a duplicate, is ignored)."""
        if step == self.step and rid in self.pending:
            self.outputs[rid] = outputs
            self._settle(rid)

    def drop(self, rid: int) -> None:
        """Robot ``rid`` is gone: stop waiting for it."""
        if rid in self.pending:
            self._settle(rid)

    def wait(self, timeout_s: float) -> None:
        """Until every agent has answered (or gone), or ``timeout_s`` has passed; ``pending`` is who lags."""
        if self._done.acquire(timeout=timeout_s):
            self._done.release()

    def _settle(self, rid: int) -> None:
        self.pending.discard(rid)
        if not self.pending:
            self._done.release()


class WorldShell:
    """The Zenoh side of the world: barrier, proxy, liveliness watch. Owns no physics."""

    def __init__(
        self,
        session: zenoh.Session,
        run: str,
        exp: ExperimentLike,
        robot_ids: frozenset[int],
        clock: str,
        stop: StopFlag,
        *,
        deadline_s: float = DEFAULT_DEADLINE_S,
        period_s: float = PERIOD_S,
        radio_flush_s: float = DEFAULT_RADIO_FLUSH_S,
        progress: bool = False,
        telemetry: Callable[[int], list[bytes]] | None = None,
    ) -> None:
        self._period_s = period_s
        self._telemetry = telemetry

        self._session = session
        self._run = run
        self._exp = exp
        self._robot_ids = robot_ids
        self._clock = clock
        self._stop = stop
        self._deadline_s = deadline_s
        self._progress = progress
        self.stats = WorldStats(clock=clock)
        self._lock = threading.Lock()  # guards the barrier state and, in real time, the experiment
        self._live: set[int] = set()
        self._ever_live: set[int] = set()
        self._all_alive = threading.Event()
        self._stopping = False  # the run is over: agents leaving now are not lost
        self._key_ids: dict[str, int] = {}
        self._barrier: _Barrier | None = None  # lockstep: the step waiting for its actuator envelopes
        # real time: the latest command of each agent
        self._latest: dict[int, tuple[int, TickOutputs]] = {}
        # lockstep waits for a slow link rather than lose a step; real time drops (a stale reading is useless)
        congestion = zenoh.CongestionControl.BLOCK if clock == "lockstep" else zenoh.CongestionControl.DROP
        self._sensor_pubs = {
            rid: session.declare_publisher(keys.sensor(run, rid), congestion_control=congestion) for rid in robot_ids
        }
        self._radio: RadioBatcher | None = None
        if clock == "realtime":
            radio_pubs = {rid: session.declare_publisher(keys.radio_rx(run, rid)) for rid in robot_ids}
            self._radio = RadioBatcher(radio_pubs, radio_flush_s)
        self._telemetry_pub = None
        if telemetry is not None:
            self._telemetry_pub = session.declare_publisher(keys.telemetry(run), congestion_control=congestion)
        self._declared: list[Any] = []

    def declare(self) -> None:
        """Token first (agents watch it), then the subscriptions."""
        liveliness = self._session.liveliness()
        self._declared.append(liveliness.declare_token(keys.world_alive(self._run)))
        on_actuator = self._on_actuator_lockstep if self._clock == "lockstep" else self._on_actuator_realtime
        session = self._session
        self._declared.append(session.declare_subscriber(keys.all_actuators(self._run), direct_callback(on_actuator)))
        if self._clock == "realtime":
            radio_tx = keys.all_radio_tx(self._run)
            self._declared.append(session.declare_subscriber(radio_tx, direct_callback(self._on_radio_tx)))
        self._declared.append(liveliness.declare_subscriber(keys.all_alive(self._run), self._on_alive, history=True))

    # --- liveliness ----------------------------------------------------------------------------------------------

    def _robot_id(self, key: str) -> int | None:
        rid = self._key_ids.get(key)
        if rid is None:
            try:
                rid = keys.robot_id_from_key(key)
            except ValueError:
                return None
            self._key_ids[key] = rid
        return rid if rid in self._robot_ids else None

    def _on_alive(self, sample: zenoh.Sample) -> None:
        rid = self._robot_id(str(sample.key_expr))
        if rid is None:
            return
        now = time.monotonic()
        with self._lock:
            if sample.kind == zenoh.SampleKind.DELETE:
                if rid not in self._live:
                    return
                self._live.discard(rid)
                self.stats.agents_lost += 1
                if self._barrier is not None:
                    self._barrier.drop(rid)
                if not (self._stopping or self._stop.is_set()):  # agents leaving at the end are not news
                    _log(f"agent {rid} lost at T={now:.6f}")
            else:
                self._live.add(rid)
                self._ever_live.add(rid)
                if self._ever_live >= self._robot_ids:
                    self._all_alive.set()

    def live(self) -> frozenset[int]:
        with self._lock:
            return frozenset(self._live)

    def wait_for_agents(self, timeout_s: float) -> None:
        """Block until the station and every robot have been alive once (or raise after ``timeout_s``)."""
        start = time.monotonic()
        while not self._all_alive.wait(0.05):
            if self._stop.is_set():
                return
            if time.monotonic() - start > timeout_s:
                with self._lock:
                    missing = sorted(self._robot_ids - self._ever_live)
                shown = ", ".join(map(str, missing[:10])) + (" ..." if len(missing) > 10 else "")
                raise SwarmfwError(f"agents {shown} did not come alive within {timeout_s:g} s")
        self.stats.start_wait_s = time.monotonic() - start
        if self._progress:
            _log(f"{len(self._robot_ids)} agents alive after {self.stats.start_wait_s:.1f} s")

    # --- lockstep ------------------------------------------------------------------------------------------------

    def _on_actuator_lockstep(self, sample: zenoh.Sample) -> None:
        rid = self._robot_id(str(sample.key_expr))
        if rid is None:
            return
        try:
            step, outputs = decode_actuator(sample.payload.to_bytes())
        except EnvelopeError:
            with self._lock:
                self.stats.decode_errors += 1
            return
        with self._lock:
            if self._barrier is not None:
                self._barrier.answer(rid, step, outputs)

    def run_lockstep(self, steps: int) -> None:
        progress = _Progress(steps, self._progress)
        phase = self.stats.phase_s
        clock = time.perf_counter
        publishers = self._sensor_pubs
        exp = self._exp
        pending_telemetry = -1  # the step whose telemetry is still to be published
        for step in range(steps):
            if self._stop.is_set():
                break
            started = clock()
            inputs = exp.sense()
            with self._lock:
                live = self._live
                barrier = self._barrier = _Barrier(step, [rid for rid in inputs if rid in live])
            sensed = clock()
            for rid in barrier.waiting:
                publishers[rid].put(encode_sensor(step, inputs[rid]))
            published = clock()
            if pending_telemetry >= 0:  # the previous step's, while the agents compute this one
                self._publish_telemetry(pending_telemetry)
            barrier.wait(self._deadline_s)
            with self._lock:
                self._barrier = None
                self.stats.lagging_ticks += len(barrier.pending)
            collected = clock()
            exp.advance(barrier.outputs)
            pending_telemetry = step
            advanced = clock()
            phase["sense"] += sensed - started
            phase["publish"] += published - sensed
            phase["wait"] += collected - published
            phase["advance"] += advanced - collected
            self.stats.steps_done = step + 1
            progress.update(step + 1)
        if pending_telemetry >= 0:
            self._publish_telemetry(pending_telemetry)

    # --- real time -----------------------------------------------------------------------------------------------

    def _on_actuator_realtime(self, sample: zenoh.Sample) -> None:
        rid = self._robot_id(str(sample.key_expr))
        if rid is None:
            return
        try:
            tick, outputs = decode_actuator(sample.payload.to_bytes())
        except EnvelopeError:
            with self._lock:
                self.stats.decode_errors += 1
            return
        with self._lock:
            previous = self._latest.get(rid)
            if previous is None or tick > previous[0]:
                self._latest[rid] = (tick, outputs)

    def _on_radio_tx(self, sample: zenoh.Sample) -> None:
        sender = self._robot_id(str(sample.key_expr))
        if sender is None or self._radio is None:
            return
        payload = sample.payload.to_bytes()
        with self._lock:
            if sender not in self._live:
                return
            live = self._live
            deliveries = [(rid, frame) for rid, frame in self._exp.deliver(sender, payload) if rid in live]
        self._radio.add(deliveries)

    def run_realtime(self, steps: int) -> None:
        radio = self._radio
        assert radio is not None
        radio.start()
        try:
            self._step_realtime(steps, radio)
        finally:
            radio.close()
            self.stats.radio_rx_sent = radio.frames_sent
            self.stats.radio_rx_batches = radio.batches_sent
            self.stats.radio_rx_wait_max_ms = round(radio.max_wait_s * 1000.0, 2)

    def _step_realtime(self, steps: int, radio: RadioBatcher) -> None:
        progress = _Progress(steps, self._progress)
        phase = self.stats.phase_s = dict.fromkeys(("idle", "lock", "step", "publish"), 0.0)
        clock = time.perf_counter
        start = time.monotonic()
        for step in range(steps):
            deadline = start + step * self._period_s
            wait_s = deadline - time.monotonic()
            idle = clock()
            if wait_s > 0.0 and self._stop.wait(wait_s):
                break
            if self._stop.is_set():
                break
            if time.monotonic() - deadline > self._period_s / 2:
                self.stats.late_ticks += 1
                if len(self.stats.late_steps) < LATE_STEPS_KEPT:
                    self.stats.late_steps.append(step)
            started = clock()
            with self._lock:
                locked = clock()
                inputs = self._exp.sense()
                outputs = {
                    rid: dataclasses.replace(self._latest[rid][1], broadcasts=())
                    for rid in inputs
                    if rid in self._live and rid in self._latest
                }
                self._exp.advance(outputs)
            stepped = clock()
            for rid, reading in inputs.items():
                if rid not in self._sensor_pubs:
                    continue
                self._sensor_pubs[rid].put(encode_sensor(step, TickInputs(reading.tick, (), reading.battery_soc)))
            # frames the medium held back (fault model), released this step; then every batch goes out
            radio.add([(rid, frame) for rid, reading in inputs.items() for frame in reading.frames])
            radio.flush_now()
            self._publish_telemetry(step)
            published = clock()
            phase["idle"] += started - idle
            phase["lock"] += locked - started
            phase["step"] += stepped - locked
            phase["publish"] += published - stepped
            self.stats.steps_done = step + 1
            progress.update(step + 1)

    def _publish_telemetry(self, step: int) -> None:
        if self._telemetry is not None and self._telemetry_pub is not None:
            for envelope in self._telemetry(step):
                self._telemetry_pub.put(envelope)

    # --- end -----------------------------------------------------------------------------------------------------

    def announce_stop(self) -> None:
        self._stopping = True
        self._session.put(keys.control(self._run), STOP_PAYLOAD)


class _Progress:
    """One stderr line about every second while the world steps (only when asked for)."""

    def __init__(self, steps: int, enabled: bool) -> None:
        self._steps = steps
        self._enabled = enabled
        self._start = time.monotonic()
        self._next = self._start + PROGRESS_EVERY_S

    def update(self, done: int) -> None:
        if not self._enabled:
            return
        now = time.monotonic()
        if now >= self._next or done == self._steps:
            self._next = now + PROGRESS_EVERY_S
            rate = done / (now - self._start) if now > self._start else 0.0
            _log(f"step {done}/{self._steps} ({rate:,.0f} steps/s)")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarmfw world", description="Run the world (physics, battery, radio proxy, metrics) over Zenoh."
    )
    parser.add_argument("--scenario", type=Path, required=True, help="scenario file (the agents load the same)")
    parser.add_argument("--out", type=Path, required=True, help="output directory (summary.json, trace.csv, plots)")
    parser.add_argument("--run", default="swarmfw", help="run id shared with the agents (default: swarmfw)")
    parser.add_argument("--clock", choices=CLOCKS, help="lockstep or realtime (default: the scenario's)")
    parser.add_argument(
        "--listen", action="append", metavar="ENDPOINT", help="endpoint to listen on (default: from router.json5)"
    )
    parser.add_argument("--zenoh-config", type=Path, help="router session JSON5 (default: deploy/zenoh/router.json5)")
    parser.add_argument(
        "--deadline-s", type=float, default=DEFAULT_DEADLINE_S, help="lockstep: wait this long for a lagging agent"
    )
    parser.add_argument(
        "--start-timeout-s",
        type=float,
        default=DEFAULT_START_TIMEOUT_S,
        help="give up if the agents are not all alive after this long",
    )
    parser.add_argument(
        "--radio-flush-ms",
        type=float,
        default=DEFAULT_RADIO_FLUSH_S * 1000.0,
        help="real time: send each robot's waiting radio frames once the oldest is this old (default 5 ms)",
    )
    parser.add_argument("--progress", action="store_true", help="print a progress line about every second")
    parser.add_argument("--profile", type=Path, help="write a cProfile of the step loop (main thread) here")
    parser.add_argument(
        "--telemetry", action="store_true", help="publish every agent's telemetry envelope after each step"
    )
    parser.add_argument("--rerun", metavar="SPEC", help=f"show the run in Rerun: {SPEC_HELP}")
    parser.add_argument("--rerun-every", metavar="N", type=int, default=1, help="draw every N-th step (default 1)")
    parser.add_argument(
        "--exit-with-parent", action="store_true", help="stop when the process that started this one goes away"
    )
    return parser


def telemetry_of(world: World) -> Callable[[int], list[bytes]]:
    """The telemetry envelopes of every agent after a step: true pose, reported state and label, SoC."""

    def envelopes(step: int) -> list[bytes]:
        out = []
        for rid in world.ids:
            x_cm, y_cm, heading_rad = world.pose(rid)
            reported = world.telemetry(rid)
            out.append(
                encode_telemetry(step, rid, x_cm, y_cm, heading_rad, reported.state, reported.label, world.soc(rid))
            )
        return out

    return envelopes


def _watch_parent(stop: StopFlag) -> None:
    """Stop the run if the process that started the world goes away (its children are then re-parented)."""
    parent = os.getppid()

    def watch() -> None:
        while not stop.wait(0.25):
            if os.getppid() != parent:
                stop.set("launcher gone")

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    if args.deadline_s <= 0 or args.start_timeout_s <= 0:
        raise SwarmfwError("--deadline-s and --start-timeout-s must be positive")
    if not 0.0 <= args.radio_flush_ms <= 1000.0:
        raise SwarmfwError(f"--radio-flush-ms {args.radio_flush_ms:g}: expected 0 to 1000 ms")
    run = keys.validate_run_id(args.run)
    scenario = load_scenario(args.scenario)
    clock: str = args.clock or scenario.clock
    scenario = dataclasses.replace(scenario, transport="zenoh", clock=clock)
    viz = None if args.rerun is None else Viz(parse_spec(args.rerun), every=args.rerun_every)
    exp = Experiment(scenario, args.out, viz)
    robot_ids = frozenset(exp.world.ids)
    config = session_config("router", config_file=args.zenoh_config, listen=args.listen)
    stop = StopFlag()
    stop.install_signal_handlers()
    if args.exit_with_parent:
        _watch_parent(stop)
    session = open_session(config, "world router")
    try:
        shell = WorldShell(
            session,
            run,
            exp,
            robot_ids,
            clock,
            stop,
            deadline_s=args.deadline_s,
            period_s=scenario.world.step_s,
            radio_flush_s=args.radio_flush_ms / 1000.0,
            progress=args.progress,
            telemetry=telemetry_of(exp.world) if args.telemetry else None,
        )
        shell.declare()
        shell.wait_for_agents(args.start_timeout_s)
        gc.freeze()  # the start-up heap (modules, physics, scenario) is never walked by a collection again
        loop = shell.run_lockstep if clock == "lockstep" else shell.run_realtime
        cpu_start_s = time.process_time()
        if args.profile is None:
            loop(scenario.steps)
        else:
            profiler = cProfile.Profile()
            profiler.runcall(loop, scenario.steps)
            profiler.dump_stats(args.profile)
        shell.stats.loop_cpu_s = round(time.process_time() - cpu_start_s, 3)
        shell.stats.phase_s = {name: round(seconds, 3) for name, seconds in shell.stats.phase_s.items()}
        shell.announce_stop()
        if stop.is_set():
            _log(f"stopped early ({stop.reason}) after {shell.stats.steps_done} steps; no summary written")
            return 130
        summary = exp.finish(dataclasses.asdict(shell.stats))
    finally:
        close_session(session)
        exp.close()  # idempotent: finish closed it already unless the run was cut short
    if args.progress:
        _log(f"outputs in {args.out} (formed_step={summary.get('formed_step')})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
