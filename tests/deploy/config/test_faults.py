"""The fault grammar: golden parses, every validation error, what a plan puts in force at each step, round trips."""

from __future__ import annotations

import json
import re

import pytest
from hypothesis import given
from hypothesis import strategies as st

from base.errors import SwarmfwError
from deploy.config.faults import (
    FORMS,
    Burst,
    Chance,
    Delay,
    Fault,
    FaultPlan,
    Partition,
    Pause,
    RobotEvent,
    StationOff,
    fault_spec,
    parse_faults,
)
from worldsim.radio_faults import RadioFaults

ROBOTS, STEPS = 9, 8000

GOLDEN: list[tuple[str, tuple[Fault, ...]]] = [
    ("", ()),
    ("loss=0.1", (Chance("loss", 0.1),)),
    ("loss=0.3@1000-2000", (Chance("loss", 0.3, 1000, 2000),)),
    ("dup=1", (Chance("dup", 1.0),)),
    ("corrupt=.5@0-1", (Chance("corrupt", 0.5, 0, 1),)),
    ("corrupt=1e-3", (Chance("corrupt", 0.001),)),
    ("burst=0.2:10", (Burst(0.2, 10.0),)),
    ("burst=0.5:1@10-8000", (Burst(0.5, 1.0, 10, 8000),)),
    ("burst=0:2.5", (Burst(0.0, 2.5),)),
    ("delay=3", (Delay(3),)),
    ("delay=0:4", (Delay(0, 4),)),
    ("delay=2:1@5-6", (Delay(2, 1, 5, 6),)),
    ("partition=100-200:1+2+5", (Partition(frozenset({1, 2, 5}), 100, 200),)),
    ("partition=0-8000:0", (Partition(frozenset({0}), 0, 8000),)),
    ("kill=3@500", (RobotEvent("kill", 3, 500),)),
    ("restart=3@0", (RobotEvent("restart", 3, 0),)),
    ("dead=9@7999", (RobotEvent("dead", 9, 7999),)),
    ("pause=1@10-20", (Pause(1, 10, 20),)),
    (
        " kill=2@100 , restart=2@300,loss=0.05 ",
        (RobotEvent("kill", 2, 100), RobotEvent("restart", 2, 300), Chance("loss", 0.05)),
    ),
    ("restart=4@50,restart=4@60", (RobotEvent("restart", 4, 50), RobotEvent("restart", 4, 60))),  # two reboots
    ("pause=1@10-20,pause=1@20-30,kill=1@30", (Pause(1, 10, 20), Pause(1, 20, 30), RobotEvent("kill", 1, 30))),
    (
        "loss=0.1,loss=0.3@10-20,loss=0.2@20-30",
        (Chance("loss", 0.1), Chance("loss", 0.3, 10, 20), Chance("loss", 0.2, 20, 30)),
    ),
    ("partition=1-5:1+2,partition=3-9:2+3", (Partition(frozenset({1, 2}), 1, 5), Partition(frozenset({2, 3}), 3, 9))),
    ("station_off=0@5000", (StationOff(0, 5000),)),
    ("station_off=0@10-20,station_off=0@20-30", (StationOff(0, 10, 20), StationOff(0, 20, 30))),
]


@pytest.mark.parametrize(("spec", "faults"), GOLDEN)
def test_golden_parses(spec: str, faults: tuple[Fault, ...]) -> None:
    specs = [spec] if spec else []
    plan = parse_faults(specs, ROBOTS, STEPS)
    assert plan == FaultPlan(faults)
    assert parse_faults(plan.to_specs(), ROBOTS, STEPS) == plan
    assert parse_faults([item for item in spec.split(",") if item], ROBOTS, STEPS) == plan  # one item a string


def test_canonical_spelling() -> None:
    spec = "loss=0.10,burst=0.2:10.0@1-2,delay=3:0,partition=5-6:5+1+0,corrupt=1e-3,dead=1@4"
    assert parse_faults([spec], ROBOTS, STEPS).describe() == (
        "loss=0.1,burst=0.2:10@1-2,delay=3,partition=5-6:0+1+5,corrupt=0.001,dead=1@4"
    )
    assert FaultPlan().describe() == "none"


