"""Rerun in Zenoh mode: ``swarmfw run --transport zenoh --rerun save:X.rrd`` has the world process record the run."""

from __future__ import annotations

from pathlib import Path

import pytest

from agent.fsm import NO_LABEL, STATE_NAMES, State
from deploy.processes import run
from tests.helpers.recordings import read_rrd, read_trace

pytestmark = pytest.mark.system


def test_a_zenoh_lockstep_run_saved_to_rerun_matches_its_trace(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rrd, out, steps, every = tmp_path / "run.rrd", tmp_path / "out", 40, 3
    argv = ["--transport", "zenoh", "--robots", "3", "--steps", str(steps), "--out", str(out), "--no-progress"]
    assert run.main([*argv, "--rerun", f"save:{rrd}", "--rerun-every", str(every)]) == 0
    assert f"  {rrd} (open it with: rerun {rrd})" in capsys.readouterr().out
    static, temporal = read_rrd(rrd)
    trace = read_trace(out / "trace.csv")
    assert static["/swarm/station"]["Points2D:positions"] == [[[0.0, 0.0]]]
    robots = temporal["/swarm/robots"]
    drawn = list(range(0, steps, every))
    assert robots["step"] == drawn
    for k, step in enumerate(drawn):
        assert len(robots["Points2D:positions"][k]) == 3
        for index, robot_id in enumerate((1, 2, 3)):
            row_step, x_cm, y_cm, _heading_rad, state, label, soc = trace[robot_id][step]
            assert row_step == step
            assert robots["Points2D:positions"][k][index] == pytest.approx([x_cm, y_cm], abs=0.06)
            assert robots["Points2D:class_ids"][k][index] == state
            held = "" if label == NO_LABEL else f" L{label}"
            assert robots["Points2D:labels"][k][index] == f"R{robot_id} {STATE_NAMES[State(state)]}{held} {soc:.0%}"
    assert any(x_cm != trace[1][0][1] for _, x_cm, *_ in trace[1])  # robot 1 moved: the positions say something
