"""``swarmfw agent``: one robot's firmware (or the charging station's) as its own OS process over Zenoh.

The process builds the same :class:`agent.firmware.Firmware` the in-process runner builds (tree and parameters from the
scenario file), and opens a Zenoh **client** session to the world's router. It subscribes to its *own* keys only
(sensor; radio rx in real time; the world's control and liveliness). It declares its liveliness token last, so the world
sees it alive only once its subscriptions are in place. No physics runs in a robot: the process loads neither pymunk nor
the world (tests/test_import_claims.py).

Theory of operation. Two clocks:

- ``--clock lockstep``: the world is the clock. Each sensor envelope (step k, the inputs of step k, radio frames
  included) is answered at once by ``Firmware.tick`` and one actuator envelope for step k, which carries its radio
  broadcasts. This runs in the subscriber callback, on the Zenoh thread that received the envelope
  (:func:`deploy.bus.zenoh_config.direct_callback`). The agent never decides when a tick happens.
- ``--clock realtime``: the agent is its own clock, as firmware on hardware. A 10 Hz tick timer on ``time.monotonic``
  starts with the first sensor envelope (power on), at a phase of its own (:func:`tick_phase_s`). Sensor envelopes and
  radio rx batches wait in Zenoh ring buffers, with no Python callback per sample. Once the world has seen the agent
  tick, it sends one sensor envelope just before each tick: the battery reading and the radio frames since the last one.
  Now and then one more follows, with frames that came after it. Before that it sends a reading each world step, and
  radio rx batches of a few milliseconds' worth of frames (:mod:`deploy.bus.radio_batcher`). Each tick drains both, the
  radio rx batches first: the latest battery reading, and every radio frame since the previous tick, oldest first. It
  runs ``Firmware.tick`` and publishes one actuator envelope with its broadcasts inside, dropped rather than queued
  under congestion, as a radio would. The world stamps the broadcasts the moment the envelope arrives. A tick that
  starts more than half a period late is counted late; a tick more than a whole period behind is skipped (and counted
  late), never replayed.

On Linux the launcher has the process forked by a warm zygote (:mod:`deploy.processes.zygote`) rather than started as
a fresh interpreter: everything above is the same, except that the modules are imported already and the scenario may
be the zygote's copy of the same file (:func:`preload_scenario`).

The process ends on the world's stop announcement, on SIGTERM/SIGINT, or when the world's liveliness token has been gone
for ``WORLD_GONE_GRACE_S``. A process frozen past the Zenoh lease sees the token go and come back when it resumes, and
carries on; one that gave up exits with :data:`protocol.contract.EXIT_BUS_LOST` (3): its session lost the run, which the
world then ends (a machine that holds fewer agents than it was given starves their sessions past the lease). It always
closes its session (a Zenoh session left open hangs the interpreter at exit). It prints one report line for the launcher
on stdout, ``swarmfw-agent-report {json}``: ticks, late ticks, CPU and firmware seconds, and envelopes and radio frames
rejected by reason.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import io
import os
import sys
import threading
import time
import traceback
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import zenoh

from base.errors import SwarmfwError
from base.hal import Controller, RadioFrame, TickInputs
from deploy.bus import bus_auth
from deploy.bus.zenoh_config import (
    StopFlag,
    close_session,
    direct_callback,
    open_session,
    session_config,
    use_small_runtime,
)
from deploy.config.plugin import firmware_rejected
from deploy.config.scenario import CLOCKS, Scenario, firmware_for, load_scenario, scenario_stations
from deploy.experiment.pacing import Pacer
from protocol import keys
from protocol.contract import EXIT_BUS_LOST, PERIOD_S, STOP_PAYLOAD, AgentReport, radio_rejected
from protocol.envelope import EnvelopeError, decode_radio_rx_batch, decode_sensor, encode_actuator
from protocol.radio import ROBOT_ID_MAX

if TYPE_CHECKING:  # loaded only with --profile (every module an agent imports is resident in each process)
    import cProfile

RADIO_QUEUE_FRAMES = 4096
"""Real time: radio frames an agent holds between two ticks (its receive buffer); older ones are dropped."""
RADIO_QUEUE_BATCHES = 1024
"""Real time: sensor envelopes and radio rx batches waiting for the next tick (about one of each a tick)."""
POWER_POLL_S = 0.1
"""Real time: how often an agent not yet powered on looks for its first sensor envelope (a robot powers on when it
will; hundreds of agents looking every 10 ms while a run starts took most of a core from the starting ones)."""
WORLD_GONE = "world gone"
"""The stop reason of an agent whose bus session lost the world (it exits with ``EXIT_BUS_LOST``)."""
WORLD_GONE_GRACE_S = 3.0
"""How long the world's liveliness token may be gone before the agent gives up (a frozen agent reconnects)."""


