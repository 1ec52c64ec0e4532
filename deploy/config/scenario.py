"""A scenario: which pattern, how many robots, how long, which seed, and every firmware and world parameter.

A :class:`Scenario` is frozen data, read from a TOML file by :func:`load_scenario`::

    [run]            pattern, robots, steps, seed, transport, clock
    [firmware]       any field of agent.params.FirmwareParams, or entry = "package.module:factory" (a plug-in:
                     deploy.config.plugin), path = a directory searched first, and the plug-in's own params
    [world]          any field of worldsim.params.WorldParams but ``radio``
    [world.radio]    any field of worldsim.params.RadioParams (occlusion = "none" | "walls" | "walls+bodies")
    [[world.walls]]  a static obstacle: from = [x, y], to = [x, y] (a segment) or min, max (a box), in cm
    [faults]         schedule = ["kill=3@2500", "loss=0.2", ...] (the grammar of deploy.config.faults), restart_lost
    [[robots]]       name, ids = "1-5", [robots.firmware], [robots.body]: a group (deploy.config.groups)

Every key is optional; an unknown key or a value of the wrong type is a one-line :class:`base.errors.SwarmfwError`
naming the file and the key. ``robots`` defaults to one robot per position of the pattern. A pattern that names a CSV
file is looked up relative to the scenario file first. The built-in scenarios, the paper's four evaluation runs and
the forest runs, can be named instead of a file (``c9``: :data:`SCENARIOS_DIR`).

A pattern of one station runs its tree (:func:`scenario_tree`): agent 0 is the station, robots are 1..N. A pattern of S
stations is a forest (:func:`scenario_model` gives a :class:`agent.forest.Forest`): agents 0..S-1 are the stations,
robots S..S+N-1, and the N robots form the forest's first N positions in label order (:meth:`Forest.prefix`).
With ``[[world.walls]]`` the tree is hung around them (:func:`scenario_walls`): no position hangs on one behind a wall
(unless no agent runs the paper's firmware: then the pattern is only drawn).

:func:`apply_overrides` lays command-line flags over a scenario. :func:`dump_scenario` writes one back as TOML that
loads to the same scenario; the Zenoh launcher hands its children the resolved scenario this way. :func:`firmware_for`
builds an agent's firmware from it, the same way for the in-process runner and for an agent process:
:func:`paper_firmware` (the default, the paper's) or a plug-in's factory.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import tomllib
import types
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Union, get_args, get_origin, get_type_hints

from agent.exchange import POLICIES
from agent.params import GAUGE_DEFAULTS, GAUGES, FirmwareParams, for_gauge
from agent.tree import Tree
from base.errors import SwarmfwError
from base.geometry import Segment
from deploy.config.faults import FaultPlan, parse_faults
from deploy.config.groups import BODY_KEYS, GROUP_KEYS, RobotGroup, body_params, check_groups, parse_ids
from deploy.config.patterns import BUILTIN_FORESTS, BUILTIN_PATTERNS, resolve_forest, resolve_pattern
from deploy.config.plugin import (
    check_entry,
    load_factory,
    module_state_names,
    plugin_firmware,
    plugin_params,
    robot_seed,
)
from protocol.radio import ROBOT_ID_MAX
from worldsim.params import RadioParams, WorldParams
from worldsim.walls import Wall, wall_segments

if TYPE_CHECKING:
    from agent.forest import Forest
    from agent.sense import DecodeMemo
    from base.hal import Controller

TRANSPORTS = ("inproc", "zenoh")
CLOCKS = ("lockstep", "realtime")
DEFAULT_PATTERN = "c"
RUN_KEYS = ("pattern", "robots", "steps", "seed", "transport", "clock")


@dataclass(frozen=True, slots=True)
class Scenario:
    """One run, fully specified. Build it with :func:`default_scenario`, :func:`load_scenario` or replace()."""

    pattern: str = DEFAULT_PATTERN  # a built-in pattern name (a, b, c, d, fig2) or a CSV file
    robots: int = 9  # robots besides the charging stations (ids 1..N with one station, S..S+N-1 with S)
    steps: int = 8000  # control steps of 0.1 s
    seed: int = 1
    transport: str = "inproc"  # "inproc": every agent in this process; "zenoh": one process per agent
    clock: str = "lockstep"  # "lockstep": the world waits for every agent; "realtime": 10 Hz wall clock
    firmware: FirmwareParams = field(default_factory=FirmwareParams)
    world: WorldParams = field(default_factory=WorldParams)
    faults: tuple[str, ...] = ()  # the fault schedule, in the grammar of deploy.config.faults (e.g. "kill=3@2500")
    restart_lost: bool = False  # Zenoh runs: restart an agent process that died unscheduled, as a supervisor
    firmware_entry: str | None = None  # a plug-in "package.module:factory" (None: the paper's firmware)
    firmware_path: str | None = None  # the directory the plug-in is searched in first (the scenario file's)
    firmware_params: dict[str, Any] = field(default_factory=dict)  # the plug-in's params: the rest of [firmware]
    groups: tuple[RobotGroup, ...] = ()  # [[robots]]: robots with a firmware and body of their own
    # robots was not given: one per label, re-derived if apply_overrides changes the pattern
    robots_from_pattern: bool = field(default=False, compare=False)

    def __post_init__(self) -> None:
        if self.robots < 1:
            raise SwarmfwError(f"robots = {self.robots}: must be at least 1")
        if self.robots > ROBOT_ID_MAX:
            raise SwarmfwError(f"robots = {self.robots}: robot ids are 1..{ROBOT_ID_MAX} (the radio's u16)")
        if self.steps < 1:
            raise SwarmfwError(f"steps = {self.steps}: must be at least 1")
        if self.seed < 0:
            raise SwarmfwError(f"seed = {self.seed}: must be >= 0")
        if self.transport not in TRANSPORTS:
            raise SwarmfwError(f"transport = {self.transport!r}: must be one of {', '.join(TRANSPORTS)}")
        if self.clock not in CLOCKS:
            raise SwarmfwError(f"clock = {self.clock!r}: must be one of {', '.join(CLOCKS)}")
        check_firmware(self.firmware)
        if self.firmware_entry is not None:
            check_entry(self.firmware_entry, "[firmware]")
        check_groups(self.groups, self.robots)
        for group in self.groups:
            if group.firmware is not None:
                check_firmware(group.firmware)
            if group.body:
                try:
                    body_params(self.world, group.body)
                except SwarmfwError as err:
                    raise SwarmfwError(f"[[robots]] {group.name!r}: [robots.body] {err}") from None
        fault_plan(self)  # a bad schedule is a one-line error now, not at its step


PERIODS = (
    "beacon_period",
    "beacon_period_still",
    "beacon_period_free",
    "guidance_period",
    "guidance_period_still",
    "request_period",
    "retry_jitter_modulus",
    "walk_leg_ticks",
)
"""The firmware's fields that count ticks modulo themselves: 0 would divide by zero at the first tick."""


