"""Faults on a schedule, in process, through the Swarm test API: what each fault does to a robot and the summary."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from agent.fsm import State
from base.errors import SwarmfwError
from base.hal import Controller, TickInputs, TickOutputs
from deploy import cli
from deploy.testing import Swarm, TraceRow

SwarmMaker = Callable[..., Swarm]
TINY = "label,pred,dist_cm,bearing_deg\n0,-1,-1,-1\n1,0,0,0\n2,1,60,0\n3,1,60,180\n"


@pytest.fixture
def tiny(tmp_path: Path) -> str:
    path = tmp_path / "tiny3.tree.csv"
    path.write_text(TINY, encoding="utf-8")
    return str(path)


def rows_of(rows: list[TraceRow], robot: int) -> dict[int, TraceRow]:
    return {row.step: row for row in rows if row.robot == robot}


def test_a_killed_robot_stops_falls_silent_and_is_not_depleted(swarm: SwarmMaker) -> None:
    s = swarm("c", robots=9, steps=700, seed=5, faults=["kill=3@400"])
    summary = s.finish()
    robot = rows_of(s.trace(), 3)
    assert robot[399].alive and robot[399].state >= 0
    assert all(not robot[k].alive and robot[k].state == -1 for k in range(400, 700))  # never shown as Joined
    assert len({(robot[k].x_cm, robot[k].y_cm) for k in range(400, 410)}) == 1  # it stopped where it was
    assert summary["depleted"] == 0
    assert summary["faults"]["robots"]["killed"] == {"3": [400]}
    assert any(e["kind"] == "fault" and e["robot"] == "3" and e["step"] == "400" for e in s.events())


def test_a_restarted_robot_boots_free_and_counts_as_back(swarm: SwarmMaker) -> None:
    s = swarm("c", robots=9, steps=1500, seed=5, faults=["kill=3@400", "restart=3@600"])
    s.run_to(601)
    world = s.run.exp.world
    assert world.alive(3) and world.telemetry(3).state == int(State.FREE)  # it remembers nothing
    summary = s.finish()
    assert summary["faults"]["robots"]["restarted"] == {"3": [600]}
    robot = rows_of(s.trace(), 3)
    assert not robot[599].alive and robot[600].alive


class Counting:
    """Wraps a controller and counts its ticks."""

    def __init__(self, inner: Controller) -> None:
        self.inner = inner
        self.ticks = 0

    def tick(self, inputs: TickInputs) -> TickOutputs:
        self.ticks += 1
        return self.inner.tick(inputs)


def test_a_paused_robot_holds_still_and_resumes(swarm: SwarmMaker) -> None:
    s = swarm("c", robots=9, steps=1200, seed=5, faults=["pause=2@900-1000"])
    s.run_to(890)
    counting = s.run.agents.controllers[2] = Counting(s.run.agents.controllers[2])
    s.run_to(1000)
    assert counting.ticks == 10  # frozen from step 900 on
    s.run_to(1010)
    assert counting.ticks == 20  # resumed at 1000
    s.run_to(1200)
    robot = rows_of(s.trace(), 2)
    held = {(robot[k].x_cm, robot[k].y_cm, robot[k].state, robot[k].label) for k in range(900, 1000)}
    assert len(held) == 1  # frozen: no motion, no new report
    assert robot[950].alive
    assert s.summary["faults"]["robots"]["paused"] == {"2": [900]}
    assert s.summary["faults"]["robots"]["resumed"] == {"2": [1000]}


def test_dead_empties_the_battery_and_is_not_depleted(swarm: SwarmMaker) -> None:
    s = swarm("c", robots=9, steps=600, seed=5, faults=["dead=4@300"])
    summary = s.finish()
    robot = rows_of(s.trace(), 4)
    assert robot[300].soc == 0.0 and not robot[300].alive and robot[300].state == -1
    assert summary["depleted"] == 0
    assert summary["faults"]["robots"]["dead"] == {"4": [300]}


def test_a_partition_drops_the_frames_that_cross_it_and_heals(swarm: SwarmMaker) -> None:
    s = swarm("c", robots=9, steps=800, seed=5, faults=["partition=300-500:1+2+3+4"])
    summary = s.finish()
    assert summary["faults"]["frames"]["partitioned"] > 0
    assert summary["radio"]["partitioned"] == summary["faults"]["frames"]["partitioned"]


def test_faults_injected_between_steps_and_declared_up_front_give_one_trajectory(swarm: SwarmMaker, tiny: str) -> None:
    up_front = swarm(tiny, robots=3, steps=400, seed=2, faults=["kill=2@150,loss=0.3@200-300"]).finish()
    stepped = swarm(tiny, robots=3, steps=400, seed=2)
    stepped.run_to(100)
    stepped.inject("kill=2@150", "loss=0.3@200-300")
    assert stepped.finish()["trajectory_sha256"] == up_front["trajectory_sha256"]
    plain = swarm(tiny, robots=3, steps=400, seed=2).finish()
    assert plain["trajectory_sha256"] != up_front["trajectory_sha256"]


def test_a_fault_injected_at_the_step_the_swarm_is_at_applies_before_that_step(swarm: SwarmMaker, tiny: str) -> None:
    # run_to(100) runs the boundary before step 100 on its way out; a fault for step 100 added then still applies
    faults = ["kill=2@100", "partition=100-250:1+3"]
    up_front = swarm(tiny, robots=3, steps=300, seed=2, faults=faults).finish()
    stepped = swarm(tiny, robots=3, steps=300, seed=2)
    stepped.run_to(100)
    stepped.inject(*faults)
    stepped.run_to(101)
    assert 2 not in stepped.run.agents.controllers  # killed before step 100 ran
    summary = stepped.finish()
    assert summary["faults"]["applied"] == up_front["faults"]["applied"]
    assert [e["step"] for e in summary["faults"]["applied"]] == [100, 100, 250]
    assert summary["trajectory_sha256"] == up_front["trajectory_sha256"]


def test_a_fault_in_the_past_is_refused(swarm: SwarmMaker, tiny: str) -> None:
    s = swarm(tiny, robots=3, steps=400)
    s.run_to(200)
    with pytest.raises(SwarmfwError, match="already run"):
        s.inject("kill=2@150")


def test_the_same_faulted_run_twice_is_the_same_run(swarm: SwarmMaker, tiny: str) -> None:
    spec = ["burst=0.3:5", "pause=1@50-120", "dead=3@200"]
    first = swarm(tiny, robots=3, steps=300, seed=4, faults=spec).finish()
    again = swarm(tiny, robots=3, steps=300, seed=4, faults=spec).finish()
    assert first["trajectory_sha256"] == again["trajectory_sha256"]
    assert first["faults"]["frames"]["burst_lost"] > 0


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("explode=3@10", "explode"),
        ("kill=12@10", "12"),
        ("pause=2@50-40", "pause=2@50-40"),
        ("loss=1.5", "loss=1.5"),
        ("partition=10-20:1+99", "99"),
    ],
)
def test_a_bad_fault_spec_is_one_line_and_exit_2(
    spec: str, message: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code = cli.main(["run", "--robots", "3", "--steps", "50", "--faults", spec, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and message in err
    assert not (tmp_path / "o").exists()  # nothing started, nothing written