ERRORS: list[tuple[str, str, str]] = [  # spec, the offending item, a fragment of the reason
    ("jam=0.1", "jam=0.1", "unknown fault 'jam'"),
    ("loss", "loss", "expected NAME=VALUE"),
    ("loss=abc", "loss=abc", "malformed value 'abc' (expected loss=P[@S-E])"),
    ("loss=0.1@5", "loss=0.1@5", "malformed"),
    ("loss=nan", "loss=nan", "malformed"),
    ("burst=0.2", "burst=0.2", "expected burst=P:L[@S-E]"),
    ("delay=1.5", "delay=1.5", "malformed"),
    ("partition=1+2", "partition=1+2", "expected partition=S-E:IDS"),
    ("partition=1-5:", "partition=1-5:", "malformed"),
    ("kill=3", "kill=3", "expected kill=ID@S"),
    ("pause=3@5", "pause=3@5", "expected pause=ID@S-E"),
    ("kill=x@5", "kill=x@5", "malformed"),
    ("loss=1.5", "loss=1.5", "probability 1.5 is outside [0, 1]"),
    ("dup=-0.1", "dup=-0.1", "outside [0, 1]"),
    ("burst=1.2:10", "burst=1.2:10", "outside [0, 1]"),
    ("burst=0.6:1", "burst=0.6:1", "over L / (L + 1) = 0.5"),
    ("burst=0.1:0.5", "burst=0.1:0.5", "mean burst length 0.5"),
    ("burst=0.1:1e999", "burst=0.1:1e999", "not a finite number"),
    ("delay=-1", "delay=-1", "delay -1 is negative"),
    ("delay=1:-2", "delay=1:-2", "jitter -2 is negative"),
    ("kill=10@5", "kill=10@5", "robot 10 is not in the run (ids 1..9"),
    ("pause=-1@5-6", "pause=-1@5-6", "robot -1 is not in the run"),
    ("partition=1-5:1+10", "partition=1-5:1+10", "robot 10 is not in the run"),
    ("kill=0@5", "kill=0@5", "the station (id 0) can only be partitioned"),
    ("restart=0@5", "restart=0@5", "station"),
    ("pause=0@5-6", "pause=0@5-6", "station"),
    ("dead=0@5", "dead=0@5", "station"),
    ("partition=1-5:1+2+1", "partition=1-5:1+2+1", "listed twice"),
    ("loss=0.1@20-10", "loss=0.1@20-10", "end step 10 is not after start step 20"),
    ("pause=1@10-10", "pause=1@10-10", "end step 10 is not after start step 10"),
    ("partition=9-3:1", "partition=9-3:1", "not after"),
    ("loss=0.1@-5-10", "loss=0.1@-5-10", "step -5 is negative"),
    ("kill=1@8000", "kill=1@8000", "step 8000 is beyond the run (steps 0..7999)"),
    ("loss=0.1@8000-8001", "loss=0.1@8000-8001", "beyond the run"),
    ("pause=1@10-8001", "pause=1@10-8001", "end step 8001 is beyond the run's 8000 steps"),
    ("loss=0.1,kill=1@2,,dup=1", "", "an empty item"),
    ("loss=0.1,", "", "an empty item"),
    ("loss=0.1,loss=0.2", "loss=0.2", "loss is already set for the whole run by 'loss=0.1'"),
    ("delay=1@0-10,delay=2@9-20", "delay=2@9-20", "overlaps 'delay=1@0-10'"),
    ("burst=0.1:5@50-60,burst=0.2:3@0-51", "burst=0.2:3@0-51", "overlaps 'burst=0.1:5@50-60'"),
    ("pause=2@10-20,pause=2@15-30", "pause=2@15-30", "overlaps 'pause=2@10-20'"),
    ("pause=2@15-30,pause=2@10-20", "pause=2@15-30", "overlaps 'pause=2@10-20'"),  # in step order, not given order
    ("kill=2@10,kill=2@20", "kill=2@20", "robot 2 is already killed by 'kill=2@10'"),
    ("kill=2@10,pause=2@20-30", "pause=2@20-30", "robot 2 is killed by 'kill=2@10' (no restart before)"),
    ("pause=2@10-30,kill=2@20", "kill=2@20", "falls inside 'pause=2@10-30'"),
    ("pause=2@10-30,restart=2@29", "restart=2@29", "falls inside"),
    ("pause=2@10-30,dead=2@12", "dead=2@12", "falls inside"),
    ("kill=2@10,restart=2@10", "restart=2@10", "robot 2 already has 'kill=2@10' at step 10"),
    ("pause=2@10-20,kill=2@10", "kill=2@10", "already has 'pause=2@10-20' at step 10"),
    ("dead=2@10,restart=2@20", "restart=2@20", "robot 2's battery is emptied before, by 'dead=2@10'"),
    ("dead=2@10,dead=2@20", "dead=2@20", "emptied before"),
    ("station_off=1@5", "station_off=1@5", "1 is not a station of the run (the station is 0)"),
    ("station_off=0", "station_off=0", "expected station_off=K@S[-E]"),
    ("station_off=0@50-40", "station_off=0@50-40", "end step 40 is not after start step 50"),
    ("station_off=0@8000", "station_off=0@8000", "beyond the run"),
    ("station_off=0@10-8001", "station_off=0@10-8001", "beyond the run's 8000 steps"),
    ("station_off=0@100,station_off=0@10-200", "station_off=0@10-200", "overlaps 'station_off=0@100'"),
    ("kill=0@5", "kill=0@5", "or switched off (station_off)"),
]


