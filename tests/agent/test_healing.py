"""Healing on hand-built states: when a label is vacant, who moves into it, who confirms, blocked arrival, duplicates.

Pattern c (see :mod:`tests.agent.builders`): 3 hangs on 1, 5 on 3, 7 on 5, 9 on 7; 2 on 1, 4 on 2, 6 on 4, 8 on 6.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from agent import healing
from agent.act import wheels
from agent.decide import Decision, answer_applications, condition, decide
from agent.entry import enter
from agent.firmware import Firmware
from agent.fsm import NO_LABEL, Condition, Conditions, State
from agent.neighbours import Neighbour
from agent.params import FirmwareParams
from agent.sense import Heard
from agent.state import FirmwareState, GuidanceFix
from protocol import radio
from tests.agent.builders import (
    ME,
    PARAMS,
    beacon,
    firmware,
    heard,
    joined,
    neighbour,
    sent,
    setup,
    state_of,
    table,
    tick,
)

T = 1000
TIMEOUT = PARAMS.vacancy_timeout
LONG_AGO = T - TIMEOUT - 1  # a label last heard held then is vacant at T
JUST_NOW = T - TIMEOUT  # ... and one last heard held then is not, yet


def joined_neighbour(robot_id: int, label: int) -> Neighbour:
    return neighbour(robot_id, State.JOINED, label, heard_tick=T)


# ---------------------------------------------------------------------------------------- vacant
def test_a_label_is_vacant_only_after_the_vacancy_timeout() -> None:
    s = joined(5, held={3: JUST_NOW})
    assert not healing.vacant(setup(), s, 3, T)
    assert healing.vacant(setup(), s, 3, T + 1)


def test_a_label_never_heard_held_is_not_vacant() -> None:
    assert not healing.vacant(setup(), joined(5), 3, T)  # deployment is not healing


def test_a_label_out_of_earshot_is_not_judged_vacant() -> None:
    # label 8 is at (200, 0), 316 cm from label 5 at (-100, -100): a holder there would not be heard
    far = joined(5, held={8: LONG_AGO})
    assert not healing.vacant(setup(), far, 8, T)
    # label 3 is 100 cm from label 5: heard if it were held
    assert healing.vacant(setup(), joined(5, held={3: LONG_AGO}), 3, T)
    deaf = FirmwareParams(vacancy_earshot_cm=90.0)
    assert not healing.vacant(setup(params=deaf), joined(5, held={3: LONG_AGO}), 3, T)


def test_sensing_records_when_a_label_was_last_heard_held() -> None:
    fw = firmware(joined(5))
    tick(fw, 100, beacon(7, State.JOINED, 3), beacon(8, State.ASKING, 4), beacon(9, State.FREE, NO_LABEL))
    held = fw.state_value.neighbours.held_tick
    assert held == {3: 100}  # an Asking robot only applies for label 4; a Free one holds nothing
    tick(fw, 104, heard(7, radio.Guidance(5, 0.0, 100.0, 0.0)))  # any frame from the holder: it is still there
    tick(fw, 150)
    assert held == {3: 104}  # long forgotten as a neighbour, remembered as the label's last sign of life


# ---------------------------------------------------------------------------------------- move up (14)
def test_a_joined_robot_whose_predecessor_is_vacant_moves_up_once_its_grandparent_is_joined() -> None:
    s = joined(5, joined_neighbour(6, 1), held={3: LONG_AGO})
    d = decide(setup(), s, Heard(), T, 1.0)
    assert d.conditions == Conditions.of(Condition.PREDECESSOR_VACANT) and d.candidate_label == 3
    assert decide(setup(), joined(5, joined_neighbour(6, 1), held={3: JUST_NOW}), Heard(), T, 1.0).conditions == (
        Conditions.of()
    )
    busy_grandparent = joined(5, neighbour(6, State.UP_ASKING, 1, heard_tick=T), held={3: LONG_AGO})
    assert decide(setup(), busy_grandparent, Heard(), T, 1.0).conditions == Conditions.of()
    assert decide(setup(), joined(5, held={3: LONG_AGO}), Heard(), T, 1.0).conditions == Conditions.of()


def test_moving_up_walks_past_vacant_labels_to_the_first_whose_predecessor_is_joined() -> None:
    s = joined(7, joined_neighbour(6, 1), held={5: LONG_AGO, 3: LONG_AGO})
    assert healing.move(setup(), s, T) == (Condition.PREDECESSOR_VACANT, 3)
    s = joined(7, joined_neighbour(6, 3), held={5: LONG_AGO, 3: T})
    assert healing.move(setup(), s, T) == (Condition.PREDECESSOR_VACANT, 5)


def test_no_move_during_the_back_off_or_for_a_label_refused_to_us() -> None:
    s = joined(5, joined_neighbour(6, 1), held={3: LONG_AGO})
    assert healing.move(setup(), replace(s, retry_after_tick=T + 1), T) is None
    assert healing.move(setup(), replace(s, refused_until={3: T + 1}), T) is None
    assert healing.move(setup(), replace(s, refused_until={3: T}), T) == (Condition.PREDECESSOR_VACANT, 3)


# ---------------------------------------------------------------------------------------- leaf fill (15)
def test_a_leaf_fills_the_lowest_vacant_label_below_its_own_whose_predecessor_is_joined() -> None:
    # robot at 8 (a leaf), predecessor 6 held; 2 and 4 vacant, 1 Joined: 2 can be filled, 4 (on 2) not yet
    s = joined(8, joined_neighbour(6, 1), joined_neighbour(7, 6), held={2: LONG_AGO, 4: LONG_AGO})
    d = decide(setup(), s, Heard(), T, 1.0)
    assert d.conditions == Conditions.of(Condition.LOWER_LABEL_VACANT) and d.candidate_label == 2
    no_joined_pred = joined(8, joined_neighbour(7, 6), held={2: LONG_AGO, 4: LONG_AGO})
    assert healing.move(setup(), no_joined_pred, T) is None


def test_a_robot_with_a_successor_held_is_no_leaf_and_stays() -> None:
    # robot at 6: successor label 8 held just now; 2 vacant and 1 Joined
    s = joined(6, joined_neighbour(6, 1), joined_neighbour(7, 4), held={2: LONG_AGO, 8: T - 1})
    assert healing.move(setup(), s, T) is None
    left_alone = joined(6, joined_neighbour(6, 1), joined_neighbour(7, 4), held={2: LONG_AGO, 8: LONG_AGO})
    assert healing.move(setup(), left_alone, T) == (Condition.LOWER_LABEL_VACANT, 2)


def test_a_leaf_never_moves_to_a_higher_label() -> None:
    # robot at 3, a leaf (its successor label 5 is unheld); label 4 is vacant and its predecessor 2 Joined
    s = joined(3, joined_neighbour(6, 1), joined_neighbour(7, 2), held={4: LONG_AGO, 5: LONG_AGO})
    assert healing.move(setup(), s, T) is None


# ---------------------------------------------------------------------------------------- applying, confirming
def test_the_predecessor_confirms_a_vacant_label_only_when_it_hears_no_holder_of_it() -> None:
    for holding in (State.JOINED, State.GO_UP, State.JOINING):
        s = joined(1, neighbour(8, holding, 3, heard_tick=T))
        assert answer_applications(setup(), s, [(9, 3, False)], T, True) == ((radio.LabelReject(3, 9),), None)
    another_applicant = joined(1, neighbour(8, State.ASKING, 3, heard_tick=T))  # applying holds nothing
    replies, granted = answer_applications(setup(), another_applicant, [(9, 3, False)], T, True)
    assert replies == (radio.LabelConfirm(3, 9),) and granted == {3: (9, T)}


def moving_robot() -> tuple[Firmware, int]:
    """A robot Joined at 5 hears its predecessor (robot 7 at 3) and grandparent (robot 6 at 1), then loses the
    predecessor; returns the firmware once it applies for label 3, and the tick."""
    fw = firmware(joined(5))
    grandparent = beacon(6, State.JOINED, 1, range_cm=141.0, bearing_rad=1.0)
    orbit_around = beacon(4, State.JOINING, 2, range_cm=220.0, bearing_rad=0.5)  # a Free robot would orbit it
    tick(fw, 100, beacon(7, State.JOINED, 3), grandparent)
    t = 101
    while state_of(fw) is State.JOINED:
        out = tick(fw, t, grandparent, orbit_around)
        t += 1
        assert t < 100 + TIMEOUT + 10
    assert t - 1 == 100 + TIMEOUT + 1  # not one tick before the vacancy timeout
    assert (fw.state, fw.announced_label, fw.label) == (State.ASKING, 3, NO_LABEL)
    assert radio.LabelApply(3) in sent(out)
    assert (out.wheel_left_cm_s, out.wheel_right_cm_s) == (0.0, 0.0)  # it holds still while it applies
    return fw, t


def test_a_robot_moving_up_applies_holding_still_and_once_confirmed_goes_to_its_new_label() -> None:
    fw, t = moving_robot()
    tick(fw, t, beacon(6, State.JOINED, 1), heard(6, radio.LabelConfirm(3, ME)))
    assert (fw.state, fw.label) == (State.JOINING, 3)


def test_a_refused_move_keeps_the_label_and_leaves_the_refused_one_alone_for_a_while() -> None:
    fw, t = moving_robot()
    tick(fw, t, beacon(6, State.JOINED, 1), heard(6, radio.LabelReject(3, ME)))
    assert (fw.state, fw.label, fw.announced_label) == (State.JOINED, 5, 5)
    assert fw.state_value.refused_until == {3: t + PARAMS.refused_label_wait}
    for k in range(1, PARAMS.refused_label_wait):
        tick(fw, t + k, beacon(6, State.JOINED, 1))
        assert state_of(fw) is State.JOINED
    tick(fw, t + PARAMS.refused_label_wait, beacon(6, State.JOINED, 1))
    assert state_of(fw) is State.ASKING  # and then it tries again


def test_an_unanswered_move_times_out_back_to_joined() -> None:
    fw, t = moving_robot()
    for k in range(PARAMS.reply_timeout + 1):
        tick(fw, t + k, beacon(6, State.JOINED, 1))
    assert (fw.state, fw.label) == (State.JOINED, 5)


def test_a_refused_applicant_from_free_still_becomes_free() -> None:
    s = FirmwareState(neighbours=table(), state=State.ASKING, target_label=3, entered_tick=T)
    assert condition(setup(), s, Heard(label_reply=False), T + 1, 1.0) is Condition.LABEL_REJECTED
    mover = replace(s, old_label=5)
    assert condition(setup(), mover, Heard(label_reply=False), T + 1, 1.0) is Condition.MOVE_REFUSED


# ---------------------------------------------------------------------------------------- duplicates (17)
def test_a_joined_robot_gives_its_label_up_to_a_lower_id_joined_at_it_too() -> None:
    s = joined(3, neighbour(ME - 1, State.JOINED, 3, heard_tick=T))
    d = decide(setup(), s, Heard(), T, 1.0)
    assert d.conditions == Conditions.of(Condition.DUPLICATE_LABEL)
    assert enter(setup(), s, State.FREE, d, T).label == NO_LABEL
    for other in (neighbour(ME + 1, State.JOINED, 3), neighbour(ME - 1, State.GO_DOWN, 3)):
        assert healing.move(setup(), joined(3, other), T) is None


def test_a_robot_that_moved_and_finds_its_new_label_held_applies_again_for_the_one_it_left() -> None:
    # chaos, b-7 seed 23146: robot 6 moved up from label 3 to 2 in a burst of lost frames, met label 2's holder (in
    # place: it keeps the label), went Free and re-entered at a leaf 300 steps later (min SoC 0.239)
    holder = neighbour(ME + 1, State.JOINED, 3, heard_tick=T)
    mover = FirmwareState(neighbours=table(holder), state=State.JOINING, label=3, old_label=5, entered_tick=T - 9)
    d = decide(setup(), mover, Heard(), T, 1.0)
    assert d.conditions == Conditions.of(Condition.MOVE_DUPLICATED)
    after = enter(setup(), mover, State.ASKING, d, T)
    assert (after.state, after.target_label, after.label, after.old_label) == (State.ASKING, 5, NO_LABEL, NO_LABEL)
    assert after.refused_until[3] == T + PARAMS.refused_label_wait  # the label another keeps: left alone a while
    # once only: refused there too, it goes Free (Asking with no label kept aside), as does a robot that never moved
    assert condition(setup(), after, Heard(label_reply=False), T + 1, 1.0) is Condition.LABEL_REJECTED
    for s, params in (
        (replace(mover, old_label=NO_LABEL), PARAMS),
        (mover, replace(PARAMS, back_when_move_duplicated=False)),
    ):
        assert decide(setup(params=params), s, Heard(), T, 1.0).conditions == Conditions.of(Condition.DUPLICATE_LABEL)


def test_a_robot_that_went_down_has_no_label_to_go_back_to() -> None:
    # the label it gave up is its partner's now
    down = FirmwareState(neighbours=table(), state=State.GO_DOWN, old_label=3, target_label=5, partner_id=ME + 1)
    d = Decision(Conditions.of(Condition.SUCCESSOR_TAKING_PLACE))
    after = enter(setup(), down, State.JOINING, d, T)
    assert (after.label, after.old_label) == (5, NO_LABEL)
    kept = enter(setup(params=replace(PARAMS, back_when_move_duplicated=False)), down, State.JOINING, d, T)
    assert kept.old_label == 3  # as before, in a forest


# ---------------------------------------------------------------------------------------- blocked short of the target
def joining(label: int, target_x_cm: float, progress_tick: int) -> FirmwareState:
    """Joining ``label`` (its predecessor straight behind, error angle 0), ``target_x_cm`` short of its target."""
    range_cm = 100.0 - target_x_cm  # label 2 is 100 cm along +x from its predecessor
    fix = GuidanceFix(T, 3, range_cm, math.pi, 0.0, 0.0)
    return FirmwareState(
        neighbours=table(),
        state=State.JOINING,
        label=label,
        error_angle_rad=0.0,
        fix=fix,
        last_guidance_tick=T,
        progress_cm=target_x_cm,
        progress_tick=progress_tick,
    )


def test_a_robot_blocked_near_its_target_has_arrived() -> None:
    blocked_since = T - PARAMS.blocked_wait - 1
    assert condition(setup(), joining(2, 20.0, blocked_since), Heard(), T, 1.0) is Condition.ARRIVED
    assert condition(setup(), joining(2, 20.0, blocked_since + 1), Heard(), T, 1.0) is None  # not blocked yet
    assert condition(setup(), joining(2, 30.0, blocked_since), Heard(), T, 1.0) is None  # too far
    going_up = replace(joining(2, 20.0, blocked_since), state=State.GO_UP)
    assert condition(setup(), going_up, Heard(), T, 1.0) is Condition.ARRIVED_UP


def test_label_1_is_reached_blocked_too_but_its_holder_keeps_closing_in_on_the_charger() -> None:
    # chaos (d-9, seed 30724): a robot going up to label 1 waited 2900 steps 11 cm from the pad, pushed back by a
    # robot Joined at label 2 beside the pad that only a Joined holder of label 1 could guide to its place
    s = replace(joining(2, 20.0, T - PARAMS.blocked_wait - 1), label=1)
    assert healing.arrived_blocked(PARAMS, s, (20.0, 0.0), T)
    holder = enter(setup(), s, State.JOINED, decide(setup(), s, Heard(), T, 1.0), T)
    assert (holder.state, holder.rest_cm) == (State.JOINED, 0.0)
    assert wheels(setup(), holder, T) != (0.0, 0.0)  # it pushes on toward the charger


def test_progress_is_getting_closer_or_being_pushed_away() -> None:
    s = FirmwareState(neighbours=table(), progress_cm=20.0, progress_tick=T - 50)
    assert healing.progress(PARAMS, s, (18.9, 0.0), T) == (18.9, T)  # closer by more than progress_cm
    assert healing.progress(PARAMS, s, (19.5, 0.0), T) == (20.0, T - 50)  # not enough
    assert healing.progress(PARAMS, s, (20.5, 0.0), T) == (20.0, T - 50)  # pressed against what blocks it
    assert healing.progress(PARAMS, s, (22.9, 0.0), T) == (20.0, T - 50)  # jostled against it (found by chaos)
    assert healing.progress(PARAMS, s, (30.5, 0.0), T) == (30.5, T)  # pushed away: a new attempt
    settled = replace(s, progress_cm=1.0)
    assert healing.progress(PARAMS, settled, (2.5, 0.0), T) == (1.0, T - 50)  # within the settle tolerance


def test_a_robot_that_arrived_blocked_rests_there_and_does_not_push_on() -> None:
    blocked = joining(2, 20.0, T - PARAMS.blocked_wait - 1)
    rested = enter(setup(), blocked, State.JOINED, decide(setup(), blocked, Heard(), T, 1.0), T)
    assert (rested.state, rested.rest_cm) == (State.JOINED, 20.0)
    assert wheels(setup(), rested, T) == (0.0, 0.0)
    assert blocked.fix is not None
    pushed = replace(rested, fix=replace(blocked.fix, range_to_pred_cm=100.0 - 24.0))  # 24 cm short now
    assert wheels(setup(), pushed, T) != (0.0, 0.0)
    arrived = enter(setup(), joining(2, 20.0, T), State.JOINED, decide(setup(), blocked, Heard(), T, 1.0), T)
    assert arrived.rest_cm == 0.0 and wheels(setup(), arrived, T) != (0.0, 0.0)  # not blocked: closes in


@pytest.mark.parametrize("new_state", [State.JOINING, State.ASKING])
def test_a_new_label_starts_the_progress_record_afresh(new_state: State) -> None:
    s = replace(joined(5), progress_cm=3.0, progress_tick=7, rest_cm=12.0, target_label=3)
    after = enter(setup(), s, new_state, decide(setup(), s, Heard(), T, 1.0), T)
    assert after.label != 5 and (after.progress_cm, after.progress_tick, after.rest_cm) == (math.inf, T, 0.0)


# ---------------------------------------------------------------------------------------- vacancy notices (18)
NOTICE_AFTER = PARAMS.vacancy_notice_after
HOPS = PARAMS.vacancy_notice_hops
LONG_VACANT = T - NOTICE_AFTER - 1  # a label last heard held then is noticed beyond earshot at T


def settled(label: int, *neighbours: Neighbour, held: dict[int, int] | None = None) -> FirmwareState:
    """A Joined robot that has held ``label`` for longer than ``vacancy_notice_after`` ticks."""
    return replace(joined(label, *neighbours, held=held), label_tick=LONG_VACANT)


def test_a_predecessor_long_settled_sends_a_notice_for_a_successor_label_long_vacant() -> None:
    # robot at 6 (200, -100); label 8 (200, 0) last heard held long ago
    s = settled(6, joined_neighbour(6, 4), held={8: LONG_VACANT})
    d = decide(setup(), s, Heard(), T, 1.0)
    assert d.notices == (radio.VacancyNotice(8, HOPS),) and d.noticed == {8: T}
    sent_now = replace(s, noticed={8: T})
    assert healing.notices_due(setup(), sent_now, [], T + 1) == {}  # ... not before every vacancy_notice_period ticks
    assert healing.notices_due(setup(), sent_now, [], T + PARAMS.vacancy_notice_period) == {8: HOPS}
    not_yet = settled(6, joined_neighbour(6, 4), held={8: T - NOTICE_AFTER})
    assert healing.notices_due(setup(), not_yet, [], T) == {}  # local healing gets its chance first
    not_its_predecessor = settled(2, held={8: LONG_VACANT, 4: T})  # label 2 (100, 0) is in earshot of 8, no more
    assert healing.notices_due(setup(), not_its_predecessor, [], T) == {}
    someone_looking = settled(6, neighbour(9, State.FREE, NO_LABEL, heard_tick=T), held={8: LONG_VACANT})
    assert healing.notices_due(setup(), someone_looking, [], T) == {}  # a robot looking for a label will fill it


def test_a_robot_new_at_its_label_sends_no_notice_of_its_own() -> None:
    # what it heard held before it came here was heard from elsewhere
    s = replace(settled(6, held={8: LONG_VACANT}), label_tick=T - NOTICE_AFTER)
    assert healing.notices_due(setup(), s, [], T) == {}
    fw = firmware(settled(5, joined_neighbour(6, 3)))
    tick(fw, T, beacon(6, State.JOINED, 3))
    entered = enter(setup(), fw.state_value, State.ASKING, decide(setup(), fw.state_value, Heard(), T, 1.0), T)
    assert entered.label_tick == T  # any change of label starts the listening time afresh


def test_a_notice_is_relayed_with_one_hop_less_until_none_is_left_or_the_label_is_heard_held() -> None:
    s = settled(3, joined_neighbour(6, 1), held={5: T})  # (label 5 held: we send none of our own)
    assert healing.notices_due(setup(), s, [(8, 2)], T) == {8: 1}
    assert healing.notices_due(setup(), s, [(8, 1), (8, 2)], T) == {8: 1}  # the best of several copies
    assert healing.notices_due(setup(), s, [(8, 0)], T) == {}
    assert healing.notices_due(setup(), s, [(3, 2)], T) == {}  # never for our own label
    held_here = settled(3, joined_neighbour(6, 1), held={8: JUST_NOW, 5: T})
    assert healing.notices_due(setup(), held_here, [(8, 2)], T) == {}  # stale: the label is held again


def test_a_leaf_hearing_a_notice_for_a_lower_label_gives_its_own_up_and_leaves_it_alone_for_a_while() -> None:
    s = joined(9, joined_neighbour(6, 7))
    d = decide(setup(), s, Heard(vacancy_notices=[(8, 0)]), T, 1.0)
    assert d.conditions == Conditions.of(Condition.VACANCY_NOTICED)
    free = enter(setup(), s, State.FREE, d, T)
    assert free.state is State.FREE and free.label == NO_LABEL
    assert free.refused_until == {9: T + PARAMS.noticed_leave_wait}  # a Free robot looks for the lower label first


def test_a_notice_moves_no_robot_with_a_successor_held_a_lower_label_or_one_that_hears_the_label_held() -> None:
    not_a_leaf = joined(7, joined_neighbour(6, 5), held={9: T})
    assert healing.move(setup(), not_a_leaf, T, [(6, 0)]) is None
    lower = joined(7, joined_neighbour(6, 5))
    assert healing.move(setup(), lower, T, [(8, 0)]) is None
    hears_it_held = joined(9, joined_neighbour(6, 7), held={8: JUST_NOW})
    assert healing.move(setup(), hears_it_held, T, [(8, 0)]) is None
    label_1 = joined(1, joined_neighbour(6, 0))
    assert healing.move(setup(), label_1, T, [(1, 0)]) is None


def test_notices_go_out_on_the_air() -> None:
    fw = firmware(settled(3, joined_neighbour(6, 1), held={5: T}))
    out = tick(fw, T, beacon(6, State.JOINED, 1), heard(7, radio.VacancyNotice(8, 2)))
    assert radio.VacancyNotice(8, 1) in sent(out)
    assert fw.state_value.noticed == {8: T}
    again = tick(fw, T + 1, beacon(6, State.JOINED, 1), heard(7, radio.VacancyNotice(8, 2)))
    assert not any(isinstance(m, radio.VacancyNotice) for m in sent(again))


def test_a_successor_label_never_held_is_noticed_too() -> None:
    # robot at 6, long settled; label 8 never heard held. In a forest robots to spare may be Free in another tree;
    # with one station a robot that died while the pattern formed leaves the label the last robot would have taken
    # (chaos, c-9 seed 41246 kill=1@551: labels 1-7 and 9 held for ever, never 8)
    s = settled(6, joined_neighbour(6, 4))
    assert healing.notices_due(setup(), s, [], T) == {8: HOPS}
    just_came = replace(s, label_tick=T - NOTICE_AFTER)
    assert healing.notices_due(setup(), just_came, [], T) == {}  # counted from when we took our label
    held = settled(6, joined_neighbour(6, 4), held={8: JUST_NOW})
    assert healing.notices_due(setup(), held, [], T) == {}


def test_a_joined_robot_that_has_not_heard_its_predecessors_label_held_for_a_minute_goes_free() -> None:
    # chaos, c-9 seed 85854: robot 6 Joined label 9 guided by a label 7 that stood 330 cm from its place (delayed
    # frames displaced that branch); label 7 moved to its place, out of robot 6's range, and robot 6 stayed Joined
    # there, never exchanging, until it ran empty. Nobody holds our predecessor's label within our range: lost
    gone = PARAMS.predecessor_gone_timeout
    s = joined(9, joined_neighbour(6, 5), held={7: T - gone})
    assert not healing.predecessor_gone(setup(), s, T)
    assert healing.predecessor_gone(setup(), s, T + 1)
    d = decide(setup(), s, Heard(), T + 1, 1.0)
    assert d.conditions == Conditions.of(Condition.PREDECESSOR_LOST)
    assert enter(setup(), s, State.FREE, d, T + 1).label == NO_LABEL
    never_heard = replace(joined(9), label_tick=T)  # counted from when we took our label
    assert not healing.predecessor_gone(setup(), never_heard, T + gone)
    assert healing.predecessor_gone(setup(), never_heard, T + gone + 1)
    off = setup(params=replace(PARAMS, predecessor_gone_timeout=0))  # 0: never
    assert not healing.predecessor_gone(off, s, T + 10 * gone)
