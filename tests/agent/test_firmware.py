"""The firmware shell: conditions gathered from real radio frames drive the FSM, and the right frames go out.

Each test starts a robot from a hand-built :class:`FirmwareState` (or from scratch), scripts what it hears, tick by
tick, and checks its state, label, wheels and broadcasts.
"""

from __future__ import annotations

import math
from dataclasses import replace

from agent.firmware import Firmware
from agent.fsm import NO_LABEL, State
from agent.state import FirmwareState
from base.hal import RadioFrame, TickOutputs
from protocol import radio
from tests.agent.builders import (
    ME,
    PARAMS,
    STATION,
    TREE,
    beacon,
    firmware,
    heard,
    joined,
    neighbour,
    sent,
    state_of,
    station_on_the_pad,
    table,
    tick,
)


def station_beacon() -> RadioFrame:
    return beacon(STATION, State.JOINED, 0, range_cm=150.0, bearing_rad=1.0)


def free_robot_applying_for_label_1() -> tuple[Firmware, int]:
    fw = firmware()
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
    fw = firmware()
    outs = [tick(fw, t, beacon(7, State.FREE, NO_LABEL)) for t in range(60)]  # hears only a Free robot: no label
    assert fw.state is State.FREE
    last_period = [m for out in outs[-PARAMS.beacon_period_free :] for m in sent(out)]
    assert radio.Beacon(int(State.FREE), NO_LABEL, 1.0) in last_period


def test_accepted_application_joins_rejected_one_frees() -> None:
    fw, t = free_robot_applying_for_label_1()
    tick(fw, t, station_beacon(), heard(STATION, radio.LabelConfirm(1, ME)))
    assert (fw.state, fw.label) == (State.JOINING, 1)

    fw, t = free_robot_applying_for_label_1()
    tick(fw, t, station_beacon(), heard(STATION, radio.LabelReject(1, ME)))
    assert (fw.state, fw.label) == (State.FREE, NO_LABEL)
    assert fw.state_value.refused_until == {1: t + PARAMS.refused_label_wait}

    fw, t = free_robot_applying_for_label_1()
    tick(fw, t, station_beacon(), heard(STATION, radio.LabelConfirm(1, 6)))  # someone else's confirmation
    assert fw.state is State.ASKING


def test_unanswered_application_times_out_to_free() -> None:
    fw, t = free_robot_applying_for_label_1()
    for k in range(PARAMS.reply_timeout + 2):
        tick(fw, t + k, station_beacon())
    assert fw.state is State.FREE


def guidance_to(label: int, pred: int, robot_xy: tuple[float, float], pred_xy: tuple[float, float]) -> RadioFrame:
    """Guidance a predecessor at ``pred_xy`` (heading 0, error angle 0) sends a robot at ``robot_xy`` (heading 0)."""
    dx, dy = robot_xy[0] - pred_xy[0], robot_xy[1] - pred_xy[1]
    range_cm = math.hypot(dx, dy)
    bearing_from_pred = math.atan2(dy, dx) % (2 * math.pi)
    bearing_to_pred = math.atan2(-dy, -dx)
    return heard(pred, radio.Guidance(label, bearing_from_pred, range_cm, 0.0), range_cm, bearing_to_pred)


def test_joining_robot_drives_to_its_target_and_joins_there() -> None:
    fw, t = free_robot_applying_for_label_1()
    tick(fw, t, station_beacon(), heard(STATION, radio.LabelConfirm(1, ME)))
    far = tick(fw, t + 1, guidance_to(1, STATION, (60.0, 0.0), (0.0, 0.0)))
    assert fw.state is State.JOINING
    # the target is right behind it: it turns in place at full speed before driving
    assert abs(far.wheel_left_cm_s + far.wheel_right_cm_s) < 1e-9 and abs(far.wheel_left_cm_s) > 20.0
    assert abs(fw.error_angle_rad or 0.0) < 1e-3  # heading 0 found from guidance alone
    near = tick(fw, t + 2, guidance_to(1, STATION, (4.0, -3.0), (0.0, 0.0)))
    assert state_of(fw) is State.JOINED and near.processing_load
    assert near.telemetry.state == int(State.JOINED) and near.telemetry.label == 1