@pytest.mark.parametrize(("spec", "item", "reason"), ERRORS)
def test_every_validation_error_is_one_line_naming_the_item(spec: str, item: str, reason: str) -> None:
    with pytest.raises(SwarmfwError) as error:
        parse_faults([spec], ROBOTS, STEPS)
    message = str(error.value)
    assert "\n" not in message
    assert reason in message
    if item:
        assert message.startswith(f"fault {item!r}: ")
    else:
        assert message.startswith(f"faults {spec!r}: ")


def test_every_name_has_a_form_and_a_golden_parse() -> None:
    parsed = {fault.name for _, faults in GOLDEN for fault in faults}
    assert parsed == set(FORMS)


PLAN = parse_faults(
    [
        "loss=0.1,loss=0.4@100-200,burst=0.2:10@150-300,delay=2:1@50-100",
        "partition=100-150:0+1,partition=120-160:2",
        "kill=3@100,restart=3@200,pause=4@100-150,dead=5@150",
    ],
    ROBOTS,
    STEPS,
)


def test_events_at_lists_what_ends_then_what_starts() -> None:
    assert PLAN.events_at(0) == (Chance("loss", 0.1),)
    assert PLAN.events_at(1) == ()
    assert PLAN.events_at(100) == (
        Delay(2, 1, 50, 100),
        Chance("loss", 0.4, 100, 200),
        Partition(frozenset({0, 1}), 100, 150),
        RobotEvent("kill", 3, 100),
        Pause(4, 100, 150),
    )
    assert PLAN.events_at(150) == (
        Partition(frozenset({0, 1}), 100, 150),
        Pause(4, 100, 150),
        Burst(0.2, 10.0, 150, 300),
        RobotEvent("dead", 5, 150),
    )
    starts = [step for step in range(STEPS + 1) for fault in PLAN.events_at(step) if fault.start == step]
    ends = [step for step in range(STEPS + 1) for fault in PLAN.events_at(step) if fault.end == step]
    assert sorted(starts) == sorted(fault.start for fault in PLAN.faults)
    assert sorted(ends) == sorted(fault.end for fault in PLAN.faults if fault.end is not None)


def test_radio_changes_at_marks_radio_boundaries_only() -> None:
    changes = [step for step in range(STEPS + 1) if PLAN.radio_changes_at(step)]
    assert changes == [0, 50, 100, 120, 150, 160, 200, 300]


def test_radio_at_lays_windows_over_the_whole_run_over_the_base() -> None:
    assert PLAN.radio_at(0) == RadioFaults(loss_probability=0.1)
    assert PLAN.radio_at(50) == RadioFaults(
        loss_probability=0.1, delay_probability=1.0, delay_ticks=2, delay_jitter_ticks=1
    )
    assert PLAN.radio_at(99).delay_ticks == 2
    assert PLAN.radio_at(100) == RadioFaults(loss_probability=0.4, partitions=(frozenset({0, 1}),))
    assert PLAN.radio_at(130).partitions == (frozenset({0, 1}), frozenset({2}))
    assert PLAN.radio_at(150) == RadioFaults(
        loss_probability=0.4, burst_probability=0.2, burst_length=10.0, partitions=(frozenset({2}),)
    )
    assert PLAN.radio_at(200) == RadioFaults(loss_probability=0.1, burst_probability=0.2, burst_length=10.0)
    assert PLAN.radio_at(7999) == RadioFaults(loss_probability=0.1)
    base = RadioFaults(
        loss_probability=0.05, corrupt_probability=0.3, delay_probability=0.5, partitions=(frozenset({7}),)
    )
    assert PLAN.radio_at(130, base) == RadioFaults(
        loss_probability=0.4,
        corrupt_probability=0.3,
        delay_probability=0.5,
        partitions=(frozenset({7}), frozenset({0, 1}), frozenset({2})),
    )
    assert parse_faults(["delay=0@0-10"], ROBOTS, STEPS).radio_at(5, base).delay_probability == 0.0  # no delay
    assert FaultPlan().radio_at(3, base) == base


def test_as_dict_for_the_summary() -> None:
    plan = parse_faults(["burst=0.2:10@5-9,partition=1-2:2+0,kill=3@4"], ROBOTS, STEPS)
    assert plan.as_dict() == {
        "spec": "burst=0.2:10@5-9,partition=1-2:0+2,kill=3@4",
        "faults": [
            {"fault": "burst", "spec": "burst=0.2:10@5-9", "start": 5, "end": 9, "probability": 0.2, "length": 10.0},
            {"fault": "partition", "spec": "partition=1-2:0+2", "start": 1, "end": 2, "robots": [0, 2]},
            {"fault": "kill", "spec": "kill=3@4", "start": 4, "end": None, "robot": 3},
        ],
    }
    assert json.loads(json.dumps(PLAN.as_dict())) == PLAN.as_dict()