GOLDEN_FRACTION = 0.6180339887498949


def tick_phase_s(robot_id: int, period_s: float) -> float:
    """Real time: how long after power-on robot ``robot_id``'s tick timer starts, in [0, period_s).

    Robots that power on together would otherwise all tick at the same moments, and so broadcast, get their
    envelopes and load the world in one burst a period; robots are not synchronised. The phases are spread by
    the golden ratio, so any run of consecutive ids is spread over the whole period."""
    return (robot_id * GOLDEN_FRACTION) % 1.0 * period_s


class AgentShell:
    """The HAL of one firmware bound to Zenoh: sensor frames in, actuator and radio frames out."""

    def __init__(
        self,
        session: zenoh.Session,
        run: str,
        robot_id: int,
        firmware: Controller,
        clock: str,
        stop: StopFlag,
        *,
        period_s: float = PERIOD_S,
        profiler: cProfile.Profile | None = None,
    ) -> None:
        self._session = session
        self._profiler = profiler
        self._period_s = period_s
        self._run = run
        self._robot_id = robot_id
        self._firmware = firmware
        self._clock = clock
        self._stop = stop
        self.report = AgentReport(robot_id, clock)
        self._failure: str | None = None
        self._soc = 0.0  # latest battery reading (real time)
        self._proximity: tuple[float, ...] = ()  # and proximity readings
        self._powered = threading.Event()  # first sensor envelope seen
        self._cpu_start_s = 0.0
        # lockstep: every frame matters, so wait rather than drop; real time: a late frame is a lost frame
        congestion = zenoh.CongestionControl.BLOCK if clock == "lockstep" else zenoh.CongestionControl.DROP
        self._actuator = session.declare_publisher(keys.actuator(run, robot_id), congestion_control=congestion)
        self._subscribers: list[Any] = []
        self._world_lock = threading.Lock()
        self._world_timer: threading.Timer | None = None
        # real time: samples wait in Zenoh's own queues until the next tick drains them (no Python callback each)
        self._sensor_queue: zenoh.Subscriber[zenoh.handlers.Handler[zenoh.Sample]] | None = None
        self._radio_queue: zenoh.Subscriber[zenoh.handlers.Handler[zenoh.Sample]] | None = None

    def declare(self) -> None:
        """Subscribe to this robot's keys and the world's, then declare the liveliness token (in that order)."""
        sensor = keys.sensor(self._run, self._robot_id)
        if self._clock == "lockstep":
            on_sensor = direct_callback(self._on_sensor_lockstep)  # the tick runs on the Zenoh thread itself
            self._subscribers.append(self._session.declare_subscriber(sensor, on_sensor))
        else:
            ring = zenoh.handlers.RingChannel
            self._sensor_queue = self._session.declare_subscriber(sensor, ring(RADIO_QUEUE_BATCHES))
            rx = keys.radio_rx(self._run, self._robot_id)
            self._radio_queue = self._session.declare_subscriber(rx, ring(RADIO_QUEUE_BATCHES))
        self._subscribers.append(self._session.declare_subscriber(keys.control(self._run), self._on_control))
        liveliness = self._session.liveliness()
        world = keys.world_alive(self._run)
        self._subscribers.append(liveliness.declare_subscriber(world, self._on_world_alive, history=True))
        self._subscribers.append(liveliness.declare_token(keys.alive(self._run, self._robot_id)))

    def run(self) -> AgentReport:
        """Serve until stopped; raise if the firmware failed."""
        if self._clock == "lockstep":
            while not self._stop.wait(1.0):
                pass
        else:
            self._tick_loop()
        if self._failure is not None:
            raise RuntimeError(f"robot {self._robot_id}: firmware failed:\n{self._failure}")
        self.report.stop_reason = self._stop.reason or ""
        self.report.radio_rejected = radio_rejected(self._firmware)
        self.report.firmware_rejected = firmware_rejected(self._firmware)
        if self._powered.is_set():
            self.report.cpu_s = round(time.process_time() - self._cpu_start_s, 3)
        self.report.firmware_s = round(self.report.firmware_s, 3)
        return self.report

    def _power_on(self) -> None:
        if not self._powered.is_set():
            if self._profiler is not None:  # profiles the thread that ticks the firmware (it calls this first)
                self._profiler.enable()
            self._cpu_start_s = time.process_time()
            self._powered.set()

    # --- lockstep ------------------------------------------------------------------------------------------------

    def _on_sensor_lockstep(self, sample: zenoh.Sample) -> None:
        if self._stop.is_set():
            return
        self._power_on()
        try:
            step, inputs = decode_sensor(sample.payload.to_bytes())
        except EnvelopeError as err:
            self._reject(err.reason)
            return
        try:
            started = time.perf_counter()
            outputs = self._firmware.tick(inputs)
            self.report.firmware_s += time.perf_counter() - started
            self._actuator.put(encode_actuator(step, outputs))
        except Exception:
            self._fail()
            return
        self.report.ticks += 1

    # --- real time -----------------------------------------------------------------------------------------------

    def _read_sensor(self, frames: list[RadioFrame] | None = None) -> None:
        """Take the latest battery reading, if a sensor envelope arrived since the last look, and the radio frames
        the sensor envelopes carry into ``frames`` (None: dropped, before power-on)."""
        assert self._sensor_queue is not None
        latest = None
        while (sample := self._sensor_queue.try_recv()) is not None:
            try:
                _, inputs = decode_sensor(sample.payload.to_bytes())
            except EnvelopeError as err:
                self._reject(err.reason)
                continue
            latest = inputs
            if frames is not None:
                frames.extend(inputs.frames)
        if latest is None:
            return
        self._soc = latest.battery_soc
        self._proximity = latest.proximity_cm
        self._power_on()

    def _drain_inbox(self) -> tuple[RadioFrame, ...]:
        """Every radio frame delivered since the last tick, oldest first: the radio rx batches' (by age), then the
        sensor envelopes' (by tick), taking the latest battery reading on the way; only the newest
        RADIO_QUEUE_FRAMES are kept."""
        assert self._radio_queue is not None
        frames: list[RadioFrame] = []
        while (sample := self._radio_queue.try_recv()) is not None:
            try:
                frames.extend(decode_radio_rx_batch(sample.payload.to_bytes()))
            except EnvelopeError as err:
                self._reject(err.reason)
        self._read_sensor(frames)
        return tuple(frames[-RADIO_QUEUE_FRAMES:])

    def _tick_loop(self) -> None:
        period_s = self._period_s
        while not self._powered.is_set():  # power on with the first sensor envelope
            if self._stop.wait(POWER_POLL_S):
                return
            self._read_sensor()
        if self._stop.wait(tick_phase_s(self._robot_id, period_s)):
            return
        pacer = Pacer(period_s, wait=self._stop.wait)
        try:
            self._paced_ticks(pacer)
        finally:
            self.report.late_ticks = pacer.late_ticks

    def _paced_ticks(self, pacer: Pacer) -> None:
        """Tick when due; a tick more than a whole period behind skips to the tick due now (each skip is late)."""
        period_s = pacer.period_s
        tick = 0
        while not self._stop.is_set():
            late_s = pacer.wait_for(tick)  # counts this tick late if it starts more than half a period late
            if late_s is None:
                return
            if late_s >= period_s:
                skipped = int(late_s / period_s)
                still_late = late_s - skipped * period_s > period_s / 2
                pacer.count_late(tick, skipped if still_late else skipped - 1)
                tick += skipped
            self._tick_realtime(tick)
            tick += 1

    def _tick_realtime(self, tick: int) -> None:
        frames = self._drain_inbox()
        try:
            started = time.perf_counter()
            outputs = self._firmware.tick(TickInputs(tick, frames, self._soc, self._proximity))
            self.report.firmware_s += time.perf_counter() - started
            self._actuator.put(encode_actuator(tick, outputs))  # its broadcasts ride inside: one message a tick
        except Exception:
            self._fail()
            return
        self.report.ticks += 1

    # --- both ----------------------------------------------------------------------------------------------------

    def _on_control(self, sample: zenoh.Sample) -> None:
        if sample.payload.to_bytes() == STOP_PAYLOAD:
            self._stop.set("world stop")

    def _on_world_alive(self, sample: zenoh.Sample) -> None:
        """The world's token: gone for longer than WORLD_GONE_GRACE_S ends the process. A token that comes back
        within the grace (this process was frozen past the Zenoh lease, and its session reconnected) does not."""
        with self._world_lock:
            if self._world_timer is not None:
                self._world_timer.cancel()
                self._world_timer = None
            if sample.kind == zenoh.SampleKind.DELETE:
                self._world_timer = threading.Timer(WORLD_GONE_GRACE_S, self._stop.set, args=(WORLD_GONE,))
                self._world_timer.daemon = True
                self._world_timer.start()

    def _reject(self, reason: str) -> None:
        """An envelope from the world that did not decode: dropped, counted by reason, never acted on."""
        self.report.decode_errors += 1
        self.report.rejected[reason] = self.report.rejected.get(reason, 0) + 1

    def _fail(self) -> None:
        if self._failure is None:
            self._failure = traceback.format_exc()
        self._stop.set("firmware failure")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarmfw agent", description="Run one robot's firmware (or the station's) against a world over Zenoh."
    )
    parser.add_argument("--id", type=int, required=True, dest="robot_id", help="agent id (0..S-1: the S stations)")
    parser.add_argument("--station", action="store_true", help="run the charging station role (ids 0..S-1)")
    parser.add_argument("--run", default="swarmfw", help="run id shared with the world (default: swarmfw)")
    parser.add_argument("--scenario", type=Path, required=True, help="scenario file the world runs")
    parser.add_argument("--clock", choices=CLOCKS, help="lockstep or realtime (default: the scenario's)")
    parser.add_argument(
        "--connect", action="append", metavar="ENDPOINT", help="router endpoint (default: from client.json5)"
    )
    bus_auth.add_tls_arguments(parser)
    parser.add_argument(
        "--zenoh-config", type=Path, help="client session JSON5 (default: deploy/bus/zenoh/client.json5)"
    )
    parser.add_argument("--credentials", type=Path, help="this robot's credentials file (from the run's bus-auth/)")
    parser.add_argument("--profile", type=Path, help="write a cProfile of the thread that ticks the firmware here")
    return parser


