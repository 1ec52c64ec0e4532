"""What a sweep writes: runs.csv, a table of medians and worst cases, box plots, and a README results section.

The report is made from the runs' summary.json files alone, so a resumed sweep writes the same report as one that ran
everything at once. ``runs.csv`` has one row per finished run: the scenario entry's name, one column per grid key, the
seed and the run directory, then every summary key flattened with dots (``after_formation.joined.median``; lists as
JSON). The table has one row per scenario entry and grid point, and one column per :data:`COLUMNS` entry, then, when a
run's pattern is a forest of several stations, one per :data:`FOREST_COLUMNS` entry: the worst tree of each run (the
summary's ``trees``). A cell is the median over the seeds and, in brackets, the worst seed: the lowest of a figure where
higher is better, the highest where lower is better. Box plots (:mod:`deploy.tools.boxplot`) show the spread over the
seeds of the figures in :data:`PLOTS`, one box per scenario entry and grid point. :func:`rewrite_between_markers` puts
the results section between :data:`BEGIN_MARKER` and :data:`END_MARKER` of a file such as the README.
"""

from __future__ import annotations

import csv
import json
import statistics
import textwrap
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from deploy.config.sweep_file import GridPoint, Run, format_value, point_label, short_key
from deploy.experiment.metrics import SETTLED_FROM_STEP
from deploy.experiment.summary import RunSummary, TreeSummary, TreeWindow
from deploy.tools.boxplot import box_plot_svg
from deploy.tools.readme_section import Markers

RUNS_CSV = "runs.csv"
RESULTS_MD = "results.md"
BEGIN_MARKER = "<!-- begin: written by swarmfw sweep (edits between these markers are overwritten) -->"
END_MARKER = "<!-- end: written by swarmfw sweep -->"
PROSE_WIDTH = 116
"""The results section's text is wrapped to this width (its table and figure line are not)."""


Figure = Callable[[RunSummary], float | None]
"""One number of a run's summary (None: the run has none, e.g. ``formed_step`` of a pattern that never formed)."""

SettledMeasure = Literal["joined", "robots_at_position", "labels_covered"]


def settled_mean(measure: SettledMeasure) -> Figure:
    """The mean of a pattern measure over the steps from :data:`SETTLED_FROM_STEP` on."""

    def figure(summary: RunSummary) -> float | None:
        window = summary["after_step_2000"]
        return None if window is None else window[measure]["mean"]

    return figure


def occupied_after_formation(summary: RunSummary) -> float | None:
    """The share of the steps after formation with every pattern label occupied."""
    window = summary["after_formation"]
    return None if window is None else window["all_labels_occupied"]


@dataclass(frozen=True, slots=True)
class Column:
    """One figure of the table: its header, which way is better, and how many decimals it shows."""

    header: str
    figure: Figure
    higher_is_better: bool
    digits: int
    pattern_only: bool = False  # a measure of the paper's firmware: n/a where every run's firmware is a plug-in


COLUMNS = (
    Column("formed at step", lambda summary: summary["formed_step"], False, 0, True),
    Column("depleted", lambda summary: summary["depleted"], False, 0),
    Column("min SoC", lambda summary: summary["min_soc"], True, 3),
    Column("Joined", settled_mean("joined"), True, 2, True),
    Column("robots at position", settled_mean("robots_at_position"), True, 2, True),
    Column("labels covered", settled_mean("labels_covered"), True, 2, True),
    Column("all labels occupied", occupied_after_formation, True, 2, True),
    Column("exchanges / 1000 steps", lambda summary: summary["exchanges_per_1000_steps"], False, 1, True),
)
"""The table's figures; Joined, robots at position and labels covered are means over steps 2000 on, all labels
occupied the share of the steps after formation with every position occupied."""

TreeMeasure = Literal["labels_covered", "at_position"]


def worst_tree_mean(measure: TreeMeasure) -> Figure:
    """The lowest over a run's trees of a tree's mean ``measure`` (over the steps of its ``after_step_2000``)."""

    def figure(summary: RunSummary) -> float | None:
        windows = [window for window in _tree_windows(summary) if window is not None]
        return min((window[measure]["mean"] for window in windows), default=None)

    return figure


def worst_tree_occupied(summary: RunSummary) -> float | None:
    """The lowest over a run's trees of the share of steps (from step 2000 on) with all its labels occupied."""
    windows = [window for window in _tree_windows(summary) if window is not None]
    return min((window["all_labels_occupied"] for window in windows), default=None)


def worst_tree_min_soc(summary: RunSummary) -> float | None:
    return min((tree["min_soc"] for tree in _trees(summary) if tree["min_soc"] is not None), default=None)


def most_depleted_tree(summary: RunSummary) -> float | None:
    return max((tree["depleted"] for tree in _trees(summary)), default=None)


