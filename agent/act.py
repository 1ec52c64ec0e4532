"""Act: wheel speeds and radio frames from the state value after the transition (paper Section IV-B).

:func:`wheels` gives the wheel speeds, :func:`broadcasts` the frames to send and :func:`processing` whether the robot
carries a base station's load. They are pure functions of the state value: they read it, never change it.

Theory of operation. :func:`wheels` applies the navigation rule of the robot's state:

- Free and Asking robots orbit the pattern; a Joined robot applying to move (healing) holds still instead.
- Joining and GoUp robots drive to their target.
- Joined and UpAsking robots close in on their target when they drifted. A robot blocked short of it closes in only
  beyond where it came to rest (:mod:`agent.healing`).
- A GoDown robot holds its place until its partner is near. It then steps aside, at right angles to the partner, for
  ``sidestep_ticks``.
- Every moving robot is pushed away from Joined robots nearer than the safety distance.

:func:`broadcasts` sends this tick's replies first. Then come the state beacon (on entering a state, then every beacon
period, staggered by id: every tick while moving, every ``beacon_period_still`` ticks holding a place and every
``beacon_period_free`` while Free, every tick by default), the repeated application or exchange request of Asking,
GoDown and UpAsking, and a Joined robot's guidance. A GoDown robot still on its place guides its other successors and
the partner going up to it, as a Joined robot would. A GoUp robot near the place it takes guides its partner going down.
:func:`processing` says when the robot carries a base station's processing load: Joined, and GoDown until the partner
has taken its place.
"""

from __future__ import annotations

import math
from typing import Final

from agent import navigation as nav
from agent.estimate import arrived, taking_place, target_shared
from agent.fsm import NO_LABEL, State
from agent.state import FirmwareState, Setup
from protocol import radio

# module constants are Final: compiled, a Final is a C static (or the literal itself), every other module name a
# look-up in the module's dict each time it is read
IN_PATTERN: Final = (State.JOINING, State.JOINED)  # robots a Free robot orbits around (Section IV-B)
GUIDED: Final = (State.JOINING, State.JOINED, State.UP_ASKING, State.GO_UP)  # states that receive guidance
STILL: Final = (State.JOINED, State.UP_ASKING)  # states that hold their place
# a neighbour's state is a plain int: compared with ints rather than the enum's members it compares natively when
# compiled, not through the interpreter's rich comparison (a sixth of a Free robot's tick at 1,000 robots)
JOINING: Final = int(State.JOINING)
JOINED: Final = int(State.JOINED)


def wheels(setup: Setup, s: FirmwareState, t: int) -> tuple[float, float]:
    """(left, right) wheel speeds in cm/s."""
    p = setup.params
    state = s.state
    u: tuple[float, float] | None = None
    if state is State.FREE or (state is State.ASKING and s.old_label == NO_LABEL):
        pattern = [
            (n.range_cm, n.bearing_rad) for n in s.neighbours.by_id.values() if n.state == JOINING or n.state == JOINED
        ]  # the neighbours in IN_PATTERN
        if pattern:
            u = nav.orbit_force(pattern, p.orbit_distance_cm, p.orbit_tangential)
    elif state is State.JOINING or state is State.GO_UP:
        v = target_shared(setup.tree, p, s, t)
        if v is not None and s.error_angle_rad is not None and not arrived(p, v):
            u = nav.shared_to_local(v, s.error_angle_rad)
    elif state is State.JOINED or state is State.UP_ASKING:
        v = target_shared(setup.tree, p, s, t)
        # a robot that came to rest blocked short of its target (healing) does not push on toward it
        if v is not None and s.error_angle_rad is not None and math.hypot(*v) > p.settle_tolerance_cm + s.rest_cm:
            u = nav.shared_to_local(v, s.error_angle_rad)
    elif state is State.GO_DOWN:
        partner = s.neighbours.get(s.partner_id)
        if partner is not None and s.room_tick >= 0 and t - s.room_tick < p.sidestep_ticks:
            u = nav.polar(p.godown_sidestep_cm, partner.bearing_rad + s.sidestep_sign * math.pi / 2)
    if u is None:
        return (0.0, 0.0)
    ux, uy = u
    rx, ry = nav.repulsion(obstacles(s), p.safety_distance_cm, p.repulsion_gain)
    return nav.wheel_speeds((ux + rx, uy + ry), p.max_speed_cm_s, p.wheel_base_cm, p.heading_gain, p.distance_gain)