# --- round trip: any valid plan, spelt and parsed again ----------------------------------------------------------

probability = st.floats(0.0, 1.0)
step = st.integers(0, STEPS - 1)


@st.composite
def windows(draw: st.DrawFn) -> list[tuple[int, int]]:
    """Disjoint windows within the run."""
    bounds = sorted(draw(st.sets(st.integers(0, STEPS), max_size=6)))
    return list(zip(bounds[::2], bounds[1::2], strict=False))


@st.composite
def radio_faults(draw: st.DrawFn) -> list[Fault]:
    faults: list[Fault] = []
    for name in ("loss", "dup", "corrupt", "burst", "delay"):
        spans: list[tuple[int, int | None]] = [*draw(windows())]
        if draw(st.booleans()):
            spans.append((0, None))
        for start, end in spans:
            if name == "burst":
                length = draw(st.floats(1.0, 1e6))
                faults.append(Burst(draw(st.floats(0.0, length / (length + 1.0))), length, start, end))
            elif name == "delay":
                faults.append(Delay(draw(st.integers(0, 50)), draw(st.integers(0, 50)), start, end))
            else:
                faults.append(Chance(name, draw(probability), start, end))  # type: ignore[arg-type]
    for start, end in draw(st.lists(windows().filter(bool).map(lambda spans: spans[0]), max_size=3)):
        faults.append(Partition(draw(st.frozensets(st.integers(0, ROBOTS), min_size=1)), start, end))
    return faults


@st.composite
def robot_story(draw: st.DrawFn, robot: int) -> list[Fault]:
    """A valid sequence of events for one robot."""
    at = sorted(draw(st.sets(step, max_size=5)))
    faults: list[Fault] = []
    killed = False
    for index, start in enumerate(at):
        choices = ["restart", "dead"] if killed else ["kill", "restart", "pause", "dead"]
        name = draw(st.sampled_from(choices))
        if name == "pause":
            faults.append(Pause(robot, start, at[index + 1] if index + 1 < len(at) else STEPS))
            continue
        faults.append(RobotEvent(name, robot, start))  # type: ignore[arg-type]
        if name == "dead":
            break
        killed = name == "kill"
    return faults


@st.composite
def plans(draw: st.DrawFn) -> FaultPlan:
    faults = draw(radio_faults())
    for robot in draw(st.sets(st.integers(1, ROBOTS), max_size=3)):
        faults += draw(robot_story(robot))
    return FaultPlan(tuple(draw(st.permutations(faults))))


@given(plans())
def test_any_valid_plan_round_trips_through_its_spelling(plan: FaultPlan) -> None:
    assert parse_faults(plan.to_specs(), ROBOTS, STEPS) == plan
    assert parse_faults([plan.describe()] if plan.faults else [], ROBOTS, STEPS) == plan
    for fault in plan.faults:
        assert parse_faults([fault_spec(fault)], ROBOTS, STEPS).faults == (fault,)
    for at in (0, 1, STEPS // 2, STEPS - 1):
        plan.radio_at(at)  # always valid RadioFaults


FOREST_ROBOTS, FOREST_STATIONS = 12, 3  # stations 0..2, robots 3..14


@pytest.mark.parametrize(
    ("spec", "reason"),
    [
        ("kill=2@5", "station 2 can only be partitioned or switched off"),
        ("kill=15@5", "robot 15 is not in the run (ids 3..14, the stations are 0..2)"),
        ("station_off=3@5", "3 is not a station of the run (stations 0..2)"),
        ("partition=1-5:2+15", "robot 15 is not in the run"),
    ],
)
def test_a_forest_run_has_stations_0_to_s_minus_1_and_robots_after_them(spec: str, reason: str) -> None:
    with pytest.raises(SwarmfwError, match=re.escape(reason)):
        parse_faults([spec], FOREST_ROBOTS, STEPS, stations=FOREST_STATIONS)


def test_a_forest_plan_takes_its_stations_and_robots() -> None:
    plan = parse_faults(["station_off=2@5000,kill=3@10,dead=14@20,partition=1-5:0+2+7"], 12, STEPS, stations=3)
    assert plan.faults[0] == StationOff(2, 5000)
    assert plan.to_specs()[0] == "station_off=2@5000"
    assert plan.as_dict()["faults"][0] == {  # type: ignore[index]
        "fault": "station_off",
        "spec": "station_off=2@5000",
        "start": 5000,
        "end": None,
        "station": 2,
    }
    assert plan.events_at(5000) == (StationOff(2, 5000),)
