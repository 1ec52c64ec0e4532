"""summary.json as a typed record: one TypedDict per part of it, the three kinds of summary, and its JSON Schema.

Each part is built by the module that measures it (the metrics, the experiment, the fault injector, the Zenoh world,
the launcher) and merged by the runner into one of three summaries: an in-process run's, a Zenoh world's (what
``swarmfw world`` writes, also when cut short) and a launched Zenoh run's (the world's plus the agents' reports).
:func:`summary_schema` derives the JSON Schema of summary.json from these types (``docs/summary.schema.json``,
written by ``python -m deploy.experiment.summary FILE``); :func:`read_summary` reads a run's summary back.
"""

# No ``from __future__ import annotations`` here: Python 3.11 sees NotRequired only in evaluated annotations.

import inspect
import json
import sys
import types
from pathlib import Path
from typing import Any, NotRequired, TypedDict, Union, cast, final, get_args, get_origin, get_type_hints, is_typeddict

from base.errors import SwarmfwError

# --- the experiment's part: every summary has it -----------------------------------------------------------------


class Spread(TypedDict):
    """A per-step measure over a window of steps: mean and percentiles (linear interpolation)."""

    mean: float
    p10: float
    median: float
    p90: float


class Window(TypedDict):
    """The pattern measures over the steps from ``from_step`` on (the whole run when that window is empty)."""

    from_step: int
    steps: int
    robots_at_position: Spread
    labels_covered: Spread
    all_labels_occupied: float
    joined: Spread
    exchanges_per_1000_steps: float


class TreeWindow(TypedDict):
    """One tree's measures over the steps from ``from_step`` on (:mod:`deploy.experiment.tree_measures`)."""

    from_step: int
    steps: int
    at_position: Spread  # share of the tree's pattern labels held in place by a Joined robot of that label
    labels_covered: Spread
    all_labels_occupied: float
    robots_serving: Spread
    exchanges_per_1000_steps: float


class TreeSummary(TypedDict):
    """One tree of the forest: its station, its pattern labels, and what the run measured on it."""

    station: int
    station_x_cm: float
    station_y_cm: float
    positions: int  # pattern labels of the tree, its charging spot included
    labels: list[int]
    robots_serving: int  # at the last step
    formed_step: int | None
    min_soc: float | None
    depleted: int
    exchanges: int
    window: TreeWindow | None  # the steps of the summary's after_step_2000 window


class MetricsSummary(TypedDict):
    """What the metrics measured over the run (:mod:`deploy.experiment.metrics` says what each figure means)."""

    disrupted_step: int | None
    healed_step: int | None
    min_soc: float | None
    depleted: int
    formed_step: int | None
    exchanges: int
    exchanges_per_1000_steps: float
    after_formation: Window | None
    after_step_2000: Window | None  # from metrics.SETTLED_FROM_STEP on
    trajectory_sha256: str
    trees: NotRequired[list[TreeSummary]]  # one per station, in station order (summaries from before it have none)


class RadioCounts(TypedDict):
    """The radio medium's counters over the whole run (the fields of :class:`worldsim.radio.RadioStats`)."""

    sent: int
    delivered: int
    oversize: int
    dead: int
    lost: int
    burst_lost: int
    partitioned: int
    corrupted: int
    duplicated: int
    delayed: int
    collided: int
    max_frame_bytes: int


class SwarmMeasures(TypedDict):
    """What any firmware's run is measured by (the pattern measures mean something only for the paper's)."""

    min_soc: float | None
    depleted: int
    distance_m: float  # every robot's path, added up
    energy_used_mah: float  # every robot's own draw, added up (the charger's input not subtracted)
    frames_sent: int
    frames_heard: int
    agents_lost: int  # robots taken out by a fault (killed, emptied) or whose process was lost


