"""The world process's side of the bus, whatever its clock: the agents' keys, their liveliness, what arrives.

:class:`WorldShell` owns no physics and no clock: it declares the world's liveliness token and the sensor
publishers, subscribes to every robot's actuator key and liveliness (with history), checks every envelope that
arrives, keeps who is live, and steps the experiment with the one step driver
(:class:`deploy.experiment.stepper.StepDriver`). Its two clocks are its subclasses: lockstep
(:class:`deploy.bus.lockstep.LockstepShell`) and real time (:class:`deploy.bus.realtime.RealtimeShell`).

Theory of operation: the shell waits until the station and every robot have been alive once, then steps. A robot whose
liveliness token goes away unscheduled is **silent** (logged on stderr as ``agent K silent at T=<time.monotonic()>``):
from the next step boundary it gets no readings and sends no commands, so its motors stop and its radio says nothing,
but its body stays and its battery keeps draining. It is **gone** (``lost``) only once its process is known to have
exited (unless it exited because its own session lost the world, :data:`protocol.contract.EXIT_BUS_LOST`: then the run
ends, its summary marked incomplete, as the machine cannot hold it; processes starved past the Zenoh lease under
overload do that): the launcher says so on the world's stdin (:meth:`WorldShell.agent_exited`), or, for agents no
launcher of this run watches (a world started by hand, agents behind a ``swarmfw router`` on another host), once it has
been silent ``gone_after_s``. At the next boundary a gone robot's body stops for good. A silent
robot whose token comes back carries on where it is, whichever incarnation of its process that is; a gone robot's
process that comes back boots anew on a revived body. The world trusts nothing it decodes: every actuator envelope is
checked (types, lengths, finite values, wheel speeds within the robot's limit, the sender known by its key) and a
bad one is dropped and counted by kind and reason (``rejected`` in the summary), never acted on. (The step's
telemetry for monitors goes out through one of the experiment's views,
:class:`deploy.bus.telemetry_pub.TelemetryPublisher`, off the step's path.)
"""

from __future__ import annotations

import abc
import dataclasses
import math
import os
import sys
import threading
import time
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

import zenoh

from base.errors import SwarmfwError
from base.hal import RadioFrame, TickInputs, TickOutputs
from deploy.bus.zenoh_config import StopFlag, direct_callback
from deploy.experiment.progress import Progress
from deploy.experiment.stepper import BoundaryHook, StepDriver
from protocol import keys
from protocol.checks import check_outputs
from protocol.contract import EXIT_BUS_LOST, STOP_PAYLOAD
from protocol.envelope import EnvelopeError, decode_actuator

if TYPE_CHECKING:
    from worldsim.links import Poses
    from worldsim.radio import RadioMedium

Subscription = tuple[str, Callable[[zenoh.Sample], None]]
"""A key expression and the callback that handles its samples (on a Zenoh thread)."""


class ExperimentLike(Protocol):
    """What the world process needs of :class:`deploy.experiment.experiment.Experiment`."""

    def sense(self) -> dict[int, TickInputs]: ...

    def advance(self, outputs: Mapping[int, TickOutputs]) -> None: ...

    def deliver(self, sender: int, payload: bytes) -> list[tuple[int, RadioFrame]]: ...

    def air(self) -> tuple[Poses, RadioMedium]: ...

    def kill(self, robot_id: int, why: str) -> None: ...

    def revive(self, robot_id: int) -> bool: ...

    def is_station(self, agent_id: int) -> bool: ...

    def note(self, robot_id: int, kind: str, text: str, level: str = "INFO") -> None: ...

    silent: frozenset[int]


