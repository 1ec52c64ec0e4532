"""Real time over Zenoh: free-running agents, a world step every period, and the radio proxy with its outbox.

:class:`RealtimeShell` is the world's shell with the real-time clock: it keeps each agent's latest command
(:class:`RealtimeAgents` applies them at every step), routes every broadcast through the medium the moment it
arrives, and owns the outbox (:class:`deploy.bus.radio_batcher.RadioBatcher`) that takes readings and frames to
the agents.

Theory of operation: a world step every ``period_s`` (:class:`deploy.experiment.pacing.Pacer`; a step more than
half a period late is counted in ``late_ticks``), applying each agent's latest actuator envelope. The radio proxy
routes each broadcast the moment it arrives (inside its agent's actuator envelope, one message per tick; or as a
raw frame on the robot's radio tx key, the way in for a radio bridge): the medium (``exp.deliver``) decides who
hears it, stamped in the receiver's frame, and the frame joins its receiver's batch in the outbox. Once the world
has seen an agent tick (its actuator envelopes carry its tick numbers), the outbox sends it one sensor envelope
``radio_lead_s`` before each of its ticks, with the newest reading and the frames since the last; otherwise (or
with ``radio_lead_s=None``) the step publishes the reading and the frames go as radio rx batches within
``radio_flush_s`` and at once after every world step. One lock keeps the proxy (Zenoh threads) and the step off
the world at once. A raw frame is checked like an actuator envelope, and a bad one dropped and counted.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

import zenoh

from base.hal import RadioFrame, TickInputs, TickOutputs
from deploy.bus.radio_batcher import RadioBatcher
from deploy.bus.radio_log import Stamps, sensor_envelope
from deploy.bus.world_shell import ExperimentLike, Subscription, WorldShell
from deploy.bus.zenoh_config import StopFlag
from deploy.experiment.pacing import Pacer
from deploy.experiment.stepper import BoundaryHook, StepDriver
from protocol import keys
from protocol.contract import PERIOD_S
from protocol.envelope import EnvelopeError, decode_radio_tx

if TYPE_CHECKING:
    from worldsim.links import Poses
    from worldsim.radio import RadioMedium

DEFAULT_RADIO_FLUSH_S = 0.005
"""By age: a frame waits at most this long in the proxy before its receiver's batch is sent."""
DEFAULT_RADIO_LEAD_S = 0.010
"""By tick: a robot's reading and frames go out this long before its next tick."""
ARRAY_FANOUT = 16.0
"""Stamp a step's broadcasts as arrays (:mod:`deploy.bus.radio_log`) when those of the step before reached this
many receivers each on average; below that, frame by frame costs less than every pair's stamps."""