class ExperimentSummary(MetricsSummary):
    """The experiment's part of every summary: the scenario's name and sizes, the metrics, the radio, the time.

    ``pattern_firmware`` is true when every agent runs the paper's firmware; otherwise ``formed_step``,
    ``healed_step`` and the windows are null (the pattern measures count Joined robots on labels)."""

    pattern: str
    robots: int
    steps: int
    seed: int
    transport: str
    clock: str
    exchange_policy: str
    exchange_policy_parameters: dict[str, float]
    exchange_policy_gauge: str  # the gauge the policy's defaults are tuned for: "reference" or "linear"
    radio_max_frame_bytes: int
    radio_frames: int
    radio_oversize: int
    radio: RadioCounts
    events: int
    firmware: str  # "paper", or the plug-in's entry (groups may run others)
    pattern_firmware: bool
    groups: dict[str, list[int]]  # [[robots]] name -> its robots
    swarm: SwarmMeasures
    wall_s: float
    steps_per_s: float | None


# --- the faults: every runner applies a fault plan ----------------------------------------------------------------


class FaultRecord(TypedDict):
    """One scheduled fault (:func:`deploy.config.faults.fault_dict`): its name, spelling, steps and values."""

    fault: str
    spec: str
    start: int
    end: int | None
    probability: NotRequired[float]  # loss, dup, corrupt, burst
    length: NotRequired[float]  # burst
    ticks: NotRequired[int]  # delay
    jitter: NotRequired[int]  # delay
    robots: NotRequired[list[int]]  # partition
    robot: NotRequired[int]  # kill, restart, dead, pause
    station: NotRequired[int]  # station_off


class AppliedFault(TypedDict):
    """A fault that started (or ended) at the boundary before ``step``."""

    step: int
    fault: str
    ends: bool


class FaultFrames(TypedDict):
    """The radio frames the faults touched (per receiver)."""

    lost: int
    burst_lost: int
    duplicated: int
    corrupted: int
    delayed: int
    partitioned: int


class FaultRobots(TypedDict):
    """What the robot and station faults did: robot id (a string; a station's for station_off and station_on) -> the
    steps it happened at."""

    killed: dict[str, list[int]]
    restarted: dict[str, list[int]]
    paused: dict[str, list[int]]
    resumed: dict[str, list[int]]
    dead: dict[str, list[int]]
    rejoined: dict[str, list[int]]
    station_off: dict[str, list[int]]  # its charger stopped
    station_on: dict[str, list[int]]  # its charger powered again


class FaultCounts(TypedDict):
    """How often each robot fault happened, all robots together."""

    killed: int
    restarted: int
    paused: int
    resumed: int
    dead: int
    rejoined: int
    station_off: int
    station_on: int


FAULT_OUTCOMES: tuple[str, ...] = tuple(get_type_hints(FaultRobots))
"""What may happen to a robot under faults, as :class:`FaultRobots` and :class:`FaultCounts` name it."""


class FaultPlanRecord(TypedDict):
    """The fault plan as plain data (:meth:`deploy.config.faults.FaultPlan.as_dict`)."""

    spec: str
    faults: list[FaultRecord]


class FaultsSummary(FaultPlanRecord):
    """The ``faults`` object: the plan, what was applied when, and what it did to frames and robots."""

    applied: list[AppliedFault]
    frames: FaultFrames
    robots: FaultRobots
    counts: FaultCounts


# --- what each runner adds ------------------------------------------------------------------------------------------


class InProcessPart(TypedDict):
    """What an in-process run adds: its faults and the radio frames its firmwares' codecs rejected, by reason."""

    faults: FaultsSummary
    codec_rejected: dict[str, int]
    firmware_rejected: dict[str, int]  # a plug-in's ticks whose outputs were dropped, by reason


