"""What a run achieved, measured from the outside: neither the firmware nor the world sees any of it.

Part of the experiment layer (ARGoS's loop functions). After every world step the
:class:`deploy.experiment.experiment.Experiment` hands :meth:`Metrics.record` every robot's pose, liveness, reported
telemetry and gauge SoC. Per step it keeps three pattern measures, one for each way the paper counts, named so that they
cannot be mixed up:

- ``robots_at_position`` (the paper's Fig. 6, "robots at their exact position"): the share of the robots that hold a
  pattern label, report Joined with it, and stand within ``in_place_tolerance_cm`` (10 cm) of that label's true
  position. That position is the station's plus ``tree.position_cm(label)``, in the world frame, whose x axis is the
  tree's shared reference direction. Each label counts once, and the share is of all robots: with more robots than
  labels it is at most labels / robots.
- ``labels_covered`` (the paper's Fig. 7 text, "robots keeping the network alive ... not in the pattern or at a nearby
  position"): the share of pattern labels with some live robot, in any state, within ``network_tolerance_cm`` (30 cm) of
  the position. A GoDown robot that has stepped aside for its successor still covers its spot: it still acts as a base
  station.
- ``all_labels_occupied`` (the paper's Fig. 7 caption, "unavailable if any of the positions ... are not occupied"): 1
  when every pattern label has a live robot within ``in_place_tolerance_cm`` of its position, else 0. A GoDown robot
  beside its spot does not occupy it.

It also keeps the share of robots in Joined (``joined``), the completed *exchanges* (a robot's telemetry going from GoUp
to Joined), the SoC of every robot (the paper's Fig. 5), its minimum, and how many robots ran empty (``depleted``). A
robot killed or emptied by an injected fault is not counted depleted. ``formed_step`` is the first step with every
pattern label held in place (Joined, within ``in_place_tolerance_cm``).

The summary gives each measure over two windows of steps: ``after_formation`` (from ``formed_step`` on) and
``after_step_2000`` (from step 2000 on, leaving out formation and the first recharges). For ``robots_at_position``,
``labels_covered`` and ``joined`` it gives the mean and the spread over the window's steps (``p10``, ``median``,
``p90``, linear interpolation between order statistics). It also gives the share of the window's steps with
``all_labels_occupied``, and ``exchanges_per_1000_steps``. A window that would be empty (the pattern never formed, or
the run ended by step 2000) is the whole run instead, and its ``from_step`` says 0: every figure is a number whenever
the run has a step.

After a robot is removed (:meth:`Metrics.disrupted`), ``healed_step`` is the first step at which labels 1..(live robots)
are each held by a Joined robot within ``network_tolerance_cm``: the swarm holds the tree's prefix again. In a forest
(below) robots may serve any tree, and with a hundred robots some exchange is nearly always under way somewhere: a
tree holds its prefix when its first K labels are held so, K the robots serving it (any state but Free), and the
forest has healed by the step by which every tree has held its own (``tree_prefix_held``). Per step it then keeps
the share of live robots in Joined. ``trajectory_sha256`` is SHA-256 over every robot's pose at every step,
quantised to mm and mrad (``round(x_cm * 10)``, ``round(y_cm * 10)``, ``round(heading_rad * 1000)``) and packed as
little-endian int32 in id order. Same seed, same firmware: the same digest.

The pattern labels are 1..K with K = min(robots, N). With fewer robots than labels, the pattern to form is the subtree
of the first K labels (Algorithm 1 numbers labels so that every prefix is a subtree, cf. Corollary 1.1).

The pattern model is a forest (:class:`agent.forest.Forest`, issue 19): S stations, labels 0..S-1 the stations, S + k
the charging spot on station k, positions in one frame whose origin is station 0. Its pattern labels are S..S+K-1
with K = min(robots, positions), and every measure above is over all of them: the figures of the whole forest. A tree
is a forest of one station (:func:`as_forest`, :meth:`agent.forest.Forest.of_tree`), whose labels 1..K are the
tree's. The same measures per tree, and which robot serves which tree, are :mod:`deploy.experiment.tree_measures`
(the summary's ``trees``, one entry per station; in a forest of one tree they equal the forest's).
"""

