"""What a tick decides, as pure functions of a hand-built state: conditions, replies, the chosen label and partner."""

from __future__ import annotations

from dataclasses import replace

from agent.decide import (
    answer_applications,
    answer_exchange_requests,
    asks_to_exchange,
    condition,
    decide,
    deny_exchange_requests,
)
from agent.fsm import NO_LABEL, Condition, Conditions, State
from agent.params import for_gauge
from agent.sense import Heard
from agent.state import FirmwareState
from protocol import radio
from tests.agent.builders import PARAMS, STATION, TREE, joined, neighbour, setup, table

T = 100


# ---------------------------------------------------------------------------------------- Free: condition (1)
def pattern_with_1_joined_and_2_joining() -> FirmwareState:
    return FirmwareState(
        neighbours=table(
            neighbour(0, State.JOINED, 0), neighbour(7, State.JOINED, 1), neighbour(8, State.JOINING, 2, heard_tick=T)
        )
    )


def test_free_robot_picks_the_lowest_free_label_whose_predecessor_is_joined() -> None:
    s = pattern_with_1_joined_and_2_joining()
    d = decide(setup(), s, Heard(), T, 1.0)
    assert d.conditions == Conditions.of(Condition.GOT_PROPER_LABEL)
    assert d.candidate_label == 3  # 1 and 2 are held; 4 hangs on 2, which is only Joining
    assert d.replies == () and d.granted is None


def test_free_robot_skips_a_label_refused_to_it_until_the_refusal_expires() -> None:
    s = replace(pattern_with_1_joined_and_2_joining(), refused_until={3: T + 1})
    assert decide(setup(), s, Heard(), T, 1.0).candidate_label == NO_LABEL
    assert decide(setup(), s, Heard(), T + 1, 1.0).candidate_label == 3


def test_free_robot_listens_first_and_respects_its_back_off() -> None:
    s = replace(pattern_with_1_joined_and_2_joining(), entered_tick=T)
    listening = decide(setup(), s, Heard(), T + PARAMS.label_search_wait - 1, 1.0)
    assert listening.conditions == Conditions.of() and listening.candidate_label == NO_LABEL
    assert decide(setup(), s, Heard(), T + PARAMS.label_search_wait, 1.0).candidate_label == 3
    backing_off = replace(s, retry_after_tick=T + 40)
    assert decide(setup(), backing_off, Heard(), T + 39, 1.0).candidate_label == NO_LABEL
    assert decide(setup(), backing_off, Heard(), T + 40, 1.0).candidate_label == 3


# ---------------------------------------------------------------------------------------- exchange requests
ON_THE_PAD = neighbour(STATION, State.JOINED, 0, range_cm=5.0)  # the station label 1's holder hears: it guides


def test_predecessor_approves_the_weakest_requester_and_denies_the_others() -> None:
    s = joined(1, ON_THE_PAD, neighbour(8, State.UP_ASKING, 2, 0.4), neighbour(9, State.UP_ASKING, 3, 0.3))
    heard = Heard(exchange_requests=[(8, 2, 0.4), (9, 3, 0.3), (4, 7, 0.1)])  # label 7 is not our successor
    d = decide(setup(), s, heard, T, soc=0.95)
    assert d.conditions == Conditions.of(Condition.EXCHANGE_GRANTED)
    assert d.replies == (radio.ExchangeApprove(3, 9), radio.ExchangeDeny(2, 8))
    assert (d.candidate_label, d.partner_id) == (3, 9)
    assert (s.state, s.label, s.partner_id) == (State.JOINED, 1, -1)  # deciding changed nothing


def test_robot_on_the_station_denies_until_charged_past_the_upper_threshold() -> None:
    s = joined(1, neighbour(8, State.UP_ASKING, 2, 0.4))
    replies, grant = answer_exchange_requests(setup(), s, [(8, 2, 0.4)], PARAMS.upper_threshold_soc)
    assert replies == (radio.ExchangeDeny(2, 8),) and grant is None


def test_predecessor_off_the_station_needs_its_own_joined_predecessor_to_guide_the_robot_going_up() -> None:
    requester = neighbour(8, State.UP_ASKING, 4, 0.3)
    replies, grant = answer_exchange_requests(setup(), joined(2, requester), [(8, 4, 0.3)], 0.6)
    assert replies == (radio.ExchangeDeny(4, 8),) and grant is None
    s = joined(2, requester, neighbour(3, State.JOINED, 1, 0.9))
    replies, grant = answer_exchange_requests(setup(), s, [(8, 4, 0.3)], 0.6)
    assert (
        replies == (radio.ExchangeApprove(4, 8),) and grant is not None and (grant.requester_id, grant.label) == (8, 4)
    )


