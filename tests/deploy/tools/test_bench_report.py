"""The benchmark table ``swarmfw bench --readme`` writes: every figure beside its ratios, from one run's bench.json,
between the README's markers (``--from`` rewrites it from a run on disk); bad input is one line and writes nothing."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from deploy import cli
from deploy.tools import bench_report


def spread(median: float, low: float, high: float, runs: int = 3) -> dict[str, float | int]:
    return {"median": median, "min": low, "max": high, "runs": runs}


def level(agents: int, ok: bool, why: str = "holds 10 Hz") -> dict[str, Any]:
    return {
        "agents": agents,
        "ok": ok,
        "why": why,
        "agent_late_fraction": 0.0002,
        "world_late_fraction": 0.0033,
        "agents_lost": 0,
    }


RESULT: dict[str, Any] = {
    "command": "swarmfw bench --readme README.md",
    "firmware": "compiled (mypyc)",
    "world": "compiled (mypyc)",
    "machine": {
        "cpus": 2,
        "python": "3.11.2",
        "load_average_at_start": [0.4, 1, 1],
        "load_average_at_end": [2.5, 2, 2],
    },
    "bench_wall_s": 1260.0,
    "lockstep": {
        "steps": 3000,
        "repeats": 3,
        "steps_per_s": {
            "inproc": spread(4000.0, 3900.0, 4100.0),
            "authenticated": spread(600.0, 550.0, 640.0),
            "open_bus": spread(620.0, 600.0, 700.0),
            "null_firmware": spread(800.0, 790.0, 900.0),
            "bare_zenoh": spread(1200.0, 1100.0, 1300.0),
        },
        "over_null_firmware": {"authenticated": 0.75, "open_bus": 0.775},
        "over_bare_zenoh": {"authenticated": 0.5, "open_bus": 0.517, "null_firmware": 0.667},
        "zenoh_authenticated_over_open": 0.968,
        "same_trajectory_sha256": True,
        "lagging_ticks": 0,
        "world_cpu_us_per_step": 410,
        "agent_cpu_us_per_tick": 260,
        "agent_firmware_us_per_tick": 80,
    },
    "memory": {
        "agents_sampled": 10,
        "agent_rss_mib_mean": 31.5,
        "agent_pss_mib_mean": 9.1,
        "agent_private_mib_mean": 6.2,
        "world_rss_mib": 98.0,
        "sampled_run_steps_per_s": 580.0,
        "sampled_run_over_ceilings": {"null_firmware": 0.731, "bare_zenoh": 0.483},
    },
    "lockstep_wide": {
        "agents": 100,
        "steps": 600,
        "repeats": 3,
        "steps_per_s": {
            "firmware": spread(75.0, 63.5, 83.0),
            "null_firmware": spread(110.0, 92.1, 129.5),
            "bare_zenoh": spread(125.0, 115.1, 136.2),
        },
        "over_null_firmware": 0.682,
        "over_bare_zenoh": 0.6,
        "null_firmware_over_bare_zenoh": 0.88,
        "same_trajectory_sha256": True,
        "lagging_ticks": 0,
        "to_first_step_s": spread(3.4, 3.1, 4.0),
    },
    "realtime": {
        "start": "cluster",
        "levels": [level(10, True), level(25, True), level(50, False, "world 1.2% late steps")],
        "limit_agents": 25,
        "first_failing_level": 50,
        "limited_by": "world 1.2% late steps; what was recorded is in out/bench/realtime-cluster-50",
    },
    "scale": {
        "levels": [
            {"start": "spread", "robots": 10, "us_per_robot_step": 27.0, "steps_per_s": 3700.0},
            {
                "start": "spread",
                "robots": 1000,
                "us_per_robot_step": 24.4,
                "steps_per_s": 41.0,
                "frames_heard_per_robot_step": 5.5,
            },
        ]
    },
}


def rows(section: str) -> dict[str, list[str]]:
    """The table's rows by their first cell."""
    out = {}
    for line in section.splitlines():
        if line.startswith("| ") and not line.startswith("| measurement"):
            cells = [cell.strip() for cell in line.strip("|").split("|")]
            out[cells[0]] = cells[1:]
    return out


def test_every_lockstep_figure_stands_beside_its_ratios_of_the_same_run() -> None:
    section = bench_report.bench_section(RESULT, "swarmfw bench --readme README.md")
    table = rows(section)
    assert table["c-9 in process"][0] == "4,000.0 (3,900.0-4,100.0) steps/s"
    figure, ratios = table["c-9 over Zenoh, 10 agent processes, authenticated bus"]
    assert figure.startswith("600.0 (550.0-640.0) steps/s, same trajectory hash as in process, 0 lagging ticks")
    assert ratios == "0.15 x in process, 0.75 x the null firmware, 0.50 x bare Zenoh; authenticated / open bus 0.97"
    assert table["ceiling: the null firmware over Zenoh (swarmfw's transport)"][1] == "0.67 x bare Zenoh"
    assert "swarmfw bench --readme README.md" in section and "2 cores" in section and "world compiled" in section
    prose = [line for line in section.splitlines() if line and not line.startswith(("|", "`", "swarmfw"))]
    assert prose and max(len(line) for line in prose) <= bench_report.PROSE_WIDTH