def test_joined_robot_asks_to_exchange_when_its_predecessor_has_more_energy() -> None:
    fw = firmware(joined(2))
    pred = beacon(3, State.JOINED, 1, 1.0)  # charged
    out = tick(fw, 100, pred, soc=0.55)
    assert fw.state is State.UP_ASKING
    assert radio.ExchangeRequest(2, round(0.55 * 255) / 255) in sent(out)
    # approved: it takes its predecessor's label and goes up
    tick(fw, 101, pred, heard(3, radio.ExchangeApprove(2, ME)), soc=0.55)
    assert (fw.state, fw.label) == (State.GO_UP, 1)


def test_no_exchange_request_without_an_energy_lead_or_when_charged() -> None:
    fw = firmware(joined(2))
    tick(fw, 100, beacon(3, State.JOINED, 1, 0.57), soc=0.55)
    assert fw.state is State.JOINED  # the lead is under the margin
    fw = firmware(joined(2))
    tick(fw, 100, beacon(3, State.JOINED, 1, 1.0), soc=0.85)
    assert fw.state is State.JOINED  # charged: no need to go to the station


def test_denied_exchange_returns_to_joined_and_backs_off() -> None:
    fw = firmware(joined(2))
    pred = beacon(3, State.JOINED, 1, 1.0)  # charged
    tick(fw, 100, pred, soc=0.55)
    tick(fw, 101, pred, heard(3, radio.ExchangeDeny(2, ME)), soc=0.55)
    assert fw.state is State.JOINED
    for t in range(102, 101 + PARAMS.reply_timeout):  # the back-off: it does not ask again at once
        tick(fw, t, pred, soc=0.55)
        assert state_of(fw) is State.JOINED
    tick(fw, 101 + PARAMS.reply_timeout, pred, soc=0.55)
    assert state_of(fw) is State.UP_ASKING


def test_robot_on_the_station_grants_only_once_charged_and_then_goes_down() -> None:
    asker = beacon(8, State.UP_ASKING, 2, 0.5)
    fw = firmware(joined(1))
    out = tick(fw, 100, asker, heard(8, radio.ExchangeRequest(2, 0.5)), soc=0.70)
    assert radio.ExchangeDeny(2, 8) in sent(out) and fw.state is State.JOINED
    out = tick(fw, 101, asker, station_on_the_pad(), heard(8, radio.ExchangeRequest(2, 0.5)), soc=0.90)
    assert radio.ExchangeApprove(2, 8) in sent(out)
    assert state_of(fw) is State.GO_DOWN and fw.announced_label == 2
    # it holds its place until the robot going up is near, steps aside, and applies for the label it left free;
    # once confirmed it joins there
    far = PARAMS.godown_make_room_cm + 10.0
    holding = tick(fw, 102, beacon(8, State.GO_UP, 1, 0.5, range_cm=far))
    assert (holding.wheel_left_cm_s, holding.wheel_right_cm_s) == (0.0, 0.0)
    moving = tick(fw, 103, beacon(8, State.GO_UP, 1, 0.5, range_cm=50.0))
    assert (moving.wheel_left_cm_s, moving.wheel_right_cm_s) != (0.0, 0.0)
    assert radio.GoDownApply(2) in sent(tick(fw, 101 + PARAMS.request_period, beacon(8, State.GO_UP, 1, 0.5)))
    tick(fw, 110, beacon(8, State.JOINED, 1, 0.5), heard(8, radio.LabelConfirm(2, ME)))
    assert (fw.state, fw.label) == (State.JOINING, 2)