def _trees(summary: RunSummary) -> list[TreeSummary]:
    return summary.get("trees", [])


def _tree_windows(summary: RunSummary) -> list[TreeWindow | None]:
    return [tree["window"] for tree in _trees(summary)]


FOREST_COLUMNS = (
    Column("worst tree: labels covered", worst_tree_mean("labels_covered"), True, 2, True),
    Column("worst tree: at position", worst_tree_mean("at_position"), True, 2, True),
    Column("worst tree: all occupied", worst_tree_occupied, True, 2, True),
    Column("worst tree: min SoC", worst_tree_min_soc, True, 3),
    Column("worst tree: depleted", most_depleted_tree, False, 0),
)
"""The forest's columns: each run's worst tree (means and shares over steps 2000 on, as the forest's columns)."""

PLOTS: tuple[tuple[str, str, Figure], ...] = (
    ("min_soc", "lowest SoC of any robot", lambda summary: summary["min_soc"]),
    ("joined", f"share of robots in Joined (mean, steps {SETTLED_FROM_STEP} on)", settled_mean("joined")),
    ("labels_covered", f"labels covered (mean, steps {SETTLED_FROM_STEP} on)", settled_mean("labels_covered")),
    ("all_labels_occupied", "share of steps with all labels occupied (after formation)", occupied_after_formation),
)
"""The box plots: file stem, title, figure (every one a share or a SoC: the axis runs 0..1)."""


@dataclass(frozen=True, slots=True)
class Group:
    """The finished runs of one scenario entry at one grid point."""

    entry: str
    point: GridPoint
    summaries: tuple[RunSummary, ...]  # in seed order

    @property
    def label(self) -> str:
        return self.entry if not self.point else f"{self.entry} {point_label(self.point)}"

    def figures(self, figure: Figure) -> list[float | None]:
        """One figure of every run, in seed order."""
        return [figure(summary) for summary in self.summaries]


def flatten(summary: Mapping[str, object], prefix: str = "") -> dict[str, object]:
    """Nested summary tables as dotted keys; lists and tuples as JSON text."""
    flat: dict[str, object] = {}
    for key, value in summary.items():
        if isinstance(value, Mapping):
            flat.update(flatten(value, f"{prefix}{key}."))
        elif isinstance(value, list | tuple):
            flat[f"{prefix}{key}"] = json.dumps(value)
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def groups(runs: Sequence[Run], summaries: Mapping[Path, RunSummary]) -> list[Group]:
    """The finished runs, by scenario entry and grid point, in the sweep's order."""
    ordered: dict[tuple[str, GridPoint], list[RunSummary]] = {}
    for run in runs:
        found = ordered.setdefault((run.entry, run.point), [])
        if run.run_dir in summaries:
            found.append(summaries[run.run_dir])
    return [Group(entry, point, tuple(found)) for (entry, point), found in ordered.items()]


# --- runs.csv ---------------------------------------------------------------------------------------------------


def write_csv(path: Path, runs: Sequence[Run], summaries: Mapping[Path, RunSummary]) -> int:
    """One row per finished run; returns the number of rows."""
    grid_keys = list(dict.fromkeys(key for run in runs for key, _ in run.point))
    rows: list[dict[str, object]] = []
    for run in runs:
        if run.run_dir not in summaries:
            continue
        row: dict[str, object] = {
            "scenario": run.entry,
            **dict(run.point),
            "seed": run.seed,
            "run_dir": str(run.run_dir),
        }
        for key, value in flatten(summaries[run.run_dir]).items():
            row.setdefault(key, value)
        rows.append(row)
    leading = ["scenario", *grid_keys, "seed", "run_dir"]
    rest = sorted({key for row in rows for key in row} - set(leading))
    with path.open("w", encoding="utf-8", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=[*leading, *rest])
        writer.writeheader()
        for row in rows:
            writer.writerow({key: _csv_value(value) for key, value in row.items()})
    return len(rows)


def _csv_value(value: object) -> object:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    return value


# --- the table --------------------------------------------------------------------------------------------------


def is_forest(found: Sequence[Group]) -> bool:
    """Whether some run's pattern has more than one station (then the table has the worst tree's columns)."""
    return any(len(_trees(summary)) > 1 for group in found for summary in group.summaries)


def table_columns(found: Sequence[Group]) -> tuple[Column, ...]:
    """:data:`COLUMNS`, and :data:`FOREST_COLUMNS` when some run is of a forest."""
    return COLUMNS + FOREST_COLUMNS if is_forest(found) else COLUMNS


