"""``swarmfw monitor``: watch a running swarm in Rerun from outside, over Zenoh, as its telemetry reader.

The monitor opens a Zenoh **client** session to the world's router (``--connect``), logged in as the run's telemetry
reader (``--credentials OUT/bus-auth/monitor.credentials.json``), and subscribes to ``keys.telemetry(run)``. The router
lets it subscribe to telemetry and watch the world's liveliness token, nothing else. Its subscription is what makes the
world publish (:mod:`deploy.bus.telemetry_pub`): the scene record, then one record per step. The Zenoh thread only
queues the samples, so a slow viewer never holds up delivery. The main thread decodes them and feeds the one drawing
code, :class:`deploy.views.viz.Viz`, as ``swarmfw run --rerun`` does. Step records that come before the first scene wait
for it, so the recording has a row for every step from the one the monitor attached at. A bad record is dropped and
counted.

While the world's liveliness token is there, the monitor waits for its first record as long as it takes (a world started
by hand may wait for its agents); without it, ``--attach-timeout-s``. It leaves when the run's last step has been drawn,
when the world's liveliness token goes away (after the records already on their way), or on SIGINT/SIGTERM. It always
closes the viewer's recording and its session. Attaching and leaving change nothing in the run: the world never waits
for a monitor, and several can watch one run at once. One line on stderr says at which step it attached, when it starts
drawing. One at the end says which steps were drawn, how many were missing (gaps in the steps received) and how many the
world dropped.
"""

from __future__ import annotations

import argparse
import queue
import sys
import threading
import time
from pathlib import Path
from typing import NoReturn

import zenoh

from base.errors import SwarmfwError
from deploy.bus import bus_auth
from deploy.bus.zenoh_config import StopFlag, close_session, open_session, session_config, use_small_runtime
from deploy.views.viz import SPEC_HELP, Viz, parse_spec
from protocol import keys
from protocol.envelope import EnvelopeError
from protocol.telemetry import SceneRecord, StepRecord, decode

