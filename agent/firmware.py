"""One robot's firmware: ``Firmware.tick(inputs) -> outputs``, a thin shell around a pure core.

Everything the robot remembers is one :class:`agent.state.FirmwareState` value. Only this shell assigns to it (and keeps
the frame decoder's memo and counters); the phases read it and return values, and sensing updates the neighbour table it
holds. Nothing here reads a clock, sleeps or performs I/O: time is the tick number.

Theory of operation. Each tick runs the same fixed pipeline over the state value:

1. **sense** (:mod:`agent.sense`): decode the frames heard since the last tick, update the neighbour table, and sort out
   what concerns us: replies, guidance, applications and requests for our successor labels;
2. **estimate** (:mod:`agent.estimate`): the error angle from fresh guidance (Section II-A), and how the robot gets on
   toward its target (:func:`agent.healing.progress`: a robot that no longer gets closer is blocked);
3. **decide** (:mod:`agent.decide`): the conditions of Table II, our replies as a predecessor, and the label and partner
   an entry action needs, as one :class:`agent.decide.Decision`. A GoDown robot whose partner has come near stops
   holding its place (:func:`agent.decide.makes_room`);
4. **step** (:func:`agent.fsm.step`): one pure FSM transition, then the new state's entry action (:mod:`agent.entry`);
5. **act** (:mod:`agent.act`): wheel speeds from the state's navigation rule; the replies, the state beacon,
   applications, requests and guidance for every successor.

No phase imports a later one, and no other module of the package but the forest's shell around it
(:mod:`agent.forest_firmware`) imports this shell (tests/test_import_claims.py).

The station is decided here, once, when the firmware is built. It starts Joined at label 0 with error angle 0: it
defines the shared reference direction. It runs its own short tick, never moves and never changes state. It confirms
applications for label 1, denies every exchange request, and beacons and guides like a Joined robot.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from agent.act import broadcasts, processing, wheels
from agent.decide import answer_applications, decide, deny_exchange_requests, makes_room
from agent.entry import enter
from agent.estimate import target_shared, updated_error_angle
from agent.fsm import State, step
from agent.healing import progress
from agent.params import FirmwareParams
from agent.sense import DecodeMemo, FrameDecoder, quantised_soc, sense
from agent.state import FirmwareState, Setup, free_robot_state, station_state
from agent.tree import Tree
from base.hal import IDLE_OUTPUTS, OFF_STATE, Telemetry, TickInputs, TickOutputs


@dataclass(frozen=True, slots=True)
class FirmwareStats:
    bad_frames: int = 0  # frames that did not decode, dropped
    transitions: int = 0  # FSM transitions taken
    rejected: dict[str, int] = field(default_factory=dict)  # the bad frames by reason (RemoteProtocolError.reason)


class Firmware:
    def __init__(
        self,
        robot_id: int,
        tree: Tree,
        params: FirmwareParams,
        station: bool = False,
        *,
        start: FirmwareState | None = None,
        decode_memo: DecodeMemo | None = None,
    ) -> None:
        """``start``: the state value to start from (default: a Free robot, or the station). ``decode_memo``: the
        memo of decoded payloads, when firmwares of one process share one (default: a memo of its own)."""
        self.setup = Setup(robot_id, tree, params)
        self.station = station
        self._decoder = FrameDecoder(decode_memo or DecodeMemo(params.decode_cache_size))
        self._transitions = 0
        # the outputs of the last tick, handed out again while the next ones are equal: a robot at rest commands the
        # same every tick, and building a TickOutputs and its Telemetry (frozen, interpreted __init__) costs more than
        # comparing them (about a tenth of a robot's tick at 1,000 robots). These are placeholders: no firmware
        # reports OFF_STATE, so the first tick makes its own
        self._outputs, self._telemetry = IDLE_OUTPUTS, IDLE_OUTPUTS.telemetry
        self._left, self._right, self._processing = 0.0, 0.0, False
        self._frames: tuple[bytes, ...] = ()
        self._telemetry_state, self._telemetry_label = OFF_STATE, -1
        self._tick: Callable[[TickInputs], TickOutputs]
        if station:  # the one place the station differs from a robot
            self._state = start if start is not None else station_state(params)
            self._tick = self._station_tick
        else:
            self._state = start if start is not None else free_robot_state(params)
            self._tick = self._robot_tick

    def tick(self, inputs: TickInputs) -> TickOutputs:
        return self._tick(inputs)

    def _robot_tick(self, inputs: TickInputs) -> TickOutputs:
        setup, t, s = self.setup, inputs.tick, self._state
        soc = quantised_soc(inputs.battery_soc)
        heard = sense(setup, s, inputs.frames, t, self._decoder)  # 1. sense (updates s.neighbours)
        if heard.guidance is not None:  # 2. estimate (and how we get on toward the target)
            s.error_angle_rad = updated_error_angle(setup.params, heard.guidance, s.error_angle_rad)
            s.fix, s.last_guidance_tick = heard.guidance, t
            target = target_shared(setup.tree, setup.params, s, t)
            if target is not None:
                s.progress_cm, s.progress_tick = progress(setup.params, s, target, t)
        decision = decide(setup, s, heard, t, soc)  # 3. decide
        if decision.granted is not None:
            s.granted = decision.granted
        if decision.noticed is not None:
            s.noticed = decision.noticed
        if makes_room(setup, s):
            s.room_tick = t
        new = step(s.state, decision.conditions)  # 4. step, and the new state's entry action
        if new is not s.state:
            s = self._state = enter(setup, s, new, decision, t)
            self._transitions += 1
        left, right = wheels(setup, s, t)  # 5. act
        replies = decision.replies + decision.notices if decision.notices else decision.replies
        frames = broadcasts(setup, s, replies, t, soc)
        return self._outputs_of(left, right, frames, processing(s), int(s.state), s.announced_label)

    def _station_tick(self, inputs: TickInputs) -> TickOutputs:
        setup, t, s = self.setup, inputs.tick, self._state
        heard = sense(setup, s, inputs.frames, t, self._decoder)
        denials = deny_exchange_requests(setup.tree, s, heard.exchange_requests)
        confirmations, granted = answer_applications(setup, s, heard.applications, t, accepting=True)
        if granted is not None:
            s.granted = granted
        frames = broadcasts(setup, s, denials + confirmations, t, quantised_soc(inputs.battery_soc))
        return self._outputs_of(0.0, 0.0, frames, False, int(s.state), s.announced_label)

    def _outputs_of(
        self, left: float, right: float, frames: tuple[bytes, ...], load: bool, state: int, label: int
    ) -> TickOutputs:
        """``TickOutputs(left, right, frames, load, Telemetry(state, label))``: the last tick's value when equal (the
        records are frozen, so sharing one is safe), a new one otherwise."""
        if state != self._telemetry_state or label != self._telemetry_label:
            self._telemetry = Telemetry(state, label)
            self._telemetry_state, self._telemetry_label = state, label
        elif (
            load is self._processing
            and _same_float(left, self._left)
            and _same_float(right, self._right)
            and frames == self._frames
        ):
            return self._outputs
        self._left, self._right, self._frames, self._processing = left, right, frames, load
        self._outputs = TickOutputs(left, right, frames, load, self._telemetry)
        return self._outputs

    # ------------------------------------------------------------------ read-only views
    @property
    def state_value(self) -> FirmwareState:
        """Everything the robot remembers, as of the end of the last tick."""
        return self._state

    @property
    def robot_id(self) -> int:
        return self.setup.robot_id

    @property
    def state(self) -> State:
        return self._state.state

    @property
    def label(self) -> int:
        return self._state.label

    @property
    def announced_label(self) -> int:
        """The label this robot's beacon carries: its own, or the one it applies for (Asking, GoDown)."""
        return self._state.announced_label

    @property
    def error_angle_rad(self) -> float | None:
        return self._state.error_angle_rad

    @property
    def stats(self) -> FirmwareStats:
        return FirmwareStats(self._decoder.bad_frames, self._transitions, dict(self._decoder.rejected))

    def target_shared(self, t: int) -> tuple[float, float] | None:
        """The vector to this robot's target in the shared frame, when fresh guidance allows it."""
        return target_shared(self.setup.tree, self.setup.params, self._state, t)


def _same_float(a: float, b: float) -> bool:
    """``a`` and ``b`` are the same value, bit for bit as far as a command goes: 0.0 and -0.0 differ."""
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


def make_firmware(
    robot_id: int, tree: Tree, params: FirmwareParams, station: bool = False, decode_memo: DecodeMemo | None = None
) -> Firmware:
    return Firmware(robot_id, tree, params, station, decode_memo=decode_memo)
