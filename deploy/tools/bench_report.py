"""The benchmark table of ``swarmfw bench``, from its ``bench.json``: every figure beside its ratios.

:func:`bench_section` turns one bench run's result (what ``bench.json`` holds) into a Markdown section: a line on
the machine and the run, then one table. Each lockstep figure is the median of the run's rounds with its spread, and
beside it its shares of the in-process run and of the two ceilings measured in the same run (the null firmware over
Zenoh, and the bare Zenoh barrier), so a reader sees what is swarmfw and what is the machine. Memory, real-time
capacity and the in-process scale rows follow when the run measured them. :func:`write_readme` puts the section
between :data:`BEGIN_MARKER` and :data:`END_MARKER` of a file such as the README (``swarmfw bench --readme``), and
``swarmfw bench --from bench.json --readme README.md`` writes it again from a run on disk, measuring nothing.
"""

from __future__ import annotations

import json
import textwrap
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from base.errors import SwarmfwError
from deploy.tools.readme_section import Markers

BEGIN_MARKER = "<!-- begin: written by swarmfw bench (edits between these markers are overwritten) -->"
END_MARKER = "<!-- end: written by swarmfw bench -->"
PROSE_WIDTH = 116
"""The section's prose is wrapped to this width (its table is not)."""

LOCKSTEP_ROWS = (
    ("inproc", "c-9 in process"),
    ("authenticated", "c-9 over Zenoh, 10 agent processes, authenticated bus"),
    ("open_bus", "c-9 over Zenoh, open bus"),
    ("null_firmware", "ceiling: the null firmware over Zenoh (swarmfw's transport)"),
    ("bare_zenoh", "ceiling: a bare Zenoh barrier of 10 Python processes (Zenoh's own)"),
)


MARKERS = Markers(BEGIN_MARKER, END_MARKER)
check_markers = MARKERS.check
"""The file's text, if it has the bench's markers once each, in order (else a one-line error)."""


def write_readme(path: Path, result: Mapping[str, Any], command: str) -> None:
    """Put :func:`bench_section` of ``result`` between the bench's markers of ``path``."""
    MARKERS.rewrite(path, bench_section(result, command))


def load_result(path: Path) -> dict[str, Any]:
    """A ``bench.json`` (a one-line error for a file that is not one)."""
    try:
        result = json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise SwarmfwError(f"{path}: cannot read: {err.strerror or err}") from None
    except json.JSONDecodeError as err:
        raise SwarmfwError(f"{path}: not JSON ({err.msg}, line {err.lineno})") from None
    if not isinstance(result, dict) or "machine" not in result:
        raise SwarmfwError(f"{path}: not a bench.json (no machine)")
    return result


def bench_section(result: Mapping[str, Any], command: str) -> str:
    """The Markdown section of one bench run: the command, the machine, and the table."""
    machine = result.get("machine", {})
    start, end = machine.get("load_average_at_start", [None])[0], machine.get("load_average_at_end", [None])[0]
    wall = result.get("bench_wall_s")
    prose = (
        f"One run on {machine.get('cpus', '?')} cores, Python {machine.get('python', '?')}, firmware "
        f"{result.get('firmware', '?')}, world {result.get('world', 'not said')}; load average {_num(start, 2)} at the "
        f"start, {_num(end, 2)} at the end"
        + (f"; {wall / 60:.0f} min in all" if isinstance(wall, int | float) else "")
        + ". Lockstep figures are medians of the run's rounds (min-max), each ratio a ratio of medians of that run."
    )
    lines = [
        "Written by",
        "",
        "```sh",
        command,
        "```",
        "",
        *textwrap.wrap(prose, PROSE_WIDTH, break_on_hyphens=False),
        "",
        "| measurement | figure | ratios in the same run |",
        "|---|---|---|",
    ]
    lines += _lockstep_rows(result.get("lockstep"))
    lines += _memory_rows(result.get("memory"))
    lines += _wide_rows(result.get("lockstep_wide"))
    for key in ("realtime", "realtime_spread"):
        lines += _realtime_rows(result.get(key))
    lines += _scale_rows(result.get("scale"))
    return "\n".join(lines) + "\n"


