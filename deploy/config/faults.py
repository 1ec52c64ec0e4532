"""The declared, seeded fault schedule of a run: its grammar, its checks, and what is in force at each step.

``swarmfw run --faults SPEC`` and a scenario's list of fault strings both go through :func:`parse_faults`. It turns
comma-separated items into a frozen :class:`FaultPlan` of typed records, or raises a one-line
:class:`base.errors.SwarmfwError` naming the offending item. The plan is pure data: no I/O, no clock, no randomness (the
radio medium draws the radio faults from its own seeded stream).

The grammar (P a probability, L a mean burst in frames, T and J steps, S and E steps, ID a robot id, IDS ids joined by
``+``, K a station id; a run of S stations has the stations 0..S-1 and the robots S..S+N-1)::

    loss=P[@S-E]       each frame is lost (independently)
    burst=P:L[@S-E]    Gilbert-Elliott burst loss per directed link: a share P of frames lost, in bursts of
                       L frames on average (L >= 1, P <= L / (L + 1))
    delay=T[:J][@S-E]  every frame arrives T steps late, plus 0..J more (uniform)
    dup=P[@S-E]        each frame is handed over twice
    corrupt=P[@S-E]    one byte of each frame is flipped
    partition=S-E:IDS  robots IDS (the station is 0) hear nobody outside the set and nobody outside hears them
    kill=ID@S          the robot's process is killed: it stops, falls silent, stays as an obstacle
    restart=ID@S       a fresh firmware boots Free and rejoins; on a robot that is not killed, a reboot (the
                       process is killed and restarted at the same boundary)
    pause=ID@S-E       the firmware is frozen and the motors stopped, then resumed
    dead=ID@S          the battery is emptied
    station_off=K@S[-E]  the charger of station K stops from step S (until E): it charges nobody, and the
                       station's battery_soc input reads 0.0 meanwhile

Steps are step boundaries: ``@S`` happens just before step S. A window ``@S-E`` is in force for the steps S <= step < E:
it starts at boundary S and ends at boundary E, with 0 <= S < E <= the run's steps. A radio item without a window holds
for the whole run, from boundary 0 on. A windowed item of the same name overrides it while in force. Both override the
scenario's ``[world.radio]`` values, which :meth:`FaultPlan.radio_at` takes as its base. Windowed items of one name may
not overlap, and each name is given for the whole run at most once. Partitions add up: a frame is dropped when it
crosses any cut in force.

Per robot, the events must make a story: no two at one step, no kill of a killed robot, no pause of a killed one, no
event inside one of its pause windows, nothing after ``dead``. A station may be partitioned or switched off
(``station_off`` windows of one station may not overlap), nothing else. A
battery that runs flat by itself during the run is the world's business, not the plan's.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Literal, cast

from base.errors import SwarmfwError

if TYPE_CHECKING:  # the world's radio: imported where used, so that an agent process never loads it
    from worldsim.radio_faults import RadioFaults

ChanceName = Literal["loss", "dup", "corrupt"]
RobotEventName = Literal["kill", "restart", "dead"]

FORMS: dict[str, str] = {
    "loss": "P[@S-E]",
    "burst": "P:L[@S-E]",
    "delay": "T[:J][@S-E]",
    "dup": "P[@S-E]",
    "corrupt": "P[@S-E]",
    "partition": "S-E:IDS",
    "kill": "ID@S",
    "restart": "ID@S",
    "pause": "ID@S-E",
    "dead": "ID@S",
    "station_off": "K@S[-E]",
}
"""Every fault name and the form of its value."""

FAULTS_HELP = ", ".join(f"{name}={form}" for name, form in FORMS.items()) + " (comma-separated)"
"""One line for a ``--faults`` flag's help."""


@dataclass(frozen=True, slots=True)
class Chance:
    """``loss``, ``dup`` or ``corrupt``: each frame suffers it with ``probability``."""

    name: ChanceName
    probability: float
    start: int = 0  # the boundary it starts at
    end: int | None = None  # the boundary it ends at; None: the whole run (no window given)


@dataclass(frozen=True, slots=True)
class Burst:
    """``burst``: Gilbert-Elliott burst loss, a share ``probability`` of frames lost in bursts of ``length``."""

    probability: float
    length: float
    start: int = 0
    end: int | None = None
    name: ClassVar[str] = "burst"


