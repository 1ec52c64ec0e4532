"""The firmware shell: conditions gathered from real radio frames drive the FSM, and the right frames go out.

Each test scripts what one robot hears, tick by tick, and checks its state, label and broadcasts.
"""

from __future__ import annotations

import math

from agent.firmware import Firmware
from agent.fsm import NO_LABEL, State
from agent.params import FirmwareParams
from base.hal import RadioFrame, TickInputs, TickOutputs
from deploy.patterns import resolve_pattern
from protocol import radio

TREE = resolve_pattern("c")  # label 1 on the station; 2 and 3 hang on 1 at 0 and 180 degrees
PARAMS = FirmwareParams()
STATION = 0


def heard(sender: int, msg: radio.Message, range_cm: float = 100.0, bearing_rad: float = 0.0) -> RadioFrame:
    return RadioFrame(sender, range_cm, bearing_rad, radio.encode(msg))


def tick(fw: Firmware, t: int, *frames: RadioFrame, soc: float = 1.0) -> TickOutputs:
    return fw.tick(TickInputs(t, tuple(frames), soc))


def sent(out: TickOutputs) -> list[radio.Message]:
    return [radio.decode(payload) for payload in out.broadcasts]


def state_of(fw: Firmware) -> State:
    """The state now (a call, so the type checker does not carry an earlier assertion over a tick)."""
    return fw.state


def station_beacon() -> RadioFrame:
    return heard(STATION, radio.Beacon(int(State.JOINED), 0, 1.0), range_cm=150.0, bearing_rad=1.0)


def free_robot_applying_for_label_1(robot_id: int = 5) -> tuple[Firmware, int]:
    fw = Firmware(robot_id, TREE, PARAMS)
    t = 0
    while fw.state is State.FREE:
        out = tick(fw, t, station_beacon())
        t += 1
        assert t < 100
    assert fw.state is State.ASKING and fw.announced_label == 1
    assert radio.LabelApply(1) in sent(out)
    return fw, t


def test_free_robot_asks_for_the_lowest_label_whose_predecessor_is_joined() -> None:
    _, t = free_robot_applying_for_label_1()
    assert t >= PARAMS.label_search_wait  # it listened before choosing


def test_free_robot_without_a_joined_predecessor_keeps_orbiting() -> None:
    fw = Firmware(5, TREE, PARAMS)
    for t in range(60):  # hears only a Free robot: no label is proper
        out = tick(fw, t, heard(7, radio.Beacon(int(State.FREE), NO_LABEL, 1.0)))
    assert fw.state is State.FREE
    assert radio.Beacon(int(State.FREE), NO_LABEL, 1.0) in sent(out)


def test_accepted_application_joins_rejected_one_frees() -> None:
    fw, t = free_robot_applying_for_label_1()
    tick(fw, t, station_beacon(), heard(STATION, radio.LabelConfirm(1, 5)))
    assert (fw.state, fw.label) == (State.JOINING, 1)

    fw, t = free_robot_applying_for_label_1()
    tick(fw, t, station_beacon(), heard(STATION, radio.LabelReject(1, 5)))
    assert (fw.state, fw.label) == (State.FREE, NO_LABEL)

    fw, t = free_robot_applying_for_label_1()
    tick(fw, t, station_beacon(), heard(STATION, radio.LabelConfirm(1, 6)))  # someone else's confirmation
    assert fw.state is State.ASKING


def test_unanswered_application_times_out_to_free() -> None:
    fw, t = free_robot_applying_for_label_1()
    for k in range(PARAMS.reply_timeout + 2):
        tick(fw, t + k, station_beacon())
    assert fw.state is State.FREE


def test_station_confirms_one_applicant_and_rejects_the_other() -> None:
    station = Firmware(STATION, TREE, PARAMS, station=True)
    out = tick(station, 0, heard(5, radio.LabelApply(1)), heard(6, radio.LabelApply(1)))
    assert radio.LabelConfirm(1, 5) in sent(out) and radio.LabelReject(1, 6) in sent(out)
    assert station.state is State.JOINED and station.label == 0
    # a repeated application by the accepted robot is confirmed again, the other still rejected
    out = tick(station, 1, heard(6, radio.LabelApply(1)), heard(5, radio.LabelApply(1)))
    assert radio.LabelConfirm(1, 5) in sent(out) and radio.LabelReject(1, 6) in sent(out)


def guidance_to(label: int, pred: int, robot_xy: tuple[float, float], pred_xy: tuple[float, float]) -> RadioFrame:
    """Guidance a predecessor at ``pred_xy`` (heading 0, error angle 0) sends a robot at ``robot_xy`` (heading 0)."""
    dx, dy = robot_xy[0] - pred_xy[0], robot_xy[1] - pred_xy[1]
    range_cm = math.hypot(dx, dy)
    bearing_from_pred = math.atan2(dy, dx) % (2 * math.pi)
    bearing_to_pred = math.atan2(-dy, -dx)
    return heard(pred, radio.Guidance(label, bearing_from_pred, range_cm, 0.0), range_cm, bearing_to_pred)


