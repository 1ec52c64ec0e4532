"""Box plots as standalone SVG text: one box per group of values (a sweep's runs of one scenario and grid point).

:func:`box_plot_svg` draws, for every group, a box from the first to the third quartile with a line at the median, and
whiskers to the smallest and largest value. Each run is also drawn as a dot, so a box of two seeds does not pretend to
more than it is. Quartiles interpolate linearly between order statistics, as the run summaries' percentiles do
(:func:`deploy.experiment.stats.percentile`). The caller fixes the value axis (a share or a SoC runs 0..1), so plots of
different sweeps compare at a glance. The text is plain SVG 1.1 with every label XML-escaped, which any browser and
GitHub's README view show; no plotting library is needed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from xml.sax.saxutils import escape

from deploy.experiment.stats import percentile

BOX_WIDTH = 28
GROUP_WIDTH = 64
PLOT_HEIGHT = 240
MARGIN_LEFT = 64
MIN_WIDTH = 480  # room for the title
MARGIN_TOP = 36
MARGIN_BOTTOM = 96  # room for the group labels, written slanted
TICKS = 5
FONT = 'font-family="sans-serif" font-size="11"'


def box_plot_svg(
    title: str,
    groups: Sequence[tuple[str, Sequence[float]]],
    *,
    y_label: str,
    y_min: float = 0.0,
    y_max: float = 1.0,
) -> str:
    """An SVG document with one box per ``(label, values)`` group (a group without values is left empty)."""
    width = max(MARGIN_LEFT + GROUP_WIDTH * len(groups) + 16, MIN_WIDTH)
    height = MARGIN_TOP + PLOT_HEIGHT + MARGIN_BOTTOM
    span = (y_max - y_min) or 1.0
    group_width = (width - MARGIN_LEFT - 16) / max(len(groups), 1)  # GROUP_WIDTH, or wider to fill MIN_WIDTH

    def y(value: float) -> float:
        clipped = min(max(value, y_min), y_max)
        return round(MARGIN_TOP + PLOT_HEIGHT * (1.0 - (clipped - y_min) / span), 2)

    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}">',
        f'<rect width="{width}" height="{height}" fill="white"/>',
        f'<text x="{width / 2}" y="20" text-anchor="middle" {FONT} font-weight="bold">{escape(title)}</text>',
        f'<text transform="translate(14 {MARGIN_TOP + PLOT_HEIGHT / 2}) rotate(-90)" text-anchor="middle" '
        f"{FONT}>{escape(y_label)}</text>",
    ]
    right = width - 16
    for k in range(TICKS + 1):
        value = y_min + span * k / TICKS
        level = y(value)
        parts.append(f'<line x1="{MARGIN_LEFT}" y1="{level}" x2="{right}" y2="{level}" stroke="#ddd"/>')
        parts.append(f'<text x="{MARGIN_LEFT - 6}" y="{level + 4}" text-anchor="end" {FONT}>{value:.2f}</text>')
    bottom = MARGIN_TOP + PLOT_HEIGHT
    parts.append(f'<line x1="{MARGIN_LEFT}" y1="{MARGIN_TOP}" x2="{MARGIN_LEFT}" y2="{bottom}" stroke="black"/>')
    for index, (label, values) in enumerate(groups):
        centre = round(MARGIN_LEFT + group_width * (index + 0.5), 2)
        parts.append(
            f'<text transform="translate({centre + 4} {bottom + 12}) rotate(30)" {FONT}>{escape(label)}</text>'
        )
        if values:
            parts.extend(_box(centre, sorted(values), y))
    parts.append("</svg>")
    return "\n".join(parts) + "\n"


def _box(centre: float, ordered: Sequence[float], y: Callable[[float], float]) -> list[str]:
    """The whiskers, the box, the median and the dots of one group (values sorted)."""
    low, high = y(ordered[0]), y(ordered[-1])
    q1, median, q3 = (y(percentile(ordered, q)) for q in (0.25, 0.5, 0.75))
    left, right = centre - BOX_WIDTH / 2, centre + BOX_WIDTH / 2
    parts = [
        f'<line x1="{centre}" y1="{low}" x2="{centre}" y2="{high}" stroke="black"/>',
        f'<line x1="{centre - 6}" y1="{low}" x2="{centre + 6}" y2="{low}" stroke="black"/>',
        f'<line x1="{centre - 6}" y1="{high}" x2="{centre + 6}" y2="{high}" stroke="black"/>',
        f'<rect x="{left}" y="{q3}" width="{BOX_WIDTH}" height="{round(q1 - q3, 2)}" fill="#9ecae1" stroke="black"/>',
        f'<line x1="{left}" y1="{median}" x2="{right}" y2="{median}" stroke="#08306b" stroke-width="2"/>',
    ]
    parts += [f'<circle cx="{centre + BOX_WIDTH / 2 + 5}" cy="{y(v)}" r="2" fill="#444"/>' for v in ordered]
    return parts