def build_firmware(scenario: Scenario, robot_id: int, station: bool) -> Controller:
    """The firmware of ``robot_id`` exactly as the in-process runner builds it from the scenario."""
    stations = scenario_stations(scenario)
    if robot_id >= stations + scenario.robots:
        where = "the station, 0" if stations == 1 else f"the stations, 0..{stations - 1}"
        raise SwarmfwError(
            f"--id {robot_id}: the scenario has robots {stations}..{stations + scenario.robots - 1} (and {where})"
        )
    if station != (robot_id < stations):
        ids = "whose id is 0" if stations == 1 else f"whose ids are 0..{stations - 1}"
        raise SwarmfwError(f"--station runs the station, {ids} (got --id {robot_id})")
    return firmware_for(scenario, robot_id, station=station)


_preloaded: tuple[str, str, bytes, Scenario] | None = None
"""The scenario the zygote read before forking this process (its path as given, the working directory, the file's
bytes, the scenario), or None (:func:`preload_scenario`)."""


def preload_scenario(path: Path) -> None:
    """Read ``path`` now, in the zygote: an agent forked from it whose ``--scenario`` is the same path, in the same
    working directory, with the same bytes, takes that scenario instead of reading it again (most of a forked agent's
    start-up CPU). A scenario that does not load, or says anything on stderr while it does, is not kept: each agent
    then reads it as a fresh one does, errors and notes included."""
    global _preloaded
    said = io.StringIO()
    try:
        data = path.read_bytes()
        with contextlib.redirect_stderr(said), warnings.catch_warnings(record=True) as warned:
            warnings.simplefilter("always")
            scenario = load_scenario(path)
    except (OSError, SwarmfwError):
        return
    if not said.getvalue() and not warned:
        _preloaded = (str(path), os.getcwd(), data, scenario)