def markdown_table(found: Sequence[Group]) -> str:
    """One row per scenario entry and grid point: the median over the seeds and, in brackets, the worst seed."""
    grid_keys = list(dict.fromkeys(key for group in found for key, _ in group.point))
    columns = table_columns(found)
    header = ["scenario", *(short_key(key) for key in grid_keys), "seeds", *(c.header for c in columns)]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for group in found:
        values = dict(group.point)
        cells = [group.entry, *(format_value(values[key]) if key in values else "" for key in grid_keys)]
        cells.append(str(len(group.summaries)))
        plugin = bool(group.summaries) and not any(summary.get("pattern_firmware", True) for summary in group.summaries)
        cells += [
            "n/a" if plugin and column.pattern_only else cell(column, group.figures(column.figure))
            for column in columns
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def cell(column: Column, values: Sequence[float | None]) -> str:
    """``median (worst)`` of one figure over the seeds; a run without the figure (a pattern that never formed, for
    ``formed_step``) is the worst case, ``never``."""
    numbers = [float(v) for v in values if v is not None]
    if not values:
        return "-"
    missing = len(values) - len(numbers)
    if not numbers:
        return "never"
    median = _number(statistics.median(numbers), column.digits)
    if missing:
        worst = f"never in {missing}"
    else:
        worst = _number(max(numbers) if not column.higher_is_better else min(numbers), column.digits)
    return f"{median} ({worst})"


def _number(value: float, digits: int) -> str:
    return f"{value:.{digits}f}"


# --- box plots --------------------------------------------------------------------------------------------------


def write_plots(out_dir: Path, found: Sequence[Group]) -> list[Path]:
    """One SVG per :data:`PLOTS` entry; returns the files."""
    paths = []
    for stem, title, figure in PLOTS:
        boxes = [(group.label, [v for v in group.figures(figure) if v is not None]) for group in found]
        path = out_dir / f"{stem}.svg"
        path.write_text(box_plot_svg(title, boxes, y_label=title.split(" (")[0]), encoding="utf-8")
        paths.append(path)
    return paths


# --- the results section ----------------------------------------------------------------------------------------


def results_section(
    command: str, runs: Sequence[Run], found: Sequence[Group], figures: Sequence[str], csv_path: Path
) -> str:
    """The results as markdown: how they were made, the table, the box plots (``figures``: their paths)."""
    seeds = sorted({run.seed for run in runs})
    steps = sorted({run.scenario.steps for run in runs})
    steps_text = f"{steps[0]} steps of 0.1 s" if len(steps) == 1 else "each scenario's steps"
    done = sum(len(group.summaries) for group in found)
    late = f"means over the steps from {SETTLED_FROM_STEP} on"
    if steps[0] <= SETTLED_FROM_STEP:
        late += f" (over the whole run for a run that ends by step {SETTLED_FROM_STEP})"
    prose = (
        f"{done} runs in process, seeds {_ranges(seeds)}, {steps_text}, each scenario's "
        "parameters as in its file with the sweep's overrides. Each cell is the median over the seeds and, in "
        f"brackets, the worst seed. Joined, robots at position and labels covered are {late}; all labels "
        "occupied is the share of the steps after formation with every position occupied (see *What the pattern "
        f"measures mean*); every run's figures are in `{csv_path}`."
    )
    if is_forest(found):
        prose += (
            " The *worst tree* columns take, in each run, the tree of one station that fares worst (its labels, its "
            "robots), over the same steps; min SoC, depleted and labels covered are the whole forest's."
        )
    if any(not summary.get("pattern_firmware", True) for group in found for summary in group.summaries):
        prose += " A pattern measure is n/a where every run of the row runs a plug-in firmware."
    lines = [
        "Written by",
        "",
        "```sh",
        command,
        "```",
        "",
        textwrap.fill(prose, width=PROSE_WIDTH, break_on_hyphens=False, break_long_words=False),
        "",
        markdown_table(found).rstrip("\n"),
    ]
    if done < len(runs):
        lines += ["", f"{len(runs) - done} of {len(runs)} runs have not finished: the table shows the others."]
    if figures:
        lines += ["", " ".join(f"![{Path(figure).stem}]({figure})" for figure in figures)]
    return "\n".join(lines) + "\n"


def _ranges(values: Sequence[int]) -> str:
    """``1-5, 8``."""
    parts: list[str] = []
    start = previous = None
    for value in [*values, None]:
        if value is not None and previous is not None and value == previous + 1:
            previous = value
            continue
        if start is not None:
            parts.append(str(start) if start == previous else f"{start}-{previous}")
        start = previous = value
    return ", ".join(parts)


MARKERS = Markers(BEGIN_MARKER, END_MARKER)
check_markers = MARKERS.check
"""The file's text, if it has the sweep's markers once each, in order (else a one-line error)."""
rewrite_between_markers = MARKERS.rewrite
"""Replace what stands between the sweep's markers of a file with a section."""
