"""Per-run credentials and the generated access control: private files, refusals, and rules that grant no more.

No session is opened here (tests/system/test_bus_security.py does that); the settings are checked against a
``zenoh.Config``, which refuses a key or a field it does not know.
"""

from __future__ import annotations

import json
import os
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import zenoh

from base.errors import SwarmfwError
from deploy.bus import bus_auth
from protocol import keys

RUN = "sec-1"
IDS = (0, 1, 2, 3)


@pytest.fixture
def no_umask() -> Iterator[None]:
    """Umask 0, so that a file's mode is the one it was created with."""
    previous = os.umask(0)
    yield
    os.umask(previous)


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_files_are_created_private_never_chmodded(tmp_path: Path, no_umask: None, monkeypatch: Any) -> None:
    def no_chmod(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("credentials must be created 0600, not chmodded")

    monkeypatch.setattr(os, "chmod", no_chmod)
    monkeypatch.setattr(os, "fchmod", no_chmod)
    monkeypatch.setattr(Path, "chmod", no_chmod)
    made = bus_auth.create_credentials(RUN, IDS, tmp_path)
    assert made.directory == tmp_path / "bus-auth"
    assert mode(made.directory) == 0o700
    files = sorted(made.directory.iterdir())
    assert {f.name for f in files} == {
        "router.usrpwd",
        "world.credentials.json",
        "monitor.credentials.json",
        "relay.credentials.json",
        *(f"robot-{rid}.credentials.json" for rid in IDS),
    }
    assert all(mode(f) == 0o600 for f in files)


def test_every_process_gets_its_own_fresh_password(tmp_path: Path) -> None:
    made = bus_auth.create_credentials(RUN, IDS, tmp_path)
    assert made.relay is not None
    paths = (made.world, made.monitor, made.relay, *made.robots.values())
    logins = [bus_auth.read_credentials(path, RUN) for path in paths]
    users = ["world", "monitor", "relay", "robot-0", "robot-1", "robot-2", "robot-3"]
    assert [login.user for login in logins] == users
    passwords = [login.password for login in logins]
    assert len(set(passwords)) == len(passwords)
    assert all(len(password) >= 43 and ":" not in password for password in passwords)
    lines = made.dictionary_file.read_text(encoding="utf-8").splitlines()
    assert lines == [f"{login.user}:{login.password}" for login in logins]
    assert bus_auth.client_credentials(made.robot(2)) == (logins[5].user, logins[5].password)
    again = bus_auth.create_credentials(RUN, IDS[:2], tmp_path)
    assert not (again.directory / "robot-3.credentials.json").exists()  # an earlier run's files are gone
    assert bus_auth.read_credentials(again.world).password not in passwords


def test_files_the_run_did_not_write_are_never_deleted(tmp_path: Path) -> None:
    (tmp_path / "bus-auth").mkdir()
    notes = tmp_path / "bus-auth" / "notes.txt"
    notes.write_text("mine", encoding="utf-8")
    with pytest.raises(SwarmfwError, match="not swarmfw credentials"):
        bus_auth.create_credentials(RUN, IDS, tmp_path)
    assert notes.read_text(encoding="utf-8") == "mine"


def test_a_credentials_file_must_be_private_well_formed_and_for_this_run(tmp_path: Path) -> None:
    made = bus_auth.create_credentials(RUN, IDS, tmp_path)
    with pytest.raises(SwarmfwError, match="for run 'sec-1', not 'other'"):
        bus_auth.read_credentials(made.robot(1), "other")
    made.robot(1).chmod(0o644)
    with pytest.raises(SwarmfwError, match="open to others"):
        bus_auth.read_credentials(made.robot(1))
    with pytest.raises(SwarmfwError, match="cannot read"):
        bus_auth.read_credentials(tmp_path / "absent.json")
    broken = tmp_path / "broken.json"
    broken.write_text('{"user": "robot-1"}', encoding="utf-8")
    broken.chmod(0o600)
    with pytest.raises(SwarmfwError, match="not a swarmfw credentials file"):
        bus_auth.read_credentials(broken)


def allowed(acl: dict[str, Any], user: str, flow: str, message: str) -> set[str]:
    """Every key expression ``user`` may send (ingress) or be sent (egress) ``message`` on."""
    rules = {rule["id"]: rule for rule in acl["rules"]}
    (policy,) = [p for p in acl["policies"] if p["subjects"] == [user]]
    found: set[str] = set()
    for rule_id in policy["rules"]:
        rule = rules[rule_id]
        assert rule["permission"] == "allow"
        if flow in rule["flows"] and message in rule["messages"]:
            found |= set(rule["key_exprs"])
    return found


def test_a_robot_is_granted_its_own_keys_and_the_worlds_announcements_only() -> None:
    acl = bus_auth.access_control(RUN, IDS)
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    user = "robot-2"
    assert allowed(acl, user, "ingress", "put") == {keys.actuator(RUN, 2), keys.radio_tx(RUN, 2)}
    assert allowed(acl, user, "ingress", "liveliness_token") == {keys.alive(RUN, 2)}
    own_in = {keys.sensor(RUN, 2), keys.radio_rx(RUN, 2)}
    assert allowed(acl, user, "ingress", "declare_subscriber") == {*own_in, keys.control(RUN)}
    assert allowed(acl, user, "egress", "put") == {*own_in, keys.control(RUN)}
    assert allowed(acl, user, "ingress", "declare_liveliness_subscriber") == {keys.world_alive(RUN)}
    assert allowed(acl, user, "ingress", "liveliness_query") == {keys.world_alive(RUN)}
    assert allowed(acl, user, "egress", "liveliness_token") == {keys.world_alive(RUN)}
    # it hears that the world subscribes to every robot's outgoing keys (write-side filtering needs that)
    assert allowed(acl, user, "egress", "declare_subscriber") == {keys.all_actuators(RUN), keys.all_radio_tx(RUN)}
    for message in ("delete", "query", "reply", "declare_queryable"):
        for flow in ("ingress", "egress"):
            assert allowed(acl, user, flow, message) == set()


def test_the_monitor_may_only_read_telemetry_and_the_worlds_token() -> None:
    acl = bus_auth.access_control(RUN, IDS)
    user = "monitor"
    assert allowed(acl, user, "ingress", "declare_subscriber") == {keys.telemetry(RUN)}
    assert allowed(acl, user, "egress", "put") == {keys.telemetry(RUN)}
    assert allowed(acl, user, "ingress", "declare_liveliness_subscriber") == {keys.world_alive(RUN)}
    assert allowed(acl, user, "egress", "liveliness_token") == {keys.world_alive(RUN)}
    for message in ("put", "delete", "liveliness_token", "declare_queryable", "query", "reply"):
        assert allowed(acl, user, "ingress", message) == set()


def test_the_world_writes_what_robots_read_and_reads_what_they_write() -> None:
    acl = bus_auth.access_control(RUN, IDS)
    every = {kind.suffix: kind.every(RUN) for kind in keys.ROBOT_KEYS}
    assert allowed(acl, "world", "ingress", "put") == {
        every["sensor"],
        every["radio/rx"],
        keys.control(RUN),
        keys.telemetry(RUN),
    }
    assert allowed(acl, "world", "ingress", "declare_subscriber") == {every["actuator"], every["radio/tx"]}
    assert allowed(acl, "world", "ingress", "liveliness_token") == {keys.world_alive(RUN)}
    assert allowed(acl, "world", "ingress", "declare_liveliness_subscriber") == {every["alive"]}


def test_robots_outside_the_run_match_no_subject_and_shared_rules_are_written_once() -> None:
    acl = bus_auth.access_control(RUN, IDS)
    assert {s["id"] for s in acl["subjects"]} == {"world", "monitor", "relay", *(f"robot-{rid}" for rid in IDS)}
    assert all(subject["usernames"] == [subject["id"]] for subject in acl["subjects"])
    bodies = {json.dumps({**rule, "id": ""}, sort_keys=True) for rule in acl["rules"]}
    assert len(bodies) == len(acl["rules"])  # no rule twice
    shared = [rule for rule in acl["rules"] if rule["key_exprs"] == [keys.control(RUN)]]
    # the world puts it and hears who subscribes; every robot subscribes and is sent it: one rule each for all
    assert len(shared) == 4


def test_a_new_kind_of_robot_key_is_granted_without_touching_bus_auth(monkeypatch: Any) -> None:
    extra = keys.RobotKey("camera", from_robot=True)
    monkeypatch.setattr(keys, "ROBOT_KEYS", (*keys.ROBOT_KEYS, extra))
    acl = bus_auth.access_control(RUN, IDS)
    assert extra.key(RUN, 2) in allowed(acl, "robot-2", "ingress", "put")
    assert extra.every(RUN) in allowed(acl, "world", "ingress", "declare_subscriber")


def test_the_settings_are_zenoh_config_keys(tmp_path: Path) -> None:
    made = bus_auth.create_credentials(RUN, IDS, tmp_path)
    router = zenoh.Config()
    bus_auth.apply(router, bus_auth.router_security(made.world, RUN, IDS))
    usrpwd = json.loads(router.get_json("transport/auth/usrpwd"))
    assert usrpwd["user"] == "world"
    assert Path(usrpwd["dictionary_file"]) == made.dictionary_file.resolve()
    assert json.loads(router.get_json("access_control/default_permission")) == "deny"
    assert len(json.loads(router.get_json("access_control/policies"))) == len(IDS) + 3
    client = zenoh.Config()
    bus_auth.apply(client, bus_auth.client_security(made.robot(3), RUN))
    assert json.loads(client.get_json("transport/auth/usrpwd/user")) == "robot-3"
    made.dictionary_file.unlink()
    with pytest.raises(SwarmfwError, match="cannot read"):
        bus_auth.router_security(made.world, RUN, IDS)


def test_tls_settings_name_the_certificate_files(tmp_path: Path) -> None:
    for name in ("ca.pem", "cert.pem", "key.pem"):
        (tmp_path / name).write_text("-----", encoding="utf-8")
    ca, cert, key = (tmp_path / name for name in ("ca.pem", "cert.pem", "key.pem"))
    router = bus_auth.tls_security("router", ca_file=ca, cert_file=cert, key_file=key, mutual=True)
    assert {k: json.loads(v) for k, v in router.items()} == {
        "transport/link/tls/root_ca_certificate": str(ca),
        "transport/link/tls/listen_certificate": str(cert),
        "transport/link/tls/listen_private_key": str(key),
        "transport/link/tls/enable_mtls": True,
    }
    client = bus_auth.tls_security("client", ca_file=ca)
    assert list(client) == ["transport/link/tls/root_ca_certificate"]
    config = zenoh.Config()
    bus_auth.apply(config, router)
    assert json.loads(config.get_json("transport/link/tls/enable_mtls")) is True
    with pytest.raises(SwarmfwError, match="needs a certificate"):
        bus_auth.tls_security("router", ca_file=ca)
    with pytest.raises(SwarmfwError, match="cannot read TLS file"):
        bus_auth.tls_security("client", ca_file=tmp_path / "absent.pem")


def test_a_relays_upstream_link_gets_the_worlds_rights_by_its_interface() -> None:
    plain = bus_auth.access_control(RUN, IDS)
    relay = bus_auth.access_control(RUN, IDS, upstream_interfaces=["eth7"])
    assert [s for s in relay["subjects"] if s["id"] == "upstream"] == [{"id": "upstream", "interfaces": ["eth7"]}]
    world_rules = next(p["rules"] for p in plain["policies"] if p["id"] == "world")
    assert next(p["rules"] for p in relay["policies"] if p["id"] == "upstream") == world_rules
    assert all(s["id"] != "upstream" for s in plain["subjects"])
