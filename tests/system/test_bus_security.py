"""The secured bus over real Zenoh sessions on loopback: who may connect, and what the router lets through.

Each test opens the world's router in this process (deploy/bus/bus_auth.py's settings on the shipped router.json5)
and client sessions to it, every one closed in a ``finally``. "Does not arrive" is shown with a marker: after the
forbidden messages, the same client sends a permitted one on the same link (or makes a round trip to the
router), and once that has arrived the forbidden ones, which would have come first, are known never to come. The
unsecured variants run the same script against a router without the settings and must see every forbidden
message arrive, so that a test whose forbidden messages were never sent cannot pass.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import statistics
import subprocess
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import zenoh

from base.errors import SwarmfwError
from deploy.bus import bus_auth
from deploy.bus.zenoh_config import close_session, open_session, session_config
from deploy.config.scenario import apply_overrides, default_scenario
from deploy.experiment import run_files
from deploy.processes.launcher import free_port, run_zenoh
from protocol import keys

RUN = "sec"
ROBOTS = (0, 1, 2, 3)
WAIT_S = 10.0
REFUSED_CONNECT_MS = 1500
"""A refused client retries until its connect timeout: kept short here (client.json5 says 20 s)."""


@dataclass
class Inbox:
    """Samples as ``(key, payload or kind)`` from any number of subscribers, with a wait for a given one."""

    got: list[tuple[str, bytes]] = field(default_factory=list)
    changed: threading.Condition = field(default_factory=threading.Condition)

    def __call__(self, sample: zenoh.Sample) -> None:
        deleted = sample.kind == zenoh.SampleKind.DELETE
        payload = b"<delete>" if deleted else sample.payload.to_bytes() or b"<token>"
        with self.changed:
            self.got.append((str(sample.key_expr), payload))
            self.changed.notify_all()

    def wait_for(self, *wanted: tuple[str, bytes]) -> list[tuple[str, bytes]]:
        """Block until every ``wanted`` sample has arrived (or fail after WAIT_S); return all samples so far."""
        with self.changed:
            arrived = self.changed.wait_for(lambda: all(item in self.got for item in wanted), WAIT_S)
            assert arrived, f"{wanted} did not all arrive within {WAIT_S} s; got {self.got}"
            return list(self.got)


@dataclass
class Bus:
    """One run's router, its credentials, and the sessions a test opened (all closed at the end)."""

    router: zenoh.Session
    endpoint: str
    credentials: bus_auth.RunCredentials
    secured: bool
    sessions: list[zenoh.Session] = field(default_factory=list)

    def client(self, credentials_file: Path | None, *, connect_ms: int | None = None) -> zenoh.Session:
        config = session_config("client", connect=[self.endpoint])
        if connect_ms is not None:
            config.insert_json5("connect/timeout_ms", json.dumps(connect_ms))
        if credentials_file is not None and self.secured:  # a client with a password cannot join a router without
            bus_auth.apply(config, bus_auth.client_security(credentials_file, RUN))
        session = zenoh.open(config)
        self.sessions.append(session)
        return session

    def robot(self, robot_id: int) -> zenoh.Session:
        return self.client(self.credentials.robot(robot_id))


def open_router(tmp_path: Path, secured: bool) -> Bus:
    credentials = bus_auth.create_credentials(RUN, ROBOTS, tmp_path)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = session_config("router", listen=[endpoint])
    if secured:
        bus_auth.apply(config, bus_auth.router_security(credentials.world, RUN, ROBOTS))
    return Bus(open_session(config, "test router"), endpoint, credentials, secured)


@contextlib.contextmanager
def running_bus(tmp_path: Path, secured: bool = True) -> Iterator[Bus]:
    bus = open_router(tmp_path, secured)
    try:
        yield bus
    finally:
        for session in reversed(bus.sessions):
            close_session(session)
        close_session(bus.router)


@pytest.fixture
def bus(tmp_path: Path) -> Iterator[Bus]:
    with running_bus(tmp_path) as opened:
        yield opened


