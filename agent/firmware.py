"""One robot's firmware: ``Firmware.tick(inputs) -> outputs``, a fixed pipeline per control tick.

Theory of operation. Each tick runs, in order:

1. **sense**   decode every radio frame heard since the last tick; update the neighbour table; collect the frames
               addressed to this robot (replies, guidance) and to its label's successors (applications, requests);
2. **estimate** update the error angle from fresh guidance and the control vector to the target (Section II-A);
3. **decide**  gather the conditions of Table II (and answer applications and exchange requests as predecessor);
4. **transition** one pure FSM step (:func:`agent.fsm.step`), then the entry actions of the new state;
5. **act**     wheel speeds from the state's navigation rule; radio frames: state beacon, applications, replies and
               guidance for every successor.

All per-robot state lives in the object: many firmwares can share a process. Nothing here reads a clock, sleeps or
performs I/O; time is the tick number. The station is the same firmware with ``station=True``: label 0, always
Joined, error angle 0 (it defines the shared reference direction), never moves.

Standard library only (plus ``protocol.radio``, itself standard library only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from agent import navigation as nav
from agent.exchange import grants_exchange, wants_exchange
from agent.fsm import NO_LABEL, Condition, Conditions, State, step
from agent.neighbours import Neighbour, NeighbourTable
from agent.params import FirmwareParams
from agent.tree import Tree
from base.hal import Telemetry, TickInputs, TickOutputs
from protocol import radio

_IN_PATTERN = (State.JOINING, State.JOINED)  # robots a Free robot orbits around (Section IV-B)
_GUIDED = (State.JOINING, State.JOINED, State.UP_ASKING, State.GO_UP)  # states that receive guidance
_BUSY_SUCCESSOR = (State.JOINING, State.GO_UP, State.GO_DOWN)  # a successor in these blocks exchanges
_HOLDING = (
    State.JOINING,
    State.JOINED,
    State.UP_ASKING,
    State.GO_UP,
    State.GO_DOWN,
)  # states that occupy a label
_STILL = (State.JOINED, State.UP_ASKING)  # states that hold their place
_GUIDANCE_FRESH_TICKS = 0  # only guidance heard this very tick steers: after any turn the error angle is stale
_DECODE_CACHE_SIZE = 256  # payloads remembered per robot


@dataclass(frozen=True, slots=True)
class GuidanceFix:
    """The latest guidance for this robot's label, with the radio stamp of the frame that carried it."""

    tick: int
    pred_id: int
    range_to_pred_cm: float
    bearing_to_pred_rad: float  # measured by this robot (the radio stamp)
    bearing_from_pred_rad: float  # measured by the predecessor (in the frame)
    pred_error_angle_rad: float


@dataclass(slots=True)
class _Heard:
    """Frames of one tick that matter to this robot, sorted by kind."""

    applications: list[tuple[int, int, bool]] = field(default_factory=list)  # (sender, label, is_go_down)
    exchange_requests: list[tuple[int, int, float]] = field(default_factory=list)  # (sender, label, soc)
    label_reply: bool | None = None  # True confirmed, False rejected, None no reply
    exchange_reply: bool | None = None  # True approved, False denied, None no reply


@dataclass(slots=True)
class FirmwareStats:
    bad_frames: int = 0
    transitions: int = 0


