"""Who is within radio range of whom, and the range and bearing of each link: the radio's geometry.

:class:`Poses` holds every live agent's pose at one step and answers, for a sender and a range, the receivers in
range (ascending id) with the sender's range and bearing in each *receiver's* frame (bearing = atan2 of the
sender's position in the receiver's body frame, wrapped to [-pi, pi); 0 = the receiver's forward axis,
counter-clockwise positive). The sender is never its own receiver. It owns the spatial grid and the links it
reuses from the step before; it knows no payloads, frames or faults (:mod:`worldsim.radio` does).

Theory of operation: the cos/sin of each heading are computed once, and at the first question of the step the
links of every sender at once, each pair of agents once for both directions (the distance is the same both ways);
later questions only look them up. Plain ``math`` is used rather than numpy: for ten agents a numpy all-pairs
matrix costs about the same (measured: 21 us against 26 us for all 90 ordered pairs, about 0.3 us a pair), and
the per-sender lists would still have to be built in Python.

The pairs in range are found by scanning every pair while there are few agents (under :data:`GRID_MIN_AGENTS`)
and through a uniform grid of square cells ``range_cm`` wide (0.1 % more) otherwise: an agent within range of
another lies in the same cell or one of the eight around it, so a swarm costs the pairs of nearby robots, not all
pairs. Both compute range and bearing with the same operations as a sender-by-sender scan and list the receivers
in ascending id, so they give the same links, bit for bit (``tests/worldsim/test_links.py`` checks both against
that scan on random layouts).

Most robots stand still most of the time, and the link between two agents depends on their two poses only. So
the world hands each step's :class:`Poses` the one before (``previous``): an agent whose pose is the same as then
keeps its cos/sin, two such agents keep the link they had (the same range and bearing), and only the pairs with an
agent that moved, came or went are computed again (``tests/worldsim/test_links.py`` checks that this gives the
links computed from scratch, step after step). An agent none of whose links changed keeps the very list of the step
before (the radio then reuses its frames, :mod:`worldsim.radio`); a list that changes is a new one. When the same
agents are live as the step before, the work follows the movers alone (:meth:`Poses._relink_movers`): the links
start as the step before's, and the grid is the step before's with the movers moved, so a spread swarm of 1,000 in
which a dozen move costs the dozen and their neighbours, not the thousand.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, Final

from worldsim.walls import Sight

Pose = tuple[float, float, float]  # x_cm, y_cm, heading_rad in the world frame
Link = tuple[int, float, float]  # receiver id, range_cm, bearing_rad of the sender in the receiver's frame
Geometry = tuple[float, float, float, float]  # x_cm, y_cm, cos(heading), sin(heading)
# a list[Link] read where its range and bearing are only handed on: compiled, a typed float is unboxed when read and
# boxed anew (a new float object) when handed to interpreted code, an Any is passed as the object it is
LinkPassed = list[tuple[int, Any, Any]]
LinksAsObjects = list[Any]  # a list[Link] read where the links are only passed on: compiled code leaves each a tuple
# (iterating a list[Link] in mypyc's code unboxes every tuple, and putting one in a list makes a new tuple of it)
Member = tuple[int, Geometry]  # an agent in a grid cell
Grid = dict[tuple[int, int], list[Member]]  # square cell -> its agents, ascending id
Reusable = tuple[dict[int, Pose], dict[int, Geometry], dict[float, dict[int, list[Link]]], dict[float, Grid]]

TWO_PI: Final = 2.0 * math.pi

GRID_MIN_AGENTS: Final = 40  # from this many live agents on, receivers are found through the grid (faster from ~30)
# cells a little wider than the range: rounding at a cell's border never hides a receiver
GRID_CELL_SLACK: Final = 1.001


class Poses:
    """Every live agent's pose at one step, with what the radio needs precomputed."""

    __slots__ = (
        "_before",
        "_geometry",
        "_grids",
        "_links",
        "_moved",
        "_poses",
        "_same_agents",
        "_sight",
        "_still",
        "_use_grid",
    )

    def __init__(
        self,
        poses: Mapping[int, Pose],
        *,
        grid: bool | None = None,
        previous: Poses | None = None,
        sight: Sight | None = None,
    ) -> None:
        """``grid``: find receivers through the grid (True), by scanning every pair (False), or by the number of
        agents (None, the default); all three give the same links. ``previous``: the poses of the step before,
        whose links those of the agents that have not moved since are taken from (the same links, found faster).
        ``sight``: the line of sight (occlusion by walls, and bodies); None: nothing blocks a link in range."""
        self._poses: dict[int, Pose] = dict(sorted(poses.items()))
        self._sight = sight
        # bodies that move may block a link between two that do not: links are then never reused
        reuse = previous is not None and not (sight is not None and sight.bodies)
        self._before: Reusable | None = previous._reusable() if reuse and previous is not None else None
        old_poses, old_geometry = (self._before[0], self._before[1]) if self._before is not None else ({}, {})
        cos, sin = math.cos, math.sin
        self._geometry: dict[int, Geometry] = {}
        self._still: set[int] = set()  # the agents at the pose they had in self._before
        self._moved: list[int] = []  # the others, ascending id
        # read as objects: compiled, a typed pose is unboxed to compare it and its floats boxed anew to store them
        poses_read: dict[int, Any] = self._poses
        old_read: dict[int, Any] = old_poses
        old_geometry_read: dict[int, Any] = old_geometry
        geometry: dict[int, Any] = self._geometry
        came = 0  # agents that were not there in self._before
        for agent_id, pose in poses_read.items():
            if old_read.get(agent_id) == pose:
                geometry[agent_id] = old_geometry_read[agent_id]
                self._still.add(agent_id)
            else:
                x, y, heading = pose
                geometry[agent_id] = (x, y, cos(heading), sin(heading))
                self._moved.append(agent_id)
                if agent_id not in old_read:
                    came += 1
        self._same_agents = came == 0 and len(old_poses) == len(self._poses)  # none came or went since self._before
        self._links: dict[float, dict[int, list[Link]]] = {}  # range_cm -> sender -> its links
        self._grids: dict[float, Grid] = {}  # range_cm -> the agents by cell (:meth:`_grid`)
        self._use_grid = len(self._geometry) >= GRID_MIN_AGENTS if grid is None else grid

    def __contains__(self, agent_id: object) -> bool:
        return agent_id in self._geometry

    def __len__(self) -> int:
        return len(self._geometry)

    @property
    def ids(self) -> tuple[int, ...]:
        """The live agents, ascending."""
        return tuple(self._geometry)

    @property
    def geometry(self) -> Mapping[int, Geometry]:
        """Each live agent's x, y, cos and sin of its heading (ascending id; read only): what the links are made of."""
        return self._geometry

    @property
    def sighted(self) -> bool:
        """Whether a line of sight (walls, bodies) may block a link in range."""
        return self._sight is not None

    def links(self, sender: int, range_cm: float) -> list[Link]:
        """The receivers within ``range_cm`` of ``sender`` (ascending id) with range and bearing. The first call
        for a range finds the links of every sender at once (each pair of agents once), later ones look them up."""
        every = self._links.get(range_cm)
        if every is None:
            every = self._link_all(range_cm)
            if self._sight is not None:
                every = self._occlude(every, self._sight)
            self._links[range_cm] = every
        return every[sender]

    def _occlude(self, links: dict[int, list[Link]], sight: Sight) -> dict[int, list[Link]]:
        """``links`` without those the line of sight blocks (each pair of agents is judged once)."""
        geometry = self._geometry
        bodies = sight.file_bodies((agent_id, g[0], g[1]) for agent_id, g in geometry.items())
        verdicts: dict[tuple[int, int], bool] = {}
        out: dict[int, list[Link]] = {}
        for sender, sender_links in links.items():
            kept = []
            for link in sender_links:
                receiver = link[0]
                low, high = (sender, receiver) if sender < receiver else (receiver, sender)
                blocked = verdicts.get((low, high))
                if blocked is None:
                    gl, gh = geometry[low], geometry[high]
                    blocked = verdicts[low, high] = sight.blocked(low, gl[0], gl[1], high, gh[0], gh[1], bodies)
                if not blocked:
                    kept.append(link)
            out[sender] = kept
        return out

    def _reusable(self) -> Reusable | None:
        """What the next step's poses may reuse: these poses, their links and grids, or, while no links have been
        asked for, what these could reuse themselves (poses rebuilt between two steps by a fault lose nothing)."""
        return (self._poses, self._geometry, self._links, self._grids) if self._links else self._before

    def _link_all(self, range_cm: float) -> dict[int, list[Link]]:
        before, self._before = self._before, None  # asked for once: the poses before are no longer needed
        old_links = None if before is None else before[2].get(range_cm)
        if before is not None and old_links is not None and self._still:
            if self._same_agents and self._use_grid:
                return self._relink_movers(range_cm, old_links, before)
            return self._relink(range_cm, old_links)
        links: dict[int, list[Link]] = {agent_id: [] for agent_id in self._geometry}
        range2 = range_cm * range_cm
        members = list(self._geometry.items())
        if not self._use_grid:  # pairs (i, j > i) in id order: every sender's receivers come out ascending
            for index, agent in enumerate(members):
                _link_pairs((agent,), members[index + 1 :], range2, links)
            return links
        grid = self._grid(range_cm)
        for (cx, cy), cell in grid.items():  # each pair of agents in one cell, or in two neighbouring cells, once
            for index, agent in enumerate(cell):
                _link_pairs((agent,), cell[index + 1 :], range2, links)
            for neighbour in ((cx + 1, cy - 1), (cx + 1, cy), (cx + 1, cy + 1), (cx, cy + 1)):
                other = grid.get(neighbour)
                if other is not None:
                    _link_pairs(cell, other, range2, links)
        for sender_links in links.values():
            sender_links.sort()  # ascending receiver id (ids are unique: the floats are never compared)
        return links

    def _relink(self, range_cm: float, old_links: dict[int, list[Link]]) -> dict[int, list[Link]]:
        """The links, from those of the step before: two agents that have not moved keep theirs; every pair with
        an agent that moved (or came) is computed, once."""
        still = self._still
        if len(still) == len(old_links) == len(self._geometry):  # nobody moved, came or went
            return old_links  # never changed once made: shared
        # a still agent loses the links to the agents that moved or went; links come in pairs (both directions, or
        # neither), so those are exactly the still agents an agent that moved or went had a link to
        losing = {link[0] for agent_id, old in old_links.items() if agent_id not in still for link in old}
        links: dict[int, list[Link]] = {}
        fresh: set[int] = set()  # agents whose list is made this step (the others keep the one of the step before)
        for agent_id in self._geometry:
            if agent_id not in still:
                links[agent_id] = []
                fresh.add(agent_id)
            elif agent_id in losing:
                kept: LinksAsObjects = old_links[agent_id]
                links[agent_id] = [link for link in kept if link[0] in still]
                fresh.add(agent_id)
            else:
                links[agent_id] = old_links[agent_id]
        return self._pair_movers(range_cm, links, fresh, self._grid(range_cm) if self._use_grid else None)

    def _relink_movers(
        self, range_cm: float, old_links: dict[int, list[Link]], before: Reusable
    ) -> dict[int, list[Link]]:
        """:meth:`_relink` when the same agents are live as in ``before`` and some moved: the same links, in time
        proportional to the movers and their neighbours rather than to the swarm (most robots stand still). Every
        list starts as the one of the step before (``old_links`` is in ascending id, as every links dict is); the
        movers' lists are made anew, those of the still agents that had a link to a mover are filtered, and the
        pairs of each mover are computed as :meth:`_relink` computes them, through the grid of the step before
        with the movers moved (:meth:`_moved_grid`)."""
        still, moved = self._still, self._moved
        links = dict(old_links)
        fresh = set(moved)
        for mover_id in moved:
            links[mover_id] = []
        for agent_id in {link[0] for mover_id in moved for link in old_links[mover_id]}:
            if agent_id in still:  # loses its link to a mover (links come in pairs: both directions, or neither)
                kept: LinksAsObjects = old_links[agent_id]
                links[agent_id] = [link for link in kept if link[0] in still]
                fresh.add(agent_id)
        return self._pair_movers(range_cm, links, fresh, self._moved_grid(range_cm, before))

    def _pair_movers(
        self, range_cm: float, links: dict[int, list[Link]], fresh: set[int], grid: Grid | None
    ) -> dict[int, list[Link]]:
        """The relinking's last part: every pair with a mover appended to ``links`` (through ``grid``, or over all
        agents without one), then the lists made this step (``fresh``) sorted; ``links``."""
        still, geometry = self._still, self._geometry
        members = list(geometry.items()) if grid is None else []
        range2 = range_cm * range_cm
        for mover_id in self._moved:  # ascending id
            mover = (mover_id, geometry[mover_id])
            near = members if grid is None else _around(grid, mover[1], range_cm)
            # each pair once: with an agent that has not moved, or with a later mover (never with itself)
            _link_pairs((mover,), [m for m in near if m[0] in still or m[0] > mover_id], range2, links, fresh)
        for agent_id in fresh:  # a list of the step before is sorted already
            links[agent_id].sort()  # ascending receiver id (ids are unique: the floats are never compared)
        return links

    def _moved_grid(self, range_cm: float, before: Reusable) -> Grid:
        """:meth:`_grid`, from the grid of ``before`` (the same agents) with the movers taken out of their old cell
        and put in their new one: the same cells with the same members in the same order. The grid of ``before``
        is left as it was (a cell that changes is copied)."""
        old_grid = before[3].get(range_cm)
        if old_grid is None:
            return self._grid(range_cm)
        old_geometry, geometry = before[1], self._geometry
        cell_cm = range_cm * GRID_CELL_SLACK
        floor = math.floor
        grid = dict(old_grid)
        copied: set[tuple[int, int]] = set()
        for mover_id in self._moved:
            was = old_geometry[mover_id]
            key = (floor(was[0] / cell_cm), floor(was[1] / cell_cm))
            grid[key] = [member for member in grid[key] if member[0] != mover_id]
            copied.add(key)
            if not grid[key]:
                del grid[key]
        for mover_id in self._moved:
            now = geometry[mover_id]
            key = (floor(now[0] / cell_cm), floor(now[1] / cell_cm))
            cell = grid.get(key)
            if cell is None:
                grid[key] = [(mover_id, now)]
                copied.add(key)
                continue
            if key not in copied:
                cell = grid[key] = cell.copy()
                copied.add(key)
            cell.append((mover_id, now))
            cell.sort(key=_member_id)  # ascending id, as _grid makes it
        self._grids[range_cm] = grid
        return grid

    def _grid(self, range_cm: float) -> Grid:
        """The agents by square cell a little wider than ``range_cm``, each cell's in ascending id (kept for the next
        step's poses, :meth:`_moved_grid`)."""
        cell_cm = range_cm * GRID_CELL_SLACK
        grid: Grid = {}
        for member in self._geometry.items():
            grid.setdefault((math.floor(member[1][0] / cell_cm), math.floor(member[1][1] / cell_cm)), []).append(member)
        self._grids[range_cm] = grid
        return grid


