"""The exchange's choreography as the paper describes it: the robot going down stays a base station until its
successor has taken its place, and the robot going up is guided by its original predecessor when it does not hear
its new one (paper Section IV-C, GoUp and GoDown; Section V: "until this happens, a predecessor is acting as a
base station").

Pattern c (tests/agent/builders.py): label 1 on the station, 2 and 3 hang on it, 4 on 2.
"""

from __future__ import annotations

import math

from agent import navigation as nav
from agent.firmware import Firmware
from agent.fsm import State
from agent.state import FirmwareState
from base.hal import RadioFrame, TickOutputs
from protocol import radio
from tests.agent.builders import (
    ME,
    PARAMS,
    TREE,
    beacon,
    firmware,
    heard,
    joined,
    sent,
    state_of,
    station_on_the_pad,
    tick,
)

PARTNER, SIBLING, GRANDPARENT = 8, 9, 3


def going_down_from_label_1() -> Firmware:
    """The robot on the station (label 1) approves robot 8 at label 2; robot 9 holds label 3, its other successor."""
    fw = firmware(joined(1))
    asker = beacon(PARTNER, State.UP_ASKING, 2, 0.5)
    tick(fw, 100, asker, sibling(), station_on_the_pad(), heard(PARTNER, radio.ExchangeRequest(2, 0.5)), soc=0.95)
    assert fw.state is State.GO_DOWN and fw.state_value.old_label == 1
    return fw


def sibling() -> RadioFrame:
    return beacon(SIBLING, State.JOINED, 3, 0.9, range_cm=100.0, bearing_rad=math.pi)


def guided_labels(out: TickOutputs) -> list[int]:
    return [m.label for m in sent(out) if isinstance(m, radio.Guidance)]


def test_go_down_holds_its_place_and_guides_until_the_robot_going_up_is_near() -> None:
    fw = going_down_from_label_1()
    far_cm = PARAMS.godown_make_room_cm + 10.0
    far = beacon(PARTNER, State.GO_UP, 1, 0.5, range_cm=far_cm, bearing_rad=0.3)
    for t in range(101, 111):
        out = tick(fw, t, far, sibling())
        assert state_of(fw) is State.GO_DOWN
        assert (out.wheel_left_cm_s, out.wheel_right_cm_s) == (0.0, 0.0)  # holds its place
        assert out.processing_load  # and the processing load of a base station
        labels = guided_labels(out)
        assert 1 in labels  # the partner going up to our place, every tick
        assert (3 in labels) == ((t + 3) % PARAMS.guidance_period_still == 0)  # the other successor, as Joined
        # in our frame, with our error angle (as the radio quantises it)
        assert radio.decode(radio.encode(radio.Guidance(1, 0.3, far_cm, 0.0))) in sent(out)
    near = beacon(PARTNER, State.GO_UP, 1, 0.5, range_cm=PARAMS.godown_make_room_cm - 1.0)
    out = tick(fw, 111, near, sibling())
    assert (out.wheel_left_cm_s, out.wheel_right_cm_s) != (0.0, 0.0)  # it makes room
    assert guided_labels(out) == [] and out.processing_load  # no longer on its place: no guidance, still a base station
    out = tick(fw, 112, far, sibling())
    assert guided_labels(out) == []  # it has left its place for good
    out = tick(fw, 113, beacon(PARTNER, State.JOINED, 1, 0.5), heard(PARTNER, radio.LabelConfirm(2, ME)))
    assert (fw.state, fw.label) == (State.JOINING, 2) and not out.processing_load  # the successor has taken its place


def test_a_successor_accepts_guidance_from_a_go_down_robot_applying_for_a_sibling_label() -> None:
    def fix_after(announced: int) -> FirmwareState:
        fw = firmware(joined(3), robot_id=SIBLING)
        tick(
            fw,
            100,
            beacon(ME, State.GO_DOWN, announced, 0.9, bearing_rad=0.5),
            heard(ME, radio.Guidance(3, math.pi, 100.0, 0.0), bearing_rad=0.5),
        )
        return fw.state_value

    fix = fix_after(announced=2).fix  # applies for label 2: it was at label 1, our predecessor
    assert fix is not None and fix.pred_id == ME
    assert fix_after(announced=4).fix is None  # applies for label 4 (on label 2): not our predecessor


def going_up_from_label_4() -> Firmware:
    """Robot 5 at label 4 asked robot 8 (label 2) to exchange; robot 8 approves: robot 5 goes up to label 2."""
    s = joined(4)
    s.state = State.UP_ASKING
    fw = firmware(s)
    tick(fw, 100, beacon(PARTNER, State.GO_DOWN, 4, 0.9), heard(PARTNER, radio.ExchangeApprove(4, ME)), soc=0.5)
    assert (fw.state, fw.label, fw.state_value.partner_id) == (State.GO_UP, 2, PARTNER)
    return fw


