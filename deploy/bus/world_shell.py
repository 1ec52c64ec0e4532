"""The Zenoh side of the world process: the agents' keys, their liveliness, and the two kinds of agents it steps.

Theory of operation: :class:`WorldShell` owns no physics. It declares the world's liveliness token, subscribes to
every robot's actuator (and, in real time, radio tx) keys and to every robot's liveliness (with history), waits
until the station and every robot have been alive once, then steps the experiment with the one step driver
(:class:`deploy.experiment.stepper.StepDriver`) and one of two :class:`deploy.experiment.stepper.StepAgents`:

- **lockstep** (:class:`LockstepAgents`, the world is the clock master): for step k it publishes each live agent
  its sensor envelope and waits (:class:`deploy.bus.barrier.LockstepBarrier`) until every live agent's actuator
  envelope for step k has arrived or ``deadline_s`` has passed. A robot that missed the deadline is counted
  (``lagging_ticks``) and idles for that step; a robot whose liveliness token goes away is dropped from the
  barrier. The broadcasts of step k ride inside the actuator envelopes and reach their receivers in the sensor
  envelopes of step k+1, exactly as in process, so the trajectory hash equals the in-process run's. Actuator
  envelopes are decoded and counted in on the Zenoh threads that receive them
  (:func:`deploy.bus.zenoh_config.direct_callback`).
- **real time** (:class:`RealtimeAgents`): a world step every ``period_s`` (:class:`deploy.experiment.pacing.Pacer`; a
step
  more than half a period late is counted in ``late_ticks``), applying each agent's latest actuator envelope. The
  radio proxy routes each broadcast the moment it arrives (inside its agent's actuator envelope, one message per
  tick; or as a raw frame on the robot's radio tx key, the way in for a radio bridge): the medium
  (``exp.deliver``) decides who hears it, stamped in the receiver's frame, and the frame joins its receiver's
  batch in the outbox (:class:`deploy.bus.radio_batcher.RadioBatcher`). Once the world has seen an agent tick (its
  actuator envelopes carry its tick numbers), the outbox sends it one sensor envelope ``radio_lead_s`` before each
  of its ticks, with the newest reading and the frames since the last; otherwise (or with ``radio_lead_s=None``)
  the step publishes the reading and the frames go as radio rx batches within ``radio_flush_s`` and at once
  after every world step. One lock keeps the proxy (Zenoh threads) and the step off the world at once.

The world trusts nothing it decodes: every actuator and radio tx envelope is checked (types, lengths, finite
values, wheel speeds within the robot's limit, the sender known by its key) and a bad one is dropped and counted
by kind and reason (``rejected`` in the summary), never acted on: in lockstep the step goes on waiting for the
robot's good answer (or its deadline), so a bad envelope can neither move a robot nor end its step early.
(The step's telemetry for monitors goes out through one of the experiment's views,
:class:`deploy.bus.telemetry_pub.TelemetryPublisher`, off the step's path.) Lost agents are logged on stderr as
``agent K lost at T=<time.monotonic()>``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import threading
import time
from collections.abc import Mapping
from typing import Any, Protocol

import zenoh

from base.errors import SwarmfwError
from base.hal import RadioFrame, TickInputs, TickOutputs
from deploy.bus.barrier import LockstepBarrier
from deploy.bus.radio_batcher import RadioBatcher, sensor_envelope
from deploy.bus.zenoh_config import StopFlag, direct_callback
from deploy.experiment.pacing import Pacer
from deploy.experiment.progress import Progress
from deploy.experiment.stepper import BoundaryHook, StepDriver
from protocol import keys
from protocol.checks import check_outputs
from protocol.contract import PERIOD_S, STOP_PAYLOAD, fault_request_line
from protocol.envelope import EnvelopeError, decode_actuator, decode_radio_tx, encode_sensor

DEFAULT_DEADLINE_S = 2.0
DEFAULT_RADIO_FLUSH_S = 0.005
"""Real time, by age: a frame waits at most this long in the proxy before its receiver's batch is sent."""
DEFAULT_RADIO_LEAD_S = 0.010
"""Real time, by tick: a robot's reading and frames go out this long before its next tick."""
RESTART_TIMEOUT_S = 60.0
"""Lockstep: how long the world waits at a restart's boundary for the fresh agent process to come alive."""


