"""Healing: when a label's holder is gone, the pattern closes around the hole (the paper leaves it as future work).

A robot that dies, is switched off or drifts out of reach leaves its label empty. The robots behind it would wait
forever for a predecessor to guide them and to exchange with. Healing moves robots up the tree so that the fewer robots
hold the tree's prefix again, labels 1..K, as a run with fewer robots than labels does. Algorithm 1 numbers labels so
that every prefix is a subtree and a predecessor always has a lower label, so every survivor can still reach the station
through exchanges.

Theory of operation. The rules, as pure functions of the state value:

- **vacant**: a label is vacant for a Joined robot when a neighbour was once heard holding it and none has been for more
  than ``vacancy_timeout`` ticks. Held means any frame from a neighbour whose beacon announced the label in a holding
  state (:data:`agent.fsm.HOLDING`); the neighbour table keeps the tick. A holder there must also be within earshot: the
  label's position is within ``vacancy_earshot_cm`` (the radio's range less a margin) of our own label's position.
  Exchanges never look like a vacancy, as the robots going up and down announce their labels all the way. A label never
  heard held is never vacant: deployment is not healing.
- **move up** (condition 14): a Joined robot whose predecessor's label is vacant applies for the nearest vacant label
  above it whose own predecessor is heard Joined (usually its predecessor's label). Its own successors follow it up in
  turn, so a hole travels down its branch.
- **leaf fill** (condition 15): a Joined leaf (none of its successor labels held) applies for the lowest vacant label
  below its own whose predecessor is heard Joined, so the hole drifts to the highest label.
- **applying**: the robot applies while holding still (Asking, its old label kept aside). The label's predecessor
  confirms only when it hears no holder of that label (:func:`agent.decide.answer_applications`). A rejected or
  unanswered application (condition 16) returns the robot to Joined at its old label, and that label is left alone for a
  while.
- **duplicate** (condition 17): a Joined robot that hears a robot with a lower id Joined at its own label goes Free, and
  finds a free label as any Free robot does. Two holders arise when a robot thought lost comes back (a pause, a
  partition, a burst of lost frames) after the pattern was healed around it.
- **claimed twice, in any state** (condition 17 too): two robots that claim one label (:data:`CLAIMING`: Joining,
  Joined, UpAsking, GoUp) leave it to one (:func:`keeps_label`): a robot in place before one on its way, then the one
  with less energy (the nearer to the charger, the better for it), else the lower id; the other goes Free. A partition
  can leave two robots on their way to the charger, each blocking the other's arrival (issue 22). A Joining robot
  that left a label of its own to get there (a healing move, or lost going up) applies once more for the label it
  left instead (condition 19): it was weak enough to be moving up, and a leaf is far from the charger.
- **blocked**: a robot that has not got ``progress_cm`` closer to its target for ``blocked_wait`` ticks is blocked (a
  dead robot's body may stand on the target). A Joining or GoUp robot blocked within ``blocked_arrive_cm`` of its target
  has arrived (conditions 5 and 11). As a Joined robot it closes in again only when pushed farther than where it came to
  rest, as driving costs energy. At label 1 too (chaos found robots waiting for ever beside the charger for robots that
  only its Joined holder could guide away), but a robot there never rests short of the charger: it keeps closing in.
  Only a push of more than ``pushed_away_cm`` beyond the closest it got is a new attempt, so a robot jostled a few cm to
  and fro against a body on its target is blocked all the same.
- **vacancy notice** (condition 18): knowledge of a vacancy is carried beyond earshot. A Joined robot notices a vacant
  successor label when it has held its own label for more than ``vacancy_notice_after`` ticks and has not heard that
  successor label held for that long (or never: a robot that died while the pattern formed leaves a label nobody
  held). Local healing has had its chance by then, and the predecessor is the one that
  would confirm an application for the label. It waits at its own label because what it heard held before it came there
  was heard from elsewhere. While it hears no Free or Asking robot (one looking for a label fills it), it sends a
  :class:`protocol.radio.VacancyNotice` naming the label every ``vacancy_notice_period`` ticks, with
  ``vacancy_notice_hops`` hops. A Joined robot that hears one with hops left relays it with one hop less (a label at
  most once a period), unless it hears that label held itself. So the notices die out within a few ticks once the label
  is held again. A Joined leaf with a higher label than a noticed one, which does not hear that label held, gives its
  own label up and goes Free. It leaves its old label alone for ``noticed_leave_wait`` ticks, long enough for its orbit
  to bring it within earshot of the vacant label's predecessor (taking it back sooner, it kept the hole open). As a Free
  robot it finds the lowest free label, and a leaf's going still leaves the swarm a prefix. In pattern c a hole at label
  8 is filled this way by label 9's holder, 400 cm away.

- **lost in place** (condition 4 for a Joined robot): a Joined robot that has heard nobody hold its predecessor's label
  for ``predecessor_gone_timeout`` ticks (:func:`predecessor_gone`) is not where it thinks it is: a robot in place
  hears its predecessor, which guided it there. Chaos found one Joined 330 cm from its label, guided by a branch that
  delayed frames had displaced and that moved back out of its range: it never exchanged and ran empty. It goes Free
  and finds a label again.

Lost predecessors while moving are handled by the recovery rows already: Joining/GoUp + (4) -> Asking -> Free, and a
Free robot then finds the lowest free label. A restarted robot boots Free and does the same. None of these rules fires
in the paper's runs without faults, whose trajectories are unchanged. What healing cannot do: a dead robot's body on the
charger ends all charging.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Final

from agent.fsm import NO_LABEL, Condition, State
from agent.params import FirmwareParams
from agent.state import FirmwareState, Setup
from agent.tree import Tree

JOINED: Final = int(State.JOINED)
FREE: Final = int(State.FREE)
ASKING: Final = int(State.ASKING)


def in_earshot(tree: Tree, params: FirmwareParams, own_label: int, label: int) -> bool:
    """A robot holding ``label`` would be heard by one standing at ``own_label``'s position."""
    ox, oy = tree.position_cm(own_label)
    x, y = tree.position_cm(label)
    return math.hypot(x - ox, y - oy) <= params.vacancy_earshot_cm


