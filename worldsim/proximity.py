"""The optional proximity sensor: a few rays around a robot, each the distance to the nearest wall or robot body.

``[world] proximity_rays = N`` (0, the default: no sensor, ``TickInputs.proximity_cm`` is empty) casts N rays from
a robot's centre, evenly spaced in its own frame: ray k at bearing ``k * 2π / N`` (ray 0 straight ahead, counter-
clockwise, as a frame's bearing). A ray reads the distance from the robot's rim to the first wall side or other
robot body it meets (a circle of the robot radius; a dead robot's body too, it is still there; the stations are pads
and never), at most ``proximity_range_cm``, which it also reads when nothing is in reach. Walls and bodies are
looked up in the occlusion's grid of :data:`worldsim.walls.CELL_CM` cells, so a reading costs the walls and bodies
near each ray.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from base.geometry import Segment
from worldsim.walls import CELL_CM, cells_near_segment

Body = tuple[int, float, float, float]  # agent id, x_cm, y_cm, heading_rad


class Proximity:
    """Reads every robot's proximity rays from the walls and the bodies' positions."""

    __slots__ = ("_angles", "_radius_cm", "_range_cm", "_wall_cells", "_walls")

    def __init__(self, walls: Sequence[Segment], rays: int, range_cm: float, radius_cm: float) -> None:
        self._walls = tuple(walls)
        self._wall_cells: dict[tuple[int, int], list[int]] = {}
        for index, wall in enumerate(self._walls):
            for cell in cells_near_segment(wall, CELL_CM, 0.0):
                self._wall_cells.setdefault(cell, []).append(index)
        self._angles = tuple(math.tau * k / rays for k in range(rays))
        self._range_cm = range_cm
        self._radius_cm = radius_cm

    def read(self, bodies: Sequence[Body]) -> dict[int, tuple[float, ...]]:
        """Every body's readings (agent id -> one distance per ray, cm), each ray against the walls and the others."""
        floor, cell_cm = math.floor, CELL_CM
        grid: dict[tuple[int, int], list[tuple[int, float, float]]] = {}
        for agent_id, x, y, _ in bodies:
            grid.setdefault((floor(x / cell_cm), floor(y / cell_cm)), []).append((agent_id, x, y))
        return {agent_id: self._rays(agent_id, x, y, heading, grid) for agent_id, x, y, heading in bodies}

    def _rays(
        self, me: int, x: float, y: float, heading: float, grid: dict[tuple[int, int], list[tuple[int, float, float]]]
    ) -> tuple[float, ...]:
        radius, reach = self._radius_cm, self._range_cm
        length = radius + reach  # from the centre: the rim, then the range
        readings = []
        for angle in self._angles:
            dx, dy = math.cos(heading + angle), math.sin(heading + angle)
            ray = (x, y, x + dx * length, y + dy * length)
            hit = length
            seen: set[int] = set()
            for cell in cells_near_segment(ray, CELL_CM, 0.0):
                for index in self._wall_cells.get(cell, ()):
                    if index not in seen:
                        seen.add(index)
                        hit = min(hit, _to_segment(x, y, dx, dy, self._walls[index], length))
            for cell in cells_near_segment(ray, CELL_CM, radius):
                for other, ox, oy in grid.get(cell, ()):
                    if other != me:
                        hit = min(hit, _to_circle(x, y, dx, dy, ox, oy, radius, length))
            readings.append(min(reach, max(0.0, hit - radius)))
        return tuple(readings)


def _to_segment(x: float, y: float, dx: float, dy: float, wall: Segment, length: float) -> float:
    """How far along the unit ray from (x, y) it meets the segment ``wall`` (``length`` when not within it)."""
    ax, ay, bx, by = wall
    ex, ey = bx - ax, by - ay
    denom = dx * ey - dy * ex
    if denom == 0.0:  # parallel: a wall seen edge-on is no obstacle to a ray of no width
        return length
    wx, wy = ax - x, ay - y
    t = (wx * ey - wy * ex) / denom
    u = (wx * dy - wy * dx) / denom
    return t if 0.0 <= t <= length and 0.0 <= u <= 1.0 else length


def _to_circle(x: float, y: float, dx: float, dy: float, cx: float, cy: float, radius: float, length: float) -> float:
    """How far along the unit ray from (x, y) it meets the circle at (cx, cy) (``length`` when it misses)."""
    wx, wy = cx - x, cy - y
    along = wx * dx + wy * dy
    off2 = wx * wx + wy * wy - along * along
    r2 = radius * radius
    if off2 > r2:
        return length
    t = along - math.sqrt(r2 - off2)
    if t < 0.0:  # the ray starts inside the circle (bodies overlap): touching
        return 0.0 if along + math.sqrt(r2 - off2) >= 0.0 else length
    return min(t, length)