def test_predecessor_with_a_busy_successor_denies() -> None:
    fw = firmware(joined(1))
    joining = beacon(9, State.JOINING, 3, 0.9, bearing_rad=math.pi)
    out = tick(fw, 100, joining, heard(8, radio.ExchangeRequest(2, 0.5)), soc=0.95)
    assert radio.ExchangeDeny(2, 8) in sent(out) and fw.state is State.JOINED


def test_garbage_frames_are_counted_by_reason_and_dropped() -> None:
    fw = firmware()
    tick(fw, 0, RadioFrame(3, 50.0, 0.0, b"\xff\x00"), RadioFrame(3, 50.0, 0.0, b""))
    tick(fw, 1, RadioFrame(3, 50.0, 0.0, b"\xff\x01"), RadioFrame(3, 50.0, 0.0, radio.encode(radio.LabelApply(2))[:-1]))
    assert fw.stats.bad_frames == 4 and fw.state is State.FREE
    assert fw.stats.rejected == {"unknown_type": 2, "empty": 1, "bad_length": 1}
    fw.stats.rejected.clear()  # a copy: the counts are the firmware's own
    assert sum(fw.stats.rejected.values()) == fw.stats.bad_frames


# ---------------------------------------------------------------------------------------- the station
def test_station_confirms_one_applicant_and_rejects_the_other() -> None:
    station = Firmware(STATION, TREE, PARAMS, station=True)
    out = tick(station, 0, heard(5, radio.LabelApply(1)), heard(6, radio.LabelApply(1)))
    assert radio.LabelConfirm(1, 5) in sent(out) and radio.LabelReject(1, 6) in sent(out)
    assert station.state is State.JOINED and station.label == 0
    # a repeated application by the accepted robot is confirmed again, the other still rejected
    out = tick(station, 1, heard(6, radio.LabelApply(1)), heard(5, radio.LabelApply(1)))
    assert radio.LabelConfirm(1, 5) in sent(out) and radio.LabelReject(1, 6) in sent(out)


def test_station_never_moves_never_exchanges_and_guides_label_1() -> None:
    station = Firmware(STATION, TREE, PARAMS, station=True)
    on_station = beacon(5, State.JOINING, 1, 0.2, range_cm=30.0, bearing_rad=0.5)
    for t in range(3 * PARAMS.beacon_period_still):
        out = tick(station, t, on_station, heard(5, radio.ExchangeRequest(1, 0.2), 30.0, 0.5), soc=1.0)
        assert (out.wheel_left_cm_s, out.wheel_right_cm_s, out.processing_load) == (0.0, 0.0, False)
        assert radio.ExchangeDeny(1, 5) in sent(out)
        guidance = [m for m in sent(out) if isinstance(m, radio.Guidance)]  # a moving successor: every tick
        assert [(g.label, g.error_angle_rad) for g in guidance] == [(1, 0.0)]
        assert abs(guidance[0].range_cm - 30.0) < 0.5 and abs(guidance[0].bearing_rad - 0.5) < 0.01
        assert (out.telemetry.state, out.telemetry.label) == (int(State.JOINED), 0)
    assert station.stats.transitions == 0


# ---------------------------------------------------------------------------------------- recovery rows
def test_go_up_robot_that_loses_its_predecessor_applies_again_for_the_label_it_went_up_to() -> None:
    start = FirmwareState(
        neighbours=table(), state=State.GO_UP, label=1, entered_tick=100, last_guidance_tick=100, error_angle_rad=0.0
    )
    fw = firmware(start)
    last_quiet = 100 + PARAMS.predecessor_lost_timeout
    for t in range(101, last_quiet + 1):  # no guidance for "a while" is not lost yet
        tick(fw, t)
        assert state_of(fw) is State.GO_UP
    out = tick(fw, last_quiet + 1)
    assert (fw.state, fw.label, fw.announced_label) == (State.ASKING, NO_LABEL, 1)
    assert radio.LabelApply(1) in sent(out)