def unheld(params: FirmwareParams, s: FirmwareState, label: int, t: int) -> bool:
    """No neighbour heard holding ``label`` for more than ``vacancy_timeout`` ticks, or ever."""
    heard = s.neighbours.held_tick.get(label)
    return heard is None or t - heard > params.vacancy_timeout


def vacant(setup: Setup, s: FirmwareState, label: int, t: int) -> bool:
    """``label`` was heard held, has not been for more than ``vacancy_timeout`` ticks, and a holder would be heard."""
    p = setup.params
    heard = s.neighbours.held_tick.get(label)
    return heard is not None and t - heard > p.vacancy_timeout and in_earshot(setup.tree, p, s.label, label)


def heard_joined(s: FirmwareState, label: int) -> bool:
    """Some neighbour announces ``label`` in state Joined (the station announces label 0)."""
    return any(n.label == label and n.state == JOINED for n in s.neighbours.by_id.values())


def predecessor_gone(setup: Setup, s: FirmwareState, t: int) -> bool:
    """A Joined robot has heard nobody hold its predecessor's label for ``predecessor_gone_timeout`` ticks (or, never
    having heard it, since it took its own label; condition 4 for a Joined robot): it is not where it thinks it is.
    (A robot gets to its label guided by its predecessor, so it has heard it; ``label_tick`` starts afresh at every
    refused healing move, so it is no bound for one that has.)"""
    timeout = setup.params.predecessor_gone_timeout
    if not timeout or s.label < 1:
        return False
    heard = s.neighbours.held_tick.get(setup.tree.pred(s.label))
    return t - (s.label_tick if heard is None else heard) > timeout