class ExperimentLike(Protocol):
    """What the world process needs of :class:`deploy.experiment.experiment.Experiment`."""

    def sense(self) -> dict[int, TickInputs]: ...

    def advance(self, outputs: Mapping[int, TickOutputs]) -> None: ...

    def deliver(self, sender: int, payload: bytes) -> list[tuple[int, RadioFrame]]: ...

    def kill(self, robot_id: int, why: str) -> None: ...

    def revive(self, robot_id: int) -> bool: ...

    def note(self, robot_id: int, kind: str, text: str, level: str = "INFO") -> None: ...


@dataclasses.dataclass
class WorldStats:
    """The transport's own counters, added to the summary."""

    transport: str = "zenoh"
    clock: str = "lockstep"
    steps_done: int = 0
    lagging_ticks: int = 0
    agents_lost: int = 0  # agent processes that went away unscheduled
    agents_lost_steps: list[list[int]] = dataclasses.field(default_factory=list)  # [robot, step] of each loss
    agents_rejoined_steps: list[list[int]] = dataclasses.field(default_factory=list)  # [robot, step] back again
    late_ticks: int = 0
    late_steps: list[int] = dataclasses.field(default_factory=list)  # real time: the first late steps
    decode_errors: int = 0  # envelopes rejected, all kinds and reasons together
    rejected: dict[str, dict[str, int]] = dataclasses.field(default_factory=dict)  # kind -> reason -> count
    radio_rx_sent: int = 0  # radio frames delivered to agents (real time)
    radio_rx_batches: int = 0  # radio rx batch envelopes they travelled in (by age, last calls; else with readings)
    radio_rx_wait_max_ms: float = 0.0  # the longest a delivered frame stayed in the proxy before it was sent
    radio_rx_by_tick: int = 0  # sensor envelopes sent by tick (and last calls), with the frames since the last
    radio_rx_late: int = 0  # of those and the last calls, sent after that tick had started (heard a tick later)
    start_wait_s: float = 0.0
    loop_cpu_s: float = 0.0  # process CPU time of the step loop (all threads: barrier, proxy, physics)
    phase_s: dict[str, float] = dataclasses.field(default_factory=dict)  # the step loop's wall time, by phase


def log(message: str) -> None:
    print(f"swarmfw world: {message}", file=sys.stderr, flush=True)


