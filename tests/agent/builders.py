"""Hand-built firmware states, neighbour tables and radio frames for the firmware's tests.

The tree is pattern c: label 1 on the station; 2 and 3 hang on 1 at 0 and 180 degrees, 100 cm away; 4 on 2, 5 on 3,
6 on 4, 7 on 5, 8 on 6, 9 on 7. Positions (cm): 1 (0, 0), 2 (100, 0), 3 (-100, 0), 4 (100, -100), 5 (-100, -100),
6 (200, -100), 7 (-200, -100), 8 (200, 0), 9 (-200, 0).
"""

from __future__ import annotations

from agent.firmware import Firmware
from agent.fsm import HOLDING, NO_LABEL, State
from agent.neighbours import Neighbour, NeighbourTable
from agent.params import FirmwareParams
from agent.sense import quantised_soc
from agent.state import FirmwareState, Setup
from base.hal import RadioFrame, TickInputs, TickOutputs
from deploy.config.patterns import resolve_pattern
from protocol import radio

TREE = resolve_pattern("c")
PARAMS = FirmwareParams()
STATION = 0
ME = 5  # the robot under test, unless a test says otherwise


def setup(robot_id: int = ME, params: FirmwareParams = PARAMS) -> Setup:
    return Setup(robot_id, TREE, params)


def neighbour(
    robot_id: int,
    state: State | None,
    label: int = NO_LABEL,
    soc: float = 1.0,
    *,
    range_cm: float = 100.0,
    bearing_rad: float = 0.0,
    heard_tick: int = 100,
) -> Neighbour:
    """A neighbour as the table holds it; ``state=None``: heard, but no beacon yet."""
    if state is None:
        return Neighbour(robot_id, range_cm, bearing_rad, heard_tick)
    return Neighbour(robot_id, range_cm, bearing_rad, heard_tick, int(state), label, quantised_soc(soc))


def table(*neighbours: Neighbour, params: FirmwareParams = PARAMS) -> NeighbourTable:
    nt = NeighbourTable(params.neighbour_expiry)
    for n in neighbours:
        nt.by_id[n.robot_id] = n
    return nt


def joined(label: int, *neighbours: Neighbour, held: dict[int, int] | None = None) -> FirmwareState:
    """A Joined robot at ``label`` that has been guided before (error angle 0), hearing ``neighbours``; ``held``:
    label -> the last tick it heard some robot holding that label (besides the neighbours heard now, whose labels
    count as heard held when they were heard, as agent.sense records them)."""
    s = FirmwareState(neighbours=table(*neighbours), state=State.JOINED, label=label, error_angle_rad=0.0)
    for n in neighbours:
        if n.label >= 0 and State(n.state) in HOLDING:
            s.neighbours.held_tick[n.label] = max(s.neighbours.held_tick.get(n.label, n.heard_tick), n.heard_tick)
    s.neighbours.held_tick.update(held or {})
    return s


def firmware(start: FirmwareState | None = None, robot_id: int = ME, params: FirmwareParams = PARAMS) -> Firmware:
    return Firmware(robot_id, TREE, params, start=start)


def heard(sender: int, msg: radio.Message, range_cm: float = 100.0, bearing_rad: float = 0.0) -> RadioFrame:
    return RadioFrame(sender, range_cm, bearing_rad, radio.encode(msg))


def beacon(sender: int, state: State, label: int, soc: float = 1.0, **stamp: float) -> RadioFrame:
    return heard(sender, radio.Beacon(int(state), label, soc), **stamp)


def station_on_the_pad() -> RadioFrame:
    """The station's beacon as label 1's holder hears it, on the pad (it guides a robot going up to label 1)."""
    return beacon(STATION, State.JOINED, 0, range_cm=1.0)


def tick(fw: Firmware, t: int, *frames: RadioFrame, soc: float = 1.0) -> TickOutputs:
    return fw.tick(TickInputs(t, tuple(frames), soc))


def sent(out: TickOutputs) -> list[radio.Message]:
    return [radio.decode(payload) for payload in out.broadcasts]


def state_of(fw: Firmware) -> State:
    """The state now (a call, so the type checker does not carry an earlier assertion over a tick)."""
    return fw.state