def move(
    setup: Setup, s: FirmwareState, t: int, notices: Sequence[tuple[int, int]] = ()
) -> tuple[Condition, int] | None:
    """A Joined robot's healing move, if one is due: (condition 14 or 15, the label to apply for) when it fills a
    vacant one, (condition 18, NO_LABEL) when ``notices`` (heard this tick: (label, hops left)) tell it, a leaf, of
    a lower label vacant; else None. A duplicate label (17) goes first, in any state (:func:`duplicated`)."""
    if s.label < 2 or t < s.retry_after_tick:  # label 1 has nowhere to go up to
        return None
    up = label_to_move_up_to(setup, s, t)
    if up != NO_LABEL:
        return Condition.PREDECESSOR_VACANT, up
    lower = lower_label_to_fill(setup, s, t)
    if lower != NO_LABEL:
        return Condition.LOWER_LABEL_VACANT, lower
    if notices and vacancy_noticed(setup, s, notices, t):
        return Condition.VACANCY_NOTICED, NO_LABEL
    return None


def label_to_move_up_to(setup: Setup, s: FirmwareState, t: int) -> int:
    """Move up: the nearest vacant label above ours, on a path of vacant labels from our predecessor's, whose own
    predecessor is heard Joined and which was not refused to us; NO_LABEL if our predecessor's label is held."""
    tree = setup.tree
    label = tree.pred(s.label)
    while label >= 1 and vacant(setup, s, label, t):
        above = tree.pred(label)
        if heard_joined(s, above) and s.refused_until.get(label, -1) <= t:
            return label
        label = above
    return NO_LABEL


def lower_label_to_fill(setup: Setup, s: FirmwareState, t: int) -> int:
    """Leaf fill: for a robot none of whose successor labels is held, the lowest vacant label below its own whose
    predecessor is heard Joined and which was not refused to it; else NO_LABEL."""
    tree, p = setup.tree, setup.params
    if not leaf(p, tree, s, t):
        return NO_LABEL
    for label in range(1, s.label):
        if vacant(setup, s, label, t) and heard_joined(s, tree.pred(label)) and s.refused_until.get(label, -1) <= t:
            return label
    return NO_LABEL


def leaf(params: FirmwareParams, tree: Tree, s: FirmwareState, t: int) -> bool:
    """None of our successor labels is held (as far as we hear)."""
    return all(unheld(params, s, child, t) for child in tree.children(s.label))


def vacancy_noticed(setup: Setup, s: FirmwareState, notices: Sequence[tuple[int, int]], t: int) -> bool:
    """Noticed vacancy: we are a leaf, and a notice names a label lower than ours that we do not hear held."""
    p, label = setup.params, s.label
    return any(v < label and unheld(p, s, v, t) for v, _ in notices) and leaf(p, setup.tree, s, t)


def notices_due(setup: Setup, s: FirmwareState, notices: Sequence[tuple[int, int]], t: int) -> dict[int, int]:
    """The vacancy notices a Joined robot sends at tick ``t``, label -> hops left: its own, for every successor
    label not heard held (or never, since we took ours) for more than ``vacancy_notice_after`` ticks, having held
    its own label that long and hearing no robot that looks for a label (with ``vacancy_notice_hops``), and a relay,
    with one hop less, of every notice heard with hops left for a label it does not hear held; a label at most once
    every ``vacancy_notice_period`` ticks (``s.noticed``)."""
    p, tree, own = setup.params, setup.tree, s.label
    held_tick = s.neighbours.held_tick
    # a label never held is a vacancy too, counted as held when we took our own label: in a forest robots to spare
    # may be Free in another tree; with one station a robot that died while the pattern formed leaves the label the
    # last robot would have taken (chaos: labels 1-7 and 9 held for ever, never 8, after a death at step 551)
    never_held = s.label_tick
    # our successor labels (we would confirm an application for one: we know best) once held, unheld for long
    stale = [
        label
        for label in tree.children(own)
        if (tick := held_tick.get(label, never_held)) is not None and t - tick > p.vacancy_notice_after
    ]
    # what we heard before we came here was heard from elsewhere; a robot looking for a label will fill the vacancy
    listened = (
        stale
        and t - s.label_tick > p.vacancy_notice_after
        and (p.notice_beside_free or not any(n.state == FREE or n.state == ASKING for n in s.neighbours.by_id.values()))
    )
    due: dict[int, int] = dict.fromkeys(stale, p.vacancy_notice_hops) if listened else {}
    for label, hops in notices:
        if hops > 0 and label >= 1 and label != own and due.get(label, -1) < hops - 1 and unheld(p, s, label, t):
            due[label] = hops - 1
    if not due:
        return due
    noticed = s.noticed
    return {
        label: hops
        for label, hops in sorted(due.items())
        if label not in noticed or t - noticed[label] >= p.vacancy_notice_period
    }


