"""A swarm that heals: the must-hold fault schedules of ``swarmfw reliability`` as scenario tests (in process).

Pattern c, 9 robots, 8000 steps, seed 5, through the ``swarm`` fixture; each run takes about 10 s (``slow``). The
firmware's healing rules are :mod:`agent.healing`; what each schedule does is :mod:`deploy.config.faults`.

Which robot holds which label at step 2500 of seed 5 (the roles the schedules pick): robot 7 is on the charging
station (label 1), robot 4 holds label 7 in the middle of the branch 1-3-5-7-9 with robot 9 behind it at label 9,
robots 3 and 6 hold labels 4 and 8 of the other branch. Killing robot 3 leaves the hole at label 8 in the end,
400 cm from label 9: out of earshot, closed only by a relayed vacancy notice (:mod:`agent.healing`).
"""

from __future__ import annotations

from collections.abc import Callable

import pytest

from deploy.testing import Swarm

SwarmMaker = Callable[..., Swarm]
SEED, STEPS = 5, 8000


def finished(swarm: SwarmMaker, *faults: str) -> Swarm:
    s = swarm("c", robots=9, steps=STEPS, seed=SEED, faults=list(faults))
    s.finish()
    return s


def rejoined_within(s: Swarm, robot: int, since: int, within: int) -> bool:
    steps = s.summary["faults"]["robots"]["rejoined"].get(str(robot), [])
    return any(since <= step <= since + within for step in steps)


@pytest.mark.slow
def test_frames_lost_at_random_the_pattern_forms_and_nobody_runs_empty(swarm: SwarmMaker) -> None:
    summary = finished(swarm, "loss=0.2").summary
    assert summary["formed_step"] is not None
    assert summary["depleted"] == 0


@pytest.mark.slow
def test_frames_lost_in_bursts_nobody_runs_empty(swarm: SwarmMaker) -> None:
    summary = finished(swarm, "burst=0.2:10").summary
    assert summary["depleted"] == 0
    min_soc = summary["min_soc"]
    assert min_soc is not None and min_soc >= 0.1  # 0.0035 before healing: duplicates left robots stranded


@pytest.mark.slow
def test_a_killed_robot_is_healed_around(swarm: SwarmMaker) -> None:
    s = finished(swarm, "kill=4@2500")  # robot 4 holds label 7; robot 9 behind it, at label 9, moves up
    assert s.summary["depleted"] == 0
    assert s.summary["healed_step"] is not None and s.summary["healed_step"] <= 3500
    assert s.joined_share(4000) >= 0.6


@pytest.mark.slow
def test_a_hole_out_of_earshot_of_every_higher_leaf_is_healed_by_a_vacancy_notice(swarm: SwarmMaker) -> None:
    s = finished(swarm, "kill=3@2500")  # robot 3 holds label 4; the hole travels down to label 8
    assert s.summary["depleted"] == 0
    assert s.summary["healed_step"] is not None and s.summary["healed_step"] <= 3500
    assert s.joined_share(4000) >= 0.6


@pytest.mark.slow
def test_killed_robots_restarted_join_again(swarm: SwarmMaker) -> None:
    s = finished(swarm, "kill=4@2500,kill=6@2500,restart=4@3000,restart=6@3000")
    assert s.summary["depleted"] == 0
    assert rejoined_within(s, 4, 3000, 500) and rejoined_within(s, 6, 3000, 500)


@pytest.mark.slow
def test_a_paused_robot_joins_again_after_it_resumes(swarm: SwarmMaker) -> None:
    s = finished(swarm, "pause=5@2000-2300")  # robot 5 is on the station: label 1 is filled, then duplicated
    assert s.summary["depleted"] == 0
    assert rejoined_within(s, 5, 2300, 500)


@pytest.mark.slow
def test_a_robot_emptied_in_the_pattern_is_healed_around(swarm: SwarmMaker) -> None:
    s = finished(swarm, "dead=4@2500")  # robot 4 holds label 7, in the middle of the branch 1-3-5-7-9
    assert s.summary["depleted"] == 0
    assert s.summary["healed_step"] is not None and s.summary["healed_step"] <= 3500


@pytest.mark.slow
def test_a_robot_emptied_on_the_station_is_pushed_off_and_healed_around(swarm: SwarmMaker) -> None:
    s = finished(swarm, "dead=7@2500")  # robot 7 stands on the charging station
    assert s.summary["depleted"] == 0  # its body is pushed off the charger's pad by the robot taking label 1
    assert s.summary["healed_step"] is not None and s.summary["healed_step"] <= 3500


@pytest.mark.slow
def test_after_a_partition_nobody_runs_empty_and_the_pattern_forms_again(swarm: SwarmMaker) -> None:
    s = finished(swarm, "partition=2000-2600:1+2+3+4")
    assert s.summary["depleted"] == 0
    assert s.formed_again(2600) is not None


@pytest.mark.slow
def test_after_a_partition_the_pattern_forms_again_within_1000_steps(swarm: SwarmMaker) -> None:
    s = finished(swarm, "partition=2000-2600:1+2+3+4")
    formed = s.formed_again(2600)
    assert formed is not None and formed <= 3600
