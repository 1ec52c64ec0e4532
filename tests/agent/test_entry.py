"""Entry actions as pure functions: (setup, state value, new state, decision, tick) -> state value."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from agent.decide import NOTHING, Decision
from agent.entry import ENTRY_ACTIONS, enter, sidestep_side
from agent.fsm import NO_LABEL, Condition, Conditions, State
from agent.params import FirmwareParams
from agent.state import FirmwareState, GuidanceFix
from tests.agent.builders import PARAMS, joined, neighbour, setup, table

T = 200
FIX = GuidanceFix(T - 1, 3, 80.0, 0.0, math.pi, 0.0)


def test_every_state_has_an_entry_action() -> None:
    assert set(ENTRY_ACTIONS) == set(State)


def test_entering_sets_the_state_and_its_entry_tick_and_leaves_the_old_value_alone() -> None:
    s = FirmwareState(neighbours=table(), state=State.JOINING, label=2, fix=FIX, entered_tick=T - 30)
    after = enter(setup(), s, State.JOINED, NOTHING, T)
    assert (after.state, after.entered_tick, after.label, after.fix) == (State.JOINED, T, 2, FIX)
    assert (s.state, s.entered_tick) == (State.JOINING, T - 30)
    assert after.neighbours is s.neighbours  # the table is carried over, not copied


def test_asking_from_free_applies_for_the_candidate() -> None:
    found = Decision(Conditions.of(Condition.GOT_PROPER_LABEL), candidate_label=3)
    after = enter(setup(), FirmwareState(neighbours=table()), State.ASKING, found, T)
    assert (after.label, after.target_label, after.announced_label) == (NO_LABEL, 3, 3)


@pytest.mark.parametrize("old", [State.JOINING, State.GO_UP])
def test_asking_after_losing_the_predecessor_applies_again_for_the_label_it_was_heading_to(old: State) -> None:
    s = FirmwareState(neighbours=table(), state=old, label=1, fix=FIX)
    after = enter(setup(), s, State.ASKING, NOTHING, T)
    assert (after.label, after.target_label) == (NO_LABEL, 1)


def test_joining_takes_the_confirmed_label_and_drops_the_old_fix() -> None:
    s = FirmwareState(neighbours=table(), state=State.ASKING, target_label=2, fix=FIX, last_guidance_tick=5)
    after = enter(setup(), s, State.JOINING, NOTHING, T)
    assert (after.label, after.target_label, after.fix, after.last_guidance_tick) == (2, NO_LABEL, None, T)


def test_free_after_a_refusal_remembers_it_and_backs_off_staggered_by_id() -> None:
    s = FirmwareState(neighbours=table(), state=State.ASKING, target_label=2, fix=FIX, refused_until={4: 9})
    after = enter(setup(robot_id=12), s, State.FREE, NOTHING, T)
    assert (after.label, after.target_label, after.fix) == (NO_LABEL, NO_LABEL, None)
    assert after.refused_until == {4: 9, 2: T + PARAMS.refused_label_wait} and s.refused_until == {4: 9}
    assert after.retry_after_tick == T + PARAMS.label_search_wait + 12 % 7
    other_jitter = FirmwareParams(retry_jitter_modulus=5)
    assert enter(setup(12, other_jitter), s, State.FREE, NOTHING, T).retry_after_tick == T + 15 + 2


def test_free_after_go_down_refuses_nothing() -> None:
    s = FirmwareState(neighbours=table(), state=State.GO_DOWN, target_label=2, old_label=1)
    after = enter(setup(), s, State.FREE, NOTHING, T)
    assert after.refused_until == {} and (after.label, after.target_label) == (NO_LABEL, NO_LABEL)


def test_joined_after_a_denial_backs_off_and_after_an_aborted_go_down_takes_its_old_label_back() -> None:
    denied = enter(setup(), replace(joined(2), state=State.UP_ASKING), State.JOINED, NOTHING, T)
    assert (denied.label, denied.retry_after_tick) == (2, T + PARAMS.reply_timeout)
    aborted = FirmwareState(neighbours=table(), state=State.GO_DOWN, target_label=2, old_label=1, partner_id=8)
    after = enter(setup(), aborted, State.JOINED, NOTHING, T)
    assert (after.label, after.target_label, after.announced_label) == (1, NO_LABEL, 1)


def test_go_up_takes_the_predecessors_label() -> None:
    s = replace(joined(4), state=State.UP_ASKING, fix=FIX)
    after = enter(setup(), s, State.GO_UP, NOTHING, T)
    assert (after.label, after.fix, after.last_guidance_tick, after.old_label) == (2, None, T, 4)


def test_a_robot_that_loses_its_way_going_up_goes_back_to_the_label_it_came_from_when_refused() -> None:
    # chaos, c-9 seed 99416: label 1's holder paused while robot 8 went up from label 4 to label 2; it lost its
    # guidance, applied again for label 2 (its partner had gone back to it), was refused and went Free, and healing
    # closed label 4 behind it: the weakest robot of the swarm had to find a leaf 400 cm from the charger (min SoC
    # 0.10). Now it keeps label 4 aside while it applies, and takes it back when refused
    going_up = enter(setup(), replace(joined(4), state=State.UP_ASKING, fix=FIX), State.GO_UP, NOTHING, T)
    asking = enter(setup(), going_up, State.ASKING, NOTHING, T + 60)
    assert (asking.label, asking.target_label, asking.old_label, asking.announced_label) == (NO_LABEL, 2, 4, 2)
    back = enter(setup(), asking, State.JOINED, Decision(Conditions.of(Condition.MOVE_REFUSED)), T + 80)
    assert (back.label, back.target_label, back.announced_label) == (4, NO_LABEL, 4)
    assert back.refused_until == {2: T + 80 + PARAMS.refused_label_wait}


def test_go_down_gives_its_label_up_for_the_approved_successors_and_steps_aside_toward_room() -> None:
    partner = neighbour(8, State.UP_ASKING, 2, bearing_rad=0.0)
    crowded_left = neighbour(9, State.JOINED, 3, range_cm=50.0, bearing_rad=math.pi / 2)
    granted = Decision(Conditions.of(Condition.EXCHANGE_GRANTED), candidate_label=2, partner_id=8)
    after = enter(setup(), replace(joined(1, partner, crowded_left), fix=FIX), State.GO_DOWN, granted, T)
    assert (after.label, after.old_label, after.target_label, after.announced_label) == (NO_LABEL, 1, 2, 2)
    assert (after.partner_id, after.fix, after.sidestep_sign) == (8, None, -1.0)


def test_sidestep_side_picks_the_side_farther_from_the_nearest_other_robot() -> None:
    partner = neighbour(8, State.GO_UP, 1, bearing_rad=1.0)
    step_cm = PARAMS.godown_sidestep_cm
    assert sidestep_side(table(partner), 8, step_cm) == 1.0  # nobody else: left, by default
    assert sidestep_side(table(), 8, step_cm) == 1.0  # partner not heard
    left = neighbour(9, State.JOINED, 3, range_cm=60.0, bearing_rad=1.0 + math.pi / 2)
    right = neighbour(10, State.JOINED, 4, range_cm=60.0, bearing_rad=1.0 - math.pi / 2)
    assert sidestep_side(table(partner, left), 8, step_cm) == -1.0
    assert sidestep_side(table(partner, right), 8, step_cm) == 1.0
    ahead = neighbour(8, State.GO_UP, 1, bearing_rad=0.0)
    mirrored = [neighbour(9 + k, State.JOINED, 3, range_cm=60.0, bearing_rad=b) for k, b in enumerate((1.5, -1.5))]
    assert sidestep_side(table(ahead, *mirrored), 8, step_cm) == 1.0  # as much room either way: left
    farther_right = replace(right, range_cm=80.0)  # the nearest robot on either side counts
    assert sidestep_side(table(partner, left, farther_right), 8, step_cm) == -1.0
