"""Rigid-body physics of the robots: differential drive, collisions, and the seeded starting layouts.

Every robot is a pymunk circle (foot-bot-like: radius 8.5 cm) on a frictionless floor, with no gravity and no damping.
The charging station has no shape: it is a pad that robots drive onto. :class:`Physics` owns the bodies.

Theory of operation.

Driving: each step the wheel commands are clamped to the maximum wheel speed. They become a forward speed v = (left +
right) / 2 and a turn rate w = (right - left) / wheel base. The body velocity points along the chord of the arc the
robot would drive in one step (heading + w dt / 2, length scaled by sinc(w dt / 2)). So a free robot ends the step
exactly where the unicycle model puts it.

Collisions: pymunk integrates positions before it finds contacts and solves velocities. A velocity set before every step
would overwrite the contact response, and robots would drive through each other. Each step is therefore a predictor and
a corrector. pymunk moves every body by its command (predictor), finds the contacts at those positions and solves the
velocities. A body in a contact is then put where its solved velocity takes it from its starting point (corrector). The
corrector works with the geometry of the predicted positions, so after a glancing contact, or in a crowd, two robots may
still overlap a little. So whenever a step had a contact, every overlapping pair is pushed apart along the line between
them (a few passes; a dead robot does not move). Robots then overlap by at most about a millimetre (measured in crowds
of nine driving into each other). A robot driving into another stops up to (closing speed x step) short of touching, as
pymunk's penetration bias pushes the predicted overlap apart. It pushes the other when it keeps driving; more
``physics_substeps`` shrink that gap. Contacts are frictionless, so they never spin a robot.

Walls (the world's ``walls``, :mod:`worldsim.walls`) are static pymunk segments of no thickness, a box its four sides;
robots collide with them as with a robot that never moves, and no start layout puts a robot inside a box or within
its radius + clearance of a wall. The separation pass knows no walls (it only pushes robots apart).

Dead bodies: by default (the world's ``dead_body``) a dead robot is a passive mass. Its wheels stop, so it never moves
by itself, but a robot driving into it pushes it; one that dies on the charger's pad can be pushed off it. With
``dead_body = "static"`` it becomes a static body (:meth:`Physics.stop`) that no push moves. A robot brought back (a
killed one restarted) becomes a moving body again (:meth:`Physics.start`).

Start layouts (the world's ``start``) are seeded, with uniformly random headings and robots at least 2 radii + clearance
apart. ``"cluster"`` places robots uniformly at random in the ring spawn_min_cm..spawn_max_cm around the station; the
ring widens if the robots do not fit. ``"spread"`` places them uniformly at random over a square centred on the station,
sized for ``spread_density_per_m2`` robots per square metre, none closer than spawn_min_cm to the station. A large swarm
is then not all within one radio range.

Cost: most robots stand still most of the time (a Joined robot in place, a dead one), and a pymunk property costs about
a microsecond. So a body's velocity is set only when its command changed or a contact changed it since. Its pose is read
back only when it may have moved in the step: after a non-zero command or turn, a separation push, or a contact in this
pymunk step or the one before. (pymunk applies a contact's penetration bias in the next step.) A body with no velocity,
no turn and no contact ends a pymunk step exactly where it started, so the pose it keeps is the one pymunk has. The
spacing check of a start layout and the separation pass look only at robots in nearby cells of a uniform grid
(:class:`_Cells`, cells a little wider than the distance that matters). A robot farther away can neither be too close
nor overlap, so the grid changes no result, only the cost. The separation pass visits the overlapping pairs in the same
order as a scan of all pairs would.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Sequence

import pymunk

from worldsim.params import WorldParams
from worldsim.walls import distance2_to_segment, wall_segments

ROBOT_MASS = 1.0  # every robot weighs the same, so a push shares the motion equally
SEPARATION_PASSES = 4  # sweeps over all pairs to push apart robots still overlapping after a contact
SPAWN_TRIES_PER_RING = 2000
SPAWN_RING_GROWTH_CM = 20.0  # the cluster's ring (or the spread's square) widens by this after as many tries
AT_REST = (0.0, 0.0)  # a body velocity (cm/s)
CELL_SLACK = 1.001  # grid cells a little wider than the distance that matters: rounding never hides a neighbour


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


class _Cells:
    """A uniform grid of square cells a little wider than ``reach_cm``: every point within ``reach_cm`` of a
    point lies in its cell or one of the eight around it."""

    __slots__ = ("_cell_cm", "_members")

    def __init__(self, reach_cm: float) -> None:
        self._cell_cm = reach_cm * CELL_SLACK
        self._members: dict[tuple[int, int], list[int]] = {}

    def cell(self, x: float, y: float) -> tuple[int, int]:
        return math.floor(x / self._cell_cm), math.floor(y / self._cell_cm)

    def add(self, index: int, cell: tuple[int, int]) -> None:
        self._members.setdefault(cell, []).append(index)

    def remove(self, index: int, cell: tuple[int, int]) -> None:
        self._members[cell].remove(index)

    def near(self, cell: tuple[int, int]) -> list[int]:
        """The members of the 3 x 3 cells around ``cell``, in no particular order."""
        cx, cy = cell
        members, empty = self._members, ()
        return [
            index for x in (cx - 1, cx, cx + 1) for y in (cy - 1, cy, cy + 1) for index in members.get((x, y), empty)
        ]


def spawn(params: WorldParams, count: int, rng: random.Random) -> list[tuple[float, float, float]]:
    """The start poses of the world's ``start`` layout."""
    return spawn_spread(params, count, rng) if params.start == "spread" else spawn_cluster(params, count, rng)


