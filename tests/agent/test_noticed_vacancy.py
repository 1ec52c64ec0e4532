"""A leaf that gives its label up for a vacancy noticed out of earshot does not take it back before it can find it.

Found by ``swarmfw chaos`` (c-9, seed 91155, ``delay=2:3@2309-3060,kill=8@4966``): the hole ended at label 8, and
label 9's holder, told of it by a vacancy notice, went Free, orbited a little, heard only label 9's predecessor
among the labels it could take, and took label 9 back once ``refused_label_wait`` (100 ticks) was over: again and
again, 1722 steps until the pattern healed. Now it leaves its label alone for ``noticed_leave_wait`` ticks, time
to orbit into earshot of label 8's predecessor. Pattern c (see :mod:`tests.agent.builders`).
"""

from __future__ import annotations

from agent.decide import candidate_label, decide
from agent.entry import enter
from agent.fsm import NO_LABEL, State
from agent.neighbours import Neighbour
from agent.sense import Heard
from tests.agent.builders import PARAMS, joined, neighbour, setup

T = 1000


def label_7_held() -> Neighbour:
    return neighbour(6, State.JOINED, 7, heard_tick=T)


def test_a_leaf_gone_free_for_a_noticed_vacancy_leaves_its_label_alone_long_enough_to_orbit_to_it() -> None:
    s = joined(9, label_7_held())
    free = enter(setup(), s, State.FREE, decide(setup(), s, Heard(vacancy_notices=[(8, 0)]), T, 1.0), T)
    assert free.label == NO_LABEL
    assert PARAMS.noticed_leave_wait > 5 * PARAMS.refused_label_wait
    for t in (T + PARAMS.refused_label_wait + 1, T + PARAMS.noticed_leave_wait - 1):  # hearing only label 9's pred
        free.neighbours.by_id[6].heard_tick = t
        assert candidate_label(setup(), free, t) == NO_LABEL
    t = T + PARAMS.noticed_leave_wait
    free.neighbours.by_id[6].heard_tick = t
    assert candidate_label(setup(), free, t) == 9  # no hole found meanwhile: label 9 again