class RealtimeShell(WorldShell):
    """The world's shell in real time (module docstring)."""

    CLOCK = "realtime"

    def __init__(
        self,
        session: zenoh.Session,
        run: str,
        exp: ExperimentLike,
        robot_ids: frozenset[int],
        stop: StopFlag,
        *,
        period_s: float = PERIOD_S,
        radio_flush_s: float = DEFAULT_RADIO_FLUSH_S,
        radio_lead_s: float | None = DEFAULT_RADIO_LEAD_S,
        progress: bool = False,
        max_speed_cm_s: float = math.inf,
        gone_after_s: float | None = None,
        array_fanout: float = ARRAY_FANOUT,
    ) -> None:
        """``array_fanout``: receivers per broadcast from which a step's frames are stamped as arrays (0: always,
        where the medium allows; ``math.inf``: never)."""
        # a stale reading is useless: drop it rather than wait for a slow link
        super().__init__(
            session,
            run,
            exp,
            robot_ids,
            stop,
            congestion=zenoh.CongestionControl.DROP,
            progress=progress,
            max_speed_cm_s=max_speed_cm_s,
            gone_after_s=gone_after_s,
        )
        self._period_s = period_s
        self.latest: dict[int, tuple[int, TickOutputs]] = {}  # the latest command of each agent, by its tick
        radio_pubs = {rid: session.declare_publisher(keys.radio_rx(run, rid)) for rid in robot_ids}
        self.radio = RadioBatcher(
            radio_pubs, radio_flush_s, sensor_publishers=self.sensor_pubs, lead_s=radio_lead_s, period_s=period_s
        )
        self._air: tuple[Poses | None, Stamps | None] = (None, None)  # the poses stamps were decided for, and them
        self._air_counts = (0, 0)  # the medium's frames sent and delivered when the step's way was decided
        self._array_fanout = array_fanout

    def _subscriptions(self) -> list[Subscription]:
        return [*super()._subscriptions(), (keys.all_radio_tx(self._run), self._on_radio_tx)]

    def _token_changed(self, rid: int) -> None:
        self.latest.pop(rid, None)  # a lost or fresh process's commands count from its own first
        self.radio.forget(rid)  # and its tick timer is its own
        self._air = (None, None)  # and the step's stamps know who hears

    def _agent_left(self, rid: int) -> None:
        return None  # no step waits for an agent

    def await_restart(self, rid: int, before: int) -> None:
        return None  # the world does not wait: the fresh process joins when it is alive

    def _on_actuator(self, sample: zenoh.Sample) -> None:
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
                self.radio.ticked(rid, tick)
            deliveries, stamps, stamped = self._heard(rid, broadcasts)
        self._hand_over(rid, deliveries, stamps, stamped)

    def _on_radio_tx(self, sample: zenoh.Sample) -> None:
        """A raw frame on a robot's radio tx key (a radio bridge's way in): on the air now, like a broadcast."""
        sender = self._robot_id(str(sample.key_expr))
        if sender is None:
            return
        try:
            payload = decode_radio_tx(sample.payload.to_bytes())
        except EnvelopeError as err:
            with self.lock:
                self._reject("radio_tx", err.reason)
            return
        with self.lock:
            deliveries, stamps, stamped = self._heard(sender, (payload,))
        self._hand_over(sender, deliveries, stamps, stamped)

    def _heard(
        self, sender: int, payloads: tuple[bytes, ...]
    ) -> tuple[list[tuple[int, RadioFrame]], Stamps | None, list[bytes]]:
        """(Under the lock.) Who among the live robots hears each of ``sender``'s broadcasts at the world's current
        poses: the frames the medium stamped, or the step's stamps and the broadcasts to stamp with them (a crowded
        radio, :meth:`_stamps`); nothing from a robot that is not live."""
        live = self.live
        if not payloads or sender not in live:
            return [], None, []
        poses, medium = self._exp.air()
        stamps = self._stamps(poses, medium)
        if stamps is not None:
            admitted = [payload for payload in payloads if medium.admit(sender, payload, poses)]
            if admitted:
                medium.delivered(stamps.receivers(sender) * len(admitted))
            return [], stamps, admitted
        deliver = self._exp.deliver
        return (
            [(rid, frame) for payload in payloads for rid, frame in deliver(sender, payload) if rid in live],
            None,
            [],
        )

    def _hand_over(
        self, sender: int, deliveries: list[tuple[int, RadioFrame]], stamps: Stamps | None, stamped: list[bytes]
    ) -> None:
        """What :meth:`_heard` found, to the outbox (outside the shell's lock: the outbox has its own)."""
        if deliveries:
            self.radio.add(deliveries)
        if stamps is not None:
            for payload in stamped:
                self.radio.add_broadcast(stamps, sender, payload)

    def _stamps(self, poses: Poses, medium: RadioMedium) -> Stamps | None:
        """(Under the lock.) This step's stamps when the radio is crowded, else None (frame by frame). Decided at
        the step's first broadcast from the step before's frames per broadcast (:data:`ARRAY_FANOUT`), and only
        where the medium draws nothing (no noise, fault or channel capacity) and no wall or body blocks a link."""
        decided, stamps = self._air
        if decided is poses:
            return stamps
        stats = medium.stats
        sent, delivered = stats.sent - self._air_counts[0], stats.delivered - self._air_counts[1]
        self._air_counts = (stats.sent, stats.delivered)
        fanout = self._array_fanout
        crowded = fanout == 0.0 or (sent > 0 and delivered >= fanout * sent)
        if crowded and medium.clean and not poses.sighted:
            stamps = Stamps(poses, self.radio.slots, medium.params.range_cm, medium.ranges, self.live)
        else:
            stamps = None
        self._air = (poses, stamps)
        return stamps

    def _drive(self, steps: int, hooks: list[BoundaryHook], progress: Callable[[int], None]) -> StepDriver:
        """The hooks run under the shell's lock (the radio proxy shares the world)."""
        radio = self.radio
        pacer = Pacer(self._period_s, wait=self._stop.wait)
        driver = StepDriver(
            self._exp,
            RealtimeAgents(self),
            pacer=pacer,
            hooks=[self._locked(hook) for hook in hooks],
            lock=self.lock,
            stop=self._stop.is_set,
            progress=progress,
        )
        radio.start()
        try:
            driver.run(steps)
        finally:
            radio.close()
            stats = self.stats
            stats.radio_rx_sent = radio.frames_sent
            stats.radio_rx_batches = radio.batches_sent
            stats.radio_rx_wait_max_ms = round(radio.max_wait_s * 1000.0, 2)
            stats.radio_rx_by_tick = radio.readings_sent
            stats.radio_rx_late = radio.late_sends
            stats.late_ticks = pacer.late_ticks
            stats.late_steps = list(pacer.late_list)
        return driver

    def _locked(self, hook: BoundaryHook) -> BoundaryHook:
        def locked(step: int) -> None:
            with self.lock:
                hook(step)

        return locked


class RealtimeAgents:
    """Free-running agent processes: apply each one's latest command; then hand out readings and radio frames."""

    def __init__(self, shell: RealtimeShell) -> None:
        self._shell = shell

    def answer(self, step: int, inputs: Mapping[int, TickInputs]) -> dict[int, TickOutputs]:
        """Runs under the shell's lock (the driver holds it around sense, answer and advance)."""
        shell = self._shell
        latest, live = shell.latest, shell.live
        return {rid: latest[rid][1] for rid in inputs if rid in live and rid in latest}  # broadcasts went on arrival

    def after(self, step: int, inputs: Mapping[int, TickInputs]) -> None:
        shell = self._shell
        radio = shell.radio
        publishers = shell.sensor_pubs
        for rid in radio.read(step, inputs):  # the readings of agents sent by their tick timer go with their frames
            publisher = publishers.get(rid)
            if publisher is not None:
                publisher.put(sensor_envelope(step, inputs[rid], 0, b""))  # its frames go through the outbox
        # frames the medium held back (fault model), released this step; then every batch by age goes out
        radio.add([(rid, frame) for rid, reading in inputs.items() for frame in reading.frames])
        radio.flush_now()
