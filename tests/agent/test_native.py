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

SUFFIX = EXTENSION_SUFFIXES[0]
TRAJECTORY = """
import json
from agent.native import running_compiled
from deploy.processes.run import InProcessRun
from deploy.config.scenario import apply_overrides, default_scenario
scenario = apply_overrides(default_scenario("c"), robots=9, steps=600, seed=4)
run = InProcessRun(scenario, None)
run.run_to(600)
print(json.dumps([running_compiled(), run.finish()["trajectory_sha256"]]))
"""


def trajectory(pure: bool) -> tuple[bool, str]:
    env = {key: value for key, value in os.environ.items() if key != native.PURE_ENV}
    if pure:
        env[native.PURE_ENV] = "1"
    done = subprocess.run(
        [sys.executable, "-c", TRAJECTORY], env=env, capture_output=True, text=True, check=True, timeout=300
    )
    compiled, sha = json.loads(done.stdout.strip().splitlines()[-1])
    return bool(compiled), str(sha)


def test_the_compiled_firmware_moves_the_robots_as_the_pure_python_one() -> None:
    problem = native.why_not(native.NATIVE_DIR) if (native.NATIVE_DIR / native.MANIFEST).exists() else "not built"
    if problem is not None:
        pytest.skip(f"no usable compiled firmware ({problem}); make install builds it")
    compiled, compiled_sha = trajectory(pure=False)
    pure, pure_sha = trajectory(pure=True)
    assert (compiled, pure) == (True, False)
    assert compiled_sha == pure_sha


def fake_tree(root: Path) -> tuple[Path, Path]:
    """A repository with a few sources and a build of them (stand-in extension files), as the builder lays it out."""
    repo, built = root / "repo", root / "build"
    for source, text in (("agent/__init__.py", ""), ("agent/native.py", ""), ("agent/fsm.py", "A = 1\n")):
        (repo / source).parent.mkdir(parents=True, exist_ok=True)
        (repo / source).write_text(text)
    for source in ("agent/sense.py", "base/hal.py", "protocol/radio.py"):
        (repo / source).parent.mkdir(parents=True, exist_ok=True)
        (repo / source).write_text(f"# {source}\n")
    sources = native.source_files(repo)
    for source in sources:
        (built / native.SOURCES / source).parent.mkdir(parents=True, exist_ok=True)
        (built / native.SOURCES / source).write_bytes((repo / source).read_bytes())
    (built / "agent").mkdir()
    for module in native.compiled_modules(repo):
        (built / "agent" / f"{module}{SUFFIX}").write_bytes(b"")
    manifest = {
        "cache_tag": sys.implementation.cache_tag,
        "suffix": SUFFIX,
        "modules": native.compiled_modules(repo),
        "sources": sources,
    }
    (built / native.MANIFEST).write_text(json.dumps(manifest))
    return repo, built


def test_a_build_of_todays_sources_goes_first_on_the_package_path(tmp_path: Path) -> None:
    repo, built = fake_tree(tmp_path)
    assert native.compiled_modules(repo) == ["fsm", "sense"]  # never the package nor its loader
    path = ["agent-source-dir"]
    assert native.use_compiled(path, built, repo)
    assert path == [str(built / "agent"), "agent-source-dir"]


@pytest.mark.parametrize(
    ("change", "why"),
    [
        (lambda repo, built: (repo / "agent/fsm.py").write_text("A = 2\n"), "agent/fsm.py was edited"),
        (lambda repo, built: (repo / "protocol/radio.py").write_text("MTU = 11\n"), "protocol/radio.py was edited"),
        (lambda repo, built: (repo / "agent/extra.py").write_text(""), "modules of agent/ changed"),
        (lambda repo, built: (repo / "base/errors.py").write_text(""), "files added or removed"),
        (lambda repo, built: (built / "agent" / f"sense{SUFFIX}").unlink(), "agent.sense is missing"),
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