class WorldShell:
    """The Zenoh side of the world: keys, liveliness, and the step loop over the agents (module docstring)."""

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
        radio_lead_s: float | None = DEFAULT_RADIO_LEAD_S,
        progress: bool = False,
        max_speed_cm_s: float = math.inf,
    ) -> None:
        self._session = session
        self._max_speed_cm_s = max_speed_cm_s
        self._run = run
        self._exp = exp
        self._robot_ids = robot_ids
        self._clock = clock
        self.clock = clock
        self._stop = stop
        self._deadline_s = deadline_s
        self._period_s = period_s
        self._progress = progress
        self.stats = WorldStats(clock=clock)
        self.lock = threading.RLock()  # guards the liveness sets, the barrier and, in real time, the experiment
        self.live: set[int] = set()
        self._ever_live: set[int] = set()
        self._all_alive = threading.Event()
        self._stopping = False  # the run is over: agents leaving now are not lost
        self._key_ids: dict[str, int] = {}
        self._incarnations: dict[int, int] = {}  # liveliness PUTs seen per robot: a restarted process is a new one
        self.expected_exit: set[int] = set()  # robots whose process is being killed on purpose (a fault)
        self.paused: set[int] = set()  # robots whose firmware is frozen (a fault): no sensor, no command
        self._lost: list[int] = []  # unscheduled losses, applied to the world at the next boundary
        self._back: list[int] = []  # lost robots whose process came back, likewise
        self._gone: set[int] = set()  # robots lost and not back
        self.barrier: LockstepBarrier | None = None  # lockstep: the step waiting for its actuator envelopes
        self.latest: dict[int, tuple[int, TickOutputs]] = {}  # real time: the latest command of each agent
        # lockstep waits for a slow link rather than lose a step; real time drops (a stale reading is useless)
        congestion = zenoh.CongestionControl.BLOCK if clock == "lockstep" else zenoh.CongestionControl.DROP
        self.sensor_pubs = {
            rid: session.declare_publisher(keys.sensor(run, rid), congestion_control=congestion) for rid in robot_ids
        }
        self.radio: RadioBatcher | None = None
        if clock == "realtime":
            radio_pubs = {rid: session.declare_publisher(keys.radio_rx(run, rid)) for rid in robot_ids}
            self.radio = RadioBatcher(
                radio_pubs, radio_flush_s, sensor_publishers=self.sensor_pubs, lead_s=radio_lead_s, period_s=period_s
            )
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
        with self.lock:
            self.latest.pop(rid, None)  # real time: a lost or fresh process's commands count from its own first
            if self.radio is not None:
                self.radio.forget(rid)  # and its tick timer is its own
            if sample.kind == zenoh.SampleKind.DELETE:
                if rid not in self.live:
                    return
                self.live.discard(rid)
                if self.barrier is not None:
                    self.barrier.drop(rid)
                if rid in self.expected_exit:  # killed on purpose: the fault injector has dealt with the body
                    self.expected_exit.discard(rid)
                elif not (self._stopping or self._stop.is_set()):  # agents leaving at the end are not news
                    self.stats.agents_lost += 1
                    self._lost.append(rid)
                    log(f"agent {rid} lost at T={now:.6f}")
            else:
                self.live.add(rid)
                self._incarnations[rid] = self._incarnations.get(rid, 0) + 1
                self._ever_live.add(rid)
                if self._ever_live >= self._robot_ids:
                    self._all_alive.set()
                if rid in self._gone:
                    self._back.append(rid)
                    log(f"agent {rid} back at T={now:.6f}")

    def incarnation(self, rid: int) -> int:
        """How many times robot ``rid``'s liveliness token has appeared (each new process declares it anew)."""
        with self.lock:
            return self._incarnations.get(rid, 0)

    def wait_alive(self, rid: int, after: int, timeout_s: float) -> bool:
        """Block until robot ``rid`` is alive in an incarnation later than ``after`` (or ``timeout_s`` passes)."""
        deadline = time.monotonic() + timeout_s
        while not self._stop.is_set():
            with self.lock:
                if rid in self.live and self._incarnations.get(rid, 0) > after:
                    return True
            if time.monotonic() >= deadline:
                return False
            self._stop.wait(0.005)
        return False

    def _liveness_hook(self, step: int) -> None:
        """At a boundary: an agent lost since the last one stops and falls silent; one that came back boots anew."""
        with self.lock:
            lost, self._lost = self._lost, []
            back, self._back = self._back, []
        exp = self._exp
        for rid in lost:
            if rid == 0:  # the station has no body to stop; its guidance simply falls silent
                continue
            exp.kill(rid, "lost: its agent process is gone")
            self._gone.add(rid)
            self.stats.agents_lost_steps.append([rid, step])
        for rid in back:
            self._gone.discard(rid)
            if rid == 0 or exp.revive(rid):
                exp.note(rid, "rejoined", f"R{rid} back: a fresh agent process boots Free")
                self.stats.agents_rejoined_steps.append([rid, step])

    def wait_for_agents(self, timeout_s: float) -> None:
        """Block until the station and every robot have been alive once (or raise after ``timeout_s``)."""
        start = time.monotonic()
        while not self._all_alive.wait(0.05):
            if self._stop.is_set():
                return
            if time.monotonic() - start > timeout_s:
                with self.lock:
                    missing = sorted(self._robot_ids - self._ever_live)
                shown = ", ".join(map(str, missing[:10])) + (" ..." if len(missing) > 10 else "")
                raise SwarmfwError(f"agents {shown} did not come alive within {timeout_s:g} s")
        self.stats.start_wait_s = time.monotonic() - start
        if self._progress:
            log(f"{len(self._robot_ids)} agents alive after {self.stats.start_wait_s:.1f} s")

    # --- the actuator and radio keys -----------------------------------------------------------------------------

    def _reject(self, kind: str, reason: str) -> None:
        """Count an envelope that was dropped, never acted on (call under the lock)."""
        self.stats.decode_errors += 1
        by_reason = self.stats.rejected.setdefault(kind, {})
        by_reason[reason] = by_reason.get(reason, 0) + 1

    def _decoded_actuator(self, sample: zenoh.Sample) -> tuple[int, int, TickOutputs] | None:
        """The robot, step and outputs of an actuator envelope; None (counted) for a bad one."""
        rid = self._robot_id(str(sample.key_expr))
        if rid is None:
            return None
        try:
            step, outputs = decode_actuator(sample.payload.to_bytes())
        except EnvelopeError as err:
            with self.lock:
                self._reject("actuator", err.reason)
            return None
        reason = check_outputs(outputs, self._max_speed_cm_s)
        if reason is not None:  # well formed but not what a robot can do: dropped; the step waits for a good one
            with self.lock:
                self._reject("outputs", reason)
            return None
        return rid, step, outputs

    def _on_actuator_lockstep(self, sample: zenoh.Sample) -> None:
        decoded = self._decoded_actuator(sample)
        if decoded is not None:
            with self.lock:
                if self.barrier is not None:
                    self.barrier.answer(*decoded)

    def _on_actuator_realtime(self, sample: zenoh.Sample) -> None:
        """Keep the newest command of each agent; its broadcasts go on the air now, stamped as they arrive."""
        decoded = self._decoded_actuator(sample)
        if decoded is None:
            return
        rid, tick, outputs = decoded
        broadcasts = outputs.broadcasts
        with self.lock:
            previous = self.latest.get(rid)
            if previous is None or tick > previous[0]:
                self.latest[rid] = (tick, dataclasses.replace(outputs, broadcasts=()) if broadcasts else outputs)
                assert self.radio is not None
                self.radio.ticked(rid, tick)
            deliveries = self._heard(rid, broadcasts)
        if deliveries:
            assert self.radio is not None
            self.radio.add(deliveries)

    def _on_radio_tx(self, sample: zenoh.Sample) -> None:
        """A raw frame on a robot's radio tx key (a radio bridge's way in): on the air now, like a broadcast."""
        sender = self._robot_id(str(sample.key_expr))
        if sender is None or self.radio is None:
            return
        try:
            payload = decode_radio_tx(sample.payload.to_bytes())
        except EnvelopeError as err:
            with self.lock:
                self._reject("radio_tx", err.reason)
            return
        with self.lock:
            deliveries = self._heard(sender, (payload,))
        if deliveries:
            self.radio.add(deliveries)

    def _heard(self, sender: int, payloads: tuple[bytes, ...]) -> list[tuple[int, RadioFrame]]:
        """(Under the lock.) Who among the live robots hears each of ``sender``'s broadcasts, stamped in their frames
        at the world's current poses; nothing from a robot that is not live."""
        live = self.live
        if not payloads or sender not in live:
            return []
        deliver = self._exp.deliver
        return [(rid, frame) for payload in payloads for rid, frame in deliver(sender, payload) if rid in live]

    # --- stepping -------------------------------------------------------------------------------------------------

    def run(self, steps: int, hooks: list[BoundaryHook] | None = None) -> StepDriver:
        """Step the experiment ``steps`` times (or until stopped) with this shell's clock; return the driver.

        ``hooks`` run at every step boundary after the liveness changes (lost and returning agents) are applied.
        In real time they run under the shell's lock (the radio proxy shares the world)."""
        hooks = [self._liveness_hook, *(hooks or [])]
        if self._clock == "realtime":
            hooks = [self._locked(hook) for hook in hooks]
        bar = Progress(steps, sys.stderr, enabled=self._progress, style="lines", prefix="swarmfw world: ")
        if self._clock == "lockstep":
            driver = StepDriver(
                self._exp, LockstepAgents(self), hooks=hooks, stop=self._stop.is_set, progress=bar.update
            )
            driver.run(steps)
        else:
            radio = self.radio
            assert radio is not None
            pacer = Pacer(self._period_s, wait=self._stop.wait)
            driver = StepDriver(
                self._exp,
                RealtimeAgents(self),
                pacer=pacer,
                hooks=hooks,
                lock=self.lock,
                stop=self._stop.is_set,
                progress=bar.update,
            )
            radio.start()
            try:
                driver.run(steps)
            finally:
                radio.close()
                self.stats.radio_rx_sent = radio.frames_sent
                self.stats.radio_rx_batches = radio.batches_sent
                self.stats.radio_rx_wait_max_ms = round(radio.max_wait_s * 1000.0, 2)
                self.stats.radio_rx_by_tick = radio.readings_sent
                self.stats.radio_rx_late = radio.late_sends
                self.stats.late_ticks = pacer.late_ticks
                self.stats.late_steps = list(pacer.late_list)
        self.stats.steps_done = driver.steps_done
        self.stats.phase_s = {name: round(seconds, 3) for name, seconds in driver.phase_s.items()}
        return driver

    def _locked(self, hook: BoundaryHook) -> BoundaryHook:
        def locked(step: int) -> None:
            with self.lock:
                hook(step)

        return locked

    # --- end -----------------------------------------------------------------------------------------------------

    def announce_stop(self) -> None:
        self._stopping = True
        self._session.put(keys.control(self._run), STOP_PAYLOAD)


