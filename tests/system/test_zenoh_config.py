"""The session configuration helper: shipped JSON5 files, overrides, and one-line errors for bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import zenoh

from base.errors import SwarmfwError
from deploy.bus.zenoh_config import close_session, config_path, session_config
from protocol.contract import loopback_endpoint


@pytest.mark.parametrize("role", ["router", "client"])
def test_shipped_files_give_loopback_sessions_without_multicast(role: str) -> None:
    config = session_config(role)  # type: ignore[arg-type]
    assert json.loads(config.get_json("mode")) == role
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False
    assert json.loads(config.get_json("scouting/gossip/enabled")) is False
    side = "listen" if role == "router" else "connect"
    assert json.loads(config.get_json(f"{side}/endpoints")) == [loopback_endpoint(7447)]
    # unused here, and its watchdog would wake every process ten times a second (Zenoh's default is on)
    assert json.loads(config.get_json("transport/shared_memory/enabled")) is False


def test_endpoint_overrides_replace_the_file_and_the_mode_is_forced(tmp_path: Path) -> None:
    other = tmp_path / "mine.json5"
    other.write_text('{ mode: "peer", scouting: { multicast: { enabled: true } } }', encoding="utf-8")
    config = session_config("client", config_file=other, connect=["tcp/10.0.0.7:7500"])
    assert json.loads(config.get_json("mode")) == "client"
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False
    assert json.loads(config.get_json("connect/endpoints")) == ["tcp/10.0.0.7:7500"]
    router = session_config("router", listen=[loopback_endpoint(17001)])
    assert json.loads(router.get_json("listen/endpoints")) == ["tcp/127.0.0.1:17001"]


@pytest.mark.parametrize("endpoint", ["127.0.0.1:7447", "tcp:127.0.0.1:7447", ""])
def test_a_malformed_endpoint_is_a_user_error(endpoint: str) -> None:
    with pytest.raises(SwarmfwError, match="not a Zenoh endpoint"):
        session_config("client", connect=[endpoint])


def test_a_missing_or_broken_config_file_is_a_user_error(tmp_path: Path) -> None:
    with pytest.raises(SwarmfwError, match="cannot read Zenoh config"):
        session_config("router", config_file=tmp_path / "absent.json5")
    broken = tmp_path / "broken.json5"
    broken.write_text("{ mode: ", encoding="utf-8")
    with pytest.raises(SwarmfwError, match="bad Zenoh config"):
        session_config("router", config_file=broken)
    assert config_path("router").name == "router.json5"


class SlowToClose:
    """A session whose close times out, as one with hundreds of peers still winding down can."""

    def close(self) -> None:
        raise zenoh.ZError("close operation timed out! at close.rs:135")


def test_a_close_that_times_out_is_one_line_not_a_traceback(capsys: pytest.CaptureFixture[str]) -> None:
    close_session(SlowToClose())  # type: ignore[arg-type]
    err = capsys.readouterr().err
    assert err == "swarmfw: closing the Zenoh session: close operation timed out! at close.rs:135\n"