@dataclasses.dataclass
class WorldStats:
    """The transport's own counters, added to the summary."""

    transport: str = "zenoh"
    clock: str = "lockstep"
    steps_done: int = 0
    lagging_ticks: int = 0
    agents_lost: int = 0  # agent processes that exited unscheduled (gone)
    agents_lost_steps: list[list[int]] = dataclasses.field(default_factory=list)  # [robot, step] of each loss
    agents_rejoined_steps: list[list[int]] = dataclasses.field(default_factory=list)  # [robot, step] back again
    agents_silent_steps: list[list[int]] = dataclasses.field(default_factory=list)  # [robot, step] token gone
    agents_heard_steps: list[list[int]] = dataclasses.field(default_factory=list)  # [robot, step] silent, back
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
    first_step_monotonic_s: float = 0.0  # time.monotonic() when every agent was alive and the steps could begin
    loop_cpu_s: float = 0.0  # process CPU time of the step loop (all threads: barrier, proxy, physics)
    phase_s: dict[str, float] = dataclasses.field(default_factory=dict)  # the step loop's wall time, by phase


def _cores() -> int:
    """The cores this process may run on (all the machine's where affinity is unknown)."""
    getaffinity = getattr(os, "sched_getaffinity", None)
    return len(getaffinity(0)) if getaffinity is not None else os.cpu_count() or 1


def log(message: str) -> None:
    print(f"swarmfw world: {message}", file=sys.stderr, flush=True)