class LockstepAgents:
    """Agent processes behind a barrier: publish each live agent its sensor envelope, wait for its answer."""

    def __init__(self, shell: WorldShell) -> None:
        self._shell = shell

    def answer(self, step: int, inputs: Mapping[int, TickInputs]) -> dict[int, TickOutputs]:
        shell = self._shell
        with shell.lock:
            live = shell.live
            paused = shell.paused
            barrier = shell.barrier = LockstepBarrier(
                step, [rid for rid in inputs if rid in live and rid not in paused]
            )
        publishers = shell.sensor_pubs
        for rid in barrier.waiting:
            publishers[rid].put(encode_sensor(step, inputs[rid]))
        barrier.wait(shell._deadline_s)
        with shell.lock:
            shell.barrier = None
            shell.stats.lagging_ticks += len(barrier.pending)
        return barrier.outputs

    def after(self, step: int, inputs: Mapping[int, TickInputs]) -> None:
        return None


class RealtimeAgents:
    """Free-running agent processes: apply each one's latest command; then hand out readings and radio frames."""

    def __init__(self, shell: WorldShell) -> None:
        self._shell = shell

    def answer(self, step: int, inputs: Mapping[int, TickInputs]) -> dict[int, TickOutputs]:
        """Runs under the shell's lock (the driver holds it around sense, answer and advance)."""
        shell = self._shell
        latest, live = shell.latest, shell.live
        return {rid: latest[rid][1] for rid in inputs if rid in live and rid in latest}  # broadcasts went on arrival

    def after(self, step: int, inputs: Mapping[int, TickInputs]) -> None:
        shell = self._shell
        radio = shell.radio
        assert radio is not None
        publishers = shell.sensor_pubs
        for rid in radio.read(step, inputs):  # the readings of agents sent by their tick timer go with their frames
            publisher = publishers.get(rid)
            if publisher is not None:
                publisher.put(sensor_envelope(step, inputs[rid], []))
        # frames the medium held back (fault model), released this step; then every batch by age goes out
        radio.add([(rid, frame) for rid, reading in inputs.items() for frame in reading.frames])
        radio.flush_now()