def test_go_up_without_its_new_predecessor_is_guided_by_its_original_one() -> None:
    fw = going_up_from_label_4()
    bearing, range_cm = 0.4, 80.0
    original = (
        beacon(PARTNER, State.GO_DOWN, 4, 0.9, range_cm=range_cm, bearing_rad=bearing),
        heard(PARTNER, radio.Guidance(2, 2.0, range_cm, 0.1), range_cm=range_cm, bearing_rad=bearing),
    )
    for t in range(101, 101 + 2 * PARAMS.predecessor_lost_timeout):  # longer than the predecessor time-out
        out = tick(fw, t, *original, soc=0.5)
        assert state_of(fw) is State.GO_UP
        assert fw.state_value.fix is not None and fw.state_value.fix.pred_id == PARTNER
        target = fw.target_shared(t)
        assert target is not None and fw.error_angle_rad is not None
        # the target is the original predecessor itself: it still stands on the place we go to
        local = nav.shared_to_local(target, fw.error_angle_rad)
        assert math.dist(local, nav.polar(range_cm, bearing)) < 1e-9
        assert out.wheel_left_cm_s + out.wheel_right_cm_s > 0.0  # driving toward it
    # once the new predecessor is heard, its guidance counts, whatever the order of the frames
    new = (
        beacon(GRANDPARENT, State.JOINED, 1, 0.9, range_cm=150.0, bearing_rad=0.2),
        heard(GRANDPARENT, radio.Guidance(2, 3.0, 150.0, 0.0), range_cm=150.0, bearing_rad=0.2),
    )
    for t, frames in ((300, (*original, *new)), (301, (*new, *original))):
        tick(fw, t, *frames, soc=0.5)
        assert fw.state_value.fix is not None and fw.state_value.fix.pred_id == GRANDPARENT
        target = fw.target_shared(t)
        assert target is not None and fw.error_angle_rad is not None
        shared_to_pred = nav.polar(150.0, 0.2 - fw.error_angle_rad)
        offset = TREE.offset_cm(2)
        assert math.dist(target, (shared_to_pred[0] + offset[0], shared_to_pred[1] + offset[1])) < 1e-9


def test_go_up_ignores_guidance_from_a_robot_that_is_neither_predecessor() -> None:
    fw = going_up_from_label_4()
    stranger = (beacon(7, State.GO_DOWN, 4, 0.9), heard(7, radio.Guidance(2, 2.0, 80.0, 0.1)))
    for t in range(101, 102 + PARAMS.predecessor_lost_timeout):
        tick(fw, t, *stranger, soc=0.5)
    assert fw.state is State.ASKING  # nobody guided it: it lost its predecessor and applies again


def test_go_up_near_the_place_it_takes_lets_its_partner_go_down_and_guides_it() -> None:
    fw = going_up_from_label_4()

    def from_grandparent(range_cm: float) -> tuple[RadioFrame, RadioFrame]:
        # the grandparent straight behind us, sending error angle 0 and bearing 0: our error angle is 0, and the
        # target (label 2, 100 cm from label 1 along the shared x axis) is 100 - range_cm ahead of us
        stamp = {"range_cm": range_cm, "bearing_rad": math.pi}
        return (
            beacon(GRANDPARENT, State.JOINED, 1, 0.9, **stamp),
            heard(GRANDPARENT, radio.Guidance(2, 0.0, range_cm, 0.0), **stamp),
        )

    applications = (heard(PARTNER, radio.GoDownApply(4)), heard(7, radio.LabelApply(4)))
    far = tick(fw, 101, *from_grandparent(100.0 + PARAMS.taking_place_cm + 5.0), *applications, soc=0.5)
    assert not [m for m in sent(far) if isinstance(m, radio.LabelConfirm | radio.LabelReject)]
    near = tick(fw, 102, *from_grandparent(100.0 + PARAMS.taking_place_cm - 5.0), *applications, soc=0.5)
    assert fw.state is State.GO_UP
    replies = [m for m in sent(near) if isinstance(m, radio.LabelConfirm | radio.LabelReject)]
    assert replies == [radio.LabelConfirm(4, PARTNER)]  # only the partner going down, nobody else
    joining = beacon(PARTNER, State.JOINING, 4, 0.9, range_cm=40.0, bearing_rad=1.0)
    out = tick(fw, 103, *from_grandparent(100.0 + PARAMS.taking_place_cm - 10.0), joining, soc=0.5)
    assert guided_labels(out) == [4]


def test_go_down_applies_every_tick_once_it_makes_room() -> None:
    fw = going_down_from_label_1()
    far = beacon(PARTNER, State.GO_UP, 1, 0.5, range_cm=PARAMS.godown_make_room_cm + 10.0)
    applying = [t for t in range(101, 111) if radio.GoDownApply(2) in sent(tick(fw, t, far))]
    assert applying == [t for t in range(101, 111) if (t - 100) % PARAMS.request_period == 0]
    near = beacon(PARTNER, State.GO_UP, 1, 0.5, range_cm=PARAMS.godown_make_room_cm - 1.0)
    assert all(radio.GoDownApply(2) in sent(tick(fw, t, near)) for t in range(111, 121))


def test_go_up_on_its_original_predecessors_guidance_is_not_yet_taking_the_place() -> None:
    fw = going_up_from_label_4()
    near = 20.0  # within taking_place_cm of the original predecessor, which it is guided by
    original = (
        beacon(PARTNER, State.GO_DOWN, 4, 0.9, range_cm=near),
        heard(PARTNER, radio.Guidance(2, 2.0, near, 0.1), range_cm=near),
    )
    out = tick(fw, 101, *original, heard(PARTNER, radio.GoDownApply(4)), soc=0.5)
    assert fw.state_value.fix is not None and fw.state_value.fix.pred_id == PARTNER
    assert radio.LabelConfirm(4, PARTNER) not in sent(out)
