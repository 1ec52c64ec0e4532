"""One run split across two hosts: two network namespaces joined by a veth pair, the world's router in one, a
second Zenoh router with half of the agents in the other; the lockstep run equals the in-process one.

The namespaces, the veth pair and their addresses exist only inside this test (made and removed by it); it skips
with the reason where network namespaces cannot be made (not root, no ``ip``).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from deploy.bus import bus_auth
from deploy.config.scenario import apply_overrides, default_scenario
from deploy.experiment.run_files import SUMMARY_FILE
from deploy.experiment.summary import read_summary, zenoh_world
from deploy.processes.launcher import new_run_id, swarmfw_command, write_scenario
from deploy.processes.run import run_inproc
from tests.helpers.processes import kill_all, wait_gone

SUBNET = "10.231.77"  # only ever inside the two namespaces below
WORLD_PORT = 7447
ROUTER_PORT = 7448


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30, check=False)


@pytest.fixture
def two_hosts() -> Iterator[tuple[str, str]]:
    """Namespaces A (world host, SUBNET.1) and B (second host, SUBNET.2), joined by a veth pair."""
    if shutil.which("ip") is None or os.geteuid() != 0:
        pytest.skip("network namespaces need root and iproute2 (ip)")
    tag = f"{os.getpid() % 100000}"
    host_a, host_b = f"swfw-a-{tag}", f"swfw-b-{tag}"
    made: list[str] = []
    try:
        for name in (host_a, host_b):
            if _ip("netns", "add", name).returncode != 0:
                pytest.skip(f"cannot make network namespace {name} here")
            made.append(name)
        steps = [
            ("link", "add", f"swa{tag}", "netns", host_a, "type", "veth", "peer", "name", f"swb{tag}", "netns", host_b),
            ("-n", host_a, "addr", "add", f"{SUBNET}.1/24", "dev", f"swa{tag}"),
            ("-n", host_b, "addr", "add", f"{SUBNET}.2/24", "dev", f"swb{tag}"),
            ("-n", host_a, "link", "set", f"swa{tag}", "up"),
            ("-n", host_b, "link", "set", f"swb{tag}", "up"),
            ("-n", host_a, "link", "set", "lo", "up"),
            ("-n", host_b, "link", "set", "lo", "up"),
        ]
        for args in steps:
            result = _ip(*args)
            if result.returncode != 0:
                pytest.skip(f"cannot wire the namespaces: ip {' '.join(args)}: {result.stderr.strip()}")
        yield host_a, host_b
    finally:
        for name in made:
            _ip("netns", "del", name)


@pytest.mark.parametrize("secured", [True, False], ids=["authenticated", "open-bus"])
def test_a_lockstep_run_across_two_hosts_equals_the_in_process_run(
    secured: bool, two_hosts: tuple[str, str], tiny_pattern: Path, tmp_path: Path, reaper: list[int]
) -> None:
    """Authenticated: every process logs in with its own credentials, the relay router as the run's relay and
    checking its own agents with the run's access control."""
    host_a, host_b = two_hosts
    scenario = apply_overrides(
        default_scenario("c"), pattern=str(tiny_pattern), robots=3, steps=300, seed=4, transport="zenoh"
    )
    scenario_path = tmp_path / "scenario.toml"
    write_scenario(scenario, scenario_path)
    run, out = new_run_id(), tmp_path / "out"
    world_endpoint = f"tcp/{SUBNET}.1:{WORLD_PORT}"
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    started: list[subprocess.Popen[bytes]] = []

    def start(host: str, *argv: str) -> subprocess.Popen[bytes]:
        cmd = ["ip", "netns", "exec", host, *swarmfw_command(), *argv]
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
        reaper.append(proc.pid)
        started.append(proc)
        return proc

    common = ["--run", run, "--scenario", str(scenario_path), "--clock", "lockstep"]
    auth = bus_auth.create_credentials(run, range(scenario.robots + 1), tmp_path) if secured else None

    def login(path: Path | None) -> list[str]:
        return [] if path is None or not secured else ["--credentials", str(path)]

    try:
        world = start(
            host_a,
            "world",
            *common[:4],
            "--out",
            str(out),
            "--listen",
            world_endpoint,
            *login(auth.world if auth else None),
        )
        relay = ["--listen", f"tcp/127.0.0.1:{ROUTER_PORT}", "--connect", world_endpoint]
        upstream = ["--upstream-interface", f"swb{os.getpid() % 100000}"] if secured else []
        start(host_b, "router", *relay, *common[:4], *login(auth.relay if auth else None), *upstream)
        for robot in (0, 1):  # on the world's host
            me = login(auth.robot(robot) if auth else None)
            start(host_a, "agent", "--id", str(robot), *common, "--connect", world_endpoint, *me)
        for robot in (2, 3):  # on the second host, through its own router
            me = login(auth.robot(robot) if auth else None)
            start(host_b, "agent", "--id", str(robot), *common, "--connect", f"tcp/127.0.0.1:{ROUTER_PORT}", *me)
        _, world_err = world.communicate(timeout=180)
        assert world.returncode == 0, world_err.decode(errors="replace")
    finally:
        for proc in started:
            with contextlib.suppress(ProcessLookupError):
                proc.terminate()
        left = wait_gone([proc.pid for proc in started], 10.0)
        kill_all(left)
        for proc in started:
            proc.wait()
    summary = zenoh_world(read_summary(out / SUMMARY_FILE))
    inproc = run_inproc(apply_overrides(scenario, transport="inproc"), None, progress=False)
    assert summary["steps"] == 300
    assert summary["trajectory_sha256"] == inproc["trajectory_sha256"]
    assert summary["decode_errors"] == 0
