"""Static obstacles (walls) and the radio's line of sight through them.

A :class:`Wall` is a segment (``from`` -> ``to``) or an axis-aligned box (``min`` -> ``max``), in cm in the world
frame; a box is its four sides. Physics makes each side a static pymunk segment; the radio asks :class:`Sight`
whether a link is blocked.

Occlusion (``[world.radio] occlusion``): ``"none"`` (the default) blocks nothing; ``"walls"`` drops a link whose
straight line touches a wall's side (closed segments: grazing an end point blocks); ``"walls+bodies"`` also drops it
when the line passes through the body of a third live agent (a circle of the robot radius; the two ends of the link
never block it), as ARGoS' range-and-bearing sensor checks occlusion by bodies.

Cost: walls and bodies are filed in a uniform grid of square cells (:data:`CELL_CM`). A link looks only at the
cells its line passes within reach of (:func:`cells_near_segment`), so a swarm costs its links times the walls and
bodies near each, not times all of them. The grid changes no verdict, only the cost:
``tests/worldsim/test_walls.py`` checks it against a scan of every wall and body.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass

from base.errors import SwarmfwError
from base.geometry import Segment, crosses

Point = tuple[float, float]

WALL_KINDS = ("segment", "box")
OCCLUSIONS = ("none", "walls", "walls+bodies")
CELL_CM = 50.0  # grid cells for occlusion: a 3 m link crosses about 7 columns
EDGE_SLACK_CM = 1e-6  # every cell look-up reaches a little further: rounding at a cell's border never hides a wall


@dataclass(frozen=True, slots=True)
class Wall:
    """One static obstacle: ``kind`` "segment" (``a`` = from, ``b`` = to) or "box" (``a`` = min, ``b`` = max)."""

    kind: str
    a: Point
    b: Point

    def __post_init__(self) -> None:
        if self.kind not in WALL_KINDS:
            raise SwarmfwError(f"wall kind {self.kind!r}: must be one of {', '.join(WALL_KINDS)}")
        if not all(math.isfinite(v) for v in (*self.a, *self.b)):
            raise SwarmfwError(f"wall {list(self.a)} -> {list(self.b)}: coordinates must be finite numbers")
        if self.kind == "segment" and self.a == self.b:
            raise SwarmfwError(f"wall from = to = {list(self.a)}: a wall must have a length > 0")
        if self.kind == "box" and not (self.a[0] < self.b[0] and self.a[1] < self.b[1]):
            raise SwarmfwError(f"box min = {list(self.a)}, max = {list(self.b)}: min must be below max on both axes")

    def segments(self) -> tuple[Segment, ...]:
        """The wall as segments: itself, or a box's four sides (counter-clockwise from its min corner)."""
        (x0, y0), (x1, y1) = self.a, self.b
        if self.kind == "segment":
            return ((x0, y0, x1, y1),)
        return ((x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0))

    def inside(self, x: float, y: float) -> bool:
        """True for a point strictly inside a box (never for a segment)."""
        return self.kind == "box" and self.a[0] < x < self.b[0] and self.a[1] < y < self.b[1]


def wall_segments(walls: Iterable[Wall]) -> tuple[Segment, ...]:
    return tuple(segment for wall in walls for segment in wall.segments())


def distance2_to_segment(x: float, y: float, s: Segment) -> float:
    """The squared distance from (x, y) to the closed segment ``s``."""
    x0, y0, x1, y1 = s
    dx, dy = x1 - x0, y1 - y0
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0.0 else max(0.0, min(1.0, ((x - x0) * dx + (y - y0) * dy) / length2))
    ex, ey = x0 + t * dx - x, y0 + t * dy - y
    return ex * ex + ey * ey


