"""``swarmfw chaos --transport zenoh``: random schedules on real processes, each equal to its in-process twin."""

from __future__ import annotations

import json
from pathlib import Path

from deploy import cli
from deploy.tools.chaos import RESULTS_FILE, WATCH_FILE


def test_a_lockstep_batch_over_zenoh_passes_and_equals_its_twins(tiny_pattern: Path, tmp_path: Path) -> None:
    scenario = tmp_path / "tiny.toml"
    scenario.write_text(f'[run]\npattern = "{tiny_pattern}"\nrobots = 3\nsteps = 600\n', encoding="utf-8")
    out = tmp_path / "chaos"
    argv = [
        "chaos",
        "--scenario",
        str(scenario),
        "--schedules",
        "2",
        "--window",
        "150-400",
        "--heal-within",
        "200",
        "--removed",
        "1",
    ]
    assert cli.main([*argv, "--transport", "zenoh", "--out", str(out), "--no-progress"]) == 0
    results = json.loads((out / RESULTS_FILE).read_text(encoding="utf-8"))
    assert [r["broken"] for r in results] == [[], []]
    for r in results:
        assert "--transport zenoh --clock lockstep" in r["command"]
        watch = json.loads((Path(r["run_dir"]) / WATCH_FILE).read_text(encoding="utf-8"))
        summary = json.loads((Path(r["run_dir"]) / "summary.json").read_text(encoding="utf-8"))
        assert watch["twin_trajectory_sha256"] == summary["trajectory_sha256"]
        assert summary["transport"] == "zenoh"