def spawn_cluster(params: WorldParams, count: int, rng: random.Random) -> list[tuple[float, float, float]]:
    """``count`` non-overlapping poses (x_cm, y_cm, heading_rad) in the ring around the station."""
    inner_cm = params.spawn_min_cm

    def draw(outer_cm: float) -> tuple[float, float] | None:
        # uniform over the ring's area: r = sqrt(U(inner^2, outer^2))
        radius_cm = math.sqrt(rng.uniform(inner_cm * inner_cm, outer_cm * outer_cm))
        angle = rng.uniform(-math.pi, math.pi)
        return radius_cm * math.cos(angle), radius_cm * math.sin(angle)

    return _fill(params, count, rng, params.spawn_max_cm, draw)


def spawn_spread(params: WorldParams, count: int, rng: random.Random) -> list[tuple[float, float, float]]:
    """``count`` non-overlapping poses uniformly at random over a square around the station holding
    ``spread_density_per_m2`` robots a square metre (the square widens if they do not fit), none within
    spawn_min_cm of the station."""
    keep_out2 = params.spawn_min_cm**2

    def draw(half_cm: float) -> tuple[float, float] | None:
        x, y = rng.uniform(-half_cm, half_cm), rng.uniform(-half_cm, half_cm)
        return (x, y) if x * x + y * y >= keep_out2 else None

    return _fill(params, count, rng, 0.5 * math.sqrt(count / params.spread_density_per_m2) * 100.0, draw)


def spawn_forest(
    params: WorldParams, stations: Sequence[tuple[float, float]], homes: Sequence[int], rng: random.Random
) -> list[tuple[float, float, float]]:
    """The start poses of a world of several stations, robot ``i`` starting near station ``homes[i]``.

    ``"cluster"``: station by station, in order, its robots in the ring spawn_min_cm..spawn_max_cm around it;
    ``"spread"``: all robots over one square around the stations' centroid, at ``spread_density_per_m2``. Either
    way no robot starts within spawn_min_cm of any station, nor too close to another robot."""
    keep_out2 = params.spawn_min_cm**2

    def clear(x: float, y: float) -> bool:
        return all((x - sx) ** 2 + (y - sy) ** 2 >= keep_out2 for sx, sy in stations)

    placed = _Placed(params)
    if params.start == "spread":
        cx = sum(x for x, _ in stations) / len(stations)
        cy = sum(y for _, y in stations) / len(stations)

        def draw_square(half_cm: float) -> tuple[float, float] | None:
            x, y = cx + rng.uniform(-half_cm, half_cm), cy + rng.uniform(-half_cm, half_cm)
            return (x, y) if clear(x, y) else None

        half_cm = 0.5 * math.sqrt(len(homes) / params.spread_density_per_m2) * 100.0
        return _fill(params, len(homes), rng, half_cm, draw_square, placed)
    inner_cm = params.spawn_min_cm
    by_station: dict[int, list[tuple[float, float, float]]] = {}
    for k, (sx, sy) in enumerate(stations):
        count = sum(1 for home in homes if home == k)
        if not count:
            continue

        def draw_ring(outer_cm: float, sx: float = sx, sy: float = sy) -> tuple[float, float] | None:
            radius_cm = math.sqrt(rng.uniform(inner_cm * inner_cm, outer_cm * outer_cm))
            angle = rng.uniform(-math.pi, math.pi)
            x, y = sx + radius_cm * math.cos(angle), sy + radius_cm * math.sin(angle)
            return (x, y) if clear(x, y) else None

        before = len(placed.poses)
        _fill(params, before + count, rng, params.spawn_max_cm, draw_ring, placed)
        by_station[k] = placed.poses[before:]
    taken = {k: iter(poses) for k, poses in by_station.items()}
    return [next(taken[home]) for home in homes]


