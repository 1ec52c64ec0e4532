"""Entry actions: what a robot's state value becomes when the FSM enters a state (paper Section IV).

After :func:`agent.fsm.step` picks a new state, :func:`enter` returns the state value after the transition. It is built
from the old value and this tick's :class:`agent.decide.Decision`: the new state, its entry tick, and whatever the new
state needs set up. :data:`ENTRY_ACTIONS` is the table, one pure function per state.

Theory of operation. What each state's entry action does:

- Asking: from Free, apply for the proper label found. After losing the predecessor (Joining, GoUp), apply again for the
  label we were heading to; going up, with the label we came from kept aside. From Joined (healing), apply for the
  vacant label found, our own kept aside. Joining a label we moved to from one of ours and finding it another's, apply
  again for the one we left (once: refused, we go Free), and leave the other alone for a while.
- Joining: take the confirmed label; the old fix is for another target. After going down, the label we left is our
  partner's: forget it.
- Free: drop the label and back off (staggered by id). A label refused to us, or one given up for a vacancy noticed
  farther off (healing), is left alone for a while.
- Joined: after a denied exchange, back off. After an arrival blocked short of the target, rest there. After an aborted
  GoDown, take our old label back. After a refused healing move or a refused return to the label we went up to, take
  our label back, back off, and leave the refused label alone for a while.
- GoUp: take our predecessor's label, and remember that predecessor: it guides us while the new one is not heard.
- GoDown: give our label up and apply for the approved successor's. Hold our place until the successor is near, then
  step aside on the side with more room.

Whenever the label changes, the record of how the robot gets on toward its target starts afresh. So does the time it has
listened from its place (healing's vacancy notices).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import replace

from agent import navigation as nav
from agent.decide import Decision
from agent.fsm import NO_LABEL, Condition, State
from agent.healing import blocked
from agent.neighbours import NeighbourTable
from agent.state import FirmwareState, Setup

EntryAction = Callable[[Setup, FirmwareState, State, Decision, int], FirmwareState]
"""(setup, state value already in the new state, old state, decision, tick) -> state value."""


def enter(setup: Setup, s: FirmwareState, new: State, decision: Decision, t: int) -> FirmwareState:
    """The state value after the transition from ``s.state`` to ``new`` at tick ``t``."""
    after = ENTRY_ACTIONS[new](setup, replace(s, state=new, entered_tick=t), s.state, decision, t)
    if after.label != s.label:  # a new target: how we got on toward the old one does not count
        return replace(after, progress_cm=math.inf, progress_tick=t, rest_cm=0.0, label_tick=t)
    return after


def _enter_asking(setup: Setup, s: FirmwareState, old: State, decision: Decision, t: int) -> FirmwareState:
    if old is State.FREE:
        return replace(s, target_label=decision.candidate_label, old_label=NO_LABEL)
    if old is State.JOINED:  # healing: apply for a vacant label, keeping ours aside in case we are refused
        if setup.params.record_label_left:
            # we held ours until now: should we move, the label we leave is a vacancy we know of (its holder gone,
            # nobody else heard it held: chaos found label 8 unheld for ever after its holder moved to label 6)
            s.neighbours.held_tick[s.label] = t
        return replace(s, target_label=decision.candidate_label, old_label=s.label, label=NO_LABEL)
    if old is State.GO_UP:
        # lost the predecessor while going up: apply again for the label, keeping the one we came from aside. Refused
        # or unanswered, we go back to it, as our partner keeps its place (chaos: label 1's holder paused while the
        # weakest robot went up to label 2; it went Free, lost label 4 to healing and ran down to 0.10 looking for one)
        return replace(
            s,
            target_label=s.label,
            label=NO_LABEL,
            old_label=s.old_label if setup.params.back_when_lost_going_up else NO_LABEL,
        )
    if Condition.MOVE_DUPLICATED in decision.conditions.holding:  # (19): the label we moved to is another's
        refused_until = {**s.refused_until, s.label: t + setup.params.refused_label_wait}
        return replace(s, target_label=s.old_label, label=NO_LABEL, old_label=NO_LABEL, refused_until=refused_until)
    # lost the predecessor while Joining: apply again for the same label
    return replace(s, target_label=s.label, label=NO_LABEL, old_label=NO_LABEL)


def _enter_joining(setup: Setup, s: FirmwareState, old: State, decision: Decision, t: int) -> FirmwareState:
    joining = replace(s, label=s.target_label, target_label=NO_LABEL, fix=None, last_guidance_tick=t)
    if old is State.GO_DOWN and setup.params.back_when_move_duplicated:
        return replace(joining, old_label=NO_LABEL)  # the label we left is our partner's now: no way back
    return joining


def _enter_free(setup: Setup, s: FirmwareState, old: State, decision: Decision, t: int) -> FirmwareState:
    p = setup.params
    refused_until = s.refused_until
    if old is State.ASKING:  # refused: a robot we cannot hear may hold it; try other labels first
        refused_until = {**refused_until, s.target_label: t + p.refused_label_wait}
    elif Condition.VACANCY_NOTICED in decision.conditions.holding:  # a lower label needs us: leave ours alone a while
        refused_until = {**refused_until, s.label: t + p.noticed_leave_wait}
    retry = t + p.label_search_wait + setup.robot_id % p.retry_jitter_modulus
    return replace(
        s, label=NO_LABEL, target_label=NO_LABEL, fix=None, retry_after_tick=retry, refused_until=refused_until
    )


def _enter_joined(setup: Setup, s: FirmwareState, old: State, decision: Decision, t: int) -> FirmwareState:
    p = setup.params
    if old is State.UP_ASKING:
        return replace(s, retry_after_tick=t + p.reply_timeout)
    if (old is State.JOINING or old is State.GO_UP) and blocked(p, s, t) and s.label != 1:  # as close as it gets
        return replace(s, rest_cm=s.progress_cm)  # (label 1 keeps closing in on the charger)
    if old is State.GO_DOWN:
        return replace(s, label=s.old_label, target_label=NO_LABEL)
    if old is State.ASKING:  # healing: our move was refused; keep our label, leave that one alone for a while
        refused_until = {**s.refused_until, s.target_label: t + p.refused_label_wait}
        return replace(
            s,
            label=s.old_label,
            old_label=NO_LABEL,
            target_label=NO_LABEL,
            retry_after_tick=t + p.reply_timeout,
            refused_until=refused_until,
        )
    return s


def _enter_up_asking(setup: Setup, s: FirmwareState, old: State, decision: Decision, t: int) -> FirmwareState:
    return s


def _enter_go_up(setup: Setup, s: FirmwareState, old: State, decision: Decision, t: int) -> FirmwareState:
    pred = setup.tree.pred(s.label)  # (the label we leave is kept aside in case we lose our way)
    kept = s.label if setup.params.back_when_lost_going_up else s.old_label
    return replace(s, label=pred, old_label=kept, fix=None, last_guidance_tick=t, partner_id=decision.partner_id)


def _enter_go_down(setup: Setup, s: FirmwareState, old: State, decision: Decision, t: int) -> FirmwareState:
    partner = decision.partner_id
    return replace(
        s,
        old_label=s.label,
        target_label=decision.candidate_label,
        label=NO_LABEL,
        fix=None,
        partner_id=partner,
        sidestep_sign=sidestep_side(s.neighbours, partner, setup.params.godown_sidestep_cm),
        room_tick=-1,
    )


ENTRY_ACTIONS: Mapping[State, EntryAction] = {
    State.FREE: _enter_free,
    State.ASKING: _enter_asking,
    State.JOINING: _enter_joining,
    State.JOINED: _enter_joined,
    State.UP_ASKING: _enter_up_asking,
    State.GO_UP: _enter_go_up,
    State.GO_DOWN: _enter_go_down,
}
"""The entry action of every state."""


def sidestep_side(neighbours: NeighbourTable, partner_id: int, step_cm: float) -> float:
    """Which way a GoDown robot steps aside, at right angles to its partner's bearing: +1 (to the left) or -1, the
    side whose end point is farther from the nearest other robot; +1 on a tie or when the partner is not heard."""
    partner = neighbours.get(partner_id)
    if partner is None:
        return 1.0
    best_sign, best_room = 1.0, -1.0
    for sign in (1.0, -1.0):
        sx, sy = nav.polar(step_cm, partner.bearing_rad + sign * math.pi / 2)
        room = min(
            (
                math.hypot(sx - ox, sy - oy)
                for n in neighbours.by_id.values()
                if n.robot_id != partner_id
                for ox, oy in (nav.polar(n.range_cm, n.bearing_rad),)
            ),
            default=math.inf,
        )
        if room > best_room:
            best_sign, best_room = sign, room
    return best_sign