def check_firmware(params: FirmwareParams) -> None:
    """The firmware's thresholds must make sense: finite, 0 <= lower < upper <= 1, every period at least one tick
    (one-line error otherwise)."""
    values = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
    for name, value in values.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise SwarmfwError(f"[firmware] {name} = {value!r}: must be a finite number")
        if isinstance(value, int | float) and not isinstance(value, bool):
            if name in PERIODS and value < 1:
                raise SwarmfwError(f"[firmware] {name} = {value!r}: must be at least 1 (ticks)")
            if value < 0:
                raise SwarmfwError(f"[firmware] {name} = {value!r}: must not be negative")
    lower, upper = params.lower_threshold_soc, params.upper_threshold_soc
    if not 0.0 <= lower < upper <= 1.0:
        raise SwarmfwError(
            f"[firmware] lower_threshold_soc = {lower!r}, upper_threshold_soc = {upper!r}: "
            "must be 0 <= lower < upper <= 1"
        )
    if params.exchange_policy not in POLICIES:
        raise SwarmfwError(
            f"[firmware] exchange_policy = {params.exchange_policy!r}: must be one of {', '.join(POLICIES)}"
        )
    if params.gauge not in GAUGES:
        raise SwarmfwError(f"[firmware] gauge = {params.gauge!r}: must be one of {', '.join(GAUGES)}")
    if not 0.0 <= params.exchange_below_soc <= 1.0:
        raise SwarmfwError(f"[firmware] exchange_below_soc = {params.exchange_below_soc!r}: must be in [0, 1]")