def deal(weights: Sequence[int], count: int) -> list[int]:
    """``count`` robots dealt to stations in proportion to ``weights`` (each tree's positions), largest remainder
    first (ties: the lower station); robot i's station, in robot order: station 0's robots first."""
    total = sum(weights)
    if total <= 0:
        raise ValueError("deal: the weights must add up to more than 0")
    shares = [count * weight / total for weight in weights]
    counts = [math.floor(share) for share in shares]
    order = sorted(range(len(weights)), key=lambda k: (-(shares[k] - counts[k]), k))
    for k in order[: count - sum(counts)]:
        counts[k] += 1
    return [k for k, n in enumerate(counts) for _ in range(n)]


def _fill(
    params: WorldParams,
    count: int,
    rng: random.Random,
    extent_cm: float,
    draw: Callable[[float], tuple[float, float] | None],
    placed: _Placed | None = None,
) -> list[tuple[float, float, float]]:
    """Poses from points ``draw(extent_cm)`` proposes (None: no point this try) until ``placed`` (default: a fresh
    layout) holds ``count``; the extent grows by SPAWN_RING_GROWTH_CM after every SPAWN_TRIES_PER_RING tries, so
    that a crowded layout still fills."""
    placed = _Placed(params) if placed is None else placed
    tries = 0
    while len(placed.poses) < count:
        if tries == SPAWN_TRIES_PER_RING:
            extent_cm += SPAWN_RING_GROWTH_CM
            tries = 0
        tries += 1
        point = draw(extent_cm)
        if point is not None:
            placed.offer(point[0], point[1], rng)
    return placed.poses


class _Placed:
    """The start poses placed so far, and the spacing check of the next one."""

    def __init__(self, params: WorldParams) -> None:
        self.min_gap_cm = 2.0 * params.robot_radius_cm + params.spawn_clearance_cm
        self.poses: list[tuple[float, float, float]] = []
        self._cells = _Cells(self.min_gap_cm)
        self._walls = params.walls
        self._wall_segments = wall_segments(params.walls)
        self._wall_gap2 = (params.robot_radius_cm + params.spawn_clearance_cm) ** 2

    def offer(self, x: float, y: float, rng: random.Random) -> None:
        """Place a robot at (x, y) with a random heading if it keeps its distance from every one placed (and from
        every wall, outside every box)."""
        if self._walls and (
            any(wall.inside(x, y) for wall in self._walls)
            or any(distance2_to_segment(x, y, segment) < self._wall_gap2 for segment in self._wall_segments)
        ):
            return
        cell, poses, gap = self._cells.cell(x, y), self.poses, self.min_gap_cm
        if all(math.hypot(x - poses[i][0], y - poses[i][1]) >= gap for i in self._cells.near(cell)):
            self._cells.add(len(poses), cell)
            poses.append((x, y, rng.uniform(-math.pi, math.pi)))