CLAIMING: Final = frozenset({State.JOINING, State.JOINED, State.UP_ASKING, State.GO_UP})
"""The states whose beacon claims the announced label as the robot's own (Asking and GoDown apply for theirs)."""
_CLAIMING: Final = frozenset(int(state) for state in CLAIMING)
_IN_PLACE: Final = frozenset({JOINED, int(State.UP_ASKING)})


def duplicated(setup: Setup, s: FirmwareState, soc: float) -> bool:
    """Another robot claims our label too (:data:`CLAIMING`, whatever state either is in) and keeps it
    (:func:`keeps_label`): one of us must go, and it is us."""
    label = s.label
    if label < 1 or s.state not in CLAIMING:
        return False
    me = (int(s.state) in _IN_PLACE, soc, setup.robot_id)
    margin = setup.params.duplicate_margin_soc
    partner = s.partner_id if s.state is State.GO_UP else -1  # it held our label: its beacon may be stale
    return any(
        n.label == label
        and n.state in _CLAIMING
        and n.robot_id != me[2]
        and n.robot_id != partner
        and keeps_label(label, (n.state in _IN_PLACE, n.soc, n.robot_id), me, margin)
        for n in s.neighbours.by_id.values()
    )


def keeps_label(label: int, a: tuple[bool, float, int], b: tuple[bool, float, int], margin_soc: float) -> bool:
    """Of two robots claiming ``label``, each (in place: Joined or UpAsking, SoC, id), whether ``a`` keeps it: a
    robot in place before one on its way; then the one with less energy, by more than ``margin_soc`` (it is the
    nearer to the charger for it, and the other can afford to find a label again from the tail); else the lower
    id. Both robots judge alike from what they hear of each other."""
    if a[0] != b[0]:
        return a[0]
    if abs(a[1] - b[1]) > margin_soc:
        return a[1] < b[1]
    return a[2] < b[2]


# ---------------------------------------------------------------------------------------- blocked short of the target
def progress(params: FirmwareParams, s: FirmwareState, target: tuple[float, float], t: int) -> tuple[float, int]:
    """The new (``progress_cm``, ``progress_tick``) once the target is ``target`` away: reset when we got
    ``progress_cm`` closer, or were pushed ``pushed_away_cm`` farther away and out of the settle tolerance (a new
    attempt; a robot jostled against a body on its target, a few cm to and fro, is blocked all the same); else
    unchanged."""
    dist_cm = math.hypot(target[0], target[1])
    if dist_cm < s.progress_cm - params.progress_cm or (
        dist_cm > s.progress_cm + params.pushed_away_cm and dist_cm > params.settle_tolerance_cm
    ):
        return dist_cm, t
    return s.progress_cm, s.progress_tick


def blocked(params: FirmwareParams, s: FirmwareState, t: int) -> bool:
    """No closer to the target for more than ``blocked_wait`` ticks."""
    return t - s.progress_tick > params.blocked_wait


def arrived_blocked(params: FirmwareParams, s: FirmwareState, target: tuple[float, float] | None, t: int) -> bool:
    """Joining / GoUp: blocked within ``blocked_arrive_cm`` of the target: as close as we will get. At label 1 too:
    the robots behind it, guided by nobody while label 1 has no Joined holder, may be the bodies in its way (a robot
    Joined at label 2 left standing on the pad, a Joined one close enough to push it back); Joined, it guides them
    to their places, and keeps closing in on the charger (it never rests short of it, :mod:`agent.entry`)."""
    return target is not None and blocked(params, s, t) and math.hypot(target[0], target[1]) <= params.blocked_arrive_cm