@dataclass(frozen=True, slots=True)
class Delay:
    """``delay``: every frame arrives ``ticks`` steps late plus a uniform 0..``jitter``."""

    ticks: int
    jitter: int = 0
    start: int = 0
    end: int | None = None
    name: ClassVar[str] = "delay"


@dataclass(frozen=True, slots=True)
class Partition:
    """``partition``: ``robots`` hear nobody outside the set, and nobody outside hears them."""

    robots: frozenset[int]
    start: int
    end: int
    name: ClassVar[str] = "partition"


@dataclass(frozen=True, slots=True)
class RobotEvent:
    """``kill``, ``restart`` or ``dead`` (the battery emptied): something that happens to a robot at ``start``."""

    name: RobotEventName
    robot: int
    start: int

    @property
    def end(self) -> None:
        """An event does not end (a kill lasts until a restart)."""
        return None


@dataclass(frozen=True, slots=True)
class Pause:
    """``pause``: the robot's firmware is frozen and its motors stopped from ``start``, resumed at ``end``."""

    robot: int
    start: int
    end: int
    name: ClassVar[str] = "pause"


@dataclass(frozen=True, slots=True)
class StationOff:
    """``station_off``: the charger of ``station`` holds off from ``start`` (to ``end``; None: the run's end)."""

    station: int
    start: int
    end: int | None = None
    name: ClassVar[str] = "station_off"


RadioFault = Chance | Burst | Delay | Partition
Fault = Chance | Burst | Delay | Partition | RobotEvent | Pause | StationOff


def fault_spec(fault: Fault) -> str:
    """The grammar's spelling of one fault (parsing it gives ``fault`` back)."""
    match fault:
        case Chance():
            value = _number(fault.probability)
        case Burst():
            value = f"{_number(fault.probability)}:{_number(fault.length)}"
        case Delay():
            value = f"{fault.ticks}:{fault.jitter}" if fault.jitter else str(fault.ticks)
        case Partition():
            return f"partition={fault.start}-{fault.end}:{'+'.join(map(str, sorted(fault.robots)))}"
        case RobotEvent():
            return f"{fault.name}={fault.robot}@{fault.start}"
        case Pause():
            return f"pause={fault.robot}@{fault.start}-{fault.end}"
        case StationOff():
            return f"station_off={fault.station}@{fault.start}" + ("" if fault.end is None else f"-{fault.end}")
    window = "" if fault.end is None else f"@{fault.start}-{fault.end}"
    return f"{fault.name}={value}{window}"


def fault_dict(fault: Fault) -> dict[str, object]:
    """One fault as plain data for summary.json: its name, spelling, steps and values."""
    out: dict[str, object] = {"fault": fault.name, "spec": fault_spec(fault), "start": fault.start, "end": fault.end}
    for field in dataclasses.fields(fault):
        if field.name == "name":
            continue
        value = getattr(fault, field.name)
        out[field.name] = sorted(value) if isinstance(value, frozenset) else value
    return out


def in_force(fault: Fault, step: int) -> bool:
    """True when ``fault`` holds during ``step`` (an event: from its step on)."""
    return fault.start <= step and (fault.end is None or step < fault.end)


