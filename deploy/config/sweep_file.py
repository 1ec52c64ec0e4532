"""A sweep file: which scenarios, which seeds, which parameter grid; and the runs it stands for.

A sweep is every scenario entry x every grid point x every seed, each run in process and in its own directory
``OUT/<scenario name>/<grid point>/s<seed>``. The file is TOML::

    seeds = [1, 2, 3]              # or "1-10"
    steps = 8000                   # optional: else each scenario file's own
    out = "out/sweeps/results"     # optional: else out/sweeps/<this file's name>

    [grid]                         # optional: every combination of these values is a grid point
    "firmware.exchange_margin_soc" = [0.04, 0.08]   # keys firmware.NAME, world.NAME, world.radio.NAME

    [[scenario]]
    name = "a-9"                   # names the table's row and the run directories
    file = "../scenarios/a6.toml"  # a scenario file, relative to this sweep file (optional)
    robots = 9                     # optional [run] overrides: pattern, robots
    [scenario.firmware]            # optional overrides of the scenario file's sections
    [scenario.world]

:func:`load_sweep` reads and checks it. :func:`plan` builds the scenario of every run before anything runs, so a bad key
or value anywhere (the sweep file, a scenario file, a grid value) is one :class:`base.errors.SwarmfwError` line naming
where, and nothing has started. A run's scenario is its scenario file with the entry's overrides, then the grid point's
values, then the seed and steps laid over it. Every run is in process and lockstep: a sweep compares firmware and world,
not transports.
"""

from __future__ import annotations

import copy
import itertools
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from base.errors import SwarmfwError
from deploy.config.scenario import Scenario, read_toml, scenario_from_document

SWEEP_KEYS = ("seeds", "steps", "out", "grid", "scenario")
ENTRY_KEYS = ("name", "file", "pattern", "robots", "firmware", "world")
GRID_SECTIONS = ("firmware.", "world.radio.", "world.")
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
DEFAULT_POINT = "default"
"""The directory of the one grid point of a sweep without a grid."""

GridPoint = tuple[tuple[str, Any], ...]
"""One value per grid key, in the grid's order (empty without a grid)."""


@dataclass(frozen=True, slots=True)
class Entry:
    """One ``[[scenario]]`` of the sweep file: its name and its scenario document, overrides applied."""

    name: str
    document: Mapping[str, Any]
    base_dir: Path  # where a CSV pattern of the scenario file is looked up


@dataclass(frozen=True, slots=True)
class Sweep:
    """A checked sweep file (with the command line's changes)."""

    path: Path
    entries: tuple[Entry, ...]
    seeds: tuple[int, ...]
    steps: int | None
    grid: tuple[tuple[str, tuple[Any, ...]], ...]  # key -> its values, in the file's order
    out: Path

    def points(self) -> list[GridPoint]:
        """Every combination of the grid's values (one empty point without a grid)."""
        keys = [key for key, _ in self.grid]
        return [tuple(zip(keys, values, strict=True)) for values in itertools.product(*(v for _, v in self.grid))]


@dataclass(frozen=True, slots=True)
class Run:
    """One run of a sweep: where it stands in the sweep, its scenario and its directory."""

    entry: str
    point: GridPoint
    seed: int
    scenario: Scenario
    run_dir: Path


def point_label(point: GridPoint) -> str:
    """``exchange_margin_soc=0.04, radio.loss=0.1``: each key without its first section; ``default`` if empty."""
    if not point:
        return DEFAULT_POINT
    return ", ".join(f"{short_key(key)}={format_value(value)}" for key, value in point)


def short_key(key: str) -> str:
    """A grid key without its first section (``firmware.`` or ``world.``)."""
    return key.split(".", 1)[1]


def format_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | tuple):
        return "[" + ",".join(format_value(item) for item in value) + "]"
    return str(value)


def point_dir(point: GridPoint) -> str:
    """A grid point as one directory name: its label with ``, `` as ``+`` and anything unsafe as ``_``."""
    return re.sub(r"[^A-Za-z0-9._=+-]", "_", point_label(point).replace(", ", "+"))


