"""The FSM as data: names match the enum, every Table II condition drives its transition, nothing else moves."""

from __future__ import annotations

import itertools

from agent.fsm import HOLDING, STATE_NAMES, TRANSITIONS, Condition, Conditions, State, holding, step

PAPER_STATE_NAMES = ["Free", "Asking", "Joining", "Joined", "UpAsking", "GoUp", "GoDown"]

# Table II index -> (from, to), read off the paper's Fig. 3 and Section IV-B/C.
TABLE_II = {
    1: (State.FREE, State.ASKING),
    2: (State.ASKING, State.FREE),
    3: (State.ASKING, State.JOINING),
    4: (State.JOINING, State.ASKING),
    5: (State.JOINING, State.JOINED),
    6: (State.UP_ASKING, State.GO_UP),
    7: (State.GO_DOWN, State.JOINING),
    8: (State.JOINED, State.UP_ASKING),
    9: (State.UP_ASKING, State.JOINED),
    10: (State.JOINED, State.GO_DOWN),
    11: (State.GO_UP, State.JOINED),
}


def test_state_names_match_the_enum() -> None:
    assert [STATE_NAMES[s] for s in State] == PAPER_STATE_NAMES
    assert [s.value for s in State] == list(range(7))
    for state in State:
        assert STATE_NAMES[state].lower() == state.name.replace("_", "").lower()


def test_every_table_ii_condition_drives_its_transition() -> None:
    for index, (src, dst) in TABLE_II.items():
        assert step(src, Conditions.of(Condition(index))) is dst, f"condition ({index})"


def test_no_condition_moves_a_state_that_has_no_row_for_it() -> None:
    rows = {(src, cond): dst for src, cond, dst in TRANSITIONS}
    for state, cond in itertools.product(State, Condition):
        expected = rows.get((state, cond), state)
        assert step(state, Conditions.of(cond)) is expected


def test_no_condition_keeps_the_state() -> None:
    for state in State:
        assert step(state, Conditions.of()) is state


def test_exchange_granted_wins_over_own_exchange_wish() -> None:
    both = Conditions.of(Condition.EXCHANGE_GRANTED, Condition.LESS_ENERGY_THAN_PREDECESSOR)
    assert step(State.JOINED, both) is State.GO_DOWN


RECOVERY_ROWS = {
    (State.GO_UP, Condition.PREDECESSOR_LOST, State.ASKING),
    (State.GO_DOWN, Condition.GODOWN_LOST, State.FREE),
    (State.GO_DOWN, Condition.EXCHANGE_ABORTED, State.JOINED),
}

HEALING_ROWS = {
    (State.JOINED, Condition.PREDECESSOR_VACANT, State.ASKING),  # move up into a vacant label
    (State.JOINED, Condition.LOWER_LABEL_VACANT, State.ASKING),  # a leaf fills a lower vacant label
    (State.ASKING, Condition.MOVE_REFUSED, State.JOINED),  # refused: keep the label we hold
    (State.JOINED, Condition.DUPLICATE_LABEL, State.FREE),  # another robot keeps our label: give it up
    (State.JOINING, Condition.MOVE_DUPLICATED, State.ASKING),  # ... having moved from a label: apply for it again
    (State.JOINING, Condition.DUPLICATE_LABEL, State.FREE),  # ... in any state that claims a label
    (State.UP_ASKING, Condition.DUPLICATE_LABEL, State.FREE),
    (State.GO_UP, Condition.DUPLICATE_LABEL, State.FREE),
    (State.JOINED, Condition.VACANCY_NOTICED, State.FREE),  # a leaf hears of a lower label vacant far off
    (State.JOINED, Condition.PREDECESSOR_LOST, State.FREE),  # nobody holds our predecessor's label: we are lost
}


def test_recovery_and_healing_rows_are_the_only_extra_rows() -> None:
    table = {(src, dst) for src, dst in TABLE_II.values()}
    # a row is extra if Table II has no such transition, or if a condition not in Table II drives it
    extra = {(src, cond, dst) for src, cond, dst in TRANSITIONS if (src, dst) not in table or cond > max(TABLE_II)}
    assert extra == RECOVERY_ROWS | HEALING_ROWS


def test_every_healing_condition_drives_its_row() -> None:
    for src, cond, dst in HEALING_ROWS:
        assert step(src, Conditions.of(cond)) is dst, cond


def test_an_exchange_granted_to_a_successor_wins_over_a_healing_move() -> None:
    for heal in (Condition.PREDECESSOR_VACANT, Condition.LOWER_LABEL_VACANT, Condition.DUPLICATE_LABEL):
        assert step(State.JOINED, Conditions.of(Condition.EXCHANGE_GRANTED, heal)) is State.GO_DOWN


def test_a_refused_move_and_a_refused_application_lead_to_different_states() -> None:
    assert step(State.ASKING, Conditions.of(Condition.MOVE_REFUSED)) is State.JOINED
    assert step(State.ASKING, Conditions.of(Condition.LABEL_REJECTED)) is State.FREE


def test_holding_is_membership_of_holding_for_any_int_state() -> None:
    # a neighbour's state is a plain int from its beacon (-1 while none was heard); holding() compares it natively
    for state in range(-3, 12):
        assert holding(state) is (state in HOLDING), state
    assert [s for s in State if holding(int(s))] == sorted(HOLDING)