def round_trip(session: zenoh.Session) -> None:
    """Wait until the router has handled everything ``session`` sent before: ask for the world's token (history)
    and wait for the answer. The router (``bus.router``) must have declared that token."""
    answered = threading.Event()
    subscriber = session.liveliness().declare_subscriber(
        keys.world_alive(RUN), lambda _sample: answered.set(), history=True
    )
    try:
        assert answered.wait(WAIT_S), "the router did not answer a liveliness query"
    finally:
        subscriber.undeclare()  # type: ignore[no-untyped-call]


def world_side(bus: Bus, inbox: Inbox, keys_: list[str]) -> list[Any]:
    """The router subscribes to ``keys_`` and watches every token of the run, as the world would; it also
    declares the world's token (so clients can round-trip)."""
    declared: list[Any] = [bus.router.declare_subscriber(key, inbox) for key in keys_]
    declared.append(bus.router.liveliness().declare_subscriber(f"{keys.ROOT}/{RUN}/**", inbox, history=True))
    declared.append(bus.router.liveliness().declare_token(keys.world_alive(RUN)))
    return declared


# --- who may connect -------------------------------------------------------------------------------------------


def test_a_client_without_credentials_cannot_open_a_session(bus: Bus) -> None:
    with pytest.raises(zenoh.ZError, match="Unable to connect"):
        bus.client(None, connect_ms=REFUSED_CONNECT_MS)


def test_a_client_with_a_wrong_password_cannot_open_a_session(bus: Bus, tmp_path: Path) -> None:
    login = bus_auth.read_credentials(bus.credentials.robot(2))
    forged = tmp_path / "forged.credentials.json"
    with forged.open("x", encoding="utf-8") as out:
        json.dump({"run": RUN, "user": login.user, "password": login.password[:-1] + "x"}, out)
    forged.chmod(0o600)
    with pytest.raises(zenoh.ZError, match="Unable to connect"):
        bus.client(forged, connect_ms=REFUSED_CONNECT_MS)
    other_run = bus_auth.create_credentials(RUN, ROBOTS, tmp_path / "other-run")  # same users, other passwords
    with pytest.raises(zenoh.ZError, match="Unable to connect"):
        bus.client(other_run.robot(2), connect_ms=REFUSED_CONNECT_MS)
    bus.robot(2)  # and the right one opens


# --- what a robot may say ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("secured", [True, False], ids=["secured", "unsecured"])
def test_a_robot_puts_only_on_its_own_outgoing_keys(tmp_path: Path, secured: bool) -> None:
    with running_bus(tmp_path, secured) as bus:
        inbox = Inbox()
        every = {kind.suffix: kind.every(RUN) for kind in keys.ROBOT_KEYS}
        world_keys = [w.build(RUN) for w in keys.WORLD_KEYS if not w.token]
        listened = [every["actuator"], every["radio/tx"], every["sensor"], every["radio/rx"], *world_keys]
        declared = world_side(bus, inbox, listened)
        robot2 = bus.robot(2)
        forbidden = [
            (keys.actuator(RUN, 3), b"forged"),
            (keys.radio_tx(RUN, 3), b"forged"),
            (keys.control(RUN), b"stop"),
            (keys.telemetry(RUN), b"forged"),
            (keys.sensor(RUN, 2), b"forged"),
            (keys.radio_rx(RUN, 3), b"forged"),
        ]
        for key, payload in forbidden:
            robot2.put(key, payload)
        tokens = [robot2.liveliness().declare_token(keys.alive(RUN, 3))]
        # the markers: its own keys, by declared publishers as the agent does, and its own token
        for key in (keys.actuator(RUN, 2), keys.radio_tx(RUN, 2)):
            publisher = robot2.declare_publisher(key)
            declared.append(publisher)
            assert wait_matching(publisher), f"robot 2 never heard that the world subscribes to {key}"
            publisher.put(b"own")
        tokens.append(robot2.liveliness().declare_token(keys.alive(RUN, 2)))
        markers = [(keys.actuator(RUN, 2), b"own"), (keys.radio_tx(RUN, 2), b"own"), (keys.alive(RUN, 2), b"<token>")]
        got = inbox.wait_for(*markers)
        if secured:
            assert sorted(set(got) - {(keys.world_alive(RUN), b"<token>")}) == sorted(markers)
        else:  # the same messages do arrive where nothing stops them: the test can see a leak
            assert set(forbidden) <= set(got)
            assert (keys.alive(RUN, 3), b"<token>") in got
        del tokens, declared