class Physics:
    """The pymunk space of one run; robots are addressed by index 0..count-1."""

    def __init__(self, params: WorldParams, starts: Sequence[tuple[float, float, float]]) -> None:
        self._dt_s = params.step_s / params.physics_substeps
        self._substeps = params.physics_substeps
        self._max_cm_s = params.max_wheel_speed_cm_s
        self._wheel_base_cm = params.wheel_base_cm
        self._min_gap_cm = 2.0 * params.robot_radius_cm
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self.space.damping = 1.0
        self.space.on_collision(post_solve=self._touched)
        moment = pymunk.moment_for_circle(ROBOT_MASS, 0.0, params.robot_radius_cm)
        self._mass, self._moment = ROBOT_MASS, moment
        for x0, y0, x1, y1 in wall_segments(params.walls):  # static sides: robots collide with them
            side = pymunk.Segment(self.space.static_body, (x0, y0), (x1, y1), 0.0)
            side.friction = 0.0
            side.elasticity = 0.0
            self.space.add(side)
        self._bodies: list[pymunk.Body] = []
        for x, y, heading in starts:
            body = pymunk.Body(ROBOT_MASS, moment)
            body.position = (x, y)
            body.angle = heading
            shape = pymunk.Circle(body, params.robot_radius_cm)
            shape.friction = 0.0
            shape.elasticity = 0.0
            self.space.add(body, shape)
            self._bodies.append(body)
        self._index = {body: index for index, body in enumerate(self._bodies)}
        self._contacts: set[int] = set()  # robots in a contact during the current pymunk step
        self._disturbed: set[int] = set()  # robots a contact or a separation push moved during the current tick
        self._moving = [True] * len(self._bodies)
        self._turn = [0.0] * len(self._bodies)
        self._commands: list[tuple[float, float]] = [(0.0, 0.0)] * len(self._bodies)  # the velocity last set
        self._commanded = [False] * len(self._bodies)  # the body's velocity is still its command (no contact since)
        self.x_cm = [x for x, _, _ in starts]
        self.y_cm = [y for _, y, _ in starts]
        self._angle = [heading for _, _, heading in starts]  # unwrapped, as pymunk integrates it
        self.heading_rad = [wrap_pi(heading) for _, _, heading in starts]

    def clamp(self, wheel_cm_s: float) -> float:
        limit = self._max_cm_s
        return limit if wheel_cm_s > limit else -limit if wheel_cm_s < -limit else wheel_cm_s

    def step(self, wheels: Sequence[tuple[float, float]]) -> None:
        """Drive every moving robot with its (left, right) wheel speeds, already clamped, for one tick."""
        disturbed = self._disturbed
        disturbed.clear()
        for _ in range(self._substeps):
            self._substep(wheels)
        commands, turns, moving = self._commands, self._turn, self._moving
        for index, body in enumerate(self._bodies):
            if moving[index] and (commands[index] != AT_REST or turns[index] or index in disturbed):
                self.x_cm[index], self.y_cm[index] = body.position
                angle = body.angle
                self._angle[index] = angle
                self.heading_rad[index] = wrap_pi(angle)

    def _substep(self, wheels: Sequence[tuple[float, float]]) -> None:
        dt, wheel_base_cm = self._dt_s, self._wheel_base_cm
        cos, sin = math.cos, math.sin
        commands, commanded, turns = self._commands, self._commanded, self._turn
        angles, moving = self._angle, self._moving
        for index, body in enumerate(self._bodies):
            if not moving[index]:
                continue
            left, right = wheels[index]
            if left == right == 0.0 and commanded[index] and commands[index] == AT_REST and not turns[index]:
                continue  # at rest and staying so: nothing to set
            speed = 0.5 * (left + right)
            turn = (right - left) / wheel_base_cm
            half = 0.5 * turn * dt
            direction = angles[index] + half
            if half:
                speed *= sin(half) / half
            velocity = (speed * cos(direction), speed * sin(direction))
            if velocity != commands[index] or not commanded[index]:
                body.velocity = velocity
                commands[index] = velocity
                commanded[index] = True
            if turn != turns[index]:
                body.angular_velocity = turn
                turns[index] = turn
        self._disturbed.update(self._contacts)  # pymunk moves them once more by the last step's penetration bias
        self._contacts.clear()
        self.space.step(dt)
        self._disturbed.update(self._contacts)
        for index in self._contacts:  # a contact changed the velocity: integrate the solved one instead
            commanded[index] = False
            if not moving[index]:
                continue
            body = self._bodies[index]
            command = commands[index]
            vx, vy = body.velocity
            x, y = body.position
            body.position = (x + (vx - command[0]) * dt, y + (vy - command[1]) * dt)
        if self._contacts:
            self._separate()
        if self._substeps > 1:
            for index, body in enumerate(self._bodies):
                if moving[index]:
                    angles[index] = body.angle

    def _separate(self) -> None:
        """Push apart any two robots that still overlap after the corrector (a static one does not move).

        Each pass visits the pairs (i, j), i < j, in order, as a scan of all pairs would, but only those in nearby
        cells of the grid (the others cannot overlap); a push moves both robots, so robot i's candidates are looked
        up again after one."""
        bodies, moving = self._bodies, self._moving
        positions: list[tuple[float, float]] = [(body.position.x, body.position.y) for body in bodies]
        moved = False
        min_cm = self._min_gap_cm
        cells = _Cells(min_cm)
        where = [cells.cell(x, y) for x, y in positions]
        for index, cell in enumerate(where):
            cells.add(index, cell)
        for _ in range(SEPARATION_PASSES):
            overlapping = False
            for i in range(len(bodies)):
                xi, yi = positions[i]
                done = i  # the pairs (i, j <= done) are visited
                while True:
                    pushed = False
                    for j in sorted(j for j in cells.near(where[i]) if j > done):
                        done = j
                        xj, yj = positions[j]
                        dx, dy = xj - xi, yj - yi
                        dist2 = dx * dx + dy * dy
                        if dist2 >= min_cm * min_cm or not (moving[i] or moving[j]):
                            continue
                        dist = math.sqrt(dist2)
                        if dist == 0.0:
                            dx, dy, dist = 1.0, 0.0, 1.0
                        push = (min_cm - dist) / dist
                        share_i = 0.0 if not moving[i] else (0.5 if moving[j] else 1.0)
                        share_j = 0.0 if not moving[j] else 1.0 - share_i
                        xi, yi = xi - dx * push * share_i, yi - dy * push * share_i
                        positions[i] = (xi, yi)
                        positions[j] = (xj + dx * push * share_j, yj + dy * push * share_j)
                        for k in (i, j):
                            cell = cells.cell(*positions[k])
                            if cell != where[k]:
                                cells.remove(k, where[k])
                                cells.add(k, cell)
                                where[k] = cell
                        overlapping = moved = pushed = True
                        break  # robot i moved: look up its candidates again
                    if not pushed:
                        break
            if not overlapping:
                break
        if moved:
            for index, (body, position, is_moving) in enumerate(zip(bodies, positions, moving, strict=True)):
                if is_moving and (body.position.x, body.position.y) != position:
                    body.position = position
                    self._disturbed.add(index)

    def _touched(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        for body in arbiter.bodies:
            index = self._index.get(body)
            if index is not None:
                self._contacts.add(index)

    def place(self, index: int, x_cm: float, y_cm: float, heading_rad: float) -> None:
        """Put robot ``index`` at a pose, at rest (test set-ups and hand-made scenes)."""
        body = self._bodies[index]
        body.position = (x_cm, y_cm)
        body.angle = heading_rad
        body.velocity = (0.0, 0.0)
        self._commanded[index] = False
        self.space.reindex_shapes_for_body(body)
        self.x_cm[index], self.y_cm[index] = x_cm, y_cm
        self._angle[index] = heading_rad
        self.heading_rad[index] = wrap_pi(heading_rad)

    def stop(self, index: int) -> None:
        """Freeze robot ``index`` for good: it becomes a static obstacle."""
        if not self._moving[index]:
            return
        body = self._bodies[index]
        body.velocity = (0.0, 0.0)
        body.angular_velocity = 0.0
        body.body_type = pymunk.Body.STATIC
        self.space.reindex_shapes_for_body(body)
        self._moving[index] = False
        self._commanded[index] = False

    def start(self, index: int) -> None:
        """Undo :meth:`stop`: robot ``index`` moves again, at rest where it stood (a robot brought back to life)."""
        if self._moving[index]:
            return
        body = self._bodies[index]
        body.body_type = pymunk.Body.DYNAMIC  # a static body has infinite mass; the switch leaves it none at all
        body.mass, body.moment = self._mass, self._moment
        body.velocity = (0.0, 0.0)
        body.angular_velocity = 0.0
        self.space.reindex_shapes_for_body(body)
        self._moving[index] = True
        self._commanded[index] = False