def pattern_tree(pattern: str, walls: Sequence[Segment] = ()) -> Tree:
    """The tree of a pattern, which must have a position besides the charging station (else: nothing to form),
    hung around ``walls`` (segments in the world frame: :func:`agent.algorithm1.build_forest`)."""
    tree = resolve_pattern(pattern, walls)
    if tree.n_labels < 2 and tree.position_cm(1) == (0.0, 0.0):
        raise SwarmfwError(f"pattern {pattern!r} has no position besides the charging station: nothing to form")
    return tree


def pattern_model(pattern: str, walls: Sequence[Segment] = ()) -> Tree | Forest:
    """The tree of a pattern of one station (as :func:`pattern_tree` reads it), or the forest of several, hung
    around ``walls``."""
    forest = resolve_forest(pattern, walls)
    return pattern_tree(pattern, walls) if forest.n_stations == 1 else forest


def pattern_positions(pattern: str, walls: Sequence[Segment] = ()) -> int:
    """The positions robots fill (the robots a full pattern takes): a tree's labels 1..N, a forest's positions."""
    model = pattern_model(pattern, walls)
    return model.n_labels if isinstance(model, Tree) else model.n_positions


def fault_plan(scenario: Scenario) -> FaultPlan:
    """The scenario's checked fault schedule (the pattern is read only when there are faults: their ids depend on
    its stations)."""
    if not scenario.faults:
        return FaultPlan()
    return parse_faults(scenario.faults, scenario.robots, scenario.steps, stations=scenario_stations(scenario))


def scenario_model(scenario: Scenario) -> Tree | Forest:
    """What the scenario's robots form: the tree's labels 1..robots, or the forest's first ``robots`` positions
    (all of them when there are at least as many robots as positions)."""
    return pattern_model(scenario.pattern, scenario_walls(scenario)).prefix(scenario.robots)


def scenario_walls(scenario: Scenario) -> tuple[Segment, ...]:
    """The scenario's walls as segments (every side of a box), which its tree is hung around; none when no agent
    runs the paper's firmware (a plug-in's run only draws the pattern: its walls must not refuse it)."""
    if not paper_runs(scenario.firmware_entry, scenario.groups):
        return ()
    return wall_segments(scenario.world.walls)


def paper_runs(entry: str | None, groups: Sequence[RobotGroup]) -> bool:
    """Some agent runs the paper's firmware: no plug-in entry (the station runs it at least), or a group of it."""
    return entry is None or any(group.firmware is not None and group.firmware_entry is None for group in groups)


def scenario_tree(scenario: Scenario) -> Tree:
    """The tree model the scenario's robots share (one station): the pattern's labels 1..robots (all of them when
    there are at least as many robots as labels)."""
    model = scenario_model(scenario)
    if not isinstance(model, Tree):
        raise SwarmfwError(f"pattern {scenario.pattern!r} is a forest of {model.n_stations} stations, not one tree")
    return model


def scenario_stations(scenario: Scenario) -> int:
    """S, the scenario's charging stations: agents 0..S-1; the robots are S..S+robots-1."""
    model = pattern_model(scenario.pattern, scenario_walls(scenario))
    return 1 if isinstance(model, Tree) else model.n_stations


def agent_ids(scenario: Scenario) -> range:
    """Every agent of the scenario: the stations 0..S-1, then the robots."""
    return range(scenario_stations(scenario) + scenario.robots)


def paper_firmware(
    robot_id: int, station: bool, tree: Tree, params: FirmwareParams, decode_memo: DecodeMemo | None = None
) -> Controller:
    """The paper's firmware of one agent: the one place every runner builds the default firmware."""
    from agent.firmware import make_firmware

    return make_firmware(robot_id, tree, params, station=station, decode_memo=decode_memo)


def firmware_for(scenario: Scenario, robot_id: int, station: bool = False) -> Controller:
    """The firmware of one agent (a station: 0..S-1), built as every runner builds it."""
    return swarm_firmware(scenario, share=False)(robot_id, station)