def _lockstep_rows(lockstep: Mapping[str, Any] | None) -> list[str]:
    if not lockstep:
        return []
    stats: Mapping[str, Mapping[str, Any]] = lockstep.get("steps_per_s", {})
    over_null = lockstep.get("over_null_firmware", {})
    over_bare = lockstep.get("over_bare_zenoh", {})
    rows = []
    for name, label in LOCKSTEP_ROWS:
        if name not in stats:
            continue
        figure = f"{_spread(stats[name])} steps/s"
        if name == "inproc":
            ratios = f"{lockstep.get('steps')} steps, {lockstep.get('repeats')} rounds"
        elif name in ("authenticated", "open_bus"):
            in_process = _ratio(stats[name], stats.get("inproc"))
            ratios = (
                f"{in_process} x in process, {_num(over_null.get(name), 2)} x the null firmware, "
                f"{_num(over_bare.get(name), 2)} x bare Zenoh"
            )
            if name == "authenticated":
                ratios += f"; authenticated / open bus {_num(lockstep.get('zenoh_authenticated_over_open'), 2)}"
                same = "same" if lockstep.get("same_trajectory_sha256") else "NOT the same"
                figure += f", {same} trajectory hash as in process, {lockstep.get('lagging_ticks', 0)} lagging ticks"
        elif name == "null_firmware":
            ratios = f"{_num(over_bare.get(name), 2)} x bare Zenoh"
        else:
            ratios = "the machine's own ceiling"
        rows.append(f"| {label} | {figure} | {ratios} |")
    if "agent_cpu_us_per_tick" in lockstep:
        world_us, agent_us = lockstep.get("world_cpu_us_per_step"), lockstep["agent_cpu_us_per_tick"]
        firmware_us = lockstep.get("agent_firmware_us_per_tick")
        rows.append(
            f"| where an authenticated c-9 step goes | world CPU {world_us} µs a step; an agent's tick {agent_us} µs "
            f"of CPU, firmware {firmware_us} µs of it | |"
        )
    return rows


def _wide_rows(wide: Mapping[str, Any] | None) -> list[str]:
    """The lockstep runs at many agent processes: the firmware's figure beside its two ceilings at that width."""
    if not wide:
        return []
    stats: Mapping[str, Mapping[str, Any]] = wide.get("steps_per_s", {})
    agents, robots = wide.get("agents"), (wide.get("agents") or 1) - 1
    rows = []
    if "firmware" in stats:
        same = "same" if wide.get("same_trajectory_sha256") else "NOT the same"
        first: Mapping[str, Any] = wide.get("to_first_step_s") or {}
        rows.append(
            f"| c over Zenoh, {agents} agent processes ({robots} robots spread), authenticated bus | "
            f"{_spread(stats['firmware'])} steps/s, {same} trajectory hash as in process, "
            f"{wide.get('lagging_ticks', 0)} lagging ticks; first step {_spread(first)} s after the call | "
            f"{_num(wide.get('over_null_firmware'), 2)} x the null firmware, {_num(wide.get('over_bare_zenoh'), 2)} x "
            f"bare Zenoh, at {agents} processes |"
        )
    if "null_firmware" in stats:
        rows.append(
            f"| ceiling: the null firmware, {agents} agent processes | {_spread(stats['null_firmware'])} steps/s | "
            f"{_num(wide.get('null_firmware_over_bare_zenoh'), 2)} x bare Zenoh |"
        )
    if "bare_zenoh" in stats:
        rows.append(
            f"| ceiling: a bare Zenoh barrier of {agents} Python processes | {_spread(stats['bare_zenoh'])} steps/s | "
            "the machine's own ceiling at that width |"
        )
    failed: list[Mapping[str, Any]] = wide.get("failed") or []
    if failed:
        runs = ", ".join(f"{row.get('run')} (round {row.get('round')})" for row in failed)
        why = _without_files(failed[0].get("why"))
        rows.append(f"| lockstep, {agents} agent processes: runs that failed | {runs} | first: {why} |")
    return rows