def obstacles(s: FirmwareState) -> list[tuple[float, float]]:
    """Joined robots to keep clear of; the robot we navigate to (our predecessor) is not an obstacle."""
    fix = s.fix
    pred_id = fix.pred_id if fix is not None else -1
    return [
        (n.range_cm, n.bearing_rad) for n in s.neighbours.by_id.values() if n.state == JOINED and n.robot_id != pred_id
    ]


def broadcasts(
    setup: Setup, s: FirmwareState, replies: tuple[radio.Message, ...], t: int, soc: float
) -> tuple[bytes, ...]:
    """Every frame this robot sends at tick ``t``, replies first."""
    p = setup.params
    out = [radio.encode(reply) for reply in replies] if replies else []
    state = s.state
    if state in STILL:
        period = p.beacon_period_still
    else:
        period = p.beacon_period_free if state is State.FREE else p.beacon_period
    if t == s.entered_tick or (t + setup.robot_id) % period == 0:  # staggered by id
        out.append(beacon_frame(int(state), s.announced_label, soc))
    resend = (t - s.entered_tick) % p.request_period == 0
    if state is State.ASKING and resend:
        out.append(radio.encode(radio.LabelApply(s.target_label)))
    elif state is State.GO_DOWN:
        if resend or s.room_tick >= 0:  # every tick once the partner is near: it may take our place any moment
            out.append(radio.encode(radio.GoDownApply(s.target_label)))
        if s.room_tick < 0 and s.error_angle_rad is not None:  # still on our place: a base station
            out.extend(guidance(setup, s.old_label, s, t, s.error_angle_rad))
            out.extend(guidance_going_up(s, s.old_label, s.error_angle_rad))
    elif state is State.UP_ASKING and resend:
        out.append(radio.encode(radio.ExchangeRequest(s.label, soc)))
    elif state is State.GO_UP and s.error_angle_rad is not None and taking_place(setup.tree, p, s, t):
        out.extend(guidance(setup, s.label, s, t, s.error_angle_rad, only=s.partner_id))
    elif state is State.JOINED and s.error_angle_rad is not None:
        out.extend(guidance(setup, s.label, s, t, s.error_angle_rad))
    return tuple(out)


_BEACONS: Final[dict[tuple[int, int, float], bytes]] = {}  # beacon_frame's memo: (state, label, SoC) -> frame
_BEACONS_SIZE: Final = 4096  # entries; emptied when full (SoC is quantised: a swarm beacons a few hundred distinct
# frames)


def beacon_frame(state: int, label: int, soc: float) -> bytes:
    """``radio.encode_beacon(state, label, soc)``, remembered: a moving robot beacons every tick, and a look-up here
    costs less than the call into the interpreted codec. Only good frames are remembered: a bad value still raises."""
    key = (state, label, soc)
    frame = _BEACONS.get(key)
    if frame is None:
        if len(_BEACONS) >= _BEACONS_SIZE:
            _BEACONS.clear()
        frame = _BEACONS[key] = radio.encode_beacon(state, label, soc)
    return frame


def processing(s: FirmwareState) -> bool:
    """Whether the robot acts as a base station (the processing load of Table III): Joined, and GoDown until the
    successor has taken its place (it holds or stays beside it meanwhile, paper Section V)."""
    return s.state is State.JOINED or s.state is State.GO_DOWN


def guidance(setup: Setup, label: int, s: FirmwareState, t: int, error_angle_rad: float, only: int = -1) -> list[bytes]:
    """A guidance frame for every successor label of ``label`` that some robot holds (Section IV-B, Joining): every
    ``guidance_period`` ticks to a moving successor, every ``guidance_period_still`` to one holding its place
    (staggered by label). Of several robots announcing a label, the lowest-id one in a guided state is guided;
    ``only``: just the robot with that id."""
    frames: list[bytes] = []
    p = setup.params
    for child in setup.tree.children(label):
        for n in s.neighbours.holders(child):
            if n.state in GUIDED and (only < 0 or n.robot_id == only):
                period = p.guidance_period_still if n.state in STILL else p.guidance_period
                if (t + child) % period:
                    break
                frames.append(
                    radio.encode(radio.Guidance(child, n.bearing_rad % nav.TWO_PI, n.range_cm, error_angle_rad))
                )
                break
    return frames


def guidance_going_up(s: FirmwareState, label: int, error_angle_rad: float) -> list[bytes]:
    """GoDown, still on our place: guidance to the partner going up to it, every tick, for the case it does not
    hear its new predecessor (paper, GoUp: it is then guided by its original predecessor)."""
    partner = s.neighbours.get(s.partner_id)
    if partner is None or partner.state != State.GO_UP or partner.label != label:
        return []
    return [radio.encode(radio.Guidance(label, partner.bearing_rad % nav.TWO_PI, partner.range_cm, error_angle_rad))]