DEFAULT_ATTACH_TIMEOUT_S = 30.0
WORLD_GONE_GRACE_S = 0.5
"""After the world's token goes, records still on their way are drawn for this long."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise SwarmfwError(message)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="swarmfw monitor", description="Watch a running swarm in Rerun (its telemetry over Zenoh).")
    parser.add_argument("--run", required=True, help="the run id (swarmfw run prints it; also in its credentials)")
    parser.add_argument(
        "--connect", action="append", required=True, metavar="ENDPOINT", help="the world's router, e.g. tcp/HOST:PORT"
    )
    parser.add_argument("--rerun", required=True, metavar="SPEC", help=f"where to draw the run: {SPEC_HELP}")
    parser.add_argument("--rerun-every", metavar="N", type=int, default=1, help="draw every N-th step (default 1)")
    parser.add_argument(
        "--credentials", type=Path, help="the run's telemetry reader login (OUT/bus-auth/monitor.credentials.json)"
    )
    bus_auth.add_tls_arguments(parser)
    parser.add_argument(
        "--zenoh-config", type=Path, help="client session JSON5 (default: deploy/bus/zenoh/client.json5)"
    )
    parser.add_argument(
        "--attach-timeout-s",
        type=float,
        default=DEFAULT_ATTACH_TIMEOUT_S,
        help=f"give up if the run's world is not seen within this long (default {DEFAULT_ATTACH_TIMEOUT_S:g} s)",
    )
    return parser


class _Inbox:
    """What the Zenoh threads hand the main thread: telemetry samples, and whether the world is there."""

    def __init__(self) -> None:
        self.samples: queue.SimpleQueue[bytes] = queue.SimpleQueue()
        self.world_seen = threading.Event()
        self.world_gone = threading.Event()

    def on_sample(self, sample: zenoh.Sample) -> None:
        self.samples.put(sample.payload.to_bytes())

    def on_world(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.DELETE:
            self.world_gone.set()
        else:
            self.world_seen.set()
            self.world_gone.clear()


class Monitor:
    """Draws the records of one run as they come (module docstring); :meth:`run` returns when it is over."""

    def __init__(self, run: str, inbox: _Inbox, viz: Viz, stop: StopFlag, attach_timeout_s: float) -> None:
        self._run = run
        self._inbox = inbox
        self._viz = viz
        self._stop = stop
        self._attach_timeout_s = attach_timeout_s
        self.scene: SceneRecord | None = None
        self.first_step: int | None = None
        self.last_step: int | None = None
        self.missing = 0  # steps skipped between two records received
        self.dropped = 0  # records the world says it dropped
        self.rejected = 0  # samples that were no telemetry record
        self.why = ""

    def run(self) -> None:
        waiting: list[StepRecord] = []  # step records before the first scene
        started = time.monotonic()
        gone_since: float | None = None
        inbox = self._inbox
        while not self._stop.is_set():
            try:
                data = inbox.samples.get(timeout=0.05)
            except queue.Empty:
                now = time.monotonic()
                waited_s = now - started
                if self.scene is None and not inbox.world_seen.is_set() and waited_s > self._attach_timeout_s:
                    raise SwarmfwError(
                        f"no world of run {self._run!r} within {self._attach_timeout_s:g} s (is the run going, and "
                        "are --run, --connect and --credentials right?)"
                    ) from None
                if inbox.world_gone.is_set():
                    gone_since = now if gone_since is None else gone_since
                    if now - gone_since >= WORLD_GONE_GRACE_S:
                        self.why = "the world went away"
                        return
                continue
            record = self._decode(data)
            if isinstance(record, SceneRecord):
                if self.scene is None:
                    self.scene = record
                    self._viz.start(record)
                    for early in waiting:
                        self._draw(early)
                    waiting.clear()
            elif isinstance(record, StepRecord):
                if self.scene is None:
                    waiting.append(record)
                else:
                    self._draw(record)
                if self.scene is not None and record.step >= self.scene.steps - 1:
                    self.why = "the run's last step was drawn"
                    return
        self.why = f"stopped ({self._stop.reason})"

    def _decode(self, data: bytes) -> SceneRecord | StepRecord | None:
        try:
            return decode(data)
        except EnvelopeError:
            self.rejected += 1
            return None

    def _draw(self, record: StepRecord) -> None:
        if self.last_step is not None and record.step <= self.last_step:
            return  # a duplicate or late one: the recording already has that step
        if self.last_step is not None:
            self.missing += record.step - self.last_step - 1
        if self.first_step is None:
            self.first_step = record.step
            print(f"swarmfw monitor: attached at step {record.step}", file=sys.stderr, flush=True)
        self.last_step = record.step
        self.dropped += record.dropped
        self._viz.log(record)

    def report(self) -> str:
        drawn = "no step" if self.first_step is None else f"steps {self.first_step}..{self.last_step}"
        return (
            f"drew {drawn} ({self.missing} missing, {self.dropped} dropped by the world, "
            f"{self.rejected} bad records); {self.why}"
        )


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    run = keys.validate_run_id(args.run)
    spec = parse_spec(args.rerun)
    if args.rerun_every < 1:
        raise SwarmfwError(f"--rerun-every {args.rerun_every}: draw at least every step (N >= 1)")
    if args.attach_timeout_s <= 0:
        raise SwarmfwError("--attach-timeout-s must be positive")
    config = session_config("client", config_file=args.zenoh_config, connect=args.connect)
    if args.credentials is not None:
        bus_auth.apply(config, bus_auth.client_security(args.credentials, run))
    bus_auth.apply(config, bus_auth.tls_from_arguments("client", args))
    viz = Viz(spec, every=args.rerun_every)
    stop = StopFlag()
    stop.install_signal_handlers()
    use_small_runtime()
    session = open_session(config, "monitor client")
    inbox = _Inbox()
    monitor = Monitor(run, inbox, viz, stop, args.attach_timeout_s)
    try:
        session.declare_subscriber(keys.telemetry(run), inbox.on_sample)
        session.liveliness().declare_subscriber(keys.world_alive(run), inbox.on_world, history=True)
        monitor.run()
    finally:
        viz.close()
        close_session(session)
    print(f"swarmfw monitor: {monitor.report()}", file=sys.stderr)
    if spec.sink == "save" and monitor.scene is not None:
        print(f"  {spec.target} (open it with: rerun {spec.target})")
    return 0