def _scenario(path: Path) -> Scenario:
    """``load_scenario(path)``, or the zygote's copy of exactly that file (:func:`preload_scenario`)."""
    if _preloaded is not None:
        given, cwd, data, scenario = _preloaded
        if str(path) == given and os.getcwd() == cwd:
            with contextlib.suppress(OSError):
                if path.read_bytes() == data:
                    return scenario
    return load_scenario(path)


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    robot_id: int = args.robot_id
    if not 0 <= robot_id <= ROBOT_ID_MAX:
        raise SwarmfwError(f"--id {robot_id}: must be in 0..{ROBOT_ID_MAX}")
    run = keys.validate_run_id(args.run)
    scenario = _scenario(args.scenario)
    station = bool(args.station) or robot_id < scenario_stations(scenario)
    clock: str = args.clock or scenario.clock
    firmware = build_firmware(scenario, robot_id, station)
    config = session_config("client", config_file=args.zenoh_config, connect=args.connect)
    if args.credentials is not None:
        bus_auth.apply(config, bus_auth.client_security(args.credentials, run))
    bus_auth.apply(config, bus_auth.tls_from_arguments("client", args))
    stop = StopFlag()
    stop.install_signal_handlers()
    use_small_runtime()
    profiler = None
    if args.profile is not None:
        import cProfile

        profiler = cProfile.Profile()
    session = open_session(config, f"agent {robot_id}")
    try:
        shell = AgentShell(
            session, run, robot_id, firmware, clock, stop, period_s=scenario.world.step_s, profiler=profiler
        )
        shell.declare()
        gc.freeze()  # the start-up heap (modules, firmware tables, Zenoh bindings) is never walked again
        report = shell.run()
    finally:
        close_session(session)
    if profiler is not None:
        profiler.dump_stats(args.profile)
    print(report.line(), flush=True)
    return EXIT_BUS_LOST if report.stop_reason == WORLD_GONE else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