def wait_matching(publisher: zenoh.Publisher) -> bool:
    """Wait until ``publisher`` knows of a matching subscriber (Zenoh sends a declared publisher's samples only then).

    zenoh-python 1.10's stub types ``matching_status`` as a bool; it is a ``MatchingStatus``."""
    deadline = time.monotonic() + WAIT_S
    status: Any = publisher.matching_status
    while not status.matching:
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
        status = publisher.matching_status
    return True


@pytest.mark.parametrize("secured", [True, False], ids=["secured", "unsecured"])
def test_a_robot_hears_only_its_own_incoming_keys_and_the_worlds_announcements(tmp_path: Path, secured: bool) -> None:
    with running_bus(tmp_path, secured) as bus:
        declared = world_side(bus, Inbox(), [])
        robot2, robot3 = bus.robot(2), bus.robot(3)
        heard2, heard3 = Inbox(), Inbox()
        for key in (keys.sensor(RUN, 3), keys.radio_rx(RUN, 3), keys.telemetry(RUN), keys.actuator(RUN, 3)):
            declared.append(robot2.declare_subscriber(key, heard2))
        declared.append(robot2.liveliness().declare_subscriber(keys.all_alive(RUN), heard2, history=True))
        for key in (keys.sensor(RUN, 2), keys.control(RUN)):
            declared.append(robot2.declare_subscriber(key, heard2))
        declared.append(robot3.declare_subscriber(keys.sensor(RUN, 3), heard3))
        declared.append(robot3.liveliness().declare_token(keys.alive(RUN, 3)))
        round_trip(robot2)
        round_trip(robot3)
        forbidden = [
            (keys.sensor(RUN, 3), b"for 3"),
            (keys.radio_rx(RUN, 3), b"for 3"),
            (keys.telemetry(RUN), b"for monitors"),
            (keys.actuator(RUN, 3), b"echo"),
        ]
        for key, payload in forbidden:
            bus.router.put(key, payload)
        robot3.put(keys.actuator(RUN, 3), b"from 3")
        round_trip(robot3)
        bus.router.put(keys.control(RUN), b"start")
        bus.router.put(keys.sensor(RUN, 2), b"for 2")
        got = heard2.wait_for((keys.control(RUN), b"start"), (keys.sensor(RUN, 2), b"for 2"))
        assert (keys.sensor(RUN, 3), b"for 3") in heard3.wait_for((keys.sensor(RUN, 3), b"for 3"))
        if secured:
            assert sorted(got) == sorted([(keys.control(RUN), b"start"), (keys.sensor(RUN, 2), b"for 2")])
        else:
            assert set(forbidden) <= set(got)
            assert (keys.alive(RUN, 3), b"<token>") in got
        del declared


@pytest.mark.parametrize("secured", [True, False], ids=["secured", "unsecured"])
def test_the_monitor_reads_telemetry_and_may_publish_nothing(tmp_path: Path, secured: bool) -> None:
    with running_bus(tmp_path, secured) as bus:
        at_world = Inbox()
        every = {kind.suffix: kind.every(RUN) for kind in keys.ROBOT_KEYS}
        declared = world_side(bus, at_world, [every["actuator"], every["radio/tx"], keys.control(RUN)])
        robot1 = bus.robot(1)
        at_robot = Inbox()
        declared.append(robot1.declare_subscriber(keys.sensor(RUN, 1), at_robot))
        other_monitor = bus.client(bus.credentials.monitor)
        at_monitor = Inbox()
        declared.append(other_monitor.declare_subscriber(keys.telemetry(RUN), at_monitor))
        round_trip(robot1)
        round_trip(other_monitor)
        monitor = bus.client(bus.credentials.monitor)
        forbidden = [
            (keys.telemetry(RUN), b"forged"),
            (keys.sensor(RUN, 1), b"forged"),
            (keys.actuator(RUN, 1), b"forged"),
            (keys.radio_tx(RUN, 1), b"forged"),
            (keys.control(RUN), b"stop"),
        ]
        for key, payload in forbidden:
            monitor.put(key, payload)
        token = monitor.liveliness().declare_token(keys.alive(RUN, 1))
        round_trip(monitor)  # its puts and its token have been handled by the router
        bus.router.put(keys.sensor(RUN, 1), b"marker")
        bus.router.put(keys.telemetry(RUN), b"marker")
        heard_robot = at_robot.wait_for((keys.sensor(RUN, 1), b"marker"))
        heard_monitor = at_monitor.wait_for((keys.telemetry(RUN), b"marker"))
        reached = set(at_world.got) | set(heard_robot) | set(heard_monitor)
        if secured:
            assert reached == {
                (keys.world_alive(RUN), b"<token>"),
                (keys.sensor(RUN, 1), b"marker"),
                (keys.telemetry(RUN), b"marker"),
            }
        else:
            assert set(forbidden) <= reached
            assert (keys.alive(RUN, 1), b"<token>") in reached
        del token, declared