def swarm_firmware(scenario: Scenario, share: bool = True) -> Callable[[int, bool], Controller]:
    """``build(robot_id, station)``: the firmware of any agent of one process (in process: every agent, restarted
    ones too), built as :func:`firmware_for` builds it; with ``share`` the paper's firmwares share the tree and one
    memo of decoded payloads. A plug-in's factory is looked up once, here (a bad entry: a one-line error). A robot
    in a ``[[robots]]`` group with a firmware of its own gets the group's."""
    default = _one_firmware(
        scenario, scenario.firmware_entry, scenario.firmware_path, scenario.firmware_params, scenario.firmware, share
    )
    if not any(group.own_firmware or group.body for group in scenario.groups):
        return default
    builders: dict[int, Callable[[int, bool], Controller]] = {}
    for group in scenario.groups:
        if group.own_firmware or group.body:
            world = body_params(scenario.world, group.body)
            entry = group.firmware_entry if group.own_firmware else scenario.firmware_entry
            path = group.firmware_path if group.own_firmware else scenario.firmware_path
            params = group.firmware_params if group.own_firmware else scenario.firmware_params
            paper = group.firmware or scenario.firmware
            build_group = _one_firmware(scenario, entry, path, params, paper, share, world.max_wheel_speed_cm_s)
            builders.update(dict.fromkeys(group.ids, build_group))

    def build(robot_id: int, station: bool) -> Controller:
        return builders.get(robot_id, default)(robot_id, station)

    return build


def _one_firmware(
    scenario: Scenario,
    entry: str | None,
    path: str | None,
    plugin_params: Mapping[str, Any],
    paper: FirmwareParams,
    share: bool,
    max_speed_cm_s: float | None = None,
) -> Callable[[int, bool], Controller]:
    """The builder of one kind of firmware: the paper's with ``paper``, or the plug-in ``entry``."""
    if entry is None:
        from agent.sense import DecodeMemo

        model = scenario_model(scenario)
        memo = DecodeMemo(paper.decode_cache_size * len(agent_ids(scenario))) if share else None
        if not isinstance(model, Tree):
            from agent.forest_firmware import make_forest_firmware

            forest = model

            def build_forest(robot_id: int, station: bool) -> Controller:
                return make_forest_firmware(robot_id, forest, paper, station=station, decode_memo=memo)

            return build_forest
        tree = model

        def build(robot_id: int, station: bool) -> Controller:
            return paper_firmware(robot_id, station, tree, paper, memo)

        return build
    factory = load_factory(entry, path)
    max_speed = scenario.world.max_wheel_speed_cm_s if max_speed_cm_s is None else max_speed_cm_s

    def build_plugin(robot_id: int, station: bool) -> Controller:
        params = {**plugin_params, "seed": robot_seed(scenario.seed, robot_id)}
        return plugin_firmware(factory, entry, robot_id, station, params, max_speed)

    return build_plugin


def state_names(scenario: Scenario) -> dict[int, dict[int, str]]:
    """Robot id -> the names its firmware gives its states, for every robot whose plug-in names them
    (:func:`deploy.config.plugin.module_state_names`); robots of the paper's firmware are not in it."""
    stations = scenario_stations(scenario)
    main: dict[int, str] = {}
    if scenario.firmware_entry is not None:
        main = module_state_names(scenario.firmware_entry, scenario.firmware_path)
    names = dict.fromkeys(range(stations, stations + scenario.robots), main) if main else {}
    for group in scenario.groups:
        if group.own_firmware:
            own = {} if group.firmware_entry is None else module_state_names(group.firmware_entry, group.firmware_path)
            for robot_id in group.ids:
                names.pop(robot_id, None)
                if own:
                    names[robot_id] = own
    return names


def check_plugin(scenario: Scenario) -> None:
    """Build every agent's plug-in firmware once (none for the paper's): a bad entry or a factory that raises is a
    one-line error before any process starts."""
    if scenario.firmware_entry is not None:
        build, stations = swarm_firmware(scenario), scenario_stations(scenario)
        for robot_id in agent_ids(scenario):
            build(robot_id, robot_id < stations)


def default_scenario(pattern: str = DEFAULT_PATTERN) -> Scenario:
    """The paper's setup on ``pattern``: one robot per position, 8000 steps, seed 1, every default (the world's
    linear gauge, and the firmware tuned for it)."""
    firmware = for_gauge(world_gauge(WorldParams()))
    return Scenario(pattern=pattern, robots=pattern_positions(pattern), robots_from_pattern=True, firmware=firmware)