from __future__ import annotations

import hashlib
import math
import struct
from array import array
from bisect import bisect_left
from collections.abc import Sequence
from typing import Protocol, runtime_checkable

from agent.fsm import State
from deploy.experiment.stats import DIGITS, spread
from deploy.experiment.summary import MetricsSummary, Window
from deploy.experiment.tree_measures import TreeMeasures
from worldsim.params import WorldParams
from worldsim.world import RobotColumns

JOINED = int(State.JOINED)
GO_UP = int(State.GO_UP)
GRID_FROM_PAIRS = 400
"""Labels x live robots above which the per-label search buckets robots in a grid (same answer, linear time)."""
SETTLED_FROM_STEP = 2000
"""The late window leaves out the steps before this one (formation and the first recharges)."""


class PatternTree(Protocol):
    """What the world needs of the tree model (agent.tree.Tree provides it)."""

    @property
    def n_labels(self) -> int: ...  # the highest label N; labels run 0..N

    def position_cm(self, label: int) -> tuple[float, float]: ...


@runtime_checkable
class PatternForest(Protocol):
    """What the metrics need of the forest model (agent.forest.Forest provides it)."""

    @property
    def n_stations(self) -> int: ...

    @property
    def n_labels(self) -> int: ...  # the highest label N; labels run 0..N, stations 0..S-1

    @property
    def stations_cm(self) -> Sequence[tuple[float, float]]: ...  # station 0 at the origin

    def position_cm(self, label: int) -> tuple[float, float]: ...  # relative to station 0

    def tree_of(self, label: int) -> int: ...


class OneTree:
    """A tree as a forest of one station at the origin, with the tree's labels (what Forest.of_tree makes of an
    agent.tree.Tree, for any object with a tree's two members)."""

    def __init__(self, tree: PatternTree) -> None:
        self._tree = tree
        self.n_labels = tree.n_labels
        self.n_stations = 1
        self.stations_cm = ((0.0, 0.0),)

    def position_cm(self, label: int) -> tuple[float, float]:
        return self._tree.position_cm(label)

    def tree_of(self, label: int) -> int:
        return 0


def healed_since(tree_prefix_held: Sequence[Sequence[int]], start: int) -> int | None:
    """The first step from ``start`` by which every tree has held its prefix at some step (a tree's at once, the
    trees' one after another: in a large forest some exchange is always under way somewhere); None if one never
    has."""
    last = start
    for held in tree_prefix_held:
        first = next((step for step in range(start, len(held)) if held[step]), None)
        if first is None:
            return None
        last = max(last, first)
    return last


def as_forest(model: PatternTree | PatternForest) -> PatternForest:
    """The pattern model as a forest: a forest as it is, a tree as the forest of its one station."""
    return model if isinstance(model, PatternForest) else OneTree(model)


def pattern_labels(model: PatternTree | PatternForest, robots: int) -> range:
    """The labels the robots are to hold: S..S+min(robots, positions)-1 (of one tree: 1..min(robots, N))."""
    forest = as_forest(model)
    first = forest.n_stations
    return range(first, min(first + robots - 1, forest.n_labels) + 1)


