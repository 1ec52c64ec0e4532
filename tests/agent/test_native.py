"""The compiled firmware: it moves the robots exactly as the pure-Python reference does, and a build that is not
exactly today's source (edited, added or removed files, another interpreter) is never used, with a warning."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from importlib.machinery import EXTENSION_SUFFIXES
from pathlib import Path

import pytest

from agent import native
from base import native as build

SUFFIX = EXTENSION_SUFFIXES[0]
TRAJECTORY = """
import json, sys
import protocol.envelope
import worldsim.radio
from agent.native import running_compiled
from deploy.processes.run import InProcessRun
from deploy.config.scenario import apply_overrides, default_scenario
from deploy.tools.benchmarks.common import with_start
robots, steps, start = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
scenario = with_start(apply_overrides(default_scenario("c"), robots=robots, steps=steps, seed=4), start)
run = InProcessRun(scenario, None)
run.run_to(steps)
world_compiled = not str(worldsim.radio.__file__).endswith(".py")
protocol_compiled = not str(protocol.envelope.__file__).endswith(".py")
print(json.dumps([running_compiled(), world_compiled, protocol_compiled, run.finish()["trajectory_sha256"]]))
"""


def trajectory(pure: bool, robots: int, steps: int, start: str) -> tuple[bool, bool, bool, str]:
    env = {key: value for key, value in os.environ.items() if key != native.PURE_ENV}
    if pure:
        env[native.PURE_ENV] = "1"
    done = subprocess.run(
        [sys.executable, "-c", TRAJECTORY, str(robots), str(steps), start],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    compiled, world_compiled, protocol_compiled, sha = json.loads(done.stdout.strip().splitlines()[-1])
    return bool(compiled), bool(world_compiled), bool(protocol_compiled), str(sha)


@pytest.mark.parametrize(
    ("robots", "steps", "start"),
    [(9, 600, "cluster"), (60, 150, "spread")],  # the second finds its links through the grid, most robots still
)
def test_the_compiled_firmware_and_world_move_the_robots_as_the_pure_python_ones(
    robots: int, steps: int, start: str
) -> None:
    problem = native.why_not(native.NATIVE_DIR) if (native.NATIVE_DIR / native.MANIFEST).exists() else "not built"
    if problem is not None:
        pytest.skip(f"no usable compiled firmware ({problem}); make install builds it")
    compiled = trajectory(pure=False, robots=robots, steps=steps, start=start)
    pure = trajectory(pure=True, robots=robots, steps=steps, start=start)
    assert compiled[:3] == (True, True, True) and pure[:3] == (False, False, False)
    assert compiled[3] == pure[3]


def fake_tree(root: Path) -> tuple[Path, Path]:
    """A repository with a few sources and a build of them (stand-in extension files), as the builder lays it out."""
    repo, built = root / "repo", root / "build"
    for source, text in (("agent/__init__.py", ""), ("agent/native.py", ""), ("agent/fsm.py", "A = 1\n")):
        (repo / source).parent.mkdir(parents=True, exist_ok=True)
        (repo / source).write_text(text)
    built_from = (
        "agent/sense.py",
        "base/hal.py",
        "base/sensing.py",
        "protocol/envelope.py",
        "protocol/radio.py",
        "worldsim/radio.py",
    )
    for source in (*built_from, "worldsim/walls.py"):
        (repo / source).parent.mkdir(parents=True, exist_ok=True)
        (repo / source).write_text(f"# {source}\n")
    sources = native.source_files(repo)
    for source in sources:
        (built / native.SOURCES / source).parent.mkdir(parents=True, exist_ok=True)
        (built / native.SOURCES / source).write_bytes((repo / source).read_bytes())
    for package in build.MANIFEST_KEYS:
        (built / package).mkdir()
        for module in build.compiled_modules(package, repo):
            (built / package / f"{module}{SUFFIX}").write_bytes(b"")
    manifest = {
        "cache_tag": sys.implementation.cache_tag,
        "suffix": SUFFIX,
        "modules": native.compiled_modules(repo),
        "world_modules": build.compiled_modules("worldsim", repo),
        "protocol_modules": build.compiled_modules("protocol", repo),
        "base_modules": build.compiled_modules("base", repo),
        "sources": sources,
    }
    (built / native.MANIFEST).write_text(json.dumps(manifest))
    return repo, built


def test_a_build_of_todays_sources_goes_first_on_the_package_path(tmp_path: Path) -> None:
    repo, built = fake_tree(tmp_path)
    assert native.compiled_modules(repo) == ["fsm", "sense"]  # never the package nor its loader
    assert build.compiled_modules("worldsim", repo) == ["radio"]  # only the world's hot modules that are there
    assert build.compiled_modules("protocol", repo) == ["envelope"]  # the envelope codec, not the frames
    assert build.compiled_modules("base", repo) == ["sensing"]  # the input records, not the output ones nor the loader
    path = ["agent-source-dir"]
    assert native.use_compiled(path, built, repo)
    assert path == [str(built / "agent"), "agent-source-dir"]
    world_path = ["worldsim-source-dir"]
    assert build.use_compiled("worldsim", world_path, built, repo)
    assert world_path == [str(built / "worldsim"), "worldsim-source-dir"]
    protocol_path = ["protocol-source-dir"]
    assert build.use_compiled("protocol", protocol_path, built, repo)
    assert protocol_path == [str(built / "protocol"), "protocol-source-dir"]


@pytest.mark.parametrize(
    ("change", "why"),
    [
        (lambda repo, built: (repo / "agent/fsm.py").write_text("A = 2\n"), "agent/fsm.py was edited"),
        (lambda repo, built: (repo / "protocol/radio.py").write_text("MTU = 11\n"), "protocol/radio.py was edited"),
        (lambda repo, built: (repo / "agent/extra.py").write_text(""), "modules of agent/ changed"),
        (lambda repo, built: (repo / "base/errors.py").write_text(""), "files added or removed"),
        (lambda repo, built: (built / "agent" / f"sense{SUFFIX}").unlink(), "agent.sense is missing"),
        (lambda repo, built: (built / "worldsim" / f"radio{SUFFIX}").unlink(), "worldsim.radio is missing"),
        (lambda repo, built: (built / "protocol" / f"envelope{SUFFIX}").unlink(), "protocol.envelope is missing"),
        (lambda repo, built: (repo / "protocol/envelope.py").write_text("C = 1\n"), "protocol/envelope.py was edited"),
        (lambda repo, built: (repo / "worldsim/walls.py").write_text("B = 1\n"), "worldsim/walls.py was edited"),
        (lambda repo, built: (repo / "worldsim/links.py").write_text(""), "modules of worldsim/ changed"),
        (lambda repo, built: (built / native.MANIFEST).write_text("{"), "unreadable"),
        (
            lambda repo, built: (built / native.MANIFEST).write_text(
                (built / native.MANIFEST).read_text().replace(sys.implementation.cache_tag, "cpython-99")
            ),
            "built for cpython-99",
        ),
    ],
)
def test_a_build_that_is_not_todays_source_is_not_used_and_says_why(tmp_path: Path, change: object, why: str) -> None:
    repo, built = fake_tree(tmp_path)
    change(repo, built)  # type: ignore[operator]
    path = ["agent-source-dir"]
    with pytest.warns(RuntimeWarning, match=why):
        assert not native.use_compiled(path, built, repo)
    assert path == ["agent-source-dir"]


def test_no_build_or_the_pure_switch_runs_pure_python_quietly(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, recwarn: pytest.WarningsRecorder
) -> None:
    repo, built = fake_tree(tmp_path)
    path = ["agent-source-dir"]
    assert not native.use_compiled(path, tmp_path / "never-built", repo)
    monkeypatch.setenv(native.PURE_ENV, "1")
    assert not native.use_compiled(path, built, repo)
    assert path == ["agent-source-dir"] and not recwarn.list
