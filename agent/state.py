"""One robot's state as one value: :class:`FirmwareState`, and :class:`Setup`, what the robot is built with.

Everything a robot remembers from one tick to the next is a field of one :class:`FirmwareState`. It holds the FSM state
and label, the label applied for, when the state was entered, the back-off, and the estimate (error angle and the
guidance fix it rests on). It also holds the exchange partner, the labels confirmed as predecessor and those refused to
the robot, its progress toward the target (to tell when it is blocked), and the :class:`agent.neighbours.NeighbourTable`
of the robots it hears. The phases of a tick read this value and return values; only the shell
(:class:`agent.firmware.Firmware`) assigns to its fields, and sensing updates the neighbour table in place.

The value is a slotted dataclass rather than a frozen one, for speed. A guidance frame changes it on about a quarter of
all ticks, and ``dataclasses.replace`` of a frozen value costs a third of a whole tick (measured on Python 3.11).
:class:`Setup` never changes: the robot's id, the tree model and the parameters.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from agent.fsm import NO_LABEL, State
from agent.neighbours import NeighbourTable
from agent.params import FirmwareParams
from agent.tree import Tree


@dataclass(frozen=True, slots=True)
class Setup:
    """What a robot is built with and keeps for life."""

    robot_id: int
    tree: Tree
    params: FirmwareParams


@dataclass(frozen=True, slots=True)
class GuidanceFix:
    """The latest guidance for this robot's label, with the radio stamp of the frame that carried it."""

    tick: int
    pred_id: int
    range_to_pred_cm: float
    bearing_to_pred_rad: float  # measured by this robot (the radio stamp)
    bearing_from_pred_rad: float  # measured by the predecessor (in the frame)
    pred_error_angle_rad: float


@dataclass(slots=True, kw_only=True)
class FirmwareState:
    """Everything one robot remembers between two ticks (only the firmware shell assigns to it)."""

    neighbours: NeighbourTable  # the robots heard; sensing updates it in place
    state: State = State.FREE
    label: int = NO_LABEL
    target_label: int = NO_LABEL  # Asking: the label applied for. GoDown: our old successor's label
    entered_tick: int = 0  # when the current state was entered
    retry_after_tick: int = 0  # back-off after a rejection or denial
    error_angle_rad: float | None = None  # None until guidance has given one
    fix: GuidanceFix | None = None  # the guidance the estimate rests on; reset whenever the target changes
    last_guidance_tick: int = 0  # Joining / GoUp: when the predecessor was last heard guiding us (or we set off)
    partner_id: int = -1  # GoDown: the robot taking our place. GoUp: the robot whose place we take
    # GoDown: the label we gave up. Asking from Joined: the label we keep if refused. Joining after such a move: the
    # label we apply for again if the new one is another's
    old_label: int = NO_LABEL
    sidestep_sign: float = 1.0  # GoDown: +1 steps aside to the left of the partner's bearing, -1 to the right
    room_tick: int = -1  # GoDown: when we began to step aside for the partner (-1: we still hold our place)
    # successor label -> (applicant id, tick confirmed); never changed in place, replaced by a new mapping
    granted: Mapping[int, tuple[int, int]] = field(default_factory=dict)
    refused_until: Mapping[int, int] = field(default_factory=dict)  # label -> tick before which we do not reapply
    noticed: Mapping[int, int] = field(default_factory=dict)  # label -> when we last sent a vacancy notice for it
    label_tick: int = 0  # when our label last changed: what we heard before is from elsewhere (agent.healing)
    # the distance to our target when we last got closer to it (or were pushed away), and when: a robot that has
    # not got closer for a while is blocked (agent.healing); reset whenever our label changes
    progress_cm: float = math.inf
    progress_tick: int = 0
    rest_cm: float = 0.0  # Joined: how far short of its target the robot came to rest, blocked (else 0)

    @property
    def announced_label(self) -> int:
        """The label this robot's beacon carries: its own, or the one it applies for (Asking, GoDown)."""
        if self.state is State.ASKING or self.state is State.GO_DOWN:
            return self.target_label
        return self.label


def free_robot_state(params: FirmwareParams) -> FirmwareState:
    """A robot as it starts: Free, no label, no estimate, nobody heard."""
    return FirmwareState(neighbours=NeighbourTable(params.neighbour_expiry))


def station_state(params: FirmwareParams) -> FirmwareState:
    """The charging station: Joined at label 0 for ever, error angle 0 (it defines the shared reference direction)."""
    return FirmwareState(
        neighbours=NeighbourTable(params.neighbour_expiry), state=State.JOINED, label=0, error_angle_rad=0.0
    )
