"""``swarmfw replay``: a finished run drawn from its files is the run its trace recorded, and draws what the live
view drew (states, labels, fault marks, metrics, events)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from deploy import cli
from deploy.views.viz import OFF_CLASS, PAUSED_CLASS
from tests.helpers.recordings import latest_at, read_rrd, read_trace

STEPS = 300
FAULTS = ["pause=3@100-200", "kill=2@150", "partition=220-260:1+3"]


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    """(the run's directory, its live recording, its replay)."""
    tmp = tmp_path_factory.mktemp("replay")
    out, live, replayed = tmp / "out", tmp / "live.rrd", tmp / "replay.rrd"
    argv = ["run", "--pattern", "d", "--robots", "3", "--steps", str(STEPS), "--seed", "2", "--no-progress"]
    argv += ["--out", str(out), "--rerun", f"save:{live}", *(arg for fault in FAULTS for arg in ("--faults", fault))]
    assert cli.main(argv) == 0
    assert cli.main(["replay", str(out), "--rerun", f"save:{replayed}"]) == 0
    return out, live, replayed


def test_a_replay_has_the_traces_positions_at_every_step(recordings: tuple[Path, Path, Path]) -> None:
    out, _, replayed = recordings
    robots = read_rrd(replayed)[1]["/swarm/robots"]
    trace = read_trace(out / "trace.csv")
    assert robots["step"] == list(range(STEPS))
    for step in range(STEPS):
        for index, robot_id in enumerate((1, 2, 3)):
            _, x_cm, y_cm, *_ = trace[robot_id][step]
            assert robots["Points2D:positions"][step][index] == pytest.approx([x_cm, y_cm], abs=1e-4)


def test_a_replay_draws_what_the_live_view_drew(recordings: tuple[Path, Path, Path]) -> None:
    _, live, replayed = recordings
    (live_static, live_rows), (static, rows) = read_rrd(live), read_rrd(replayed)
    assert static["/swarm/targets"] == live_static["/swarm/targets"]
    for path in ("/swarm/robots", "/events"):
        for column in ("step", "Points2D:class_ids", "Points2D:labels", "TextLog:text", "TextLog:level"):
            assert rows[path].get(column) == live_rows[path].get(column), (path, column)
    for path in ("/swarm/dead", "/swarm/partitions", "/swarm/exchanges"):  # sent while there are some
        counts = [len(s) for s in latest_at(rows[path], "LineStrips2D:strips", range(STEPS))]
        assert counts == [len(s) for s in latest_at(live_rows[path], "LineStrips2D:strips", range(STEPS))], path
    for path in ("/metrics", "/soc"):
        assert rows[path]["step"] == list(range(STEPS))
        values, live_values = ([v for cell in r[path]["Scalars:scalars"] for v in cell] for r in (rows, live_rows))
        assert values == pytest.approx(live_values, abs=1e-4)
    assert static["/soc"]["SeriesLines:names"] == [["R1", "R2", "R3"]]

    classes = rows["/swarm/robots"]["Points2D:class_ids"]
    assert [cls[2] for cls in classes[100:150]] == [PAUSED_CLASS] * 50  # R3 paused, drawn so
    assert {cls[1] for cls in classes[150:]} == {OFF_CLASS}  # R2 killed: off for good, with a cross on it
    crosses = [len(strips) for strips in latest_at(rows["/swarm/dead"], "LineStrips2D:strips", range(STEPS))]
    assert crosses == [0] * 150 + [2] * 150
    rings = [len(strips) for strips in latest_at(rows["/swarm/partitions"], "LineStrips2D:strips", range(STEPS))]
    assert rings == [0] * 220 + [2] * 40 + [0] * 40  # robots 1 and 3 ringed while they are cut off
    texts = {cell[0].split(maxsplit=1)[1] for cell in rows["/events"]["TextLog:text"]}
    assert {"radio partition=220-260:1+3 starts", "R2 killed: its firmware process is gone", "R3 resumed"} <= texts


def test_replaying_a_directory_that_is_no_run_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["replay", str(tmp_path), "--rerun", f"save:{tmp_path / 'x.rrd'}"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("swarmfw replay: error:") and err.count("\n") == 1
    assert not (tmp_path / "x.rrd").exists()


def test_a_run_from_before_scene_json_is_drawn_from_its_summary(
    recordings: tuple[Path, Path, Path], tmp_path: Path
) -> None:
    out, _, replayed = recordings
    old = tmp_path / "old"
    shutil.copytree(out, old)
    (old / "scene.json").unlink()
    again = tmp_path / "again.rrd"
    assert cli.main(["replay", str(old), "--rerun", f"save:{again}"]) == 0
    (static, rows), (first_static, first_rows) = read_rrd(again), read_rrd(replayed)
    assert static["/swarm/targets"] == first_static["/swarm/targets"]
    assert rows["/swarm/robots"] == first_rows["/swarm/robots"]