def test_memory_real_time_and_scale_rows_say_what_held_and_what_failed() -> None:
    table = rows(bench_report.bench_section(RESULT, "swarmfw bench"))
    memory = table["memory per agent process (mean of 10)"]
    assert memory[0].startswith("resident 31.5 MiB, proportional 9.1 MiB, private 6.2 MiB")
    assert "580.0 steps/s, 0.73 x the null firmware, 0.48 x bare Zenoh" in memory[1]
    realtime = table["real time at 10 Hz, cluster start, < 1 % late ticks (levels 10, 25, 50)"]
    assert realtime[0].startswith("25 agent processes held") and realtime[1] == "50 fail: world 1.2% late steps"
    scale = table["in process, spread start: a robot-step at 10 / 1000 robots"]
    assert scale[0] == "27 / 24 µs" and scale[1].startswith("1000 robots: 41.0 steps/s")


def test_the_wide_lockstep_figure_stands_beside_its_ceilings_at_the_same_width() -> None:
    table = rows(bench_report.bench_section(RESULT, "swarmfw bench"))
    figure, ratios = table["c over Zenoh, 100 agent processes (99 robots spread), authenticated bus"]
    assert figure == (
        "75.0 (63.5-83.0) steps/s, same trajectory hash as in process, 0 lagging ticks; first step 3.4 (3.1-4.0) s "
        "after the call"
    )
    assert ratios == "0.68 x the null firmware, 0.60 x bare Zenoh, at 100 processes"
    assert table["ceiling: the null firmware, 100 agent processes"] == [
        "110.0 (92.1-129.5) steps/s",
        "0.88 x bare Zenoh",
    ]
    assert table["ceiling: a bare Zenoh barrier of 100 Python processes"][0] == "125.0 (115.1-136.2) steps/s"


def test_a_wide_run_that_failed_is_in_the_table_and_a_variant_with_no_run_has_no_row() -> None:
    wide = dict(RESULT["lockstep_wide"])
    wide["steps_per_s"] = {name: value for name, value in wide["steps_per_s"].items() if name != "firmware"}
    wide["failed"] = [
        {"round": 1, "run": "firmware", "why": "the run stopped at step 9 of 600: bus lost; what was recorded is in x"},
        {"round": 2, "run": "firmware", "why": "the world stalled"},
    ]
    table = rows(bench_report.bench_section(RESULT | {"lockstep_wide": wide}, "swarmfw bench"))
    assert not any(name.startswith("c over Zenoh, 100") for name in table)
    assert table["lockstep, 100 agent processes: runs that failed"] == [
        "firmware (round 1), firmware (round 2)",
        "first: the run stopped at step 9 of 600: bus lost",
    ]
    assert table["ceiling: the null firmware, 100 agent processes"][0] == "110.0 (92.1-129.5) steps/s"


def test_a_run_that_skipped_parts_has_only_the_rows_it_measured() -> None:
    skipped = {
        key: value for key, value in RESULT.items() if key not in ("realtime", "scale", "memory", "lockstep_wide")
    }
    table = rows(bench_report.bench_section(skipped, "swarmfw bench --skip-realtime --skip-scale --skip-wide"))
    assert not any(name.startswith(("real time", "in process,", "memory", "c over Zenoh, 100")) for name in table)
    assert "c-9 in process" in table


def readme(tmp_path: Path) -> Path:
    path = tmp_path / "README.md"
    path.write_text(
        f"# title\n\n{bench_report.BEGIN_MARKER}\nold\n{bench_report.END_MARKER}\n\ntail\n", encoding="utf-8"
    )
    return path


def test_from_a_bench_json_the_table_goes_between_the_markers_and_nothing_runs(
    tmp_path: Path, no_benchmarks: None
) -> None:
    source = tmp_path / "bench.json"
    source.write_text(json.dumps(RESULT), encoding="utf-8")
    path = readme(tmp_path)
    assert cli.main(["bench", "--from", str(source), "--readme", str(path)]) == 0
    text = path.read_text(encoding="utf-8")
    assert text.startswith("# title\n\n") and text.endswith(f"{bench_report.END_MARKER}\n\ntail\n")
    assert "old" not in text and text.count(bench_report.BEGIN_MARKER) == 1
    assert "| c-9 in process | 4,000.0 (3,900.0-4,100.0) steps/s |" in text
    assert "swarmfw bench --readme README.md" in text  # the command that measured it, not the one that copied it


@pytest.mark.parametrize(
    ("argv", "said"),
    [
        (["--from", "{json}"], "--from writes --readme's table from a bench.json: give --readme too"),
        (["--from", "{bad}", "--readme", "{readme}"], "not JSON"),
        (["--from", "{json}", "--readme", "{nomarkers}"], "expected the line <!-- begin: written by swarmfw bench"),
        (["--readme", "{nomarkers}", "--quick"], "expected the line <!-- begin: written by swarmfw bench"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(
    argv: list[str], said: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], no_benchmarks: None
) -> None:
    files = {
        "json": tmp_path / "bench.json",
        "bad": tmp_path / "bad.json",
        "readme": readme(tmp_path),
        "nomarkers": tmp_path / "plain.md",
    }
    files["json"].write_text(json.dumps(RESULT), encoding="utf-8")
    files["bad"].write_text("{not json", encoding="utf-8")
    files["nomarkers"].write_text("# no markers\n", encoding="utf-8")
    before = {name: path.read_text(encoding="utf-8") for name, path in files.items()}
    out = tmp_path / "bench-out"
    filled = [arg.format(**{name: str(path) for name, path in files.items()}) for arg in argv]
    assert cli.main(["bench", "--out", str(out), *filled]) == 2
    captured = capsys.readouterr()
    assert said in captured.err and len(captured.err.strip().splitlines()) == 1
    assert {name: path.read_text(encoding="utf-8") for name, path in files.items()} == before
    assert not out.exists()
