"""The fault schedules ``swarmfw chaos`` found to break the swarm (issue 22), as scenario runs that must now hold.

``partition=2921-3039:0+9`` on c-9, seed 8210, cut robot 9 off together with the station: the station confirmed
robot 9 label 1 while robot 4 went up to label 1 outside. After the heal the two stood on either side of the
charger, neither arriving nor yielding, and the charger served nobody: 5 robots ran empty. Now the one with more
energy gives label 1 up (:func:`agent.healing.keeps_label`) and the charger serves the other at once.

``kill=8@4966`` (seed 91155, among six such schedules of 500) left the hole at label 8, out of earshot of label 9's
holder: told of it by a vacancy notice, it went Free and took label 9 back again and again; the pattern healed
1722 steps later. Now a leaf gone Free for a noticed vacancy leaves its label alone for ``noticed_leave_wait``.
With the claims fixed, seed 79091's schedule still ran a robot down to 0.13: its successor, jostled against a body
beside its target, never counted as blocked (:func:`agent.healing.progress`). On d-9 a robot going up to label 1
waited for ever 11 cm from the pad, held back by a robot left beside it that only a Joined label 1 could guide
away: now a robot blocked near label 1 takes it too (:func:`agent.healing.arrived_blocked`) and closes in.
Seed 38002's partition cut the charger's robot off from the station: it let robot 9 go up to label 1 unguided, and
after the heal robot 9, next in line at label 2, yielded by id to a stronger robot there; min SoC 0.22. Now label 1
approves an exchange only while it hears the station, and of two claimants the one with less energy keeps a label.
"""

from __future__ import annotations

import math

import pytest

from deploy.config.scenario import load_scenario
from deploy.testing import SwarmFactory

LIVELOCK = "partition=2921-3039:0+9"
HEAL = 3039
ASKING, JOINED, GO_UP, JOINING, UP_ASKING = 1, 3, 5, 2, 4
CLAIMING = {JOINING, JOINED, UP_ASKING, GO_UP}


def test_after_the_partition_one_robot_claims_label_1_and_the_charger_serves_it(swarm: SwarmFactory) -> None:
    s = swarm(load_scenario("c9"), seed=8210, steps=HEAL + 150, faults=[LIVELOCK])
    s.run_to(HEAL + 150)
    pad = s.run.exp.metrics.label_positions[1]
    tolerance_cm = s.scenario.world.in_place_tolerance_cm
    rows = [row for row in s.trace() if row.step >= HEAL]
    claims: dict[int, set[int]] = {}
    served: list[int] = []
    for row in rows:
        if row.label == 1 and row.state in CLAIMING:
            claims.setdefault(row.step, set()).add(row.robot)
        if row.label == 1 and row.state == JOINED and math.dist((row.x_cm, row.y_cm), pad) <= tolerance_cm:
            served.append(row.step)
    # the partition left two claimants of label 1: robot 9 and robot 2, its holder outside (cut off from the
    # station, robot 2 no longer lets robot 4 go up to label 1 unguided) ...
    assert claims[HEAL] == {2, 9}
    assert max(len(robots) for step, robots in claims.items() if step >= HEAL + 10) == 1  # ... at once only one
    assert served and served[0] <= HEAL + 100  # and a robot is charging on the pad soon after


BESIDE_THE_CHARGER = "corrupt=0.07@1886-2870,partition=1815-2217:2+4"  # d-9 #54's faults before step 2700