def world_gauge(world: WorldParams) -> str:
    """The gauge the world's batteries read (``FirmwareParams.gauge``): ``"reference"`` with the voltage curve,
    ``"linear"`` without."""
    return "reference" if world.battery_curve else "linear"


# --- overrides --------------------------------------------------------------------------------------------------


def apply_overrides(
    scenario: Scenario,
    *,
    pattern: str | None = None,
    robots: int | None = None,
    steps: int | None = None,
    seed: int | None = None,
    transport: str | None = None,
    clock: str | None = None,
    faults: tuple[str, ...] = (),
    restart_lost: bool | None = None,
    firmware_entry: str | None = None,
) -> Scenario:
    """The scenario with every flag that is not None laid over it (command line beats file; ``faults`` are added to
    the file's). A ``firmware_entry`` given here keeps the scenario's plug-in path and params, if it names one, else
    is searched in the working directory first."""
    changes: dict[str, Any] = {}
    if firmware_entry is not None:
        check_entry(firmware_entry, "--firmware")
        changes["firmware_entry"] = firmware_entry
        if scenario.firmware_entry is None:
            changes["firmware_path"] = str(Path.cwd())
            changes["firmware_params"] = {}
    if faults:
        changes["faults"] = (*scenario.faults, *faults)
    if restart_lost is not None:
        changes["restart_lost"] = restart_lost
    if pattern is not None:
        positions = pattern_positions(pattern, scenario_walls(scenario))
        changes["pattern"] = pattern
        if robots is None and scenario.robots_from_pattern:
            changes["robots"] = positions
    if robots is not None:
        changes["robots"] = robots
        changes["robots_from_pattern"] = False
    for name, value in (("steps", steps), ("seed", seed), ("transport", transport), ("clock", clock)):
        if value is not None:
            changes[name] = value
    return dataclasses.replace(scenario, **changes)


# --- reading ----------------------------------------------------------------------------------------------------


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """The TOML document in ``path`` (a ``what``: scenario, sweep file); one-line errors for a file that cannot be
    read or is not TOML."""
    try:
        with path.open("rb") as file:
            return tomllib.load(file)
    except OSError as err:
        raise SwarmfwError(f"{path}: cannot read {what}: {err.strerror or err}") from None
    except tomllib.TOMLDecodeError as err:
        raise SwarmfwError(f"{path}: not valid TOML: {err}") from None


SCENARIOS_DIR = Path(__file__).resolve().parent / "scenarios"
"""The built-in scenarios: the paper's four evaluation runs (``a6``, ``b7``, ``c9``, ``d9``) and the forests
(``forest25``, ``forest50``, ``forest75``, ``forest100``, ``forest100s12``, ``forest50-off``)."""
_OLD_SCENARIOS_DIR = ("deploy", "scenarios")
_moved_said: list[bool] = []


