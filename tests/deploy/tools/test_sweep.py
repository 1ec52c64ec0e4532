"""``swarmfw sweep`` on a tiny sweep: the CSV rows, resumption, the table, the box plots, the README section, and
bad sweep files as one line with exit status 2."""

from __future__ import annotations

import csv
import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import cast

import pytest

from deploy import cli
from deploy.config.sweep_file import load_sweep, plan
from deploy.experiment.run_files import SCENARIO_FILE, SUMMARY_FILE
from deploy.experiment.summary import RunSummary, read_summary
from deploy.tools.sweep import finished
from deploy.tools.sweep_report import BEGIN_MARKER, COLUMNS, END_MARKER, Group, cell, markdown_table, table_columns

REPO = Path(__file__).resolve().parents[3]
SVG = "{http://www.w3.org/2000/svg}"

TINY = f"""
seeds = [1, 2]
steps = 150

[grid]
"firmware.exchange_margin_soc" = [0.04, 0.08]

[[scenario]]
name = "d-3"
pattern = "d"
robots = 3

[[scenario]]
name = "b-2"
file = "{REPO / "deploy" / "config" / "scenarios" / "b7.toml"}"
robots = 2
[scenario.world]
battery_curve = true
"""

README = f"""# A project

Some text before.

{BEGIN_MARKER}
old results, typed by hand
{END_MARKER}

Some text after.
"""