def test_no_robot_going_up_to_label_1_waits_beside_the_charger(swarm: SwarmFactory) -> None:
    # chaos, d-9 seed 30724: robot 5, going up to label 1 from step 2361, stood 11 cm from the pad until step 5281,
    # pushed back by robot 4, Joined at label 2 but left beside the pad, which only a Joined label 1 could guide.
    # A robot blocked near label 1 now takes it and closes in (tests/agent/test_healing.py has the rule). Later fixes
    # (a label left by a healing move counts as heard held; a robot lost going up goes back) change how this
    # partition heals, so what the run keeps is the property: every robot going up to label 1 gets there (Joined
    # on the pad) within 300 steps, six times in this stretch
    s = swarm(load_scenario("d9"), seed=30724, steps=2870, faults=[BESIDE_THE_CHARGER])
    s.run_to(2870)
    pad = s.run.exp.metrics.label_positions[1]
    tolerance_cm = s.scenario.world.in_place_tolerance_cm
    since: dict[int, int] = {}
    climbs: list[tuple[int, int, float]] = []  # (steps going up, state after, distance to the pad after)
    for row in s.trace():
        if row.state == GO_UP and row.label == 1:
            since.setdefault(row.robot, row.step)
        elif row.robot in since:
            climbs.append((row.step - since.pop(row.robot), row.state, math.dist((row.x_cm, row.y_cm), pad)))
    assert all(2870 - step <= 300 for step in since.values())  # nobody on the way for longer at the end
    arrived = [(steps, d) for steps, state, d in climbs if state == JOINED]
    assert len(arrived) >= 5 and all(steps <= 300 and d <= tolerance_cm for steps, d in arrived)
    assert all(steps <= 300 for steps, _, _ in climbs)


EARLY_KILL = "kill=1@503,loss=0.19@318-900"  # chaos --steps 2400 --window 300-900, seed 41246


def test_a_label_left_by_a_healing_move_is_noticed_and_filled(swarm: SwarmFactory) -> None:
    # robot 1 dies on the charger at step 503; robot 9 heals up from label 8 to label 6 at step ~880. Nobody else had
    # heard label 8 held, so nobody noticed it empty: labels 1-7 and 9 held to the end, the prefix 1-8 never
    # (healed: never). The label a robot leaves now counts as heard held by itself; label 9's holder is told and
    # fills label 8
    summary = swarm(load_scenario("c9"), seed=41246, steps=2400, faults=[EARLY_KILL]).finish()
    assert summary["depleted"] == 0
    healed, disrupted = summary["healed_step"], summary["disrupted_step"]
    assert disrupted == 503
    assert healed is not None and healed - disrupted <= 1000


KILLED_DURING_FORMATION = "kill=1@551,loss=0.19@468-900"  # chaos --transport zenoh --clock realtime, seed 41246


def test_a_label_never_held_after_a_death_during_formation_is_noticed_and_filled(swarm: SwarmFactory) -> None:
    # robot 1 dies at label 2 at step 551 while the pattern still forms; healing fills label 2, but label 8 was never
    # held (label 9 was taken first), and only labels once heard held were noticed: labels 1-7 and 9 held to the
    # end, never the prefix (healed: never). Label 8's predecessor now notices it never held once it has held its
    # own long enough, and label 9's holder is told and fills it
    summary = swarm(load_scenario("c9"), seed=41246, steps=2400, faults=[KILLED_DURING_FORMATION]).finish()
    assert summary["depleted"] == 0
    healed, disrupted = summary["healed_step"], summary["disrupted_step"]
    assert disrupted == 551
    assert healed is not None and healed - disrupted <= 1000


DISPLACED = "partition=2370-2439:1+6+8,delay=3@2296-2426,delay=3@3090-3963,partition=3224-3616:3+4+9"  # c-9 #363


def test_a_robot_joined_out_of_its_predecessors_range_finds_a_label_again(swarm: SwarmFactory) -> None:
    # chaos, c-9 seed 85854: delayed frames displaced a branch; robot 6 Joined label 9 by a label 7 330 cm from its
    # place, at (54, 216), and stayed there when label 7 moved back out of its range: never exchanging, it ran empty
    # at step 7284 (the schedule's last fault, corrupt=0.02@4644-5000, does not matter). Now, a minute without
    # hearing label 7 held, it goes Free and finds a label again: from step 5500 every Joined robot is at its label
    s = swarm(load_scenario("c9"), seed=85854, steps=5600, faults=[DISPLACED])
    s.run_to(5600)
    positions = s.run.exp.metrics.label_positions
    joined = [row for row in s.trace() if row.step >= 5500 and row.state == JOINED]
    assert {row.robot for row in joined} == set(range(1, 10))
    assert all(math.dist((row.x_cm, row.y_cm), positions[row.label]) < 30.0 for row in joined)


MOVED_INTO_A_HELD_LABEL = "partition=2017-2455:0,burst=0.28:19@2214-3131,partition=4795-4890:1+2+5+6"  # b-7 #27


