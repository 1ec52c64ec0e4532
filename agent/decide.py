"""Decide: what one tick concludes, as a :class:`Decision` value (paper Table II and Section IV-C).

:func:`decide` reads the state value and what was heard, and changes nothing. Its :class:`Decision` holds the conditions
of Table II that hold (for :func:`agent.fsm.step`), the replies this robot owes as a predecessor, and the successor
labels it has confirmed. It also holds what an entry action will need: the proper label a Free robot applies for, the
successor whose exchange a Joined robot approved, or the vacant label a Joined robot applies for. That last one is
healing's (:mod:`agent.healing`), and goes before any exchange wish of the robot's own. Last come the vacancy notices a
Joined robot sends or relays.

Theory of operation. As a predecessor, a robot confirms one applicant per successor label, GoDown applicants first, then
by id. It does so while it is Joined and not handing over its own place; a GoUp robot near the place it takes confirms
its partner going down. It approves at most one exchange request per tick, the weakest requester's. It approves only
while it is Joined, its successors hold still, someone can guide the robot going up (its own Joined predecessor: at
label 1 the station, which a partition can cut off), and no Free or Asking robot is about to take a free successor
label. The station gives the same answers, but denies every exchange.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Final

from agent import healing
from agent.estimate import arrived, taking_place, target_shared
from agent.exchange import grants_exchange, queued_with, wants_exchange
from agent.fsm import HOLDING, NO_LABEL, Condition, Conditions, State
from agent.neighbours import Neighbour
from agent.sense import Heard
from agent.state import FirmwareState, Setup
from agent.tree import Tree
from protocol import radio

BUSY_SUCCESSOR: Final = (State.JOINING, State.GO_UP, State.GO_DOWN)  # a successor in these blocks exchanges
JOINED: Final = int(State.JOINED)  # a neighbour's state is a plain int: compared with an int, natively when compiled
QUEUEING: Final = (State.JOINED, State.UP_ASKING, State.GO_UP)  # a robot in these holds or climbs to a label: it queues

Granted = Mapping[int, tuple[int, int]]  # successor label -> (applicant id, tick confirmed)


@dataclass(frozen=True, slots=True)
class ExchangeGrant:
    """The exchange request a predecessor approved: who takes its place, and the label that robot leaves."""

    requester_id: int
    label: int


@dataclass(frozen=True, slots=True)
class Decision:
    """What one tick concludes."""

    conditions: Conditions
    replies: tuple[radio.Message, ...] = ()  # as predecessor, in the order they go out
    granted: Granted | None = None  # the successor labels confirmed, when this tick confirmed any (else unchanged)
    # Free: the proper label to apply for. Joined: the label of the approved successor, or the vacant label to
    # apply for (healing)
    candidate_label: int = NO_LABEL
    partner_id: int = -1  # Joined: the successor approved to take our place. UpAsking: the predecessor that approved
    notices: tuple[radio.Message, ...] = ()  # Joined: the vacancy notices we send or relay (agent.healing)
    noticed: Mapping[int, int] | None = None  # when notices go out: the new record of when each label's went out


NOTHING: Final = Decision(Conditions.of())
"""The decision of most ticks: no condition holds, nothing to answer."""


def decide(setup: Setup, s: FirmwareState, heard: Heard, t: int, soc: float) -> Decision:
    """The conditions, replies and choices of tick ``t`` for a robot (not the station) in state ``s``."""
    replies, grant = answer_exchange_requests(setup, s, heard.exchange_requests, soc)
    applications = heard.applications
    if s.state is State.GO_UP:  # near the place we take, we confirm our partner's application to go down
        accepting = taking_place(setup.tree, setup.params, s, t)
        applications = [a for a in applications if a[0] == s.partner_id] if accepting else []
    else:
        accepting = s.state is State.JOINED and grant is None
    confirmations, granted = answer_applications(setup, s, applications, t, accepting)
    replies += confirmations
    if grant is not None:  # condition (10): the successor we approved takes our place, we go down to its label
        return Decision(Conditions.of(Condition.EXCHANGE_GRANTED), replies, granted, grant.label, grant.requester_id)
    if s.state is State.FREE:
        candidate = candidate_label(setup, s, t)
        holds = Condition.GOT_PROPER_LABEL if candidate != NO_LABEL else None
    elif healing.duplicated(setup, s, soc):  # condition (17), whatever state claims the label: we give it up
        candidate, holds = NO_LABEL, Condition.DUPLICATE_LABEL
        if s.state is State.JOINING and s.old_label != NO_LABEL and setup.params.back_when_move_duplicated:
            holds = Condition.MOVE_DUPLICATED  # (19): moved from a label of ours: back to it
    elif s.state is State.JOINED and healing.predecessor_gone(setup, s, t):  # (4): not where we think we are
        candidate, holds = NO_LABEL, Condition.PREDECESSOR_LOST
    elif s.state is State.JOINED and (move := healing.move(setup, s, t, heard.vacancy_notices)) is not None:
        holds, candidate = move  # conditions (14), (15), (18): healing goes before any exchange
    else:
        candidate, holds = NO_LABEL, condition(setup, s, heard, t, soc)
    notices: tuple[radio.Message, ...] = ()
    noticed: Mapping[int, int] | None = None
    if s.state is State.JOINED and (due := healing.notices_due(setup, s, heard.vacancy_notices, t)):
        notices = tuple(radio.VacancyNotice(label, hops) for label, hops in due.items())
        noticed = {**s.noticed, **dict.fromkeys(due, t)}
    if holds is None:
        if not replies and granted is None and not notices:
            return NOTHING
        return Decision(NOTHING.conditions, replies, granted, notices=notices, noticed=noticed)
    partner = heard.exchange_replier if holds is Condition.EXCHANGE_APPROVED else -1  # GoUp: whose place we take
    return Decision(Conditions.of(holds), replies, granted, candidate, partner, notices, noticed)


def candidate_label(setup: Setup, s: FirmwareState, t: int) -> int:
    """Free: the proper label to apply for, once the back-off and the listening time are over; else NO_LABEL."""
    if t >= s.retry_after_tick and t - s.entered_tick >= setup.params.label_search_wait:
        return proper_label(setup.tree, s, t)
    return NO_LABEL


def condition(setup: Setup, s: FirmwareState, heard: Heard, t: int, soc: float) -> Condition | None:
    """The condition that holds in every state but Free, besides (10) and a Joined robot's healing moves (14, 15,
    17); at most one does at a time."""
    p = setup.params
    state = s.state
    if state is State.ASKING:
        if heard.label_reply is True:
            return Condition.LABEL_ACCEPTED
        if heard.label_reply is False or t - s.entered_tick > p.reply_timeout:
            # a Joined robot applying to move (healing) keeps the label it holds
            return Condition.LABEL_REJECTED if s.old_label == NO_LABEL else Condition.MOVE_REFUSED
    elif state is State.JOINING or state is State.GO_UP:
        target = target_shared(setup.tree, p, s, t)
        if arrived(p, target) or healing.arrived_blocked(p, s, target, t):
            return Condition.ARRIVED if state is State.JOINING else Condition.ARRIVED_UP
        if t - s.last_guidance_tick > p.predecessor_lost_timeout:
            return Condition.PREDECESSOR_LOST
    elif state is State.JOINED:
        if asks_to_exchange(setup, s, t, soc):
            return Condition.LESS_ENERGY_THAN_PREDECESSOR
    elif state is State.UP_ASKING:
        if heard.exchange_reply is True:
            return Condition.EXCHANGE_APPROVED
        if heard.exchange_reply is False or t - s.entered_tick > p.reply_timeout:
            return Condition.EXCHANGE_DENIED
    elif state is State.GO_DOWN:
        taker = s.neighbours.get(s.partner_id)  # the successor taking our place
        in_state = t - s.entered_tick
        if heard.label_reply is True:
            return Condition.SUCCESSOR_TAKING_PLACE
        if taker is None or t - taker.heard_tick > p.godown_wait or in_state > p.godown_timeout_factor * p.godown_wait:
            return Condition.GODOWN_LOST
        if taker.label != s.old_label and in_state > p.reply_timeout:
            return Condition.EXCHANGE_ABORTED  # our approval never reached it: keep our place
    return None


def makes_room(setup: Setup, s: FirmwareState) -> bool:
    """GoDown: the robot taking our place has come within ``godown_make_room_cm``; we stop holding our place (as a
    base station, guiding our successors) and step aside for it (make before break)."""
    if s.state is not State.GO_DOWN or s.room_tick >= 0:
        return False
    taker = s.neighbours.get(s.partner_id)
    return taker is not None and taker.range_cm < setup.params.godown_make_room_cm


# ---------------------------------------------------------------------------------------- conditions (1) and (8)
def proper_label(tree: Tree, s: FirmwareState, t: int) -> int:
    """Condition (1): the lowest free label whose predecessor is heard in state Joined (and not refused to us)."""
    occupied: set[int] = set()
    joined: set[int] = set()
    for n in s.neighbours.by_id.values():
        if n.state > 0:
            occupied.add(n.label)
        if n.state == JOINED:
            joined.add(n.label)
    if not joined:  # no label has its predecessor heard Joined (most Free robots, far from the pattern)
        return NO_LABEL
    refused_until = s.refused_until
    for label in range(1, tree.n_labels + 1):
        if label not in occupied and tree.pred(label) in joined and refused_until.get(label, -1) <= t:
            return label
    return NO_LABEL


def asks_to_exchange(setup: Setup, s: FirmwareState, t: int, soc: float) -> bool:
    """Condition (8) for a Joined robot: the energy rule (:func:`agent.exchange.wants_exchange`) says ask, and the
    predecessor's own rule lets it agree (the robot on the station charges up to the upper threshold first). Never
    at label 1, during the back-off after a denial, while a successor is busy, or without a Joined predecessor."""
    p = setup.params
    if s.label < 2 or t < s.retry_after_tick or successors_busy(setup.tree, s):
        return False
    pred = pred_neighbour(setup.tree, s)
    if pred is None:
        return False
    hops = setup.tree.depth(s.label)
    queued = 0
    if p.need_per_queued_soc > 0.0 and p.exchange_policy == "need":  # counted only where the gauge's tuning uses it
        queued = queued_with(soc, pattern_socs(s), p)
    return wants_exchange(soc, pred.soc, hops, p, queued) and grants_exchange(pred.label, pred.soc, soc, p)


def pattern_socs(s: FirmwareState) -> list[float]:
    """The SoC of every robot heard in the pattern below label 1 (the one on the station charges already)."""
    return [n.soc for n in s.neighbours.by_id.values() if n.label >= 2 and n.state in QUEUEING]


def successors_busy(tree: Tree, s: FirmwareState) -> bool:
    """A successor of ours is Joining, going up or going down: no exchange may start (Section IV-C)."""
    children = tree.children(s.label) if s.label >= 0 else ()
    return any(n.label in children and n.state in BUSY_SUCCESSOR for n in s.neighbours.by_id.values())


def deployment_pending(tree: Tree, s: FirmwareState) -> bool:
    """Deployment before charging: one of our successor labels is free and a Free or Asking robot is about to
    take it; we stay to guide it rather than start an exchange (a robot in the pattern cannot guide while it
    moves). Once no robot looks for a label, or all our successor labels are held, exchanges go ahead."""
    children = tree.children(s.label)
    if not children:
        return False
    searching = False
    held: set[int] = set()
    for n in s.neighbours.by_id.values():
        if n.state == State.FREE or n.state == State.ASKING:
            searching = True
        elif n.state > 0:
            held.add(n.label)
    return searching and any(child not in held for child in children)


def pred_neighbour(tree: Tree, s: FirmwareState) -> Neighbour | None:
    """Our predecessor, if it is heard in state Joined."""
    for n in s.neighbours.holders(tree.pred(s.label)):
        if n.state == State.JOINED:
            return n
    return None


# ---------------------------------------------------------------------------------------- replies as predecessor
def successor_requests(tree: Tree, label: int, requests: list[tuple[int, int, float]]) -> list[tuple[int, int, float]]:
    """The exchange requests for our successor labels, weakest requester first (then lowest id)."""
    if label < 0 or not requests:
        return []
    children = tree.children(label)
    return sorted((r for r in requests if r[1] in children), key=lambda r: (r[2], r[0]))


def answer_exchange_requests(
    setup: Setup, s: FirmwareState, requests: list[tuple[int, int, float]], soc: float
) -> tuple[tuple[radio.Message, ...], ExchangeGrant | None]:
    """As predecessor: approve the weakest requester if we may (conditions (6)/(9) of our successors), deny the rest.

    Returns the replies and the approved request, if any (condition (10) for us).
    """
    if not requests:
        return (), None
    tree = setup.tree
    mine = successor_requests(tree, s.label, requests)
    if not mine:
        return (), None
    may_grant = (
        s.state is State.JOINED
        and not successors_busy(tree, s)
        and pred_neighbour(tree, s) is not None  # someone must guide the robot going up (at label 1: the station)
        and not deployment_pending(tree, s)
    )
    replies: list[radio.Message] = []
    grant: ExchangeGrant | None = None
    for sender, label, requester_soc in mine:
        if may_grant and grant is None and grants_exchange(s.label, soc, requester_soc, setup.params):
            grant = ExchangeGrant(sender, label)
            replies.append(radio.ExchangeApprove(label, sender))
        else:
            replies.append(radio.ExchangeDeny(label, sender))
    return tuple(replies), grant


def deny_exchange_requests(
    tree: Tree, s: FirmwareState, requests: list[tuple[int, int, float]]
) -> tuple[radio.Message, ...]:
    """Deny every exchange request for our successor labels, in the order :func:`answer_exchange_requests` answers."""
    return tuple(radio.ExchangeDeny(label, sender) for sender, label, _ in successor_requests(tree, s.label, requests))


def answer_applications(
    setup: Setup, s: FirmwareState, applications: list[tuple[int, int, bool]], t: int, accepting: bool
) -> tuple[tuple[radio.Message, ...], Granted | None]:
    """As predecessor: confirm one applicant per successor label, GoDown applicants first, reject the others.

    A label stays promised to the applicant confirmed last for ``reply_timeout`` ticks; one that another robot
    announces is not given away. Returns the replies and, if any applicant was confirmed, the confirmed labels.
    """
    if s.label < 0 or not applications:
        return (), None
    children = setup.tree.children(s.label)
    reply_timeout = setup.params.reply_timeout
    granted = s.granted
    confirmed: dict[int, tuple[int, int]] | None = None  # a copy of ``granted`` once we confirm anyone
    replies: list[radio.Message] = []
    for sender, label, _ in sorted(applications, key=lambda a: (not a[2], a[0])):
        if label not in children:
            continue
        previous = granted.get(label)
        if previous is not None and t - previous[1] > reply_timeout:
            previous = None
        taken_by_other = any(n.robot_id != sender and n.state in HOLDING for n in s.neighbours.holders(label))
        if accepting and not taken_by_other and (previous is None or previous[0] == sender):
            if confirmed is None:
                granted = confirmed = dict(granted)
            confirmed[label] = (sender, t)
            replies.append(radio.LabelConfirm(label, sender))
        else:
            replies.append(radio.LabelReject(label, sender))
    return tuple(replies), confirmed
