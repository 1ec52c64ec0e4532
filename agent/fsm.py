"""The behaviour FSM of the paper's Section IV, as data plus one pure step function.

Theory of operation (after crazyflie-firmware's supervisor). The firmware (:mod:`agent.decide`) gathers the conditions
that hold into a :class:`Conditions`: the eleven of Table II, two recovery and six healing conditions. :func:`step`
then looks the current state up in :data:`TRANSITIONS` and takes the first row whose condition holds. Nothing here reads
inputs or keeps state.

Table II of the paper, and the transition each condition drives (Fig. 3):

====  ==============================================================  ===========================
 (1)  Get a proper label                                              Free      -> Asking
 (2)  Label application is rejected (or unanswered)                   Asking    -> Free
 (3)  Label application is accepted                                   Asking    -> Joining
 (4)  Communication with predecessor is lost for a while              Joining   -> Asking
 (5)  Arrived at the target position                                  Joining   -> Joined
 (6)  Application to start the exchange process is approved           UpAsking  -> GoUp
 (7)  A successor is taking the place of its predecessor              GoDown    -> Joining
 (8)  Robot has less energy than its predecessor or the lower threshold  Joined -> UpAsking
 (9)  The exchange process is denied (or unanswered)                  UpAsking  -> Joined
(10)  The exchange process is approved (by this robot, for a successor)  Joined -> GoDown
(11)  Arrived at the target position (going up)                      GoUp      -> Joined
====  ==============================================================  ===========================

Row (8) is the paper's wording; the energy rule the firmware applies is :func:`agent.exchange.wants_exchange`.

Three recovery rows are not in Table II; without them a robot could wait forever after losing a peer or a frame:

- GoUp + (4) -> Asking: re-apply for the label it was going up to;
- GoDown + ``GODOWN_LOST`` (12) -> Free: the robot that was taking our place is gone;
- GoDown + ``EXCHANGE_ABORTED`` (13) -> Joined: the successor we approved never went up (our approval crossed its
  time-out, say), so we keep our place.

The station never leaves Joined: it takes no FSM step at all (:mod:`agent.firmware`).

Seven healing rows handle a lost robot, which the paper leaves to future work (:mod:`agent.healing` says when a label is
*vacant*):

- Joined + ``PREDECESSOR_VACANT`` (14) -> Asking: move up, applying for the nearest vacant label above us whose own
  predecessor is Joined;
- Joined + ``LOWER_LABEL_VACANT`` (15) -> Asking: a leaf fills a lower vacant label, so the hole drifts to the highest
  label and the swarm holds the tree's prefix;
- Asking + ``MOVE_REFUSED`` (16) -> Joined: that application was rejected or unanswered, so we keep the label we hold
  (or, having lost our way going up, take back the label we came from);
- Joined + ``DUPLICATE_LABEL`` (17) -> Free: another robot is Joined at our label too (after a partition or a pause,
  say) and keeps it (it has less energy, or as much and a lower id), so we give it up and look for a free label;
  (condition 17 also takes a Joining, UpAsking or GoUp robot to Free: of two robots that claim one label, in any
  state, one keeps it, :func:`agent.healing.keeps_label`);
- Joined + ``VACANCY_NOTICED`` (18) -> Free: a leaf hears a vacancy notice for a label lower than its own, out of its
  earshot. It gives its label up, and as a Free robot finds the lowest free label.
- Joining + ``MOVE_DUPLICATED`` (19) -> Asking: condition 17 for a robot that left a label it held to move (for a
  vacancy, or up in an exchange and lost its way) and was confirmed: it applies again for the label it left, likely
  still vacant, rather than going Free (refused, it goes Free);
- Joined + ``PREDECESSOR_LOST`` (4) -> Free: nobody has been heard holding our predecessor's label for
  ``predecessor_gone_timeout`` ticks (60 s; a Joining robot waits 5 s). A robot in place always hears its
  predecessor, so we are not where we think we are (we arrived by a displaced guide, say): we find a label again.

Conditions (5) and (11), "arrived", also hold for a robot blocked short of its target, say by a dead robot's body
(:mod:`agent.healing`).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import Final

NO_LABEL: Final = -1


class State(IntEnum):
    FREE = 0
    ASKING = 1
    JOINING = 2
    JOINED = 3
    UP_ASKING = 4
    GO_UP = 5
    GO_DOWN = 6


HOLDING: Final = frozenset({State.JOINING, State.JOINED, State.UP_ASKING, State.GO_UP, State.GO_DOWN})
"""The states whose beacon says the robot occupies the label it announces."""

_HOLDING_LOW: Final = int(State.JOINING)  # HOLDING is the states from Joining to GoDown, as ints
_HOLDING_HIGH: Final = int(State.GO_DOWN)


def holding(state: int) -> bool:
    """``state in HOLDING`` for a state as a plain int (a neighbour's, from its beacon; -1 unheard): two integer
    comparisons when compiled, where a look-up in the frozenset hashes a boxed int."""
    return _HOLDING_LOW <= state <= _HOLDING_HIGH


STATE_NAMES: dict[State, str] = {
    State.FREE: "Free",
    State.ASKING: "Asking",
    State.JOINING: "Joining",
    State.JOINED: "Joined",
    State.UP_ASKING: "UpAsking",
    State.GO_UP: "GoUp",
    State.GO_DOWN: "GoDown",
}
"""The paper's names for the states (Section IV-A)."""


class Condition(IntEnum):
    """Table II's eleven conditions, numbered as in the paper, plus the recovery and healing conditions."""

    GOT_PROPER_LABEL = 1
    LABEL_REJECTED = 2
    LABEL_ACCEPTED = 3
    PREDECESSOR_LOST = 4
    ARRIVED = 5
    EXCHANGE_APPROVED = 6
    SUCCESSOR_TAKING_PLACE = 7
    LESS_ENERGY_THAN_PREDECESSOR = 8
    EXCHANGE_DENIED = 9
    EXCHANGE_GRANTED = 10
    ARRIVED_UP = 11
    GODOWN_LOST = 12  # recovery, not in Table II
    EXCHANGE_ABORTED = 13  # recovery, not in Table II
    PREDECESSOR_VACANT = 14  # healing: move up into a vacant label above us
    LOWER_LABEL_VACANT = 15  # healing: a leaf fills a lower vacant label
    MOVE_REFUSED = 16  # healing: our application to move was rejected or unanswered; we keep our label
    DUPLICATE_LABEL = 17  # healing: another robot claims our label too and keeps it; we give it up
    VACANCY_NOTICED = 18  # healing: a leaf hears of a lower label vacant beyond its earshot; it gives its own up
    MOVE_DUPLICATED = 19  # healing: the label we moved to is another's, who keeps it; we go back to the one we left


@dataclass(frozen=True, slots=True)
class Conditions:
    """The set of conditions that hold at one tick."""

    holding: frozenset[Condition]

    @staticmethod
    def of(*conditions: Condition) -> Conditions:
        return Conditions(frozenset(conditions))


TRANSITIONS: tuple[tuple[State, Condition, State], ...] = (
    # deployment path
    (State.FREE, Condition.GOT_PROPER_LABEL, State.ASKING),
    (State.ASKING, Condition.LABEL_ACCEPTED, State.JOINING),
    (State.ASKING, Condition.LABEL_REJECTED, State.FREE),
    (State.JOINING, Condition.ARRIVED, State.JOINED),
    (State.JOINING, Condition.PREDECESSOR_LOST, State.ASKING),
    # charging path: go up
    (State.JOINED, Condition.EXCHANGE_GRANTED, State.GO_DOWN),
    (State.JOINED, Condition.LESS_ENERGY_THAN_PREDECESSOR, State.UP_ASKING),
    (State.UP_ASKING, Condition.EXCHANGE_APPROVED, State.GO_UP),
    (State.UP_ASKING, Condition.EXCHANGE_DENIED, State.JOINED),
    (State.GO_UP, Condition.ARRIVED_UP, State.JOINED),
    (State.GO_UP, Condition.PREDECESSOR_LOST, State.ASKING),
    # charging path: go down
    (State.GO_DOWN, Condition.SUCCESSOR_TAKING_PLACE, State.JOINING),
    (State.GO_DOWN, Condition.GODOWN_LOST, State.FREE),
    (State.GO_DOWN, Condition.EXCHANGE_ABORTED, State.JOINED),
    # healing: a label whose holder is gone is filled from below
    (State.JOINED, Condition.PREDECESSOR_VACANT, State.ASKING),
    (State.JOINED, Condition.LOWER_LABEL_VACANT, State.ASKING),
    (State.ASKING, Condition.MOVE_REFUSED, State.JOINED),
    (State.JOINED, Condition.DUPLICATE_LABEL, State.FREE),
    (State.JOINED, Condition.VACANCY_NOTICED, State.FREE),
    (State.JOINED, Condition.PREDECESSOR_LOST, State.FREE),
    # healing: two robots that claim one label, whatever their states, leave it to one (agent.healing.keeps_label)
    (State.JOINING, Condition.MOVE_DUPLICATED, State.ASKING),
    (State.JOINING, Condition.DUPLICATE_LABEL, State.FREE),
    (State.UP_ASKING, Condition.DUPLICATE_LABEL, State.FREE),
    (State.GO_UP, Condition.DUPLICATE_LABEL, State.FREE),
)
"""Rows in priority order: for a state, the first row whose condition holds is taken."""

_ROWS_BY_STATE: Final[dict[State, tuple[tuple[Condition, State], ...]]] = {
    state: tuple((cond, dst) for src, cond, dst in TRANSITIONS if src is state) for state in State
}


def step(state: State, conditions: Conditions) -> State:
    """The pure transition function: the next state given the conditions that hold now."""
    holding = conditions.holding
    for condition, destination in _ROWS_BY_STATE[state]:
        if condition in holding:
            return destination
    return state
