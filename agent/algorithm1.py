"""Algorithm 1 of the paper: the tree model of a point cloud G.

:func:`build_tree` takes the points of G, the first being the charging station v0, and returns a
:class:`agent.tree.Tree`; a bad cloud raises :class:`agent.tree.TreeError`. Points are taken in order of distance to v0,
and each hangs on the nearest labelled point it can see: no point of G lies on the segment between them. The station
only ever takes label 1 as a successor (Section II-B), so later labels see label 1, which sits on it, instead. Reading
pattern files is :mod:`deploy.config.pattern_files`'s business.

Two tolerances make the result reproducible:

- a point lies on a segment if it is within :data:`POINT_TOLERANCE_CM` of the segment's line and its projection falls
  inside the segment, more than :data:`POINT_TOLERANCE_CM` from either end. Two points closer than
  :data:`POINT_TOLERANCE_CM` are duplicates (:func:`find_duplicate`);
- when several visible predecessors are equally near (within :data:`TIE_TOLERANCE_CM`), the lowest label wins.

:func:`build_forest` grows the forest of several stations at once: the copies of every station come first, then the
other points in order of distance to their nearest station. Each still hangs on the nearest labelled point it can
see, of any tree, and so joins that point's tree (:class:`agent.forest.Forest`).

Walls block sight too: given the scenario's walls as segments (``walls``, in cm in the world frame, station 0 at the
origin), a point never hangs on a labelled point behind one, so a robot never navigates by a predecessor whose frames
the walls stop. A segment blocks as the radio's occlusion does (:func:`worldsim.walls.crosses`: closed segments, a
line that grazes a wall's end is blocked). Without walls the tree is the paper's, bit for bit. A point that sees no
labelled point past the walls is a :class:`agent.tree.TreeError`; :func:`hidden_edge` finds an edge of a given tree
(a tree table) that crosses a wall.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

from agent.forest import Forest
from agent.tree import Point, Tree, TreeError, Vertex
from base.geometry import Segment, crosses

POINT_TOLERANCE_CM = 1e-6
"""Closer than this to a segment's line counts as on it; closer than this to another point is a duplicate."""

TIE_TOLERANCE_CM = 1e-9
"""Candidate predecessors whose distances differ by no more than this are tied; the lowest label wins."""


def build_tree(points: Sequence[Point], walls: Sequence[Segment] = ()) -> Tree:
    """Algorithm 1: the tree model of a point cloud whose first point is the charging station v0, around ``walls``
    (in the world frame: v0 at the origin)."""
    if not points:
        raise TreeError("a point cloud needs at least one point: the charging station v0")
    return build_forest(points, (0,), walls).tree(0)


def build_forest(points: Sequence[Point], stations: Sequence[int], walls: Sequence[Segment] = ()) -> Forest:
    """Algorithm 1 grown from every station at once: ``points`` is the cloud G, ``stations`` the indices of its
    charging stations, in the order that numbers them (station k gets label k); ``walls`` block sight (in the world
    frame: station 0 at the origin)."""
    cloud = [(float(x), float(y)) for x, y in points]
    if not stations:
        raise TreeError("a forest needs at least one charging station")
    for station in stations:
        if not 0 <= station < len(cloud):
            raise TreeError(f"station index {station} is not a point of the cloud (points 0..{len(cloud) - 1})")
    if len(set(stations)) != len(stations):
        raise TreeError(f"station indices {list(stations)} name a point twice")
    for index, (x, y) in enumerate(cloud):
        if not (math.isfinite(x) and math.isfinite(y)):
            raise TreeError(f"point {index} ({x}, {y}) is not finite")
    duplicate = find_duplicate(cloud)
    if duplicate is not None:
        first, second = duplicate
        raise TreeError(f"points {first} and {second} coincide at ({cloud[second][0]:g}, {cloud[second][1]:g})")
    roots = [cloud[station] for station in stations]
    x0, y0 = roots[0]
    # the walls moved into the cloud's own frame, so the points are compared as given (no rounding of theirs)
    blocking = [(ax + x0, ay + y0, bx + x0, by + y0) for ax, ay, bx, by in walls]
    n_stations = len(roots)
    taken = set(stations)
    # Line 3: the copies of the stations (distance 0) come first, then the points by distance to their nearest
    # station; the sort is stable, so ties keep the input order.
    unlabelled = sorted(
        (point for index, point in enumerate(cloud) if index not in taken),
        key=lambda point: min(math.dist(point, root) for root in roots),
    )
    labelled = [*roots, *roots]
    vertices = [Vertex(k, -1, -1.0, -1.0) for k in range(n_stations)]
    vertices += [_record(n_stations + k, k, root, root) for k, root in enumerate(roots)]
    for candidate in unlabelled:
        label = len(labelled)
        pred = _nearest_visible(candidate, labelled, cloud, n_stations, blocking)
        if pred is None:  # without walls impossible by Theorem 2: then a numerical surprise is an error, not a bad tree
            x, y = candidate[0] - x0, candidate[1] - y0
            why = ": a wall stands between it and every one (move the point or the wall)" if blocking else ""
            raise TreeError(f"point ({x:g}, {y:g}) sees no labelled point{why}")
        vertices.append(_record(label, pred, labelled[pred], candidate))
        labelled.append(candidate)
    return Forest([(x - x0, y - y0) for x, y in roots], vertices)