def test_go_down_robot_whose_partner_vanished_becomes_free() -> None:
    start = FirmwareState(
        neighbours=table(neighbour(8, State.GO_UP, 1, heard_tick=100)),
        state=State.GO_DOWN,
        target_label=2,
        old_label=1,
        partner_id=8,
        entered_tick=100,
    )
    fw = firmware(start)
    for t in range(101, 101 + PARAMS.neighbour_expiry):  # still in the table
        tick(fw, t)
        assert state_of(fw) is State.GO_DOWN
    tick(fw, 101 + PARAMS.neighbour_expiry)  # forgotten: gone
    assert (fw.state, fw.label, fw.announced_label) == (State.FREE, NO_LABEL, NO_LABEL)


def test_go_down_robot_gives_up_after_its_overall_timeout_even_if_its_partner_is_heard() -> None:
    start = FirmwareState(
        neighbours=table(), state=State.GO_DOWN, target_label=2, old_label=1, partner_id=8, entered_tick=100
    )
    fw = firmware(start)
    limit = 100 + PARAMS.godown_timeout_factor * PARAMS.godown_wait
    for t in range(101, limit + 1):  # the partner went up to our old label and stays there, but never confirms
        tick(fw, t, beacon(8, State.JOINED, 1))
        assert state_of(fw) is State.GO_DOWN
    tick(fw, limit + 1, beacon(8, State.JOINED, 1))
    assert fw.state is State.FREE


def test_go_down_robot_whose_approval_was_never_acted_on_rejoins_at_its_old_label() -> None:
    start = FirmwareState(
        neighbours=table(), state=State.GO_DOWN, target_label=2, old_label=1, partner_id=8, entered_tick=100
    )
    fw = firmware(start)
    still_asking = beacon(8, State.UP_ASKING, 2, 0.5)  # the partner never went up: it still announces label 2
    for t in range(101, 101 + PARAMS.reply_timeout):
        tick(fw, t, still_asking)
        assert state_of(fw) is State.GO_DOWN
    out = tick(fw, 101 + PARAMS.reply_timeout, still_asking)
    assert (fw.state, fw.label, fw.announced_label) == (State.JOINED, 1, 1)
    assert radio.Beacon(int(State.JOINED), 1, 1.0) in sent(out)


# ---------------------------------------------------------------------------------------- radio duty
def guidance_ticks(out_by_tick: dict[int, TickOutputs], label: int) -> list[int]:
    return [
        t
        for t, out in out_by_tick.items()
        if any(isinstance(m, radio.Guidance) and m.label == label for m in sent(out))
    ]


def test_a_moving_successor_is_guided_every_tick_a_still_one_every_still_period() -> None:
    fw = firmware(joined(1))
    outs = {}
    for t in range(100, 120):
        moving = beacon(8, State.JOINING, 2, bearing_rad=0.0)
        still = beacon(9, State.JOINED, 3, bearing_rad=math.pi)
        outs[t] = tick(fw, t, moving, still)
    assert guidance_ticks(outs, 2) == list(range(100, 120))
    period = PARAMS.guidance_period_still
    assert guidance_ticks(outs, 3) == [t for t in range(100, 120) if (t + 3) % period == 0]  # staggered by label
    assert len(guidance_ticks(outs, 3)) == 20 // period


def test_a_moving_robot_beacons_every_tick_a_still_one_every_still_period() -> None:
    def beacon_ticks(fw: Firmware, frames: tuple[RadioFrame, ...] = ()) -> list[int]:
        return [t for t in range(100, 120) if any(isinstance(m, radio.Beacon) for m in sent(tick(fw, t, *frames)))]

    moving = FirmwareState(neighbours=table(), state=State.JOINING, label=2, entered_tick=90, last_guidance_tick=90)
    assert beacon_ticks(firmware(moving)) == list(range(100, 120))
    period = PARAMS.beacon_period_still
    still = beacon_ticks(firmware(joined(2), robot_id=8))
    assert still == [t for t in range(100, 120) if (t + 8) % period == 0]  # staggered by id
    assert len(still) == 20 // period