def scenario_path(path: str | Path) -> Path:
    """Where the scenario ``path`` is: a file, a built-in's name (``c9``), or a built-in at its old place
    ``deploy/scenarios/`` (said once on stderr: they live in ``deploy/config/scenarios/`` now)."""
    given = Path(path)
    if given.exists():
        return given
    if given.suffix == "" and len(given.parts) == 1 and (SCENARIOS_DIR / f"{given}.toml").is_file():
        return SCENARIOS_DIR / f"{given}.toml"
    if given.parts[-3:-1] == _OLD_SCENARIOS_DIR and (SCENARIOS_DIR / given.name).is_file():
        if not _moved_said:
            _moved_said.append(True)
            print(f"swarmfw: note: {given} is now {SCENARIOS_DIR / given.name} (or just {given.stem})", file=sys.stderr)
        return SCENARIOS_DIR / given.name
    return given


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario TOML file (see the module docstring for its sections); ``path`` as :func:`scenario_path`
    takes it."""
    path = scenario_path(path)
    return scenario_from_document(read_toml(path, "scenario"), str(path), base_dir=path.parent)


def scenario_from_document(document: Mapping[str, Any], source: str, base_dir: Path | None = None) -> Scenario:
    """A scenario from a parsed TOML document; ``source`` names it in error messages."""
    for key, value in document.items():
        if key not in ("run", "firmware", "world", "faults", "robots"):
            raise SwarmfwError(
                f"{source}: unknown section or key {key!r} (expected [run], [firmware], [world], [faults], [[robots]])"
            )
        if key == "robots":
            if not (isinstance(value, list) and all(isinstance(item, dict) for item in value)):
                raise SwarmfwError(f"{source}: robots must be an array of tables [[robots]]")
        elif not isinstance(value, dict):
            raise SwarmfwError(f"{source}: {key} must be a table [{key}]")
    run = dict(document.get("run", {}))
    for key in run:
        if key not in RUN_KEYS:
            raise SwarmfwError(f"{source}: [run] unknown key {key!r} (expected one of {', '.join(RUN_KEYS)})")
    hints = get_type_hints(Scenario)
    values = {key: _coerce(run[key], hints[key], f"{source}: [run] {key}") for key in run}
    pattern = str(values.get("pattern", DEFAULT_PATTERN))
    values["pattern"] = _locate_pattern(pattern, base_dir)
    try:
        world = dict(document.get("world", {}))
        radio = world.pop("radio", {})
        if not isinstance(radio, dict):
            raise SwarmfwError(f"{source}: [world] radio must be a table [world.radio]")
        walls = _walls(world.pop("walls", []), f"{source}: [[world.walls]]")
        values["world"] = _build(
            WorldParams,
            world,
            f"{source}: [world]",
            radio=_build(RadioParams, radio, f"{source}: [world.radio]"),
            walls=walls,
        )
        gauge = world_gauge(values["world"])  # the firmware's "need" defaults follow the world's gauge unless set
        values.update(_firmware_table(document.get("firmware", {}), f"{source}: [firmware]", base_dir, gauge))
        values.update(_faults_table(document.get("faults", {}), f"{source}: [faults]"))
        groups = document.get("robots", [])
        values["groups"] = tuple(_group(table, i, source, base_dir, gauge) for i, table in enumerate(groups))
        segments = wall_segments(walls) if paper_runs(values.get("firmware_entry"), values["groups"]) else ()
        if "robots" not in values:
            values["robots"] = pattern_positions(values["pattern"], segments)
            values["robots_from_pattern"] = True
        else:
            pattern_model(values["pattern"], segments)
        return Scenario(**values)
    except SwarmfwError as err:
        message = str(err)
        raise SwarmfwError(message if message.startswith(source) else f"{source}: {message}") from None


WALL_KEYS = {"segment": ("from", "to"), "box": ("min", "max")}


def _walls(tables: Any, where: str) -> tuple[Wall, ...]:
    """``[[world.walls]]``: each a segment (``from = [x, y]``, ``to = [x, y]``) or a box (``min``, ``max``), in cm."""
    if not (isinstance(tables, list) and all(isinstance(table, dict) for table in tables)):
        raise SwarmfwError(f"{where}: walls must be an array of tables [[world.walls]]")
    walls: list[Wall] = []
    for number, table in enumerate(tables, 1):
        at = f"{where} {number}"
        kinds = [kind for kind, keys in WALL_KEYS.items() if set(table) == set(keys)]
        if not kinds:
            raise SwarmfwError(f"{at}: keys {sorted(table)}: expected from and to (a segment) or min and max (a box)")
        kind = kinds[0]
        first, second = (_coerce(table[key], tuple[float, float], f"{at} {key}") for key in WALL_KEYS[kind])
        try:
            walls.append(Wall(kind, first, second))
        except SwarmfwError as err:
            raise SwarmfwError(f"{at}: {err}") from None
    return tuple(walls)


def _firmware_table(table: Mapping[str, Any], where: str, base_dir: Path | None, gauge: str) -> dict[str, Any]:
    """``[firmware]``: the paper's FirmwareParams overrides over the defaults tuned for ``gauge`` (the world's, unless
    the table names one), or with ``entry`` a plug-in, its ``path`` (relative to the scenario file; default: the
    scenario file's directory) and its params (the rest of the table)."""
    if "entry" not in table:
        if "path" in table:
            raise SwarmfwError(f'{where} path: only with entry = "package.module:factory" (a plug-in)')
        gauge = _coerce(table.get("gauge", gauge), str, f"{where} gauge")
        if gauge not in GAUGES:
            raise SwarmfwError(f"{where} gauge = {gauge!r}: must be one of {', '.join(GAUGES)}")
        return {"firmware": _build(FirmwareParams, {**GAUGE_DEFAULTS[gauge], **table, "gauge": gauge}, where)}
    entry = _coerce(table["entry"], str, f"{where} entry")
    check_entry(entry, where)
    path = _coerce(table.get("path", "."), str, f"{where} path")
    if base_dir is not None and not os.path.isabs(path):
        path = str((base_dir / path).resolve())
    elif not os.path.isabs(path):
        path = str(Path(path).resolve())
    return {"firmware_entry": entry, "firmware_path": path, "firmware_params": plugin_params(table)}


def _group(table: Mapping[str, Any], index: int, source: str, base_dir: Path | None, gauge: str) -> RobotGroup:
    """One ``[[robots]]`` table: name (default ``group<N>``), ids, an optional firmware table and body table."""
    name = _coerce(table.get("name", f"group{index + 1}"), str, f"{source}: [[robots]] {index + 1} name")
    where = f"{source}: [[robots]] {name!r}"
    for key in table:
        if key not in GROUP_KEYS:
            raise SwarmfwError(f"{where} unknown key {key!r} (expected one of {', '.join(GROUP_KEYS)})")
    if "ids" not in table:
        raise SwarmfwError(f'{where} needs ids = "1-5" (the robots in the group)')
    spec = _coerce(table["ids"], str, f"{where} ids")
    ids = parse_ids(spec, where)
    firmware_table, body_table = table.get("firmware"), table.get("body", {})
    if not isinstance(body_table, dict) or (firmware_table is not None and not isinstance(firmware_table, dict)):
        raise SwarmfwError(f"{where}: firmware and body must be tables [robots.firmware], [robots.body]")
    body: dict[str, float] = {}
    for key, value in body_table.items():
        if key not in BODY_KEYS:
            raise SwarmfwError(f"{where} [robots.body] unknown key {key!r} (expected one of {', '.join(BODY_KEYS)})")
        body[key] = _coerce(value, float, f"{where} [robots.body] {key}")
    own: dict[str, Any] = {}
    if firmware_table is not None:
        own = _firmware_table(firmware_table, f"{where} [robots.firmware]", base_dir, gauge)
    return RobotGroup(name, ids, spec, body=body, **own)


FAULT_KEYS = ("schedule", "restart_lost")


def _faults_table(table: Mapping[str, Any], where: str) -> dict[str, Any]:
    """``[faults]``: ``schedule = ["kill=3@2500", ...]`` (strings of the fault grammar), ``restart_lost = true``."""
    values: dict[str, Any] = {}
    for key in table:
        if key not in FAULT_KEYS:
            raise SwarmfwError(f"{where} unknown key {key!r} (expected one of {', '.join(FAULT_KEYS)})")
    if "schedule" in table:
        values["faults"] = _coerce(table["schedule"], tuple[str, ...], f"{where} schedule")
    if "restart_lost" in table:
        values["restart_lost"] = _coerce(table["restart_lost"], bool, f"{where} restart_lost")
    return values


def _locate_pattern(pattern: str, base_dir: Path | None) -> str:
    """A CSV pattern named relative to the scenario file, as a path that works from anywhere."""
    if pattern in BUILTIN_PATTERNS or pattern in BUILTIN_FORESTS or base_dir is None or os.path.isabs(pattern):
        return pattern
    beside = base_dir / pattern
    return str(beside) if beside.exists() else pattern


def _build(cls: type[Any], table: Mapping[str, Any], where: str, **fixed: Any) -> Any:
    """An instance of the parameter dataclass ``cls`` from a TOML table, every value type-checked."""
    hints = get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls) if f.name not in fixed]
    kwargs: dict[str, Any] = dict(fixed)
    for key, value in table.items():
        if key not in names:
            raise SwarmfwError(f"{where} unknown key {key!r} (expected one of {', '.join(names)})")
        kwargs[key] = _coerce(value, hints[key], f"{where} {key}")
    try:
        return cls(**kwargs)
    except SwarmfwError as err:
        raise SwarmfwError(f"{where} {err}") from None