@dataclass(frozen=True, slots=True)
class FaultPlan:
    """The checked fault schedule of one run, in the order it was given."""

    faults: tuple[Fault, ...] = ()

    def events_at(self, step: int) -> tuple[Fault, ...]:
        """What changes at the boundary before ``step``: first the faults that end there, then those that start.

        A fault starts at this boundary when ``fault.start == step``, and ends when ``fault.end == step``.
        """
        ending = tuple(fault for fault in self.faults if fault.end == step)
        return ending + tuple(fault for fault in self.faults if fault.start == step)

    def radio_changes_at(self, step: int) -> bool:
        """True when a radio fault starts or ends at the boundary before ``step``."""
        return any(isinstance(fault, RadioFault) for fault in self.events_at(step))

    def radio_at(self, step: int, base: RadioFaults | None = None) -> RadioFaults:
        """The radio faults in force during ``step``, laid over ``base`` (the scenario's; default: none).

        Whole-run items override ``base``, windowed ones override both; partitions add to ``base``'s.
        """
        from worldsim.radio_faults import RadioFaults

        faults = RadioFaults() if base is None else base
        cuts = list(faults.partitions)
        active = [fault for fault in self.faults if isinstance(fault, RadioFault) and in_force(fault, step)]
        for fault in sorted(active, key=lambda fault: fault.end is not None):  # stable: whole-run ones first
            match fault:
                case Chance(name="loss"):
                    faults = dataclasses.replace(faults, loss_probability=fault.probability)
                case Chance(name="dup"):
                    faults = dataclasses.replace(faults, duplicate_probability=fault.probability)
                case Chance(name="corrupt"):
                    faults = dataclasses.replace(faults, corrupt_probability=fault.probability)
                case Burst():
                    faults = dataclasses.replace(faults, burst_probability=fault.probability, burst_length=fault.length)
                case Delay():
                    faults = dataclasses.replace(
                        faults,
                        delay_probability=1.0 if fault.ticks or fault.jitter else 0.0,
                        delay_ticks=fault.ticks,
                        delay_jitter_ticks=fault.jitter,
                    )
                case Partition():
                    cuts.append(fault.robots)
        return dataclasses.replace(faults, partitions=tuple(cuts))

    def to_specs(self) -> tuple[str, ...]:
        """Every fault in the grammar: ``parse_faults(plan.to_specs(), ...) == plan``."""
        return tuple(fault_spec(fault) for fault in self.faults)

    def describe(self) -> str:
        """One line: every fault in the grammar, comma-separated ("none" when there is none)."""
        return ",".join(self.to_specs()) or "none"

    def as_dict(self) -> dict[str, object]:
        """The plan for summary.json: its spelling and every fault with its steps."""
        return {"spec": ",".join(self.to_specs()), "faults": [fault_dict(fault) for fault in self.faults]}


# --- parsing ---------------------------------------------------------------------------------------------------

_INT = r"-?[0-9]+"
_NUMBER = r"-?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?"
_WINDOW = rf"(?:@(?P<start>{_INT})-(?P<end>{_INT}))?"
_VALUES: dict[str, re.Pattern[str]] = {
    "chance": re.compile(rf"(?P<p>{_NUMBER}){_WINDOW}"),
    "burst": re.compile(rf"(?P<p>{_NUMBER}):(?P<length>{_NUMBER}){_WINDOW}"),
    "delay": re.compile(rf"(?P<ticks>{_INT})(?::(?P<jitter>{_INT}))?{_WINDOW}"),
    "partition": re.compile(rf"(?P<start>{_INT})-(?P<end>{_INT}):(?P<ids>{_INT}(?:\+{_INT})*)"),
    "event": re.compile(rf"(?P<robot>{_INT})@(?P<start>{_INT})"),
    "pause": re.compile(rf"(?P<robot>{_INT})@(?P<start>{_INT})-(?P<end>{_INT})"),
    "station_off": re.compile(rf"(?P<station>{_INT})@(?P<start>{_INT})(?:-(?P<end>{_INT}))?"),
}
_SHAPES: dict[str, str] = {
    "loss": "chance",
    "burst": "burst",
    "delay": "delay",
    "dup": "chance",
    "corrupt": "chance",
    "partition": "partition",
    "kill": "event",
    "restart": "event",
    "pause": "pause",
    "dead": "event",
    "station_off": "station_off",
}


@dataclass(frozen=True, slots=True)
class _Ids:
    """The agents of a run: stations 0..stations-1, robots stations..stations+robots-1."""

    robots: int
    stations: int = 1

    @property
    def last(self) -> int:
        return self.stations + self.robots - 1

    def robot_range(self) -> str:
        station_ids = "the station is 0" if self.stations == 1 else f"the stations are 0..{self.stations - 1}"
        return f"ids {self.stations}..{self.last}, {station_ids}"


def parse_faults(specs: Sequence[str], robots: int, steps: int, stations: int = 1) -> FaultPlan:
    """The checked plan of ``specs`` (each one or more comma-separated items) for a run of ``robots`` and ``steps``
    (and ``stations`` charging stations: agents 0..stations-1, the robots after them)."""
    faults: list[Fault] = []
    items: dict[Fault, str] = {}  # each fault's item as written, for the cross-item messages
    for spec in specs:
        for raw in spec.split(","):
            item = raw.strip()
            if not item:
                raise SwarmfwError(f"faults {spec!r}: an empty item (two commas, or one at an end)")
            fault = _parse_item(item, _Ids(robots, stations), steps)
            faults.append(fault)
            items.setdefault(fault, item)
    _check_radio(faults, items)
    _check_robots(faults, items)
    _check_stations(faults, items)
    return FaultPlan(tuple(faults))