def _member_id(member: Member) -> int:
    return member[0]


def _around(grid: Grid, geometry: Geometry, range_cm: float) -> list[Member]:
    """The agents of :meth:`Poses._grid` in the 3 x 3 cells around the one ``geometry`` is in: every agent within
    ``range_cm`` of it, and others."""
    cell_cm, empty = range_cm * GRID_CELL_SLACK, ()
    cx, cy = math.floor(geometry[0] / cell_cm), math.floor(geometry[1] / cell_cm)
    return [member for x in (cx - 1, cx, cx + 1) for y in (cy - 1, cy, cy + 1) for member in grid.get((x, y), empty)]


def _link_pairs(
    first: Sequence[Member],
    second: Sequence[Member],
    range2: float,
    links: dict[int, list[Link]],
    fresh: set[int] | None = None,
) -> None:
    """Append to ``links`` both directions of every pair (one agent of ``first``, one of ``second``) in range. With
    ``fresh`` (the agents whose list was made this step), the list of an agent of ``second`` not in it (a list of the
    step before) is copied before it gains a link, and the agent joins ``fresh``.

    Range and bearing are those a sender-by-sender scan computes: the sender's position minus the receiver's,
    turned into the receiver's frame; the distance is computed once, as the square of a difference does not
    depend on its sign (IEEE subtraction is antisymmetric, but for the sign of a zero)."""
    atan2, sqrt, pi = math.atan2, math.sqrt, math.pi
    for i, (xi, yi, ci, si) in first:
        links_i = links[i]
        for j, (xj, yj, cj, sj) in second:
            dx, dy = xi - xj, yi - yj  # i sends, j receives
            dist2 = dx * dx + dy * dy
            if dist2 > range2:
                continue
            dist = sqrt(dist2)
            bearing = atan2(cj * dy - sj * dx, cj * dx + sj * dy)
            if bearing >= pi:  # atan2 returns +pi straight behind; the interval is [-pi, pi)
                bearing -= TWO_PI
            links_i.append((j, dist, bearing))
            dx, dy = xj - xi, yj - yi  # j sends, i receives (not -dx: a zero difference must stay +0.0)
            bearing = atan2(ci * dy - si * dx, ci * dx + si * dy)
            if bearing >= pi:
                bearing -= TWO_PI
            if fresh is not None and j not in fresh:
                fresh.add(j)
                links[j] = links[j].copy()
            links[j].append((i, dist, bearing))