# --- a whole run on the secured bus ------------------------------------------------------------------------------


def write_session_file(path: Path, settings: dict[str, str]) -> Path:
    """A session JSON5 file (0600: it holds a password) with the shipped files' scouting off and ``settings``."""
    tree: dict[str, Any] = {"scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}}}
    for key, value in settings.items():
        *parents, leaf = key.split("/")
        node = tree
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = json.loads(value)
    with open(path, "x", encoding="utf-8", opener=lambda name, flags: os.open(name, flags, 0o600)) as out:
        json.dump(tree, out)
    return path


@pytest.mark.parametrize("clock", ["lockstep", pytest.param("realtime", marks=pytest.mark.slow)])
def test_a_whole_run_on_the_secured_bus_runs_as_an_open_one(tmp_path: Path, reaper: list[int], clock: str) -> None:
    """The launcher gives the world and every agent their own credentials and the generated ACL (its default):
    nothing the real processes say is refused, and the run equals one on an open bus."""
    scenario = apply_overrides(default_scenario("c"), robots=4, steps=150, seed=3, transport="zenoh")
    ids = range(scenario.robots + 1)
    secured = run_zenoh(scenario, tmp_path / "secured", clock=clock, on_start=reaper.extend)
    assert secured["bus_auth"] is True
    auth_dir = tmp_path / "secured" / run_files.AUTH_DIR
    for path in auth_dir.iterdir():
        assert path.stat().st_mode & 0o077 == 0, path  # readable by the user alone
    assert secured["agent_reports"] == len(ids) and secured["agents_lost"] == 0
    assert secured["decode_errors"] == 0 and secured["agent_rejected"] == {}
    if clock == "lockstep":
        plain = run_zenoh(scenario, tmp_path / "plain", on_start=reaper.extend, secure=False)
        assert plain["bus_auth"] is False
        assert secured["trajectory_sha256"] == plain["trajectory_sha256"]
        assert secured["lagging_ticks"] == 0 and secured["agent_ticks"] == len(ids) * scenario.steps
    else:
        assert secured["radio_rx_sent"] > 0 and secured["agent_ticks"] > 0


# --- TLS ----------------------------------------------------------------------------------------------------------


def openssl(*args: str, cwd: Path) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True, timeout=60)