def _fail(item: str, reason: str) -> SwarmfwError:
    return SwarmfwError(f"fault {item!r}: {reason}")


def _parse_item(item: str, robots: _Ids, steps: int) -> Fault:
    name, equals, value = item.partition("=")
    name = name.strip()
    if not equals:
        raise _fail(item, f"expected NAME=VALUE, NAME one of {', '.join(FORMS)}")
    if name not in FORMS:
        raise _fail(item, f"unknown fault {name!r} (expected one of {', '.join(FORMS)})")
    match = _VALUES[_SHAPES[name]].fullmatch(value.strip())
    if match is None:
        raise _fail(item, f"malformed value {value.strip()!r} (expected {name}={FORMS[name]})")
    return _BUILDERS[_SHAPES[name]](item, name, match, robots, steps)


def _window(item: str, match: re.Match[str], steps: int) -> tuple[int, int | None]:
    """The window of ``match``: (0, None) when it has none."""
    if match["start"] is None:
        return 0, None
    start, end = int(match["start"]), int(match["end"])
    _check_step(item, start, steps)
    if end <= start:
        raise _fail(item, f"end step {end} is not after start step {start}")
    if end > steps:
        raise _fail(item, f"end step {end} is beyond the run's {steps} steps")
    return start, end


def _check_step(item: str, step: int, steps: int) -> None:
    if step < 0:
        raise _fail(item, f"step {step} is negative")
    if step >= steps:
        raise _fail(item, f"step {step} is beyond the run (steps 0..{steps - 1})")


def _probability(item: str, text: str) -> float:
    value = float(text)
    if not 0.0 <= value <= 1.0:
        raise _fail(item, f"probability {text} is outside [0, 1]")
    return value


def _ticks(item: str, what: str, text: str) -> int:
    value = int(text)
    if value < 0:
        raise _fail(item, f"{what} {value} is negative")
    return value


def _robot(item: str, text: str, robots: _Ids, station: bool = False) -> int:
    robot = int(text)
    if 0 <= robot < robots.stations and not station:
        what = "the station (id 0)" if robots.stations == 1 else f"station {robot}"
        raise _fail(item, f"{what} can only be partitioned or switched off (station_off)")
    if not 0 <= robot <= robots.last:
        raise _fail(item, f"robot {robot} is not in the run ({robots.robot_range()})")
    return robot


def _station_off(item: str, name: str, match: re.Match[str], robots: _Ids, steps: int) -> Fault:
    station = int(match["station"])
    if not 0 <= station < robots.stations:
        ids = "the station is 0" if robots.stations == 1 else f"stations 0..{robots.stations - 1}"
        raise _fail(item, f"{station} is not a station of the run ({ids})")
    start = int(match["start"])
    _check_step(item, start, steps)
    if match["end"] is None:
        return StationOff(station, start)
    end = int(match["end"])
    if end <= start:
        raise _fail(item, f"end step {end} is not after start step {start}")
    if end > steps:
        raise _fail(item, f"end step {end} is beyond the run's {steps} steps")
    return StationOff(station, start, end)


def _chance(item: str, name: str, match: re.Match[str], robots: _Ids, steps: int) -> Fault:
    return Chance(cast(ChanceName, name), _probability(item, match["p"]), *_window(item, match, steps))


def _burst(item: str, name: str, match: re.Match[str], robots: _Ids, steps: int) -> Fault:
    share, length = _probability(item, match["p"]), float(match["length"])
    if not (math.isfinite(length) and length >= 1.0):
        raise _fail(item, f"mean burst length {match['length']} is not a finite number >= 1 (frames)")
    if share > length / (length + 1.0):
        raise _fail(item, f"share {match['p']} is over L / (L + 1) = {length / (length + 1.0):.6g}")
    return Burst(share, length, *_window(item, match, steps))


def _delay(item: str, name: str, match: re.Match[str], robots: _Ids, steps: int) -> Fault:
    ticks = _ticks(item, "delay", match["ticks"])
    jitter = 0 if match["jitter"] is None else _ticks(item, "jitter", match["jitter"])
    return Delay(ticks, jitter, *_window(item, match, steps))