# --- reading ----------------------------------------------------------------------------------------------------


def load_sweep(path: Path) -> Sweep:
    """Read and check a sweep file (see the module docstring)."""
    document = read_toml(path, "sweep file")
    for key in document:
        if key not in SWEEP_KEYS:
            raise SwarmfwError(f"{path}: unknown key {key!r} (expected one of {', '.join(SWEEP_KEYS)})")
    if "seeds" not in document:
        raise SwarmfwError(f'{path}: seeds is missing (e.g. seeds = [1, 2, 3] or seeds = "1-10")')
    seeds = parse_seeds(document["seeds"], f"{path}: seeds")
    steps = document.get("steps")
    if steps is not None and (not isinstance(steps, int) or isinstance(steps, bool) or steps < 1):
        raise SwarmfwError(f"{path}: steps = {steps!r}: expected an integer >= 1")
    out = document.get("out", str(Path("out") / "sweeps" / path.stem))
    if not isinstance(out, str) or not out:
        raise SwarmfwError(f"{path}: out = {out!r}: expected a directory name")
    grid = parse_grid(document.get("grid", {}), f"{path}: [grid]")
    entries = document.get("scenario")
    if not isinstance(entries, list) or not entries or not all(isinstance(e, dict) for e in entries):
        raise SwarmfwError(f"{path}: expected at least one [[scenario]] table")
    built = tuple(_entry(entry, path, index) for index, entry in enumerate(entries))
    names = [entry.name for entry in built]
    duplicate = next((name for name in names if names.count(name) > 1), None)
    if duplicate is not None:
        raise SwarmfwError(f"{path}: two [[scenario]] tables are named {duplicate!r}")
    return Sweep(path, built, seeds, steps, grid, Path(out))


def parse_seeds(value: Any, where: str) -> tuple[int, ...]:
    """``[1, 2, 5]``, ``"1-10"`` or ``"1,2,5"``: distinct seeds >= 0, in the given order."""
    seeds: list[int] = []
    if isinstance(value, str):
        for part in value.split(","):
            first, dash, last = part.strip().partition("-")
            if not first.isdigit() or (dash and not last.isdigit()):
                raise SwarmfwError(f'{where} = {value!r}: expected seeds like "1-10" or "1,2,5"')
            seeds += range(int(first), int(last if dash else first) + 1)
    elif isinstance(value, list) and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in value):
        seeds = list(value)
    else:
        raise SwarmfwError(f'{where} = {value!r}: expected an array of integers >= 0 or a string like "1-10"')
    if not seeds:
        raise SwarmfwError(f"{where} = {value!r}: no seed")
    if len(set(seeds)) != len(seeds):
        raise SwarmfwError(f"{where} = {value!r}: a seed appears twice")
    return tuple(seeds)


def parse_grid(table: Any, where: str) -> tuple[tuple[str, tuple[Any, ...]], ...]:
    """``[grid]``: dotted keys (quoted, or as sub-tables) to non-empty arrays of values."""
    if not isinstance(table, dict):
        raise SwarmfwError(f"{where} must be a table")
    grid: list[tuple[str, tuple[Any, ...]]] = []
    for key, values in _flatten(table):
        if not key.startswith(GRID_SECTIONS) or key in GRID_SECTIONS or key.endswith("."):
            raise SwarmfwError(f"{where} {key!r}: a grid key is firmware.NAME, world.NAME or world.radio.NAME")
        if not isinstance(values, list) or not values:
            raise SwarmfwError(f"{where} {key!r} = {values!r}: expected a non-empty array of values")
        grid.append((key, tuple(values)))
    return tuple(grid)