class WorldCounts(TypedDict):
    """The Zenoh world's transport counters (:class:`deploy.bus.world_shell.WorldStats`, less its transport and
    clock: the experiment's)."""

    steps_done: int
    lagging_ticks: int
    agents_lost: int  # gone: agent processes that exited unscheduled
    agents_lost_steps: list[list[int]]  # [robot, step]: its body stopped for good
    agents_rejoined_steps: list[list[int]]  # [robot, step]: a fresh process on a revived body
    agents_silent_steps: list[list[int]]  # [robot, step]: liveliness lost, process not known to be gone
    agents_heard_steps: list[list[int]]  # [robot, step]: silent, then heard again (it carries on)
    late_ticks: int
    late_steps: list[int]
    decode_errors: int
    rejected: dict[str, dict[str, int]]  # envelope kind -> reason -> count
    radio_rx_sent: int
    radio_rx_batches: int
    radio_rx_wait_max_ms: float
    radio_rx_by_tick: int
    radio_rx_late: int
    start_wait_s: float
    first_step_monotonic_s: float  # the world's time.monotonic() when every agent was alive (its first step next)
    loop_cpu_s: float
    phase_s: dict[str, float]


class TelemetryCounts(TypedDict):
    """The step records the world published to telemetry readers, and those it dropped."""

    published: int
    dropped: int


class WorldEnd(TypedDict):
    """Whether the Zenoh world ran every step, and if not, what stopped it (a signal, the launcher gone, an agent
    whose bus session lost the world, a stall)."""

    complete: bool
    stop_reason: NotRequired[str | None]  # only when not complete


class WorldPart(WorldCounts, WorldEnd):
    """What the Zenoh world adds: its counters, its faults, its telemetry, and whether it ran every step."""

    faults: FaultsSummary
    telemetry: TelemetryCounts


class AgentExit(TypedDict):
    """An agent process that exited unscheduled, and its exit status (negative: the signal)."""

    robot: int
    status: int


class LauncherCounts(TypedDict):
    """The launcher's supervision: unscheduled exits, restarts of lost agents, fault requests carried out."""

    agents_exited: list[AgentExit]
    agents_restarted_lost: int
    fault_requests: dict[str, int]


class AgentReports(TypedDict):
    """The agents' own reports, all agents together (ticks, late ticks, CPU and firmware seconds, rejections)."""

    agent_reports: int
    agent_ticks: int
    agent_late_ticks: int
    agent_late_fraction: float
    agent_cpu_s: float
    agent_firmware_s: float
    agent_stop_reasons: dict[str, int]
    agent_rejected: dict[str, int]
    codec_rejected: dict[str, int]
    firmware_rejected: dict[str, int]  # a plug-in's ticks whose outputs were dropped, by reason


class LauncherPart(AgentReports):
    """What the launcher adds to its world's summary: the agents' reports, its supervision, the bus's security."""

    launcher: LauncherCounts
    bus_auth: bool


# --- the three summaries --------------------------------------------------------------------------------------------


@final
class InProcessSummary(ExperimentSummary, InProcessPart):
    """The summary of an in-process run (``swarmfw run --transport inproc``, a sweep's run, a test's swarm)."""


@final
class ZenohWorldSummary(ExperimentSummary, WorldPart):
    """The summary ``swarmfw world`` writes (a launched run's until the launcher adds its part, or one cut short)."""


@final
class ZenohSummary(ExperimentSummary, WorldPart, LauncherPart):
    """The summary of a run launched over Zenoh (``swarmfw run --transport zenoh``)."""


RunSummary = InProcessSummary | ZenohWorldSummary | ZenohSummary
"""What a summary.json holds."""


def zenoh_world(summary: RunSummary) -> ZenohWorldSummary:
    """``summary`` as a Zenoh world's (a launched run's has the world's part too); a one-line :class:`SwarmfwError`
    for an in-process run's."""
    if "telemetry" not in summary:
        raise SwarmfwError(f"not a Zenoh world's summary (transport {summary['transport']!r})")
    return summary


def zenoh_run(summary: RunSummary) -> ZenohSummary:
    """``summary`` as a launched Zenoh run's; a one-line :class:`SwarmfwError` if it is another kind."""
    if "launcher" not in summary:
        raise SwarmfwError(f"not the summary of a run launched over Zenoh (transport {summary['transport']!r})")
    return summary