class Metrics:
    """Per-step measurements of one run and their summary."""

    def __init__(self, model: PatternForest | PatternTree, params: WorldParams, robots: int) -> None:
        forest = as_forest(model)
        labels = pattern_labels(forest, robots)
        self.labels = labels
        self.label_positions = {label: forest.position_cm(label) for label in labels}
        self.trees = TreeMeasures(forest, labels, robots)
        # a forest's prefix is one per tree (None: one tree, whose prefix is labels first..first+K-1)
        self._tree_labels = self.trees.labels if forest.n_stations > 1 else None
        # per tree, per step: the tree holds its prefix (one tree: labels 1..live robots each held by a Joined robot)
        self.tree_prefix_held: list[array[int]] = [array("b") for _ in range(forest.n_stations)]
        self._positions = list(self.label_positions.values())
        self._robots = robots
        self._in_place2 = params.in_place_tolerance_cm**2
        self._network2 = params.network_tolerance_cm**2
        self._cell_cm = max(params.in_place_tolerance_cm, params.network_tolerance_cm)  # _near_by_grid's cells
        self.grid_from_pairs = GRID_FROM_PAIRS  # (a benchmark sets it out of reach to time the plain search)
        cell = self._cell_cm if self._cell_cm > 0.0 else 1.0
        self._position_cells = [  # per position: its cell and the 8 around it
            tuple((cx + i, cy + j) for i in (-1, 0, 1) for j in (-1, 0, 1))
            for cx, cy in ((math.floor(x / cell), math.floor(y / cell)) for x, y in self._positions)
        ]
        # _near_by_grid's box: the positions' bounding box widened by the larger tolerance; a robot outside it is
        # farther than either tolerance from every position (a pattern of a few labels among a thousand robots)
        xs, ys = [x for x, _ in self._positions], [y for _, y in self._positions]
        self._box = (
            (min(xs) - self._cell_cm, max(xs) + self._cell_cm, min(ys) - self._cell_cm, max(ys) + self._cell_cm)
            if self._positions
            else (math.inf, -math.inf, math.inf, -math.inf)
        )
        self._pack_pose = struct.Struct("<3i").pack
        # per robot: its last pose, as the very float objects, and their quantised bytes; the world keeps a robot's
        # floats while it stands still, and a still robot's bytes are not computed again
        self._pose_bytes: list[tuple[float, float, float, bytes] | None] = [None] * robots
        self._digest = hashlib.sha256()
        self.steps = 0
        self.soc: list[array[float]] = [array("d") for _ in range(robots)]  # per robot, per step
        self.robots_at_position: array[float] = array("d")  # per step, Fig. 6: share of robots at their position
        self.labels_covered: array[float] = array("d")  # per step, Fig. 7 text: share of labels with a robot near
        self.all_labels_occupied: array[int] = array("b")  # per step, Fig. 7 caption: 1 if every label occupied
        self.joined: array[float] = array("d")  # per step: share of robots in Joined
        self.joined_live_fraction: array[float] = array("d")  # per step: share of live robots in Joined
        self.exchange_steps: list[int] = []  # the step of every completed exchange, in order
        self.disrupted_step: int | None = None  # the last step a robot was removed (killed, emptied, lost)
        self.min_soc = math.inf
        self.formed_step: int | None = None
        self._previous_state = [-1] * robots
        self.depleted = 0
        self._near_seen: tuple[Sequence[float], Sequence[float], Sequence[bool]] | None = None  # _near's last input
        self._near_flags: tuple[list[bool], list[bool]] = ([], [])  # and its answer
        self.distance_cm = 0.0  # every robot's path, added up (from the first step's poses on)

    @property
    def exchanges(self) -> int:
        return len(self.exchange_steps)

    def record(self, step: int, robots: RobotColumns, removed: frozenset[int] = frozenset()) -> None:
        """Measure the world after ``step``; ``removed`` robots were taken out by a fault (not depleted)."""
        x_cm, y_cm, heading_rad = robots.x_cm, robots.y_cm, robots.heading_rad
        alive, states, labels, soc = robots.alive, robots.state, robots.label, robots.soc
        self.steps += 1
        quantised, paths = self._poses_seen(x_cm, y_cm, heading_rad)
        self._digest.update(b"".join(quantised))
        self.distance_cm += sum(paths)
        for series, level in zip(self.soc, soc, strict=True):
            series.append(level)
        if removed:
            soc = [level for robot_id, level in zip(robots.robot_id, soc, strict=True) if robot_id not in removed]
        lowest = min(soc, default=math.inf)
        if lowest < self.min_soc:
            self.min_soc = lowest
        previous = self._previous_state
        exchanged: list[int] = []  # the labels of the exchanges completed at this step
        if states != previous:  # a robot changed its state: an exchange completes when GoUp turns Joined
            for i, state in enumerate(states):
                if state == JOINED and previous[i] == GO_UP:
                    self.exchange_steps.append(step)
                    exchanged.append(labels[i])
            self._previous_state = list(states)
        joined = 0
        in_place: set[int] = set()
        held: set[int] = set()  # labels with a Joined holder within the coverage tolerance
        positions = self.label_positions
        tolerance2, network2 = self._in_place2, self._network2
        for i, state in enumerate(states):
            if state != JOINED or not alive[i]:
                continue
            joined += 1
            label = labels[i]
            target = positions.get(label)
            if target is not None:
                dx, dy = x_cm[i] - target[0], y_cm[i] - target[1]
                dist2 = dx * dx + dy * dy
                if dist2 <= tolerance2:
                    in_place.add(label)
                if dist2 <= network2:
                    held.add(label)
        live = sum(alive)
        self.depleted = len(alive) - live - len(removed)
        self.joined_live_fraction.append(joined / live if live else 0.0)
        covered_flags, occupied_flags = self._near(x_cm, y_cm, alive)
        covered, occupied = sum(covered_flags), sum(occupied_flags)
        removed_index = {i for i, robot_id in enumerate(robots.robot_id) if robot_id in removed} if removed else ()
        self.trees.record(
            step, states, labels, alive, robots.soc, removed_index, covered_flags, occupied_flags, in_place, exchanged
        )
        if self._tree_labels is None:
            first = self.labels.start
            prefix = range(first, first + min(live, len(positions)))
            self.tree_prefix_held[0].append(all(label in held for label in prefix))
        else:  # each tree: its first labels, as many as robots serve it, held by Joined robots
            serving = self.trees.serving
            for tree, members in enumerate(self._tree_labels):
                self.tree_prefix_held[tree].append(all(label in held for label in members[: serving[tree][-1]]))
        self.robots_at_position.append(len(in_place) / self._robots)
        self.labels_covered.append(covered / len(positions))
        self.all_labels_occupied.append(occupied == len(positions))
        self.joined.append(joined / self._robots)
        if self.formed_step is None and len(in_place) == len(positions):
            self.formed_step = step

    def _poses_seen(
        self, x_cm: Sequence[float], y_cm: Sequence[float], heading_rad: Sequence[float]
    ) -> tuple[list[bytes], list[float]]:
        """Every robot's pose in the digest's units (``round(x_cm * 10)``, ``round(y_cm * 10)``,
        ``round(heading_rad * 1000)``) as little-endian int32, one bytes of 12 per robot in id order; and, in id order,
        the distance each robot that moved since the step before covered (one whose floats are those of the step
        before adds hypot(0, 0) = 0.0, and is left out; nothing at the first step)."""
        cache, pack, hypot = self._pose_bytes, self._pack_pose, math.hypot
        parts: list[bytes] = []
        paths: list[float] = []
        for i in range(self._robots):
            x, y, heading = x_cm[i], y_cm[i], heading_rad[i]
            last = cache[i]
            if last is None or not (last[0] is x and last[1] is y and last[2] is heading):
                if last is not None and (last[0] is not x or last[1] is not y):
                    paths.append(hypot(x - last[0], y - last[1]))
                last = cache[i] = (x, y, heading, pack(round(x * 10.0), round(y * 10.0), round(heading * 1000.0)))
            parts.append(last[3])
        return parts, paths

    def _near(
        self, x_cm: Sequence[float], y_cm: Sequence[float], alive: Sequence[bool]
    ) -> tuple[list[bool], list[bool]]:
        """Per pattern label, in label order: whether some live robot is within the network tolerance (covered)
        and within the in-place tolerance (occupied). The same robots at the same places as the step before: the
        same answer."""
        seen = (tuple(x_cm), tuple(y_cm), tuple(alive))  # (lists are copied: a later change in place shows)
        if seen == self._near_seen:
            return self._near_flags
        network2, occupied2 = self._network2, self._in_place2
        live = [(x, y) for x, y, is_alive in zip(x_cm, y_cm, alive, strict=True) if is_alive]
        if self._cell_cm > 0.0 and len(live) * len(self._positions) > self.grid_from_pairs:
            flags = self._near_by_grid(live)
            self._near_seen, self._near_flags = seen, flags
            return flags
        covered: list[bool] = []
        occupied: list[bool] = []
        for tx, ty in self._positions:
            nearest2 = math.inf
            for x, y in live:
                dx, dy = x - tx, y - ty
                dist2 = dx * dx + dy * dy
                if dist2 < nearest2:
                    nearest2 = dist2
                    if dist2 <= occupied2:
                        break
            covered.append(nearest2 <= network2)
            occupied.append(nearest2 <= occupied2)
        self._near_seen, self._near_flags = seen, (covered, occupied)
        return covered, occupied

    def _near_by_grid(self, live: Sequence[tuple[float, float]]) -> tuple[list[bool], list[bool]]:
        """What :meth:`_near` answers, for a large swarm: the live robots bucketed in square cells as wide as the
        larger tolerance, so that any robot within it of a position is in the 3 x 3 cells around the position's.
        The same distances are compared with the same bounds: the same flags, in linear instead of quadratic time."""
        cell, network2, occupied2 = self._cell_cm, self._network2, self._in_place2
        floor = math.floor
        buckets: dict[tuple[int, int], list[tuple[float, float]]] = {}
        low_x, high_x, low_y, high_y = self._box
        for x, y in live:
            if low_x <= x <= high_x and low_y <= y <= high_y:  # near no position otherwise (the box, __init__)
                buckets.setdefault((floor(x / cell), floor(y / cell)), []).append((x, y))
        covered: list[bool] = []
        occupied: list[bool] = []
        get, nowhere = buckets.get, ()
        for (tx, ty), cells in zip(self._positions, self._position_cells, strict=True):
            nearest2 = math.inf
            for key in cells:
                for x, y in get(key, nowhere):
                    dx, dy = x - tx, y - ty
                    dist2 = dx * dx + dy * dy
                    if dist2 < nearest2:
                        nearest2 = dist2
            covered.append(nearest2 <= network2)
            occupied.append(nearest2 <= occupied2)
        return covered, occupied

    @property
    def trajectory_sha256(self) -> str:
        return self._digest.hexdigest()

    def disrupted(self, step: int) -> None:
        """A robot was removed at ``step``: the pattern has to heal from there."""
        self.disrupted_step = step

    @property
    def healed_step(self) -> int | None:
        """After the last removal: the first step with labels 1..(live robots) each held by a Joined robot within
        the coverage tolerance (the swarm holds the tree's prefix again); in a forest the step by which every tree
        has held its own prefix again. None if it never did (or nothing broke)."""
        start = self.disrupted_step
        return None if start is None else healed_since(self.tree_prefix_held, start)

    def joined_live_mean(self, from_step: int) -> float | None:
        """The mean share of live robots in Joined over the steps from ``from_step`` on."""
        shares = self.joined_live_fraction[from_step:]
        return sum(shares) / len(shares) if shares else None

    def window(self, from_step: int | None) -> Window | None:
        """The pattern measures over the steps from ``from_step`` on; the whole run if that leaves no step (or
        ``from_step`` is None); None for a run without steps."""
        if from_step is None or from_step >= self.steps:
            from_step = 0
        steps = self.steps - from_step
        if steps <= 0:
            return None
        occupied = self.all_labels_occupied[from_step:]
        exchanges = len(self.exchange_steps) - bisect_left(self.exchange_steps, from_step)
        return {
            "from_step": from_step,
            "steps": steps,
            "robots_at_position": spread(self.robots_at_position[from_step:]),
            "labels_covered": spread(self.labels_covered[from_step:]),
            "all_labels_occupied": round(sum(occupied) / steps, DIGITS),
            "joined": spread(self.joined[from_step:]),
            "exchanges_per_1000_steps": round(1000.0 * exchanges / steps, 3),
        }

    def summary(self) -> MetricsSummary:
        """The run's figures (see the module's docstring for each one's meaning)."""
        return {
            "disrupted_step": self.disrupted_step,
            "healed_step": self.healed_step,
            "min_soc": None if math.isinf(self.min_soc) else round(self.min_soc, DIGITS),
            "depleted": self.depleted,
            "formed_step": self.formed_step,
            "exchanges": self.exchanges,
            "exchanges_per_1000_steps": round(1000.0 * self.exchanges / self.steps, 3) if self.steps else 0.0,
            "after_formation": self.window(self.formed_step),
            "after_step_2000": self.window(SETTLED_FROM_STEP),
            "trajectory_sha256": self.trajectory_sha256,
            "trees": self.trees.summary(SETTLED_FROM_STEP if self.steps > SETTLED_FROM_STEP else 0),
        }