def _coerce(value: Any, hint: Any, where: str) -> Any:
    """``value`` checked against (and converted to) the annotated type ``hint``."""
    origin = get_origin(hint)
    if origin in (Union, types.UnionType):
        members = [arg for arg in get_args(hint) if arg is not type(None)]
        if len(members) == 1:
            return _coerce(value, members[0], where)
        raise TypeError(f"unsupported parameter type {hint!r}")
    if hint is bool:
        if isinstance(value, bool):
            return value
        raise SwarmfwError(f"{where} = {value!r}: expected true or false")
    if hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise SwarmfwError(f"{where} = {value!r}: expected an integer")
    if hint is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        raise SwarmfwError(f"{where} = {value!r}: expected a number")
    if hint is str:
        if isinstance(value, str):
            return value
        raise SwarmfwError(f"{where} = {value!r}: expected a string")
    if origin is tuple:
        args = get_args(hint)
        if not isinstance(value, list):
            raise SwarmfwError(f"{where} = {value!r}: expected an array")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(item, args[0], f"{where}[{i}]") for i, item in enumerate(value))
        if len(value) != len(args):
            raise SwarmfwError(f"{where} = {value!r}: expected an array of {len(args)} values")
        return tuple(_coerce(item, arg, f"{where}[{i}]") for i, (item, arg) in enumerate(zip(value, args, strict=True)))
    raise TypeError(f"unsupported parameter type {hint!r}")


