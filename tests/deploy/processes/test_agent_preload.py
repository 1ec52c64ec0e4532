"""The scenario a zygote reads once for its agents: taken only while the file is byte for byte the one it read."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import pytest

from deploy.config import scenario as scenarios
from deploy.config.scenario import apply_overrides, default_scenario, load_scenario
from deploy.processes import agent
from deploy.processes.launcher import write_scenario


@pytest.fixture
def scenario_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setattr(agent, "_preloaded", None)
    monkeypatch.chdir(tmp_path)
    path = Path("scenario.toml")  # relative, as the launcher may pass it
    write_scenario(apply_overrides(default_scenario("c"), robots=3, steps=50), path)
    return path


def test_an_agent_takes_the_preloaded_scenario_of_the_same_file(scenario_file: Path) -> None:
    agent.preload_scenario(scenario_file)
    assert agent._preloaded is not None
    warm = agent._preloaded[3]
    assert agent._scenario(scenario_file) is warm
    assert warm == load_scenario(scenario_file)


def test_a_changed_file_or_another_directory_is_read_again(scenario_file: Path, tmp_path: Path) -> None:
    agent.preload_scenario(scenario_file)
    write_scenario(apply_overrides(default_scenario("c"), robots=3, steps=60), scenario_file)
    assert agent._scenario(scenario_file).steps == 60
    write_scenario(apply_overrides(default_scenario("c"), robots=3, steps=50), scenario_file)
    assert agent._preloaded is not None and agent._scenario(scenario_file) is agent._preloaded[3]
    other = tmp_path / "other"
    other.mkdir()
    write_scenario(dataclasses.replace(default_scenario("c"), robots=4), other / "scenario.toml")
    os.chdir(other)
    assert agent._scenario(scenario_file).robots == 4  # same path, another directory: another file


def test_a_scenario_that_fails_or_says_something_is_not_kept(
    scenario_file: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario_file.write_text("[run]\nrobots = -1\n", encoding="utf-8")
    agent.preload_scenario(scenario_file)
    assert agent._preloaded is None
    monkeypatch.setattr(scenarios, "_moved_said", [])  # the note is said once a process
    agent.preload_scenario(Path("deploy/scenarios/c9.toml"))  # an old path: a note on stderr
    assert agent._preloaded is None
    assert capsys.readouterr().err == ""  # the zygote keeps it to itself: each agent says it as a fresh one does