def test_predecessor_with_a_busy_successor_denies() -> None:
    for busy in (State.JOINING, State.GO_UP, State.GO_DOWN):
        s = joined(1, neighbour(8, State.UP_ASKING, 2, 0.4), neighbour(9, busy, 3))
        replies, grant = answer_exchange_requests(setup(), s, [(8, 2, 0.4)], 0.95)
        assert replies == (radio.ExchangeDeny(2, 8),) and grant is None, busy


def test_pending_deployment_denies_an_exchange_request() -> None:
    """A predecessor with a free successor label and a Free or Asking robot in earshot stays to guide it."""
    requester = neighbour(8, State.UP_ASKING, 2, 0.4)
    request = [(8, 2, 0.4)]
    for searching in (State.FREE, State.ASKING):
        s = joined(1, ON_THE_PAD, requester, neighbour(9, searching, 3 if searching is State.ASKING else NO_LABEL))
        replies, grant = answer_exchange_requests(setup(), s, request, 0.95)
        assert replies == (radio.ExchangeDeny(2, 8),) and grant is None, searching
    # nobody looking for a label, or no successor label free: the exchange goes ahead
    no_one_searching = joined(1, ON_THE_PAD, requester)
    all_held = joined(1, ON_THE_PAD, requester, neighbour(9, State.JOINED, 3), neighbour(10, State.FREE))
    for s in (no_one_searching, all_held):
        replies, grant = answer_exchange_requests(setup(), s, request, 0.95)
        assert replies == (radio.ExchangeApprove(2, 8),) and grant is not None


def test_the_station_denies_every_request_for_its_successor_in_order() -> None:
    station = FirmwareState(neighbours=table(), state=State.JOINED, label=0, error_angle_rad=0.0)
    requests = [(8, 1, 0.4), (9, 1, 0.2), (4, 2, 0.1)]
    assert deny_exchange_requests(TREE, station, requests) == (radio.ExchangeDeny(1, 9), radio.ExchangeDeny(1, 8))


# ---------------------------------------------------------------------------------------- applications
def test_go_down_applicant_is_confirmed_first_and_the_others_rejected_without_touching_the_state() -> None:
    s = joined(1)
    replies, granted = answer_applications(setup(), s, [(6, 2, False), (9, 2, True), (4, 8, False)], T, True)
    assert replies == (radio.LabelConfirm(2, 9), radio.LabelReject(2, 6))  # label 8 is not our successor
    assert granted == {2: (9, T)} and s.granted == {}


def test_a_confirmed_label_stays_promised_for_the_reply_timeout() -> None:
    s = replace(joined(1), granted={2: (9, T)})
    later = T + PARAMS.reply_timeout
    assert answer_applications(setup(), s, [(6, 2, False)], later, True) == ((radio.LabelReject(2, 6),), None)
    assert answer_applications(setup(), s, [(9, 2, False)], later, True)[0] == (radio.LabelConfirm(2, 9),)
    replies, granted = answer_applications(setup(), s, [(6, 2, False)], later + 1, True)
    assert replies == (radio.LabelConfirm(2, 6),) and granted == {2: (6, later + 1)}


def test_a_label_another_robot_announces_is_not_given_away() -> None:
    s = joined(1, neighbour(7, State.JOINED, 2))
    assert answer_applications(setup(), s, [(6, 2, False)], T, True) == ((radio.LabelReject(2, 6),), None)
    assert answer_applications(setup(), s, [(7, 2, True)], T, True)[0] == (radio.LabelConfirm(2, 7),)


def test_label_1_cut_off_from_the_station_denies_an_exchange() -> None:
    # chaos, c-9 seed 38002: partitioned with robot 8 on the pad but not the station, robot 9 went up to label 1
    # unguided, went Free and had to find a label again from the tail after the heal (min SoC 0.22)
    request = [(8, 2, 0.4)]
    replies, grant = answer_exchange_requests(setup(), joined(1, neighbour(8, State.UP_ASKING, 2, 0.4)), request, 0.95)
    assert replies == (radio.ExchangeDeny(2, 8),) and grant is None
    s = joined(1, ON_THE_PAD, neighbour(8, State.UP_ASKING, 2, 0.4))
    assert answer_exchange_requests(setup(), s, request, 0.95)[1] is not None


def test_a_predecessor_that_is_not_accepting_rejects_every_application() -> None:
    s = joined(1)
    assert answer_applications(setup(), s, [(6, 2, False)], T, False) == ((radio.LabelReject(2, 6),), None)
    # in decide: a robot that approves an exchange this tick does not also confirm an application
    heard = Heard(applications=[(6, 3, False)], exchange_requests=[(8, 2, 0.4)])
    d = decide(setup(), joined(1, ON_THE_PAD, neighbour(8, State.UP_ASKING, 2, 0.4)), heard, T, 0.95)
    assert d.replies == (radio.ExchangeApprove(2, 8), radio.LabelReject(3, 6)) and d.granted is None


