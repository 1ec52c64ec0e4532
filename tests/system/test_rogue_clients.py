"""Rogue clients attack a secured lockstep run: the run goes on exactly as if they were not there.

The run is started by the launcher's own functions with fresh per-process credentials. While it steps, rogues try
everything: a client without credentials, a monitor that publishes, and a client holding robot 2's credentials
that spoofs robot 3's commands and radio frames, the station's frames, the world's ``stop``, and sends garbage,
NaN and absurd wheel speeds on its own key. The trajectory must equal the undisturbed in-process run, no agent is
lost, and the world counts what it dropped on robot 2's own key by reason.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest
import zenoh

from base.errors import SwarmfwError
from base.hal import Telemetry, TickOutputs
from deploy.bus import bus_auth
from deploy.bus.zenoh_config import close_session, open_session, session_config
from deploy.config.scenario import apply_overrides, default_scenario
from deploy.experiment.run_files import SUMMARY_FILE
from deploy.experiment.summary import read_summary, zenoh_world
from deploy.processes.launcher import ProcessGroup, RunLayout, free_port, new_run_id, start_run, write_scenario
from deploy.processes.run import run_inproc
from protocol import keys, radio
from protocol.envelope import encode_actuator

STEPS = 2500


def _client(layout: RunLayout, credentials: Path | None, connect_ms: int = 20000) -> zenoh.Session:
    config = session_config("client", connect=[layout.endpoint])
    config.insert_json5("connect/timeout_ms", str(connect_ms))
    if credentials is not None and layout.auth is not None:
        bus_auth.apply(config, bus_auth.client_security(credentials, layout.run))
    return open_session(config, "rogue")


def _attack(layout: RunLayout, auth: bus_auth.RunCredentials, stop: threading.Event, tried: dict[str, int]) -> None:
    run = layout.run

    def without_credentials() -> None:
        try:
            close_session(_client(layout, None, connect_ms=1500))
            tried["open_without_credentials"] = 1  # it must not get this far on a secured bus
        except SwarmfwError:
            tried["refused_without_credentials"] = 1

    stranger = threading.Thread(target=without_credentials, daemon=True)
    stranger.start()
    insider = _client(layout, auth.robot(2))
    monitor = _client(layout, auth.monitor)
    beacon = radio.encode(radio.Beacon(3, 1, 1.0))
    spoof = encode_actuator(0, TickOutputs(25.0, -25.0, (beacon,), True, Telemetry(3, 1)))
    absurd = encode_actuator(0, TickOutputs(1e9, -1e9, (), False, Telemetry(3, 2)))
    tried["attack_started_at"] = int(time.monotonic() * 1000)
    try:
        while not stop.is_set():
            for step in range(0, STEPS, 7):
                as_3 = encode_actuator(step, TickOutputs(25.0, -25.0, (beacon,), True, Telemetry(3, 1)))
                insider.put(keys.actuator(run, 3), as_3)  # denied: not its key
                insider.put(keys.radio_tx(run, 3), beacon)
                insider.put(keys.radio_tx(run, 0), beacon)
                insider.put(keys.sensor(run, 3), spoof)  # only the world may publish sensors
                insider.put(keys.control(run), b"stop")  # only the world may announce the end
                insider.put(keys.actuator(run, 2), b"\xc1garbage")  # its own key: decoded, rejected, counted
                insider.put(
                    keys.actuator(run, 2),
                    encode_actuator(step, TickOutputs(float("nan"), 0.0, (), False, Telemetry(3, 2))),
                )
                insider.put(
                    keys.actuator(run, 2), encode_actuator(step, TickOutputs(1e9, -1e9, (), False, Telemetry(3, 2)))
                )
                monitor.put(keys.control(run), b"stop")
                monitor.put(keys.actuator(run, 1), absurd)
                tried["puts"] = tried.get("puts", 0) + 10
            stop.wait(0.05)
    finally:
        close_session(insider)
        close_session(monitor)
        stranger.join(timeout=30)


@pytest.mark.parametrize("secured", [True, False], ids=["secured", "open-bus"])
def test_rogue_clients_change_nothing_in_a_secured_lockstep_run(
    secured: bool, tiny_pattern: Path, tmp_path: Path, reaper: list[int]
) -> None:
    """The open-bus twin runs the same attack without credentials and must be hurt by it (so the attack is real)."""
    scenario = apply_overrides(
        default_scenario("c"), pattern=str(tiny_pattern), robots=3, steps=STEPS, seed=6, transport="zenoh"
    )
    out = tmp_path / "out"
    out.mkdir()
    scenario_path = out / "scenario.toml"
    write_scenario(scenario, scenario_path)
    run = new_run_id()
    auth = bus_auth.create_credentials(run, range(scenario.robots + 1), out)
    layout = RunLayout(run, free_port(), scenario_path, out, "lockstep", auth if secured else None)
    tried: dict[str, int] = {}
    stop = threading.Event()
    with ProcessGroup() as group:
        world, _, supervisor = start_run(group, layout, scenario.robots)
        reaper.extend(group.pids)
        attacker = threading.Thread(target=_attack, args=(layout, auth, stop, tried), daemon=True)
        attacker.start()
        try:
            world_code = world.popen.wait(timeout=300)
            world_done_at = int(time.monotonic() * 1000)
        finally:
            stop.set()
            attacker.join(timeout=30)
    if not secured:
        assert "open_without_credentials" in tried  # anyone may join an open bus ...
        if world_code != 0:  # ... and hurt: a forged stop before the agents came alive ends the run at its start
            return
        summary = zenoh_world(read_summary(out / SUMMARY_FILE))
        inproc = run_inproc(apply_overrides(scenario, transport="inproc"), None, progress=False)
        assert summary["trajectory_sha256"] != inproc["trajectory_sha256"] or summary["agents_lost"] > 0  # ... or here
        return
    assert world_code == 0
    summary = zenoh_world(read_summary(out / SUMMARY_FILE))
    inproc = run_inproc(apply_overrides(scenario, transport="inproc"), None, progress=False)
    assert tried.get("refused_without_credentials") == 1 and "open_without_credentials" not in tried
    assert tried["puts"] > 0 and tried["attack_started_at"] < world_done_at  # the attack ran during the run
    assert summary["steps"] == STEPS and summary["complete"] is True
    assert summary["trajectory_sha256"] == inproc["trajectory_sha256"]
    assert summary["agents_lost"] == 0 and supervisor.exited == []
    rejected = summary["rejected"]
    assert rejected["actuator"]["not_msgpack"] > 0 and rejected["actuator"]["not_finite"] > 0  # garbage, NaN
    assert rejected["outputs"]["too_fast"] > 0  # well-formed, but no robot drives at 1e9 cm/s