def make_certificates(directory: Path) -> None:
    """A throwaway CA, a router certificate for localhost and 127.0.0.1, and a client certificate."""
    ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]
    openssl("req", "-x509", *ec, "-keyout", "ca.key", "-out", "ca.pem", "-days", "2", "-subj", "/CN=swarmfw test CA",
            cwd=directory)  # fmt: skip
    # version 3 certificates (extensions), as rustls requires
    router_ext = "basicConstraints=CA:FALSE\nextendedKeyUsage=serverAuth\nsubjectAltName=DNS:localhost,IP:127.0.0.1\n"
    (directory / "router.ext").write_text(router_ext, encoding="utf-8")
    client_ext = "basicConstraints=CA:FALSE\nextendedKeyUsage=clientAuth\nsubjectAltName=DNS:robot-2\n"
    (directory / "client.ext").write_text(client_ext, encoding="utf-8")
    for name in ("router", "client"):
        openssl("req", *ec, "-keyout", f"{name}.key", "-out", f"{name}.csr", "-subj", f"/CN={name}", cwd=directory)
        openssl("x509", "-req", "-in", f"{name}.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial",
                "-out", f"{name}.pem", "-days", "2", "-extfile", f"{name}.ext", cwd=directory)  # fmt: skip


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl to make throwaway certificates")
def test_mutual_tls_with_passwords_admits_only_a_client_with_a_certificate(tmp_path: Path) -> None:
    certs = tmp_path / "certs"
    certs.mkdir()
    make_certificates(certs)
    credentials = bus_auth.create_credentials(RUN, ROBOTS, tmp_path)
    port = free_port()
    router_config = session_config("router", listen=[f"tls/127.0.0.1:{port}"])
    bus_auth.apply(router_config, bus_auth.router_security(credentials.world, RUN, ROBOTS))
    cert, key = certs / "router.pem", certs / "router.key"
    tls = bus_auth.tls_security("router", ca_file=certs / "ca.pem", cert_file=cert, key_file=key, mutual=True)
    bus_auth.apply(router_config, tls)

    def client(mutual: bool) -> zenoh.Config:
        config = session_config("client", connect=[f"tls/localhost:{port}"])
        config.insert_json5("connect/timeout_ms", json.dumps(REFUSED_CONNECT_MS * 2))
        bus_auth.apply(config, bus_auth.client_security(credentials.robot(2), RUN))
        cert, key = (certs / "client.pem", certs / "client.key") if mutual else (None, None)
        tls = bus_auth.tls_security("client", ca_file=certs / "ca.pem", cert_file=cert, key_file=key, mutual=mutual)
        bus_auth.apply(config, tls)
        return config

    router = open_session(router_config, "tls router")
    sessions: list[zenoh.Session] = []
    try:
        inbox = Inbox()
        subscriber = router.declare_subscriber(keys.all_radio_tx(RUN), inbox)
        with pytest.raises(zenoh.ZError, match="Unable to connect"):
            sessions.append(zenoh.open(client(mutual=False)))
        robot = zenoh.open(client(mutual=True))
        sessions.append(robot)
        robot.put(keys.radio_tx(RUN, 2), b"over tls")
        inbox.wait_for((keys.radio_tx(RUN, 2), b"over tls"))
        subscriber.undeclare()  # type: ignore[no-untyped-call]
    finally:
        for session in sessions:
            close_session(session)
        close_session(router)


def test_router_settings_need_the_dictionary(tmp_path: Path) -> None:
    credentials = bus_auth.create_credentials(RUN, ROBOTS, tmp_path)
    credentials.dictionary_file.unlink()
    with pytest.raises(SwarmfwError):
        bus_auth.router_security(credentials.world, RUN, ROBOTS)


# --- a measurement, printed -------------------------------------------------------------------------------------


def open_timed(config: zenoh.Config, sessions: list[zenoh.Session]) -> float:
    started = time.perf_counter()
    sessions.append(zenoh.open(config))
    return time.perf_counter() - started


def test_print_secured_and_unsecured_session_open_times(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Not a check: the time to open the world's router and one client session, with and without the settings."""
    robots = range(301)
    figures: dict[str, tuple[float, float]] = {}
    for secured in (False, True):
        routers, clients = [], []
        for attempt in range(3):
            credentials = bus_auth.create_credentials(RUN, robots, tmp_path / f"{secured}-{attempt}")
            endpoint = f"tcp/127.0.0.1:{free_port()}"
            router = session_config("router", listen=[endpoint])
            client = session_config("client", connect=[endpoint])
            if secured:
                bus_auth.apply(router, bus_auth.router_security(credentials.world, RUN, robots))
                bus_auth.apply(client, bus_auth.client_security(credentials.robot(7), RUN))
            sessions: list[zenoh.Session] = []
            try:
                routers.append(open_timed(router, sessions))
                clients.append(open_timed(client, sessions))
            finally:
                for session in reversed(sessions):
                    close_session(session)
        name = f"secured ({len(robots)} robots in the ACL)" if secured else "unsecured"
        figures[name] = (statistics.median(routers), statistics.median(clients))
    with capsys.disabled():
        for name, (router_s, client_s) in figures.items():
            print(f"\n  session open, {name}: router {router_s * 1000:.1f} ms, client {client_s * 1000:.2f} ms")