def cells_near_segment(s: Segment, cell_cm: float, reach_cm: float) -> Iterator[tuple[int, int]]:
    """Every grid cell holding a point within ``reach_cm`` of the segment ``s`` (and a few more).

    Column by column: a point within reach of the segment in column cx lies within reach of a segment point whose
    x is within reach of the column, and the segment's y over that x interval runs between its values at the ends."""
    x0, y0, x1, y1 = s
    if x0 > x1:
        x0, y0, x1, y1 = x1, y1, x0, y0
    reach = reach_cm + EDGE_SLACK_CM
    dx, dy = x1 - x0, y1 - y0
    floor = math.floor
    for cx in range(floor((x0 - reach) / cell_cm), floor((x1 + reach) / cell_cm) + 1):
        lo = min(max(x0, cx * cell_cm - reach), x1)
        hi = max(min(x1, (cx + 1) * cell_cm + reach), x0)
        if dx:  # the fractions of the way, clamped: a near-vertical segment must not overflow a slope
            ya = y0 + dy * min(1.0, max(0.0, (lo - x0) / dx))
            yb = y0 + dy * min(1.0, max(0.0, (hi - x0) / dx))
        else:
            ya, yb = y0, y1
        for cy in range(floor((min(ya, yb) - reach) / cell_cm), floor((max(ya, yb) + reach) / cell_cm) + 1):
            yield cx, cy


BodyCells = dict[tuple[int, int], list[tuple[int, float, float]]]  # cell -> (agent id, x_cm, y_cm) filed there


class Sight:
    """The radio's line of sight: which links the walls (and, with ``bodies``, the agents' bodies) block.

    The walls are filed once; the bodies, whose poses change, step by step (:meth:`file_bodies`)."""

    __slots__ = ("_bodies", "_not_bodies", "_radius_cm", "_wall_cells", "_walls")

    def __init__(
        self, walls: Sequence[Segment], bodies: bool, radius_cm: float, not_bodies: frozenset[int] = frozenset()
    ) -> None:
        """``not_bodies``: agents with no body that blocks (the stations: a pad robots drive onto)."""
        self._walls = tuple(walls)
        self._wall_cells: dict[tuple[int, int], list[int]] = {}
        for index, wall in enumerate(self._walls):
            for cell in cells_near_segment(wall, CELL_CM, 0.0):
                self._wall_cells.setdefault(cell, []).append(index)
        self._bodies = bodies
        self._radius_cm = radius_cm
        self._not_bodies = not_bodies

    @property
    def bodies(self) -> bool:
        """True when bodies block links (the links then depend on every agent's pose, not on two)."""
        return self._bodies

    def file_bodies(self, positions: Iterable[tuple[int, float, float]]) -> BodyCells:
        """The blocking bodies among ``positions`` (agent id, x_cm, y_cm) by grid cell (none without ``bodies``)."""
        cells: BodyCells = {}
        if not self._bodies:
            return cells
        floor, skip = math.floor, self._not_bodies
        for agent_id, x, y in positions:
            if agent_id not in skip:
                cells.setdefault((floor(x / CELL_CM), floor(y / CELL_CM)), []).append((agent_id, x, y))
        return cells

    def blocked(self, i: int, xi: float, yi: float, j: int, xj: float, yj: float, bodies: BodyCells) -> bool:
        """True when the line from agent ``i`` at (xi, yi) to agent ``j`` at (xj, yj) is blocked by a wall or by
        one of ``bodies`` (from :meth:`file_bodies`) other than ``i`` and ``j``."""
        line = (xi, yi, xj, yj)
        walls, wall_cells = self._walls, self._wall_cells
        if wall_cells:
            seen: set[int] = set()
            for cell in cells_near_segment(line, CELL_CM, 0.0):
                for index in wall_cells.get(cell, ()):
                    if index not in seen:
                        seen.add(index)
                        if crosses(line, walls[index]):
                            return True
        if bodies:
            radius2 = self._radius_cm * self._radius_cm
            for cell in cells_near_segment(line, CELL_CM, self._radius_cm):
                for k, x, y in bodies.get(cell, ()):
                    if k != i and k != j and distance2_to_segment(x, y, line) < radius2:
                        return True
        return False

    def blocked_brute(self, i: int, xi: float, yi: float, j: int, xj: float, yj: float, bodies: BodyCells) -> bool:
        """:meth:`blocked` by a scan of every wall and body (the reference the grid is tested against)."""
        line = (xi, yi, xj, yj)
        if any(crosses(line, wall) for wall in self._walls):
            return True
        radius2 = self._radius_cm * self._radius_cm
        return any(
            k != i and k != j and distance2_to_segment(x, y, line) < radius2
            for members in bodies.values()
            for k, x, y in members
        )
