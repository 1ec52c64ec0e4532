"""Plane geometry both sides need: whether two closed segments share a point (the radio's line of sight through a
wall, worldsim/walls.py, and Algorithm 1's sight between two positions, agent/algorithm1.py). Standard library
only."""

from __future__ import annotations

Segment = tuple[float, float, float, float]  # x0, y0, x1, y1 in cm


def _orient(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> float:
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


def _on(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> bool:
    """c, collinear with a-b, lies within a-b's bounding box."""
    return min(ax, bx) <= cx <= max(ax, bx) and min(ay, by) <= cy <= max(ay, by)


def crosses(p: Segment, q: Segment) -> bool:
    """True when the closed segments ``p`` and ``q`` share a point."""
    ax, ay, bx, by = p
    cx, cy, dx, dy = q
    d1, d2 = _orient(cx, cy, dx, dy, ax, ay), _orient(cx, cy, dx, dy, bx, by)
    d3, d4 = _orient(ax, ay, bx, by, cx, cy), _orient(ax, ay, bx, by, dx, dy)
    if ((d1 > 0 > d2) or (d1 < 0 < d2)) and ((d3 > 0 > d4) or (d3 < 0 < d4)):
        return True
    return (
        (d1 == 0 and _on(cx, cy, dx, dy, ax, ay))
        or (d2 == 0 and _on(cx, cy, dx, dy, bx, by))
        or (d3 == 0 and _on(ax, ay, bx, by, cx, cy))
        or (d4 == 0 and _on(ax, ay, bx, by, dx, dy))
    )