def test_joining_robot_drives_to_its_target_and_joins_there() -> None:
    fw, t = free_robot_applying_for_label_1()
    tick(fw, t, station_beacon(), heard(STATION, radio.LabelConfirm(1, 5)))
    far = tick(fw, t + 1, guidance_to(1, STATION, (60.0, 0.0), (0.0, 0.0)))
    assert fw.state is State.JOINING
    # the target is right behind it: it turns in place at full speed before driving
    assert abs(far.wheel_left_cm_s + far.wheel_right_cm_s) < 1e-9 and abs(far.wheel_left_cm_s) > 20.0
    assert abs(fw.error_angle_rad or 0.0) < 1e-3  # heading 0 found from guidance alone
    near = tick(fw, t + 2, guidance_to(1, STATION, (4.0, -3.0), (0.0, 0.0)))
    assert state_of(fw) is State.JOINED and near.processing_load
    assert near.telemetry.state == int(State.JOINED) and near.telemetry.label == 1


def joined_robot(label: int, robot_id: int = 5) -> Firmware:
    fw = Firmware(robot_id, TREE, PARAMS)
    fw.state, fw.label, fw.error_angle_rad = State.JOINED, label, 0.0
    return fw


def test_joined_robot_asks_to_exchange_when_its_predecessor_has_more_energy() -> None:
    fw = joined_robot(2)
    pred = heard(3, radio.Beacon(int(State.JOINED), 1, 0.95))
    out = tick(fw, 100, pred, soc=0.60)
    assert fw.state is State.UP_ASKING
    assert radio.ExchangeRequest(2, round(0.60 * 255) / 255) in sent(out)
    # approved: it takes its predecessor's label and goes up
    tick(fw, 101, pred, heard(3, radio.ExchangeApprove(2, 5)), soc=0.60)
    assert (fw.state, fw.label) == (State.GO_UP, 1)


def test_no_exchange_request_without_an_energy_lead_or_when_charged() -> None:
    fw = joined_robot(2)
    tick(fw, 100, heard(3, radio.Beacon(int(State.JOINED), 1, 0.62)), soc=0.60)
    assert fw.state is State.JOINED  # the lead is under the margin
    fw = joined_robot(2)
    tick(fw, 100, heard(3, radio.Beacon(int(State.JOINED), 1, 1.0)), soc=0.85)
    assert fw.state is State.JOINED  # charged: no need to go to the station


def test_denied_exchange_returns_to_joined() -> None:
    fw = joined_robot(2)
    pred = heard(3, radio.Beacon(int(State.JOINED), 1, 0.95))
    tick(fw, 100, pred, soc=0.60)
    tick(fw, 101, pred, heard(3, radio.ExchangeDeny(2, 5)), soc=0.60)
    assert fw.state is State.JOINED


def test_robot_on_the_station_grants_only_once_charged_and_then_goes_down() -> None:
    asker = heard(8, radio.Beacon(int(State.UP_ASKING), 2, 0.5), bearing_rad=0.0)
    fw = joined_robot(1)
    out = tick(fw, 100, asker, heard(8, radio.ExchangeRequest(2, 0.5)), soc=0.70)
    assert radio.ExchangeDeny(2, 8) in sent(out) and fw.state is State.JOINED
    out = tick(fw, 101, asker, heard(8, radio.ExchangeRequest(2, 0.5)), soc=0.90)
    assert radio.ExchangeApprove(2, 8) in sent(out)
    assert state_of(fw) is State.GO_DOWN and fw.announced_label == 2
    # it steps aside, then applies for the label it left free; once confirmed it joins there
    moving = tick(fw, 102, heard(8, radio.Beacon(int(State.GO_UP), 1, 0.5)))
    assert (moving.wheel_left_cm_s, moving.wheel_right_cm_s) != (0.0, 0.0)
    assert radio.GoDownApply(2) in sent(tick(fw, 100 + PARAMS.request_period + 1, heard(8, radio.Beacon(5, 1, 0.5))))
    tick(fw, 110, heard(8, radio.Beacon(int(State.JOINED), 1, 0.5)), heard(8, radio.LabelConfirm(2, 5)))
    assert (fw.state, fw.label) == (State.JOINING, 2)


def test_predecessor_with_a_busy_successor_denies() -> None:
    fw = joined_robot(1)
    joining = heard(9, radio.Beacon(int(State.JOINING), 3, 0.9), bearing_rad=math.pi)
    out = tick(fw, 100, joining, heard(8, radio.ExchangeRequest(2, 0.5)), soc=0.95)
    assert radio.ExchangeDeny(2, 8) in sent(out) and fw.state is State.JOINED


def test_garbage_frames_are_counted_and_dropped() -> None:
    fw = Firmware(5, TREE, PARAMS)
    tick(fw, 0, RadioFrame(3, 50.0, 0.0, b"\xff\x00"), RadioFrame(3, 50.0, 0.0, b""))
    assert fw.stats.bad_frames == 2 and fw.state is State.FREE