def dump_summary(summary: RunSummary) -> str:
    """The text of summary.json: sorted, indented JSON (the one form swarmfw writes it in)."""
    return json.dumps(summary, indent=2, sort_keys=True) + "\n"


def read_summary(path: Path) -> RunSummary:
    """A run's summary.json; a one-line :class:`SwarmfwError` when it is missing or not a swarmfw summary.

    It checks the keys every summary has, not the whole schema (the tests validate what swarmfw writes)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise SwarmfwError(f"cannot read {path}: {err.strerror or err}") from None
    except ValueError:
        raise SwarmfwError(f"{path} is not a swarmfw summary (not JSON)") from None
    if not isinstance(data, dict):
        raise SwarmfwError(f"{path} is not a swarmfw summary (not a JSON object)")
    missing = sorted(ExperimentSummary.__required_keys__ - data.keys())
    if missing:
        raise SwarmfwError(f"{path} is not a swarmfw summary (no {missing[0]!r})")
    return cast(RunSummary, data)


# --- the JSON Schema ------------------------------------------------------------------------------------------------

SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"
_PRIMITIVES: dict[object, str] = {bool: "boolean", int: "integer", float: "number", str: "string", type(None): "null"}


def summary_schema() -> dict[str, Any]:
    """The JSON Schema of summary.json, from :data:`RunSummary`: every TypedDict an object in ``$defs`` with
    ``additionalProperties: false``, its NotRequired keys not required."""
    defs: dict[str, Any] = {}
    root = _schema(RunSummary, defs)
    return {
        "$schema": SCHEMA_DIALECT,
        "title": "swarmfw summary.json",
        "description": "A run's summary, written in its output directory (deploy/experiment/summary.py).",
        **root,
        "$defs": dict(sorted(defs.items())),
    }


def schema_text() -> str:
    """:func:`summary_schema` as the text of ``docs/summary.schema.json``."""
    return json.dumps(summary_schema(), indent=2) + "\n"


def _schema(hint: object, defs: dict[str, Any]) -> dict[str, Any]:
    """The schema of one type of the summary (a TypeError for a type summary.json cannot hold)."""
    if hint in _PRIMITIVES:
        return {"type": _PRIMITIVES[hint]}
    origin, args = get_origin(hint), get_args(hint)
    if origin in (Union, types.UnionType):
        if all(arg in _PRIMITIVES for arg in args):
            return {"type": [_PRIMITIVES[arg] for arg in args]}
        return {"anyOf": [_schema(arg, defs) for arg in args]}
    if origin is list:
        return {"type": "array", "items": _schema(args[0], defs)}
    if origin is dict and args[0] is str:
        return {"type": "object", "additionalProperties": _schema(args[1], defs)}
    if isinstance(hint, type) and is_typeddict(hint):
        name = hint.__name__
        if name not in defs:
            defs[name] = {}  # taken before its fields are walked
            fields = get_type_hints(hint)
            required: frozenset[str] = hint.__required_keys__  # type: ignore[attr-defined]
            defs[name] = {
                "description": inspect.cleandoc(hint.__doc__ or ""),
                "type": "object",
                "properties": {key: _schema(fields[key], defs) for key in sorted(fields)},
                "required": sorted(required),
                "additionalProperties": False,
            }
        return {"$ref": f"#/$defs/{name}"}
    raise TypeError(f"summary.json cannot hold a {hint!r}")


def main(argv: list[str]) -> int:
    """``python -m deploy.experiment.summary [FILE]``: write the schema to FILE (default: stdout)."""
    if len(argv) > 1:
        print("usage: python -m deploy.experiment.summary [FILE]", file=sys.stderr)
        return 2
    if not argv:
        sys.stdout.write(schema_text())
        return 0
    try:
        Path(argv[0]).write_text(schema_text(), encoding="utf-8")
    except OSError as err:
        print(f"swarmfw: cannot write {argv[0]}: {err.strerror or err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