class Firmware:
    def __init__(self, robot_id: int, tree: Tree, params: FirmwareParams, station: bool = False) -> None:
        self.robot_id = robot_id
        self.tree = tree
        self.params = params
        self.station = station
        self.state = State.JOINED if station else State.FREE
        self.label = 0 if station else NO_LABEL
        self.target_label = NO_LABEL  # Asking: label applied for. GoDown: our old successor's label.
        self.entered_tick = 0
        self.retry_after_tick = 0  # back-off after a rejection or denial
        self.error_angle_rad: float | None = 0.0 if station else None
        self.fix: GuidanceFix | None = None
        self.last_guidance_tick = 0
        self.partner_id = -1  # GoDown: the robot taking our place
        self.old_label = NO_LABEL  # GoDown: the label we gave up
        self.sidestep_sign = 1.0
        self.neighbours = NeighbourTable(params.neighbour_expiry)
        self.granted: dict[int, tuple[int, int]] = {}  # successor label -> (applicant id, tick)
        self.refused_until: dict[int, int] = {}  # label -> tick before which we do not apply for it again
        self.stats = FirmwareStats()
        self._candidate = NO_LABEL
        self._replies: list[bytes] = []
        self._decode_cache: dict[bytes, radio.Message] = {}
        self._sidestep_ticks = round(params.godown_sidestep_cm / params.max_speed_cm_s / 0.1) + 10

    # ------------------------------------------------------------------ the tick pipeline
    def tick(self, inputs: TickInputs) -> TickOutputs:
        t = inputs.tick
        soc = _quantised_soc(inputs.battery_soc)
        heard = self._sense(inputs, t)
        self._estimate(t)
        self._replies = []
        conditions = self._decide(t, soc, heard)
        new_state = step(self.state, conditions)
        if new_state is not self.state:
            self._enter(new_state, t)
        left, right = self._wheels(t)
        return TickOutputs(
            left,
            right,
            self._broadcasts(t, soc),
            self.state is State.JOINED and not self.station,
            Telemetry(int(self.state), self.announced_label),
        )

    @property
    def announced_label(self) -> int:
        """The label this robot's beacon carries: its own, or the one it applies for (Asking, GoDown)."""
        if self.state in (State.ASKING, State.GO_DOWN):
            return self.target_label
        return self.label

    # ------------------------------------------------------------------ 1. sense
    def _sense(self, inputs: TickInputs, t: int) -> _Heard:
        heard = _Heard()
        table = self.neighbours
        me = self.robot_id
        for frame in inputs.frames:
            nb = table.heard(frame.sender, frame.range_cm, frame.bearing_rad, t)
            msg = self._decode(frame.payload)
            if msg is None:
                continue
            if isinstance(msg, radio.Beacon):
                nb.state, nb.label, nb.soc = msg.state, msg.label, msg.soc
            elif isinstance(msg, radio.Guidance):
                if msg.label == self.label and self.label > 0 and self._is_pred(nb):
                    self.fix = GuidanceFix(
                        t, frame.sender, frame.range_cm, frame.bearing_rad, msg.bearing_rad, msg.error_angle_rad
                    )
                    self.last_guidance_tick = t
            elif isinstance(msg, radio.LabelApply | radio.GoDownApply):
                heard.applications.append((frame.sender, msg.label, isinstance(msg, radio.GoDownApply)))
            elif isinstance(msg, radio.LabelConfirm | radio.LabelReject):
                if msg.applicant == me and msg.label == self.target_label:
                    heard.label_reply = isinstance(msg, radio.LabelConfirm)
            elif isinstance(msg, radio.ExchangeRequest):
                heard.exchange_requests.append((frame.sender, msg.label, msg.soc))
            elif isinstance(msg, radio.ExchangeApprove | radio.ExchangeDeny):
                if msg.requester == me and msg.label == self.label:  # a reply to our own request
                    heard.exchange_reply = isinstance(msg, radio.ExchangeApprove)
                continue
        table.expire(t)
        return heard

    def _decode(self, payload: bytes) -> radio.Message | None:
        """Decode a frame, remembering recent payloads: beacons and guidance repeat byte for byte while robots hold
        still, so most frames are decoded once. A bad frame is counted and dropped."""
        cache = self._decode_cache
        msg = cache.get(payload)
        if msg is None:
            try:
                msg = radio.decode(payload)
            except radio.RemoteProtocolError:
                self.stats.bad_frames += 1
                return None
            if len(cache) >= _DECODE_CACHE_SIZE:
                cache.clear()
            cache[payload] = msg
        return msg

    def _is_pred(self, nb: Neighbour) -> bool:
        """Whether a neighbour is (announces) this robot's predecessor; unknown neighbours get the benefit."""
        return nb.state < 0 or nb.label == self.tree.pred(self.label)

    # ------------------------------------------------------------------ 2. estimate
    def _estimate(self, t: int) -> None:
        fix = self.fix
        if self.station or fix is None or fix.tick != t:
            return
        if fix.range_to_pred_cm >= self.params.min_pred_range_cm or self.error_angle_rad is None:
            self.error_angle_rad = nav.error_angle(
                fix.bearing_to_pred_rad, fix.bearing_from_pred_rad, fix.pred_error_angle_rad
            )

    def target_shared(self, t: int) -> tuple[float, float] | None:
        """The vector to this robot's target in the shared frame, when fresh guidance allows it."""
        fix, e = self.fix, self.error_angle_rad
        if fix is None or e is None or self.label <= 0 or t - fix.tick > _GUIDANCE_FRESH_TICKS:
            return None
        return nav.target_vector_shared(
            fix.range_to_pred_cm, fix.bearing_to_pred_rad, e, self.tree.offset_cm(self.label)
        )

    def _arrived(self, t: int) -> bool:
        v = self.target_shared(t)
        tol = self.params.arrive_tolerance_cm
        return v is not None and abs(v[0]) < tol and abs(v[1]) < tol

    # ------------------------------------------------------------------ 3. decide
    def _decide(self, t: int, soc: float, heard: _Heard) -> Conditions:
        p = self.params
        holding: set[Condition] = set()
        granted_exchange = self._answer_exchange_requests(heard, soc)
        self._answer_applications(heard, t, accepting=self.state is State.JOINED and not granted_exchange)
        state = self.state
        if state is State.FREE:
            if t >= self.retry_after_tick and t - self.entered_tick >= p.label_search_wait:
                self._candidate = self._proper_label(t)
                if self._candidate != NO_LABEL:
                    holding.add(Condition.GOT_PROPER_LABEL)
        elif state is State.ASKING:
            if heard.label_reply is True:
                holding.add(Condition.LABEL_ACCEPTED)
            elif heard.label_reply is False or t - self.entered_tick > p.reply_timeout:
                holding.add(Condition.LABEL_REJECTED)
        elif state is State.JOINING or state is State.GO_UP:
            if self._arrived(t):
                holding.add(Condition.ARRIVED if state is State.JOINING else Condition.ARRIVED_UP)
            elif t - self.last_guidance_tick > p.predecessor_lost_timeout:
                holding.add(Condition.PREDECESSOR_LOST)
        elif state is State.JOINED:
            if granted_exchange:
                holding.add(Condition.EXCHANGE_GRANTED)
            elif self._wants_exchange(t, soc):
                holding.add(Condition.LESS_ENERGY_THAN_PREDECESSOR)
        elif state is State.UP_ASKING:
            if heard.exchange_reply is True:
                holding.add(Condition.EXCHANGE_APPROVED)
            elif heard.exchange_reply is False or t - self.entered_tick > p.reply_timeout:
                holding.add(Condition.EXCHANGE_DENIED)
        elif state is State.GO_DOWN:
            partner = self.neighbours.get(self.partner_id)
            if heard.label_reply is True:
                holding.add(Condition.SUCCESSOR_TAKING_PLACE)
            elif (
                partner is None or t - partner.heard_tick > p.godown_wait or t - self.entered_tick > 10 * p.godown_wait
            ):
                holding.add(Condition.GODOWN_LOST)
            elif partner.label != self.old_label and t - self.entered_tick > p.reply_timeout:
                holding.add(Condition.EXCHANGE_ABORTED)  # our approval never reached it: keep our place
        return Conditions(frozenset(holding))

    def _proper_label(self, t: int) -> int:
        """Condition (1): the lowest free label whose predecessor is heard in state Joined."""
        occupied: set[int] = set()
        joined: set[int] = set()
        for n in self.neighbours.by_id.values():
            if n.state > 0:
                occupied.add(n.label)
            if n.state == State.JOINED:
                joined.add(n.label)
        tree = self.tree
        refused_until = self.refused_until
        for label in range(1, tree.n_labels + 1):
            if label not in occupied and tree.pred(label) in joined and refused_until.get(label, -1) <= t:
                return label
        return NO_LABEL

    def _successors_busy(self) -> bool:
        """A successor of ours is Joining, going up or going down: no exchange may start (Section IV-C)."""
        children = self.tree.children(self.label) if self.label >= 0 else ()
        return any(n.label in children and n.state in _BUSY_SUCCESSOR for n in self.neighbours.by_id.values())

    def _deployment_pending(self) -> bool:
        """Deployment before charging: one of our successor labels is free and a Free or Asking robot is about to
        take it; we stay to guide it rather than start an exchange (a robot in the pattern cannot guide while it
        moves). Once no robot looks for a label, or all our successor labels are held, exchanges go ahead."""
        children = self.tree.children(self.label)
        if not children:
            return False
        searching = False
        held: set[int] = set()
        for n in self.neighbours.by_id.values():
            if n.state == State.FREE or n.state == State.ASKING:
                searching = True
            elif n.state > 0:
                held.add(n.label)
        return searching and any(child not in held for child in children)

    def _pred_neighbour(self) -> Neighbour | None:
        pred_label = self.tree.pred(self.label)
        for n in self.neighbours.holders(pred_label):
            if n.state == State.JOINED:
                return n
        return None

    def _wants_exchange(self, t: int, soc: float) -> bool:
        """Condition (8): the predecessor has more energy, or ours is below the lower threshold."""
        p = self.params
        if self.label < 2 or t < self.retry_after_tick or self._successors_busy():
            return False
        pred = self._pred_neighbour()
        if pred is None:
            return False
        # ask only when the predecessor's own rule lets it agree (the station robot charges up to the threshold)
        return wants_exchange(soc, pred.soc, p) and grants_exchange(pred.label, pred.soc, soc, p)

    def _answer_exchange_requests(self, heard: _Heard, soc: float) -> bool:
        """As predecessor: approve the weakest requester if we may (conditions (6)/(9) of our successors).

        Returns whether we granted one (condition (10) for us).
        """
        if self.label < 0 or not heard.exchange_requests:
            return False
        children = self.tree.children(self.label)
        requests = sorted((r for r in heard.exchange_requests if r[1] in children), key=lambda r: (r[2], r[0]))
        if not requests:
            return False
        may_grant = (
            self.state is State.JOINED
            and not self.station
            and not self._successors_busy()
            and (self.label == 1 or self._pred_neighbour() is not None)  # someone must guide the robot going up
            and not self._deployment_pending()
        )
        granted = False
        for sender, label, requester_soc in requests:
            if may_grant and not granted and grants_exchange(self.label, soc, requester_soc, self.params):
                granted = True
                self.partner_id, self._candidate = sender, label
                self._replies.append(radio.encode(radio.ExchangeApprove(label, sender)))
            else:
                self._replies.append(radio.encode(radio.ExchangeDeny(label, sender)))
        return granted

    def _answer_applications(self, heard: _Heard, t: int, accepting: bool) -> None:
        """As predecessor: confirm one applicant per successor label, GoDown applicants first."""
        if self.label < 0 or not heard.applications:
            return
        children = self.tree.children(self.label)
        for sender, label, _ in sorted(heard.applications, key=lambda a: (not a[2], a[0])):
            if label not in children:
                continue
            previous = self.granted.get(label)
            if previous is not None and t - previous[1] > self.params.reply_timeout:
                previous = None
            taken_by_other = any(n.robot_id != sender and n.state in _HOLDING for n in self.neighbours.holders(label))
            ok = accepting and not taken_by_other and (previous is None or previous[0] == sender)
            if ok:
                self.granted[label] = (sender, t)
                self._replies.append(radio.encode(radio.LabelConfirm(label, sender)))
            else:
                self._replies.append(radio.encode(radio.LabelReject(label, sender)))

    # ------------------------------------------------------------------ 4. entry actions
    def _enter(self, new: State, t: int) -> None:
        old = self.state
        p = self.params
        self.stats.transitions += 1
        self.state = new
        self.entered_tick = t
        if new is State.ASKING:
            if old is State.FREE:
                self.target_label = self._candidate
            else:  # lost the predecessor while Joining or going up: apply again for the same label
                self.target_label, self.label = self.label, NO_LABEL
        elif new is State.JOINING:
            self.label, self.target_label = self.target_label, NO_LABEL
            self.fix, self.last_guidance_tick = None, t
        elif new is State.FREE:
            if old is State.ASKING:  # refused: a robot we cannot hear may hold it; try other labels first
                self.refused_until[self.target_label] = t + p.refused_label_wait
            self.label = self.target_label = NO_LABEL
            self.fix = None
            self.retry_after_tick = t + p.label_search_wait + self.robot_id % 7
        elif new is State.JOINED:
            if old is State.UP_ASKING:
                self.retry_after_tick = t + p.reply_timeout
            elif old is State.GO_DOWN:
                self.label, self.target_label = self.old_label, NO_LABEL
        elif new is State.GO_UP:
            self.label = self.tree.pred(self.label)
            self.fix, self.last_guidance_tick = None, t
        elif new is State.GO_DOWN:
            self.old_label = self.label
            self.target_label, self.label = self._candidate, NO_LABEL
            self.fix = None
            self.sidestep_sign = self._choose_sidestep_side()

    def _choose_sidestep_side(self) -> float:
        """Step aside to the side with more room (farther from the nearest other robot)."""
        partner = self.neighbours.get(self.partner_id)
        if partner is None:
            return 1.0
        step_cm = self.params.godown_sidestep_cm
        best_sign, best_room = 1.0, -1.0
        for sign in (1.0, -1.0):
            sx, sy = nav.polar(step_cm, partner.bearing_rad + sign * math.pi / 2)
            room = min(
                (
                    math.hypot(sx - ox, sy - oy)
                    for n in self.neighbours.by_id.values()
                    if n.robot_id != self.partner_id
                    for ox, oy in (nav.polar(n.range_cm, n.bearing_rad),)
                ),
                default=math.inf,
            )
            if room > best_room:
                best_sign, best_room = sign, room
        return best_sign

    # ------------------------------------------------------------------ 5. act
    def _wheels(self, t: int) -> tuple[float, float]:
        state = self.state
        if self.station:
            return (0.0, 0.0)
        p = self.params
        u: tuple[float, float] | None = None
        if state is State.FREE or state is State.ASKING:
            pattern = [(n.range_cm, n.bearing_rad) for n in self.neighbours.by_id.values() if n.state in _IN_PATTERN]
            if pattern:
                u = nav.orbit_force(pattern, p.orbit_distance_cm, p.orbit_tangential)
        elif state is State.JOINING or state is State.GO_UP:
            v = self.target_shared(t)
            if v is not None and self.error_angle_rad is not None and not self._arrived(t):
                u = nav.shared_to_local(v, self.error_angle_rad)
        elif state is State.JOINED or state is State.UP_ASKING:
            v = self.target_shared(t)
            if v is not None and self.error_angle_rad is not None and math.hypot(*v) > p.settle_tolerance_cm:
                u = nav.shared_to_local(v, self.error_angle_rad)
        elif state is State.GO_DOWN:
            partner = self.neighbours.get(self.partner_id)
            if partner is not None and t - self.entered_tick < self._sidestep_ticks:
                u = nav.polar(p.godown_sidestep_cm, partner.bearing_rad + self.sidestep_sign * math.pi / 2)
        if u is None:
            return (0.0, 0.0)
        ux, uy = u
        rx, ry = nav.repulsion(self._obstacles(), p.safety_distance_cm, 1.5)
        return nav.wheel_speeds((ux + rx, uy + ry), p.max_speed_cm_s, p.wheel_base_cm, p.heading_gain, p.distance_gain)

    def _obstacles(self) -> list[tuple[float, float]]:
        """Joined robots to keep clear of; the robot we navigate to (our predecessor) is not an obstacle."""
        fix = self.fix
        pred_id = fix.pred_id if fix is not None else -1
        return [
            (n.range_cm, n.bearing_rad)
            for n in self.neighbours.by_id.values()
            if n.state == State.JOINED and n.robot_id != pred_id
        ]

    def _broadcasts(self, t: int, soc: float) -> tuple[bytes, ...]:
        p = self.params
        out = self._replies
        state = self.state
        period = p.beacon_period_still if state in _STILL else p.beacon_period
        if t == self.entered_tick or (t + self.robot_id) % period == 0:  # staggered by id
            out.append(radio.encode(radio.Beacon(int(state), self.announced_label, soc)))
        resend = (t - self.entered_tick) % p.request_period == 0
        if state is State.ASKING and resend:
            out.append(radio.encode(radio.LabelApply(self.target_label)))
        elif state is State.GO_DOWN and resend:
            out.append(radio.encode(radio.GoDownApply(self.target_label)))
        elif state is State.UP_ASKING and resend:
            out.append(radio.encode(radio.ExchangeRequest(self.label, soc)))
        elif state is State.JOINED and self.error_angle_rad is not None:
            out.extend(self._guidance(t, self.error_angle_rad))
        return tuple(out)

    def _guidance(self, t: int, error_angle_rad: float) -> list[bytes]:
        """A guidance frame for every successor label that some robot holds (Section IV-B, Joining): every tick
        to a moving successor, less often to one holding its place."""
        frames: list[bytes] = []
        p = self.params
        for child in self.tree.children(self.label):
            for n in self.neighbours.holders(child):
                if n.state in _GUIDED:
                    period = p.guidance_period_still if n.state in _STILL else p.guidance_period
                    if (t + child) % period:
                        break
                    frames.append(
                        radio.encode(radio.Guidance(child, n.bearing_rad % nav.TWO_PI, n.range_cm, error_angle_rad))
                    )
                    break
        return frames


def _quantised_soc(soc: float) -> float:
    """The energy as the radio carries it, so that a robot compares like with like."""
    return round(min(1.0, max(0.0, soc)) * 255.0) / 255.0


def make_firmware(robot_id: int, tree: Tree, params: FirmwareParams, station: bool = False) -> Firmware:
    return Firmware(robot_id, tree, params, station)