def _partition(item: str, name: str, match: re.Match[str], robots: _Ids, steps: int) -> Fault:
    start, end = _window(item, match, steps)
    assert end is not None
    ids = [_robot(item, text, robots, station=True) for text in match["ids"].split("+")]
    if len(set(ids)) != len(ids):
        raise _fail(item, "a robot is listed twice")
    return Partition(frozenset(ids), start, end)


def _event(item: str, name: str, match: re.Match[str], robots: _Ids, steps: int) -> Fault:
    start = int(match["start"])
    _check_step(item, start, steps)
    return RobotEvent(cast(RobotEventName, name), _robot(item, match["robot"], robots), start)


def _pause(item: str, name: str, match: re.Match[str], robots: _Ids, steps: int) -> Fault:
    robot = _robot(item, match["robot"], robots)
    start, end = _window(item, match, steps)
    assert end is not None
    return Pause(robot, start, end)


_BUILDERS: dict[str, Callable[[str, str, re.Match[str], _Ids, int], Fault]] = {
    "chance": _chance,
    "burst": _burst,
    "delay": _delay,
    "partition": _partition,
    "event": _event,
    "pause": _pause,
    "station_off": _station_off,
}


def _check_radio(faults: list[Fault], items: dict[Fault, str]) -> None:
    """Each radio name: at most one whole-run item, and windows that do not overlap."""
    seen: dict[str, list[Fault]] = {}
    for fault in faults:
        if not isinstance(fault, Chance | Burst | Delay):
            continue
        for other in seen.setdefault(fault.name, []):
            if fault.end is None and other.end is None:
                raise _fail(items[fault], f"{fault.name} is already set for the whole run by {items[other]!r}")
            if fault.end is not None and other.end is not None and fault.start < other.end and other.start < fault.end:
                raise _fail(items[fault], f"overlaps {items[other]!r}")
        seen[fault.name].append(fault)


def _check_robots(faults: list[Fault], items: dict[Fault, str]) -> None:
    """Per robot, in step order: a story that makes sense (see the module's docstring)."""
    by_robot: dict[int, list[RobotEvent | Pause]] = {}
    for fault in faults:
        if isinstance(fault, RobotEvent | Pause):
            by_robot.setdefault(fault.robot, []).append(fault)
    for robot, events in by_robot.items():
        events.sort(key=lambda fault: fault.start)  # stable: same-step events keep their order
        previous: RobotEvent | Pause | None = None
        killed: RobotEvent | None = None
        pause: Pause | None = None  # the latest pause window
        for fault in events:
            item = items[fault]
            if previous is not None and previous.start == fault.start:
                raise _fail(item, f"robot {robot} already has {items[previous]!r} at step {fault.start}")
            if isinstance(previous, RobotEvent) and previous.name == "dead":
                raise _fail(item, f"robot {robot}'s battery is emptied before, by {items[previous]!r}")
            if pause is not None and fault.start < pause.end:
                raise _fail(item, f"{'overlaps' if isinstance(fault, Pause) else 'falls inside'} {items[pause]!r}")
            if isinstance(fault, Pause):
                if killed is not None:
                    raise _fail(item, f"robot {robot} is killed by {items[killed]!r} (no restart before)")
                pause = fault
            elif fault.name == "kill":
                if killed is not None:
                    raise _fail(item, f"robot {robot} is already killed by {items[killed]!r}")
                killed = fault
            elif fault.name == "restart":
                killed = None
            previous = fault


def _check_stations(faults: list[Fault], items: dict[Fault, str]) -> None:
    """Per station, ``station_off`` windows that do not overlap (one without an end lasts to the run's end)."""
    seen: dict[int, list[StationOff]] = {}
    for fault in faults:
        if not isinstance(fault, StationOff):
            continue
        for other in seen.setdefault(fault.station, []):
            fault_end, other_end = fault.end or math.inf, other.end or math.inf
            if fault.start < other_end and other.start < fault_end:
                raise _fail(items[fault], f"overlaps {items[other]!r}")
        seen[fault.station].append(fault)


def _number(value: float) -> str:
    """A float spelt so that ``float()`` gives it back: ``10`` for 10.0, else its repr."""
    return str(int(value)) if value.is_integer() and abs(value) < 1e15 else repr(value)