def test_a_free_robot_beacons_every_free_period_and_at_once_on_entering_free() -> None:
    # nobody steers by a Free robot's range and bearing; that it is there, the tables keep (neighbour_expiry)
    assert PARAMS.beacon_period_free == 1  # the default: every tick, as before
    params = replace(PARAMS, beacon_period_free=5)
    period = params.beacon_period_free
    assert period <= params.neighbour_expiry // 2  # one beacon of two lost still keeps it in every table
    fw = firmware(robot_id=3, params=params)
    ticks = [t for t in range(40) if any(isinstance(m, radio.Beacon) for m in sent(tick(fw, t)))]
    assert fw.state is State.FREE
    assert ticks == [0] + [t for t in range(1, 40) if (t + 3) % period == 0]  # on entering, then staggered by id
    # an Asking robot whose application goes unanswered goes back to Free and says so in the tick it does
    asking = FirmwareState(neighbours=table(), state=State.ASKING, target_label=2, entered_tick=0)
    fw = firmware(asking, robot_id=3, params=params)
    timeout = params.reply_timeout
    outs = {t: tick(fw, t) for t in range(timeout, timeout + 3)}
    entered = next(t for t, out in outs.items() if out.telemetry.state == int(State.FREE))
    assert (entered + 3) % period != 0  # not a tick of the period: the beacon is the one on entering Free
    assert radio.Beacon(outs[entered].telemetry.state, outs[entered].telemetry.label, 1.0) in sent(outs[entered])


# ---------------------------------------------------------------------------------------- GoDown sidestep
def go_down_next_to(obstacle_bearing_rad: float) -> tuple[Firmware, list[TickOutputs]]:
    """Robot on the station approves robot 8 (straight ahead) while a Joined robot stands 50 cm away at the given
    bearing; returns the firmware and its outputs while it steps aside (and the partner goes up to label 1)."""
    fw = firmware(joined(1))
    other = beacon(9, State.JOINED, 3, range_cm=50.0, bearing_rad=obstacle_bearing_rad)
    request = heard(8, radio.ExchangeRequest(2, 0.5))
    tick(fw, 100, beacon(8, State.UP_ASKING, 2, 0.5), other, station_on_the_pad(), request, soc=0.95)
    assert fw.state is State.GO_DOWN
    near = beacon(8, State.GO_UP, 1, 0.5, range_cm=50.0)  # near enough: it makes room at once
    outs = [tick(fw, t, near, other) for t in range(101, 101 + 2 * PARAMS.sidestep_ticks)]
    assert state_of(fw) is State.GO_DOWN
    return fw, outs


def test_go_down_steps_aside_at_right_angles_to_its_partner_toward_the_side_with_more_room() -> None:
    for obstacle_bearing, expected_sign in ((math.pi / 2, -1.0), (-math.pi / 2, 1.0)):
        fw, outs = go_down_next_to(obstacle_bearing)
        assert fw.state_value.sidestep_sign == expected_sign
        first = outs[0]
        # a target at right angles to the heading (the partner is straight ahead): a pure turn, toward the free side
        assert abs(first.wheel_left_cm_s + first.wheel_right_cm_s) < 1e-9 and abs(first.wheel_left_cm_s) > 10.0
        assert math.copysign(1.0, first.wheel_right_cm_s) == expected_sign  # right wheel forward: turning left


def test_go_down_steps_aside_only_for_the_first_sidestep_ticks() -> None:
    _, outs = go_down_next_to(math.pi / 2)
    moving = [k for k, out in enumerate(outs, start=1) if (out.wheel_left_cm_s, out.wheel_right_cm_s) != (0.0, 0.0)]
    assert moving == list(range(1, PARAMS.sidestep_ticks + 1))  # from the tick the partner was near