# --- writing ----------------------------------------------------------------------------------------------------


def dump_scenario(scenario: Scenario) -> str:
    """The scenario as TOML that :func:`load_scenario` reads back to an equal scenario (from any directory)."""
    pattern = scenario.pattern
    if pattern not in BUILTIN_PATTERNS and pattern not in BUILTIN_FORESTS:
        pattern = str(Path(pattern).resolve())
    run = {name: getattr(scenario, name) for name in RUN_KEYS}
    run["pattern"] = pattern
    world: dict[str, Any] = {
        f.name: getattr(scenario.world, f.name)
        for f in dataclasses.fields(WorldParams)
        if f.name not in ("radio", "walls")
    }
    world["walls"] = [dict(zip(WALL_KEYS[wall.kind], (wall.a, wall.b), strict=True)) for wall in scenario.world.walls]
    radio = {f.name: getattr(scenario.world.radio, f.name) for f in dataclasses.fields(RadioParams)}
    firmware: dict[str, Any] = {f.name: getattr(scenario.firmware, f.name) for f in dataclasses.fields(FirmwareParams)}
    if scenario.firmware_entry is not None:
        firmware = {"entry": scenario.firmware_entry, "path": scenario.firmware_path, **scenario.firmware_params}
    faults = {"schedule": scenario.faults, "restart_lost": scenario.restart_lost}
    lines: list[str] = []
    sections = (("run", run), ("firmware", firmware), ("world", world), ("world.radio", radio), ("faults", faults))
    for section, table in sections:
        lines.append(f"[{section}]")
        lines += [f"{key} = {_toml_value(value)}" for key, value in table.items() if value is not None]
        lines.append("")
    for group in scenario.groups:
        lines += ["[[robots]]", f"name = {_toml_value(group.name)}", f"ids = {_toml_value(group.spec)}"]
        if group.firmware_entry is not None:
            own = {"entry": group.firmware_entry, "path": group.firmware_path, **group.firmware_params}
            lines += ["[robots.firmware]", *(f"{key} = {_toml_value(value)}" for key, value in own.items())]
        elif group.firmware is not None:
            params = {f.name: getattr(group.firmware, f.name) for f in dataclasses.fields(FirmwareParams)}
            lines.append("[robots.firmware]")
            lines += [f"{key} = {_toml_value(value)}" for key, value in params.items() if value is not None]
        if group.body:
            lines += ["[robots.body]", *(f"{key} = {_toml_value(value)}" for key, value in group.body.items())]
        lines.append("")
    return "\n".join(lines)


def _toml_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_toml_value(item) for item in value) + "]"
    if isinstance(value, dict):  # a plug-in's params may hold tables: inline
        return "{" + ", ".join(f"{json.dumps(str(key))} = {_toml_value(item)}" for key, item in value.items()) + "}"
    raise TypeError(f"cannot write {value!r} as TOML")