# ---------------------------------------------------------------------------------------- condition (8) and the rest
IN_NEED = 0.52  # in need and urgent: the station robot, past the upper threshold, gives way (agent.exchange)


def test_a_joined_robot_asks_only_with_a_joined_predecessor_that_would_agree() -> None:
    pred = neighbour(3, State.JOINED, 1, 0.95)
    assert asks_to_exchange(setup(), joined(2, pred), T, IN_NEED)
    assert not asks_to_exchange(setup(), joined(2, replace(pred, state=int(State.UP_ASKING))), T, IN_NEED)
    assert not asks_to_exchange(setup(), joined(2, replace(pred, soc=PARAMS.upper_threshold_soc)), T, IN_NEED)
    assert not asks_to_exchange(setup(), replace(joined(2, pred), retry_after_tick=T + 1), T, IN_NEED)
    assert not asks_to_exchange(setup(), joined(2, pred, neighbour(8, State.JOINING, 4)), T, IN_NEED)
    station_robot = joined(1, neighbour(0, State.JOINED, 0, 1.0))
    assert not asks_to_exchange(setup(), station_robot, T, 0.1)  # label 1 is where the charge is


def test_on_the_linear_gauge_a_joined_robot_in_a_queue_for_the_charger_asks_sooner() -> None:
    """Label 4 (2 hops) at 0.73 with a full predecessor is not in need alone; on the linear gauge, with the robots
    it hears in the pattern as low as it, the charger has to serve them first, and it is. The reference battery's
    tuning does not count the queue."""
    soc, linear = 0.73, setup(params=for_gauge("linear"))
    pred = neighbour(3, State.JOINED, 2, 0.99)
    station_robot = neighbour(2, State.JOINED, 1, soc)  # on the station: it charges already, it does not count
    assert not asks_to_exchange(linear, joined(4, pred, station_robot), T, soc)
    queue = [neighbour(10 + i, State.JOINED, 5 + i, soc) for i in range(4)]
    assert asks_to_exchange(linear, joined(4, pred, station_robot, *queue), T, soc)
    assert not asks_to_exchange(setup(), joined(4, pred, station_robot, *queue), T, soc)
    free = [replace(n, state=int(State.FREE), label=NO_LABEL) for n in queue]  # not in the pattern: no queue
    assert not asks_to_exchange(linear, joined(4, pred, station_robot, *free), T, soc)


def test_asking_and_up_asking_give_up_after_the_reply_timeout() -> None:
    for state, given_up in ((State.ASKING, Condition.LABEL_REJECTED), (State.UP_ASKING, Condition.EXCHANGE_DENIED)):
        s = FirmwareState(neighbours=table(), state=state, label=2, target_label=2, entered_tick=T)
        assert condition(setup(), s, Heard(), T + PARAMS.reply_timeout, 1.0) is None
        assert condition(setup(), s, Heard(), T + PARAMS.reply_timeout + 1, 1.0) is given_up


def test_replies_to_our_own_application_or_request_drive_asking_and_up_asking() -> None:
    asking = FirmwareState(neighbours=table(), state=State.ASKING, target_label=2, entered_tick=T)
    assert condition(setup(), asking, Heard(label_reply=True), T + 1, 1.0) is Condition.LABEL_ACCEPTED
    assert condition(setup(), asking, Heard(label_reply=False), T + 1, 1.0) is Condition.LABEL_REJECTED
    up_asking = FirmwareState(neighbours=table(), state=State.UP_ASKING, label=2, entered_tick=T)
    assert condition(setup(), up_asking, Heard(exchange_reply=True), T + 1, 1.0) is Condition.EXCHANGE_APPROVED
    assert condition(setup(), up_asking, Heard(exchange_reply=False), T + 1, 1.0) is Condition.EXCHANGE_DENIED


def test_go_down_conditions() -> None:
    def go_down(partner_label: int, heard_tick: int) -> FirmwareState:
        partner = neighbour(8, State.GO_UP, partner_label, heard_tick=heard_tick)
        return FirmwareState(
            neighbours=table(partner), state=State.GO_DOWN, target_label=2, old_label=1, partner_id=8, entered_tick=T
        )

    later = T + PARAMS.reply_timeout + 1
    assert (
        condition(setup(), go_down(1, later), Heard(label_reply=True), later, 1.0) is Condition.SUCCESSOR_TAKING_PLACE
    )
    assert condition(setup(), go_down(1, later), Heard(), later, 1.0) is None  # it went up: wait for our confirmation
    assert condition(setup(), go_down(2, later), Heard(), later, 1.0) is Condition.EXCHANGE_ABORTED
    stale = later - PARAMS.godown_wait - 1
    assert condition(setup(), go_down(1, stale), Heard(), later, 1.0) is Condition.GODOWN_LOST
