"""Acting on a hand-built state: wheel speeds, frames and the parameters that used to be constants in the tick."""

from __future__ import annotations

import math

from agent.act import broadcasts, wheels
from agent.estimate import target_shared
from agent.fsm import State
from agent.neighbours import Neighbour
from agent.params import FirmwareParams
from agent.state import FirmwareState, GuidanceFix
from protocol import radio
from tests.agent.builders import PARAMS, TREE, neighbour, setup, table

T = 300


def joining_with_target_ahead(*others: Neighbour, fix_tick: int = T) -> FirmwareState:
    """Joining label 2 (100 cm along +x from label 1), its predecessor 50 cm straight ahead: target 150 cm ahead."""
    pred = neighbour(3, State.JOINED, 1, range_cm=50.0, bearing_rad=0.0, heard_tick=T)
    fix = GuidanceFix(fix_tick, 3, 50.0, 0.0, math.pi, 0.0)
    return FirmwareState(
        neighbours=table(pred, *others),
        state=State.JOINING,
        label=2,
        error_angle_rad=0.0,
        fix=fix,
        entered_tick=T - 10,
        last_guidance_tick=fix_tick,
    )


def test_the_target_is_trusted_only_on_guidance_no_older_than_the_freshness() -> None:
    s = joining_with_target_ahead(fix_tick=T - 1)
    assert target_shared(TREE, PARAMS, s, T - 1) == (150.0, 0.0)
    assert target_shared(TREE, PARAMS, s, T) is None  # guidance_fresh_ticks = 0: this tick's only
    assert wheels(setup(), s, T) == (0.0, 0.0)
    lenient = FirmwareParams(guidance_fresh_ticks=1)
    assert target_shared(TREE, lenient, s, T) == (150.0, 0.0)
    assert target_shared(TREE, lenient, s, T + 1) is None


def test_a_joined_robot_inside_the_safety_distance_pushes_with_the_repulsion_gain() -> None:
    close_on_the_left = neighbour(9, State.JOINED, 3, range_cm=20.0, bearing_rad=math.pi / 2, heard_tick=T)
    s = joining_with_target_ahead(close_on_the_left)
    left, right = wheels(setup(params=FirmwareParams(repulsion_gain=0.0)), s, T)
    assert left == right == PARAMS.max_speed_cm_s  # no push: straight at the target
    left, right = wheels(setup(), s, T)
    assert left > right  # pushed away from it: turning right
    harder = wheels(setup(params=FirmwareParams(repulsion_gain=3.0)), s, T)
    assert harder[0] - harder[1] > left - right


def test_the_predecessor_we_drive_to_is_no_obstacle() -> None:
    s = joining_with_target_ahead()
    pred = s.neighbours.by_id[3]
    pred.range_cm, pred.bearing_rad = 10.0, 0.5  # well inside the safety distance, off to the left
    assert wheels(setup(), s, T) == (PARAMS.max_speed_cm_s, PARAMS.max_speed_cm_s)


def test_sidestep_ticks_come_from_the_sidestep_at_full_speed_and_the_tick_period() -> None:
    assert PARAMS.sidestep_ticks == round(25.0 / 25.0 / 0.1) + 10 == 20
    assert FirmwareParams(tick_s=0.05).sidestep_ticks == 30
    assert FirmwareParams(godown_sidestep_slack_ticks=0).sidestep_ticks == 10


def test_replies_go_out_first_then_the_beacon_then_the_repeated_application() -> None:
    s = FirmwareState(neighbours=table(), state=State.ASKING, target_label=2, entered_tick=T)
    frames = broadcasts(setup(), s, (radio.LabelReject(4, 6),), T, 0.5)
    assert [radio.decode(f) for f in frames] == [
        radio.LabelReject(4, 6),
        radio.Beacon(int(State.ASKING), 2, round(0.5 * 255) / 255),
        radio.LabelApply(2),
    ]