def _flatten(table: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    items: list[tuple[str, Any]] = []
    for key, value in table.items():
        if isinstance(value, dict):
            items += _flatten(value, f"{prefix}{key}.")
        else:
            items.append((f"{prefix}{key}", value))
    return items


def _entry(table: Mapping[str, Any], path: Path, index: int) -> Entry:
    """One ``[[scenario]]``: its scenario file read and its overrides laid over it."""
    where = f"{path}: [[scenario]] #{index + 1}"
    for key in table:
        if key not in ENTRY_KEYS:
            raise SwarmfwError(f"{where}: unknown key {key!r} (expected one of {', '.join(ENTRY_KEYS)})")
    name = table.get("name")
    if not isinstance(name, str) or not NAME.fullmatch(name):
        raise SwarmfwError(f"{where}: name = {name!r}: expected a short name of letters, digits, '.', '_', '-'")
    document: dict[str, Any] = {}
    base_dir = path.parent
    if "file" in table:
        file = table["file"]
        if not isinstance(file, str):
            raise SwarmfwError(f"{where}: file = {file!r}: expected a path")
        scenario_path = path.parent / file
        try:
            document = read_toml(scenario_path, "scenario")
        except SwarmfwError as err:
            raise SwarmfwError(f"{where}: {err}") from None
        base_dir = scenario_path.parent
    run = document.get("run", {})
    if not isinstance(run, dict):
        raise SwarmfwError(f"{where}: run must be a table [run] in its scenario file")
    for key in ("pattern", "robots"):
        if key in table:
            run[key] = table[key]
    document["run"] = run
    for section in ("firmware", "world"):
        if section in table:
            if not isinstance(table[section], dict):
                raise SwarmfwError(f"{where}: {section} must be a table [scenario.{section}]")
            document[section] = _merged(document.get(section, {}), table[section])
    return Entry(name, document, base_dir)


def _merged(base: Any, over: Mapping[str, Any]) -> Any:
    """``base`` (a table, if it is one) with the values of ``over`` laid over it, sub-tables merged."""
    if not isinstance(base, dict):
        return copy.deepcopy(dict(over))
    merged = copy.deepcopy(base)
    for key, value in over.items():
        merged[key] = _merged(merged.get(key, {}), value) if isinstance(value, dict) else value
    return merged


# --- the runs ---------------------------------------------------------------------------------------------------


def plan(sweep: Sweep) -> list[Run]:
    """Every run of the sweep, its scenario built (and so checked), in the order entry, grid point, seed."""
    runs: list[Run] = []
    for entry in sweep.entries:
        for point in sweep.points():
            for seed in sweep.seeds:
                document = copy.deepcopy(dict(entry.document))
                run = document["run"]  # a table: _entry made sure
                run.update(seed=seed, transport="inproc", clock="lockstep")
                if sweep.steps is not None:
                    run["steps"] = sweep.steps
                for key, value in point:
                    _set(document, key, value)
                source = f"{sweep.path}: scenario {entry.name!r}" + (f" at {point_label(point)}" if point else "")
                scenario = scenario_from_document(document, source, base_dir=entry.base_dir)
                run_dir = sweep.out / entry.name / point_dir(point) / f"s{seed}"
                runs.append(Run(entry.name, point, seed, scenario, run_dir))
    return runs


def _set(document: dict[str, Any], key: str, value: Any) -> None:
    """Set the dotted ``key`` (``world.radio.loss``) of a scenario document."""
    *sections, name = key.split(".")
    table = document
    for section in sections:
        inner = table.setdefault(section, {})
        if not isinstance(inner, dict):
            raise SwarmfwError(f"{key}: {section} is not a table in the scenario")
        table = inner
    table[name] = value


def grid_from_options(options: Sequence[str], where: str) -> tuple[tuple[str, tuple[Any, ...]], ...]:
    """``--grid KEY=V1,V2`` (or ``KEY=[TOML array]``) options as grid entries."""
    table: dict[str, Any] = {}
    for option in options:
        key, equals, text = option.partition("=")
        if not equals or not key:
            raise SwarmfwError(f"{where} {option!r}: expected KEY=VALUE[,VALUE...]")
        if text.lstrip().startswith("["):
            values = _toml_value(text, f"{where} {option!r}")
        else:
            values = [_toml_scalar(item.strip()) for item in text.split(",")]
        table[key.strip()] = values
    return parse_grid(table, where)


def _toml_value(text: str, where: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        raise SwarmfwError(f"{where}: not a TOML value") from None


def _toml_scalar(text: str) -> Any:
    """A TOML number, boolean or string; a bare word is a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