class WorldShell(abc.ABC):
    """The Zenoh side of the world: keys, liveliness, checked envelopes and the step loop (module docstring).

    A subclass is one clock: it handles the actuator envelopes (:meth:`_on_actuator`), drives the steps
    (:meth:`_drive`) and says what a coming or going agent process means to it."""

    CLOCK: ClassVar[str]
    """The clock's name in the summary (``clock``)."""

    def __init__(
        self,
        session: zenoh.Session,
        run: str,
        exp: ExperimentLike,
        robot_ids: frozenset[int],
        stop: StopFlag,
        *,
        congestion: zenoh.CongestionControl,
        progress: bool = False,
        max_speed_cm_s: float = math.inf,
        gone_after_s: float | None = None,
    ) -> None:
        """``congestion``: what the sensor publishers do on a slow link (wait, or drop a reading);
        ``gone_after_s``: how long a robot may be silent before it counts as gone (None: until its exit is told)."""
        self._session = session
        self._gone_after_s = gone_after_s
        self._max_speed_cm_s = max_speed_cm_s
        self._run = run
        self._exp = exp
        self._robot_ids = robot_ids
        self._stop = stop
        self._progress = progress
        self.stats = WorldStats(clock=self.CLOCK)
        self.bus_lost: int | None = None  # the first robot whose agent lost its bus session: the run ends
        self.lock = threading.RLock()  # guards the liveness sets and what each clock adds to them
        self.live: set[int] = set()
        self._ever_live: set[int] = set()
        self._all_alive = threading.Event()
        self._stopping = False  # the run is over: agents leaving now are not lost
        self._key_ids: dict[str, int] = {}
        self._incarnations: dict[int, int] = {}  # liveliness PUTs seen per robot: a restarted process is a new one
        self.expected_exit: set[int] = set()  # robots whose process is being killed on purpose (a fault)
        self.paused: set[int] = set()  # robots whose firmware is frozen (a fault): no sensor, no command
        self._silent: dict[int, float] = {}  # robots whose token went unscheduled -> since when (monotonic)
        self._exited: set[int] = set()  # robots whose process exited while their token still stood
        self._changes: list[tuple[str, int]] = []  # silent / gone / back, applied to the world at the next boundary
        self._gone: set[int] = set()  # robots lost and not back
        self.silent: set[int] = set()  # robots the world treats as silent (applied at a boundary), for the records
        self.sensor_pubs = {
            rid: session.declare_publisher(keys.sensor(run, rid), congestion_control=congestion) for rid in robot_ids
        }
        self._declared: list[Any] = []

    def declare(self) -> None:
        """Token first (agents watch it), then the subscriptions."""
        liveliness = self._session.liveliness()
        self._declared.append(liveliness.declare_token(keys.world_alive(self._run)))
        for key, callback in self._subscriptions():
            self._declared.append(self._session.declare_subscriber(key, direct_callback(callback)))
        self._declared.append(liveliness.declare_subscriber(keys.all_alive(self._run), self._on_alive, history=True))

    def _subscriptions(self) -> list[Subscription]:
        """The keys this clock listens to besides liveliness."""
        return [(keys.all_actuators(self._run), self._on_actuator)]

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
            self._token_changed(rid)
            if sample.kind == zenoh.SampleKind.DELETE:
                if rid not in self.live:
                    return
                self.live.discard(rid)
                self._agent_left(rid)
                if rid in self.expected_exit:  # killed on purpose: the fault injector has dealt with the body
                    self.expected_exit.discard(rid)
                    self._exited.discard(rid)
                elif self._stopping or self._stop.is_set():  # agents leaving at the end are not news
                    return
                elif rid in self._exited:  # its process is known to have exited already
                    self._exited.discard(rid)
                    self._go(rid, now)
                else:
                    self._silent[rid] = now
                    self._changes.append(("silent", rid))
                    log(f"agent {rid} silent at T={now:.6f}")
            else:
                self.live.add(rid)
                self._incarnations[rid] = self._incarnations.get(rid, 0) + 1
                self._ever_live.add(rid)
                if self._ever_live >= self._robot_ids:
                    self._all_alive.set()
                if self._silent.pop(rid, None) is not None or rid in self._gone or ("gone", rid) in self._changes:
                    self._changes.append(("back", rid))
                    log(f"agent {rid} back at T={now:.6f}")

    def agent_exited(self, rid: int, pid: int, status: int) -> None:
        """The launcher says robot ``rid``'s process ``pid`` has exited (``status``; negative: the signal): a silent
        robot is gone now, a live one as soon as its token goes. An agent that lost its bus session
        (``EXIT_BUS_LOST``) ends the run: what it did next is the machine's doing, not the robot's."""
        if rid not in self._robot_ids:
            return
        with self.lock:
            if rid in self.expected_exit or self._stopping or self._stop.is_set():
                return
            if status == EXIT_BUS_LOST:  # the emulator failed, not the robot: the run ends, marked incomplete
                self.bus_lost = rid
                self._stop.set(
                    f"bus lost: agent {rid} lost its Zenoh session with the world and gave up "
                    f"({len(self._robot_ids)} agent processes on {_cores()} cores: overloaded?)"
                )
                return
            if rid in self._silent:
                del self._silent[rid]
                self._go(rid, time.monotonic(), f" (pid {pid}, exit status {status})")
            elif rid in self.live:
                self._exited.add(rid)

    def settle(self, rid: int) -> None:
        """(Under the lock.) A fault acts on robot ``rid``'s process now (a kill, a restart): its silence is over."""
        self._silent.pop(rid, None)
        self._exited.discard(rid)
        if rid in self.silent:
            self.silent.discard(rid)
            self._exp.silent = frozenset(self.silent)

    def _go(self, rid: int, now: float, why: str = "") -> None:
        """(Under the lock.) Robot ``rid``'s process is gone: it is lost at the next boundary."""
        self.stats.agents_lost += 1
        self._changes.append(("gone", rid))
        log(f"agent {rid} lost at T={now:.6f}{why}")

    def _silent_too_long(self) -> None:
        """(Under the lock.) Robots silent past ``gone_after_s`` (no launcher tells their exit) count as gone."""
        bound = self._gone_after_s
        if bound is None or not self._silent:
            return
        now = time.monotonic()
        for rid, since in list(self._silent.items()):
            if now - since >= bound:
                del self._silent[rid]
                self._go(rid, now, f" (silent {now - since:.1f} s)")

    @abc.abstractmethod
    def _token_changed(self, rid: int) -> None:
        """(Under the lock.) Robot ``rid``'s token came or went: what this clock keeps of its process is stale."""

    @abc.abstractmethod
    def _agent_left(self, rid: int) -> None:
        """(Under the lock.) Live robot ``rid``'s token went away: this clock stops waiting for it."""

    def incarnation(self, rid: int) -> int:
        """How many times robot ``rid``'s liveliness token has appeared (each new process declares it anew)."""
        with self.lock:
            return self._incarnations.get(rid, 0)

    @abc.abstractmethod
    def await_restart(self, rid: int, before: int) -> None:
        """Robot ``rid``'s process was asked to restart (its incarnation was ``before``): wait for it, or go on."""

    def _liveness_hook(self, step: int) -> None:
        """At a boundary: a robot silent since the last one stops and falls silent; a gone one stops for good; one
        that was silent and is heard again carries on; a gone one whose process came back boots anew."""
        with self.lock:
            self._silent_too_long()
            changes, self._changes = self._changes, []
        if changes:
            self._apply(changes, step)

    def _apply(self, changes: list[tuple[str, int]], step: int) -> None:
        exp, stats = self._exp, self.stats
        for index, (what, rid) in enumerate(changes):
            if what == "silent":
                if ("gone", rid) in changes[index:]:  # its exit came within the same step: simply gone
                    continue
                self.silent.add(rid)
                stats.agents_silent_steps.append([rid, step])
                exp.note(rid, "silent", f"R{rid} silent: no liveliness, no commands; its motors stop", "WARN")
            elif what == "gone":
                self.silent.discard(rid)
                if exp.is_station(rid):  # a station has no body to stop; its guidance simply falls silent
                    continue
                exp.kill(rid, "lost: its agent process is gone")
                self._gone.add(rid)
                stats.agents_lost_steps.append([rid, step])
            elif rid in self._gone:
                self._gone.discard(rid)
                if exp.is_station(rid) or exp.revive(rid):
                    exp.note(rid, "rejoined", f"R{rid} back: a fresh agent process boots Free")
                    stats.agents_rejoined_steps.append([rid, step])
            elif rid in self.silent:
                self.silent.discard(rid)
                stats.agents_heard_steps.append([rid, step])
                exp.note(rid, "heard", f"R{rid} heard again: its agent process carries on")
        exp.silent = frozenset(self.silent)  # the records show who is silent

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
        alive = time.monotonic()
        self.stats.start_wait_s = alive - start
        self.stats.first_step_monotonic_s = alive  # CLOCK_MONOTONIC: the launcher's clock too (one machine)
        if self._progress:
            log(f"{len(self._robot_ids)} agents alive after {self.stats.start_wait_s:.1f} s")

    # --- the actuator key -----------------------------------------------------------------------------------------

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

    @abc.abstractmethod
    def _on_actuator(self, sample: zenoh.Sample) -> None:
        """An actuator envelope arrived (on a Zenoh thread)."""

    # --- stepping -------------------------------------------------------------------------------------------------

    def run(self, steps: int, hooks: list[BoundaryHook] | None = None) -> StepDriver:
        """Step the experiment ``steps`` times (or until stopped) with this shell's clock; return the driver.

        ``hooks`` run at every step boundary after the liveness changes (lost and returning agents) are applied."""
        bar = Progress(steps, sys.stderr, enabled=self._progress, style="lines", prefix="swarmfw world: ")
        driver = self._drive(steps, [self._liveness_hook, *(hooks or [])], bar.update)
        self.stats.steps_done = driver.steps_done
        self.stats.phase_s = {name: round(seconds, 3) for name, seconds in driver.phase_s.items()}
        return driver

    @abc.abstractmethod
    def _drive(self, steps: int, hooks: list[BoundaryHook], progress: Callable[[int], None]) -> StepDriver:
        """Build this clock's step driver with ``hooks`` and run it ``steps`` steps."""

    # --- end -----------------------------------------------------------------------------------------------------

    def announce_stop(self) -> None:
        self._stopping = True
        self._session.put(keys.control(self._run), STOP_PAYLOAD)