def find_duplicate(cloud: Sequence[Point]) -> tuple[int, int] | None:
    """Indices (i, j), i < j, of the first pair of points closer than POINT_TOLERANCE_CM, or None."""
    for second in range(len(cloud)):
        for first in range(second):
            if math.dist(cloud[first], cloud[second]) <= POINT_TOLERANCE_CM:
                return first, second
    return None


def hidden_edge(forest: Forest, walls: Sequence[Segment]) -> tuple[int, int] | None:
    """The first (label, predecessor) of ``forest`` whose positions a wall stands between (``walls`` in the world
    frame: station 0 at the origin), or None. A tree table is taken as given; this is how it is checked."""
    for vertex in forest.vertices:
        if vertex.pred < forest.n_stations:  # a station and its charging spot are one place
            continue
        (ax, ay), (bx, by) = forest.position_cm(vertex.label), forest.position_cm(vertex.pred)
        if any(crosses((ax, ay, bx, by), wall) for wall in walls):
            return vertex.label, vertex.pred
    return None


def _nearest_visible(
    candidate: Point, labelled: Sequence[Point], cloud: Sequence[Point], first: int, walls: Sequence[Segment]
) -> int | None:
    """Lines 7-8: the label of the nearest labelled point that sees ``candidate``; ties go to the lowest. Labels
    below ``first`` are the stations, which take no successor but their charging spot (Section II-B)."""
    best: int | None = None
    best_dist_cm = math.inf
    for label in range(first, len(labelled)):
        dist_cm = math.dist(labelled[label], candidate)
        if (
            dist_cm < best_dist_cm - TIE_TOLERANCE_CM
            and _visible(labelled[label], candidate, cloud)
            and not _behind_wall(labelled[label], candidate, walls)
        ):
            best, best_dist_cm = label, dist_cm
    return best


def _behind_wall(a: Point, b: Point, walls: Sequence[Segment]) -> bool:
    line = (a[0], a[1], b[0], b[1])
    return any(crosses(line, wall) for wall in walls)


def _visible(a: Point, b: Point, cloud: Iterable[Point]) -> bool:
    """No point of the cloud lies on the segment ab (its ends excluded)."""
    return not any(_on_segment(point, a, b) for point in cloud)


def _on_segment(point: Point, a: Point, b: Point) -> bool:
    length_cm = math.dist(a, b)
    if length_cm <= POINT_TOLERANCE_CM:
        return False
    ux, uy = (b[0] - a[0]) / length_cm, (b[1] - a[1]) / length_cm
    px, py = point[0] - a[0], point[1] - a[1]
    along_cm = px * ux + py * uy
    across_cm = abs(px * uy - py * ux)
    return across_cm <= POINT_TOLERANCE_CM and POINT_TOLERANCE_CM < along_cm < length_cm - POINT_TOLERANCE_CM


def _record(label: int, pred: int, pred_point: Point, point: Point) -> Vertex:
    """Lines 13-20: the table row of ``point`` seen from its predecessor."""
    dx, dy = point[0] - pred_point[0], point[1] - pred_point[1]
    bearing_deg = math.degrees(math.atan2(dy, dx)) % 360.0
    if bearing_deg >= 360.0:  # a tiny negative angle rounds up to 360
        bearing_deg = 0.0
    return Vertex(label, pred, math.hypot(dx, dy), bearing_deg)