def test_a_robot_that_moved_into_a_held_label_applies_for_the_one_it_left(swarm: SwarmFactory) -> None:
    # chaos, b-7 seed 23146: in the burst of lost frames robot 6 (weak) moved up by healing from label 3 to label 2,
    # which robot 7 held in place; hearing it at step 3099 it went Free and re-entered at a leaf: min SoC 0.239. Now
    # it applies for label 3 again at once (robot 1 had just taken it: refused, it goes Free, two ticks on)
    s = swarm(load_scenario("b7"), seed=23146, steps=8000, faults=[MOVED_INTO_A_HELD_LABEL])
    s.run_to(3102)
    robot6 = {row.step: (row.state, row.label) for row in s.trace() if row.robot == 6 and 3098 <= row.step <= 3101}
    assert robot6[3098] == (JOINING, 2)
    assert robot6[3099] == (ASKING, 3)  # Asking announces the label applied for
    summary = s.finish()
    assert summary["depleted"] == 0
    assert summary["min_soc"] is not None and summary["min_soc"] >= 0.25


CHAOS_FOUND = [
    (8210, LIVELOCK),
    (71542, "kill=8@3862,restart=8@4171,pause=7@4335-4435,pause=5@3166-3615,corrupt=0.1@1643-2152,delay=2:2@4306-4663"),
    (79091, "dead=8@3379,dead=1@4101,pause=4@2170-2732,delay=4:2@2268-2689,corrupt=0.05@4018-4738"),
    (38002, "partition=4399-4951:5+7+8+9,pause=9@3479-3641,dup=0.24@2610-3229,delay=3:2@2833-3774"),
]
D9_FOUND = [
    (30724, "restart=7@2805,delay=2:2@3958-4861,dup=0.05@3508-3844,corrupt=0.07@1886-2870,partition=1815-2217:2+4"),
    (61495, "dup=0.07@2434-2877,corrupt=0.05@4842-5000,dead=6@2774,partition=4525-5000:0+2+8"),
]


@pytest.mark.slow
@pytest.mark.parametrize(("seed", "faults"), CHAOS_FOUND, ids=[str(seed) for seed, _ in CHAOS_FOUND])
def test_the_schedules_of_issue_22_deplete_nobody(swarm: SwarmFactory, seed: int, faults: str) -> None:
    summary = swarm(load_scenario("c9"), seed=seed, faults=[faults]).finish()
    assert summary["depleted"] == 0
    assert summary["min_soc"] is not None and summary["min_soc"] >= 0.3


SLOW_HEALS = [
    (91155, "delay=2:3@2309-3060,kill=8@4966"),
    (19738, "dup=0.22@4490-4844,kill=8@4893,dead=2@2901,burst=0.05:18@3875-4642,corrupt=0.01@1992-2160"),
    (77865, "corrupt=0.01@3826-4285,corrupt=0.02@4408-4759,kill=9@4113,delay=3:1@3330-4131,kill=4@2103"),
]


@pytest.mark.slow
@pytest.mark.parametrize(("seed", "faults"), SLOW_HEALS, ids=[str(seed) for seed, _ in SLOW_HEALS])
def test_a_hole_out_of_earshot_heals_within_1000_steps(swarm: SwarmFactory, seed: int, faults: str) -> None:
    summary = swarm(load_scenario("c9"), seed=seed, faults=[faults]).finish()
    assert summary["depleted"] == 0
    healed, disrupted = summary["healed_step"], summary["disrupted_step"]
    assert healed is not None and disrupted is not None and healed - disrupted <= 1000


@pytest.mark.slow
@pytest.mark.parametrize(("seed", "faults"), D9_FOUND, ids=[str(seed) for seed, _ in D9_FOUND])
def test_the_d9_schedules_that_held_a_robot_beside_the_charger_deplete_nobody(
    swarm: SwarmFactory, seed: int, faults: str
) -> None:
    summary = swarm(load_scenario("d9"), seed=seed, faults=[faults]).finish()
    assert summary["depleted"] == 0
    assert summary["min_soc"] is not None and summary["min_soc"] >= 0.3