def _memory_rows(memory: Mapping[str, Any] | None) -> list[str]:
    if not memory:
        return []
    shares = memory.get("sampled_run_over_ceilings", {})
    resident, proportional = memory.get("agent_rss_mib_mean"), memory.get("agent_pss_mib_mean")
    private, world = memory.get("agent_private_mib_mean"), memory.get("world_rss_mib")
    return [
        f"| memory per agent process (mean of {memory.get('agents_sampled')}) | resident {resident} MiB, proportional "
        f"{proportional} MiB, private {private} MiB; world resident {world} MiB | sampled in a run of its own: "
        f"{memory.get('sampled_run_steps_per_s')} steps/s, {_num(shares.get('null_firmware'), 2)} x the null firmware, "
        f"{_num(shares.get('bare_zenoh'), 2)} x bare Zenoh |"
    ]


def _realtime_rows(realtime: Mapping[str, Any] | None) -> list[str]:
    if not realtime:
        return []
    holding = [level for level in realtime.get("levels", []) if level.get("ok")]
    held = holding[-1] if holding else None
    figure = f"{realtime.get('limit_agents')} agent processes held"
    if held is not None:
        figure += (
            f" (agents {_pct(held.get('agent_late_fraction'))}, world {_pct(held.get('world_late_fraction'))} late, "
            f"{held.get('agents_lost', 0)} lost)"
        )
    failing = realtime.get("first_failing_level")
    why = _without_files(realtime.get("limited_by"))
    beyond = f"{failing} fail: {why}" if failing is not None else "every level held"
    levels = ", ".join(str(level.get("agents")) for level in realtime.get("levels", []))
    return [
        f"| real time at 10 Hz, {realtime.get('start')} start, < 1 % late ticks (levels {levels}) | {figure} "
        f"| {beyond} |"
    ]


def _scale_rows(scale: Mapping[str, Any] | None) -> list[str]:
    if not scale:
        return []
    rows = []
    levels = scale.get("levels", [])
    for start in ("spread", "cluster"):
        mine = [level for level in levels if level.get("start") == start]
        if not mine:
            continue
        robots = " / ".join(str(level["robots"]) for level in mine)
        costs = " / ".join(_num(level.get("us_per_robot_step"), 0) for level in mine)
        largest = mine[-1]
        rows.append(
            f"| in process, {start} start: a robot-step at {robots} robots | {costs} µs | {largest['robots']} robots: "
            f"{_num(largest.get('steps_per_s'), 1)} steps/s, {_num(largest.get('frames_heard_per_robot_step'), 1)} "
            "frames heard a robot-step |"
        )
    return rows


def _without_files(why: Any) -> str:
    """A failure's reason without where its run's files are (not for a table)."""
    return str(why).split("; what was recorded")[0]


def _spread(stat: Mapping[str, Any]) -> str:
    median, low, high = stat.get("median"), stat.get("min"), stat.get("max")
    if stat.get("runs", 1) == 1 or low == high:
        return _num(median, 1)
    return f"{_num(median, 1)} ({_num(low, 1)}-{_num(high, 1)})"


def _ratio(a: Mapping[str, Any], b: Mapping[str, Any] | None) -> str:
    if b is None or not b.get("median"):
        return "-"
    return _num(float(a["median"]) / float(b["median"]), 2)


def _num(value: Any, digits: int) -> str:
    if not isinstance(value, int | float) or isinstance(value, bool):
        return "-"
    return f"{value:,.{digits}f}"


def _pct(value: Any) -> str:
    return "-" if not isinstance(value, int | float) else f"{value * 100:.2f} %"