class ZenohControl:
    """Faults on agent processes: the launcher sends the real signals; the world keeps its barrier in step.

    Each action is one request line on the world's stdout (:func:`protocol.contract.fault_request_line`), which the
    launcher reads and carries out: SIGKILL, a fresh process, SIGSTOP, SIGCONT. The world does not wait for a kill
    (the body is already stopped and out of the barrier) nor for a pause or resume; in lockstep it waits at a
    restart's boundary until the fresh process is alive, so that its first step is the same as in process. A
    world started by hand (no launcher reading its stdout) still applies every effect on the world's side.
    """

    def __init__(self, shell: WorldShell, restart_timeout_s: float = RESTART_TIMEOUT_S) -> None:
        self._shell = shell
        self._timeout_s = restart_timeout_s

    def _request(self, action: str, robot_id: int) -> None:
        print(fault_request_line(action, robot_id), flush=True)

    def kill(self, robot_id: int) -> None:
        shell = self._shell
        with shell.lock:
            shell.paused.discard(robot_id)
            if robot_id in shell.live:
                shell.expected_exit.add(robot_id)
        self._request("kill", robot_id)

    def restart(self, robot_id: int) -> None:
        shell = self._shell
        before = shell.incarnation(robot_id)
        with shell.lock:
            shell.paused.discard(robot_id)
            if robot_id in shell.live:
                shell.expected_exit.add(robot_id)
        self._request("restart", robot_id)
        if shell.clock == "lockstep" and not shell.wait_alive(robot_id, before, self._timeout_s):
            log(f"agent {robot_id} did not come back within {self._timeout_s:g} s of its restart")

    def pause(self, robot_id: int) -> None:
        with self._shell.lock:
            self._shell.paused.add(robot_id)
        self._request("pause", robot_id)

    def resume(self, robot_id: int) -> None:
        self._request("resume", robot_id)
        with self._shell.lock:
            self._shell.paused.discard(robot_id)
