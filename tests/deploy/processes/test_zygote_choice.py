"""Whether agents are forked by the zygote: the environment, the flag of ``swarmfw run``, and the fallback."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from deploy.processes import launcher, run, zygote
from deploy.processes.launcher import ProcessGroup


@pytest.mark.parametrize(("value", "forks"), [("0", False), (" 0 ", False), ("1", True), (None, True)])
def test_swarmfw_zygote_0_turns_the_zygote_off(value: str | None, forks: bool) -> None:
    env = {} if value is None else {zygote.ENV: value}
    assert zygote.wanted(env) is (forks and zygote.available())


def test_a_group_without_the_zygote_starts_none() -> None:
    with ProcessGroup(zygote=False) as group:
        group.start_zygote()
        assert group.zygote is None


class _Stop(Exception):
    pass


@pytest.mark.parametrize(("flags", "expected"), [(["--no-zygote"], False), ([], None)])
def test_no_zygote_reaches_the_launcher(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, flags: list[str], expected: bool | None
) -> None:
    seen: dict[str, Any] = {}

    def fake_run_zenoh(*_args: object, **kwargs: Any) -> None:
        seen.update(kwargs)
        raise _Stop

    monkeypatch.setattr(launcher, "run_zenoh", fake_run_zenoh)
    with pytest.raises(_Stop):
        run.main(["--transport", "zenoh", "--steps", "5", "--out", str(tmp_path / "out"), *flags])
    assert seen["zygote"] is expected


def test_the_zygote_preloads_nothing_an_agent_would_not_load() -> None:
    # what the zygote imports is in every agent it forks: no physics, no world, no secrets, no profiler
    watched = ("pymunk", "numpy", "matplotlib", "rerun", "worldsim.world", "worldsim.physics", "secrets", "cProfile")
    probe = (
        "import json, sys\n"
        "from deploy.processes import zygote\n"
        "for module in zygote.PRELOAD:\n"
        "    __import__(module)\n"
        f"print(json.dumps([m for m in {watched!r} if m in sys.modules]))\n"
    )
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout) == []