def sweep(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = cli.main(["sweep", "--no-progress", *argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(encoding="utf-8", newline="") as file:
        return list(csv.DictReader(file))


def test_a_tiny_sweep_writes_every_run_resumes_and_rewrites_the_readme(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file = tmp_path / "tiny.toml"
    file.write_text(TINY, encoding="utf-8")
    readme = tmp_path / "README.md"
    readme.write_text(README, encoding="utf-8")
    out = tmp_path / "out"
    argv = [str(file), "--out", str(out), "--jobs", "2", "--readme", str(readme), "--figures", str(tmp_path / "fig")]
    code, stdout, err = sweep(argv, capsys)
    assert code == 0, err
    assert "8 runs, 0 finished before, 8 to run" in stdout

    rows = read_csv(out / "runs.csv")
    assert [(r["scenario"], r["firmware.exchange_margin_soc"], r["seed"]) for r in rows] == [
        (name, margin, seed) for name in ("d-3", "b-2") for margin in ("0.04", "0.08") for seed in ("1", "2")
    ]
    assert {r["steps"] for r in rows} == {"150"} and {r["robots"] for r in rows} == {"3", "2"}
    assert all(r["transport"] == "inproc" and r["after_formation.joined.median"] != "" for r in rows)
    d3 = read_summary(out / "d-3" / "exchange_margin_soc=0.04" / "s2" / SUMMARY_FILE)
    assert d3["seed"] == 2 and d3["pattern"] == "d"
    b2 = (out / "b-2" / "exchange_margin_soc=0.08" / "s1" / SCENARIO_FILE).read_text(encoding="utf-8")
    assert "battery_curve = true" in b2 and "exchange_margin_soc = 0.08" in b2  # the file, the entry, the grid
    summaries = sorted(out.glob("*/*/*/summary.json"))
    assert len(summaries) == 8 and not list(out.glob("*/*/*/trace.csv"))  # summaries only, by default
    first = {path: path.stat().st_mtime_ns for path in summaries}
    table = (out / "results.md").read_text(encoding="utf-8")
    csv_text = (out / "runs.csv").read_text(encoding="utf-8")

    # resumed: nothing runs again and the results are the same
    code, stdout, err = sweep(argv, capsys)
    assert code == 0, err
    assert "8 runs, 8 finished before, 0 to run" in stdout
    assert {path: path.stat().st_mtime_ns for path in summaries} == first
    assert (out / "runs.csv").read_text(encoding="utf-8") == csv_text
    assert (out / "results.md").read_text(encoding="utf-8") == table

    # the table: a row per scenario and grid point, the seeds, medians with the worst seed in brackets
    lines = [line for line in table.splitlines() if line.startswith("|")]
    assert lines[0].startswith("| scenario | exchange_margin_soc | seeds | formed at step |")
    assert len(lines) == 2 + 4
    assert [line.split(" | ")[:3] for line in lines[2:]] == [
        ["| d-3", "0.04", "2"],
        ["| d-3", "0.08", "2"],
        ["| b-2", "0.04", "2"],
        ["| b-2", "0.08", "2"],
    ]
    assert lines[2].count("|") == 3 + len(COLUMNS) + 1
    assert "\nswarmfw sweep " in table and "seeds 1-2, 150 steps" in table

    # the box plots: well-formed SVG, one box per scenario and grid point
    for stem in ("min_soc", "joined", "labels_covered", "all_labels_occupied"):
        root = ET.parse(out / f"{stem}.svg").getroot()
        assert root.tag == f"{SVG}svg"
        assert len(root.findall(f"{SVG}rect")) == 1 + 4  # the background and the boxes
        assert (tmp_path / "fig" / f"{stem}.svg").read_bytes() == (out / f"{stem}.svg").read_bytes()

    # the README: only the text between the markers changed; the plots linked from beside it
    text = readme.read_text(encoding="utf-8")
    assert "old results" not in text
    head, rest = text.split(BEGIN_MARKER)
    section, tail = rest.split(END_MARKER)
    assert head == README.split(BEGIN_MARKER)[0] and tail == README.split(END_MARKER)[1]
    assert lines[2] in section and "![min_soc](fig/min_soc.svg)" in section
    assert f"\nswarmfw sweep {file} --readme {readme} --figures {tmp_path / 'fig'}\n" in section  # no --out, --jobs


def test_a_run_is_finished_only_with_its_summary_for_the_same_scenario(tmp_path: Path) -> None:
    file = tmp_path / "one.toml"
    file.write_text(f'seeds = [3]\nsteps = 20\nout = "{tmp_path / "out"}"\n[[scenario]]\nname = "c-2"\nrobots = 2\n')
    (run,) = plan(load_sweep(file))
    assert run.run_dir == tmp_path / "out" / "c-2" / "default" / "s3"
    assert cli.main(["sweep", "--no-progress", "--jobs", "1", str(file)]) == 0
    assert finished(run)
    (run.run_dir / SCENARIO_FILE).write_text("[run]\nsteps = 10\n", encoding="utf-8")  # another scenario's
    assert not finished(run)
    (run.run_dir / "summary.json").unlink()
    assert not finished(run)


def test_a_run_that_crashes_is_reported_and_the_others_finish(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from deploy.processes import run as run_module

    class CrashOnSeed2(run_module.InProcessRun):
        def run_to(self, step: int) -> None:
            if self.scenario.seed == 2:
                raise RuntimeError("a bug")
            super().run_to(step)

    monkeypatch.setattr(run_module, "InProcessRun", CrashOnSeed2)  # the workers are forked: they see it too
    file = tmp_path / "two.toml"
    file.write_text('seeds = [1, 2]\nsteps = 20\n[[scenario]]\nname = "c-2"\nrobots = 2\n', encoding="utf-8")
    code, stdout, err = sweep([str(file), "--out", str(tmp_path / "out"), "--jobs", "2"], capsys)
    assert code == 1
    assert err.count("\n") == 1 and "s2 failed: RuntimeError: a bug" in err
    assert "Traceback" in (tmp_path / "out" / "c-2" / "default" / "s2" / "error.txt").read_text(encoding="utf-8")
    assert len(read_csv(tmp_path / "out" / "runs.csv")) == 1
    assert "not finished: c-2 default seed 2" in stdout


def test_a_worker_that_dies_is_reported_and_never_waited_for(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from deploy.processes import run as run_module

    class DieOnSeed2(run_module.InProcessRun):
        def run_to(self, step: int) -> None:
            if self.scenario.seed == 2:
                os._exit(9)  # as if killed: no exception, no result, the worker is gone
            super().run_to(step)

    monkeypatch.setattr(run_module, "InProcessRun", DieOnSeed2)
    file = tmp_path / "two.toml"
    file.write_text('seeds = [1, 2]\nsteps = 20\n[[scenario]]\nname = "c-2"\nrobots = 2\n', encoding="utf-8")
    code, stdout, err = sweep([str(file), "--out", str(tmp_path / "out"), "--jobs", "1"], capsys)
    assert code == 1
    assert "s2 failed: a worker process died" in err
    assert "not finished: c-2 default seed 2" in stdout
    assert (tmp_path / "out" / "c-2" / "default" / "s1" / "summary.json").is_file()  # ran before the worker died


@pytest.mark.parametrize(
    ("sweep_text", "message"),
    [
        ('seeds = [1]\nsed = 3\n[[scenario]]\nname = "x"\n', "unknown key 'sed'"),
        ('[[scenario]]\nname = "x"\n', "seeds is missing"),
        ('seeds = "1-"\n[[scenario]]\nname = "x"\n', "expected seeds like"),
        ("seeds = [1, 1]\n[[scenario]]\nname = 'x'\n", "a seed appears twice"),
        ("seeds = [1]\n", "at least one [[scenario]]"),
        ('seeds = [1]\n[[scenario]]\nname = "x y"\n', "expected a short name"),
        ('seeds = [1]\n[[scenario]]\nname = "x"\n[[scenario]]\nname = "x"\n', "two [[scenario]] tables"),
        ('seeds = [1]\n[[scenario]]\nname = "x"\nfile = "nowhere.toml"\n', "cannot read"),
        ('seeds = [1]\n[[scenario]]\nname = "x"\nsteps = 4\n', "unknown key 'steps'"),
        ('seeds = [1]\n[grid]\n"agent.x" = [1]\n[[scenario]]\nname = "x"\n', "a grid key is firmware.NAME"),
        ('seeds = [1]\n[grid]\n"firmware.reply_timeout" = 3\n[[scenario]]\nname = "x"\n', "non-empty array"),
        ('seeds = [1]\n[grid]\n"firmware.nope" = [1]\n[[scenario]]\nname = "x"\n', "unknown key 'nope'"),
        ('seeds = [1]\n[grid]\n"world.capacity_mah" = ["big"]\n[[scenario]]\nname = "x"\n', "expected a number"),
        ('seeds = [1]\n[[scenario]]\nname = "x"\n[scenario.firmware]\nupper_threshold_soc = 2.0\n', "upper <= 1"),
        ("seeds = [1\n", "not valid TOML"),
    ],
)
def test_a_bad_sweep_file_is_one_line_and_runs_nothing(
    sweep_text: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file = tmp_path / "bad.toml"
    file.write_text(sweep_text, encoding="utf-8")
    code, _, err = sweep([str(file), "--out", str(tmp_path / "out")], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and message in err, err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--only", "nope"], "no such scenario entry"),
        (["--seeds", "x"], "expected seeds like"),
        (["--grid", "firmware.reply_timeout"], "expected KEY=VALUE"),
        (["--grid", "firmware.reply_timeout=[1,"], "not a TOML value"),
        (["--jobs", "0"], "at least 1"),
        (["--readme", "NO_MARKERS.md"], "expected the line"),
        (["--figures", "fig"], "give --readme too"),
    ],
)
def test_bad_options_are_one_line_and_run_nothing(
    extra: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file = tmp_path / "good.toml"
    file.write_text('seeds = [1]\nsteps = 5\n[[scenario]]\nname = "x"\nrobots = 2\n', encoding="utf-8")
    (tmp_path / "NO_MARKERS.md").write_text("# nothing to replace\n", encoding="utf-8")
    extra = [str(tmp_path / word) if word.endswith(".md") else word for word in extra]
    code, _, err = sweep([str(file), "--out", str(tmp_path / "out"), *extra], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and message in err, err
    assert not (tmp_path / "out").exists()


def test_a_cell_is_the_median_and_the_worst_seed() -> None:
    min_soc = next(column for column in COLUMNS if column.header == "min SoC")
    formed = next(column for column in COLUMNS if column.header == "formed at step")
    assert cell(min_soc, [0.61, 0.58, 0.6]) == "0.600 (0.580)"  # higher is better: the worst is the lowest
    assert cell(formed, [300, 500, 420]) == "420 (500)"  # lower is better: the worst is the highest
    assert cell(formed, [300, None, 420]) == "360 (never in 1)"
    assert cell(formed, [None, None]) == "never"


def test_the_readme_results_are_the_results_sweep() -> None:
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    assert readme.count(BEGIN_MARKER) == readme.count(END_MARKER) == 1
    section = readme.split(BEGIN_MARKER)[1].split(END_MARKER)[0]
    assert "\nswarmfw sweep deploy/config/sweeps/results.toml --readme README.md --figures docs/results\n" in section
    names = [entry.name for entry in load_sweep(REPO / "deploy" / "config" / "sweeps" / "results.toml").entries]
    rows = [line for line in section.splitlines() if line.startswith("| ")][1:]  # the header first
    assert list(dict.fromkeys(row.split(" | ")[0].removeprefix("| ") for row in rows)) == names


def _tree(station: int, covered: float, min_soc: float, depleted: int) -> dict[str, object]:
    spread = {"mean": covered, "p10": covered, "median": covered, "p90": covered}
    window = {"from_step": 2000, "steps": 100, "at_position": spread, "labels_covered": spread}
    window |= {"all_labels_occupied": covered / 2, "robots_serving": spread, "exchanges_per_1000_steps": 1.0}
    return {"station": station, "min_soc": min_soc, "depleted": depleted, "window": window}


def _forest_summary(trees: list[dict[str, object]]) -> RunSummary:
    spread = {"mean": 0.9, "p10": 0.9, "median": 0.9, "p90": 0.9}
    window = {"robots_at_position": spread, "labels_covered": spread, "joined": spread, "all_labels_occupied": 0.5}
    summary = {"formed_step": 900, "depleted": 1, "min_soc": 0.5, "exchanges_per_1000_steps": 2.0, "trees": trees}
    return cast(RunSummary, summary | {"after_step_2000": window, "after_formation": window})


def test_a_forest_sweep_shows_the_worst_tree_of_every_run() -> None:
    forest = Group(
        "forest-25",
        (),
        (
            _forest_summary([_tree(0, 0.95, 0.70, 0), _tree(1, 0.80, 0.55, 1)]),  # worst tree: 0.80, 0.55, 1
            _forest_summary([_tree(0, 0.90, 0.65, 0), _tree(1, 0.99, 0.75, 0)]),  # worst tree: 0.90, 0.65, 0
            _forest_summary([_tree(0, 0.70, 0.60, 2), _tree(1, 0.99, 0.75, 0)]),  # worst tree: 0.70, 0.60, 2
        ),
    )
    one_tree = Group("c-9", (), (_forest_summary([_tree(0, 0.9, 0.6, 0)]),))
    assert table_columns([one_tree]) == COLUMNS  # one station: the table as it was
    table = markdown_table([forest, one_tree])
    header, _, row, single = table.splitlines()
    cells = dict(zip(header.strip("| ").split(" | "), row.strip("| ").split(" | "), strict=True))
    assert cells["worst tree: labels covered"] == "0.80 (0.70)"
    assert cells["worst tree: all occupied"] == "0.40 (0.35)"
    assert cells["worst tree: min SoC"] == "0.600 (0.550)"
    assert cells["worst tree: depleted"] == "1 (2)"
    assert cells["labels covered"] == "0.90 (0.90)"  # the forest's own columns stay
    assert single.count("|") == header.count("|")


def test_a_sweep_of_a_plugin_firmware_passes_its_params_and_says_n_a_for_the_pattern(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file = tmp_path / "gradient.toml"
    file.write_text(
        'seeds = [1]\nsteps = 30\n[grid]\n"firmware.max_hops" = [1, 12]\n'
        f'[[scenario]]\nname = "gradient"\nfile = "{REPO / "examples" / "gradient" / "gradient.toml"}"\nrobots = 10\n',
        encoding="utf-8",
    )
    out = tmp_path / "out"
    code, _, err = sweep([str(file), "--out", str(out), "--jobs", "1"], capsys)
    assert code == 0, err
    rows = read_csv(out / "runs.csv")
    assert [(r["firmware.max_hops"], r["firmware"], r["pattern_firmware"]) for r in rows] == [
        ("1", "gradient:make", "false"),
        ("12", "gradient:make", "false"),
    ]
    for hops in (1, 12):
        assert f"max_hops = {hops}\n" in (out / "gradient" / f"max_hops={hops}" / "s1" / SCENARIO_FILE).read_text()
    assert all(float(row["swarm.frames_sent"]) > 0 for row in rows)  # the measures of any firmware are there
    lines = [line for line in (out / "results.md").read_text(encoding="utf-8").splitlines() if line.startswith("| gr")]
    assert len(lines) == 2
    for line in lines:
        cells = line.strip("| ").split(" | ")
        by_header = dict(zip(["scenario", "max_hops", "seeds", *(c.header for c in COLUMNS)], cells, strict=True))
        assert by_header["formed at step"] == by_header["Joined"] == by_header["exchanges / 1000 steps"] == "n/a"
        assert by_header["depleted"] == "0 (0)" and by_header["min SoC"].startswith("0.99")
    prose = " ".join((out / "results.md").read_text(encoding="utf-8").split())  # (wrapped at 110 columns)
    assert "n/a where every run of the row runs a plug-in firmware" in prose
