"""A robot jostled against a body on its target, a few cm to and fro, is blocked and arrives all the same.

Found by ``swarmfw chaos`` (c-9, seed 79091, ``dead=8@3379,dead=1@4101,pause=4@2170-2732,...``): robot 5, Joining
label 6, stood 12 cm short of its spot for 1300 steps, pressed against robot 2 (Joined at label 8 but standing
beside label 6, unguided while label 6 had no Joined holder). Every push of a cm or two away from the target
counted as a new attempt and reset its blocked timer, so it never arrived; label 4's holder could not go to
recharge while its successor was Joining, and ran down to a gauge reading of 0.13. Pattern c (see
:mod:`tests.agent.builders`).
"""

from __future__ import annotations

from agent import healing
from agent.fsm import State
from agent.state import FirmwareState
from tests.agent.builders import PARAMS, table

T = 1000


def test_a_robot_pushed_to_and_fro_near_its_target_is_blocked_after_blocked_wait() -> None:
    s = FirmwareState(neighbours=table(), state=State.JOINING, label=6, progress_cm=12.0, progress_tick=T)
    for t in range(T + 1, T + PARAMS.blocked_wait + 2):
        distance_cm = (12.0, 14.9, 11.6, 13.5)[t % 4]  # as robot 5 was, steps 3400-3418
        s.progress_cm, s.progress_tick = healing.progress(PARAMS, s, (distance_cm, 0.0), t)
    assert s.progress_tick == T  # the closest it got, long ago
    assert healing.arrived_blocked(PARAMS, s, (13.5, 0.0), T + PARAMS.blocked_wait + 1)
