"""The pattern measures of each tree of a forest (issue 19): what :mod:`deploy.experiment.metrics` measures for the
whole pattern, tree by tree.

A forest of S stations (:class:`agent.forest.Forest`) gives every label to the tree of one station
(``tree_of``). The pattern labels of a run (:func:`deploy.experiment.metrics.pattern_labels`) are split by tree, and
after every step :class:`TreeMeasures` counts per tree, from the flags the metrics computed for every pattern label:

- ``labels_covered``: the share of the tree's pattern labels with some live robot, in any state, within the network
  tolerance (30 cm) of the position: the forest's ``labels_covered`` restricted to the tree;
- ``all_labels_occupied``: 1 when every one of them has a live robot within the in-place tolerance (10 cm);
- ``at_position``: the share of the tree's pattern labels held in place: by a live robot that reports Joined with
  that label, within the in-place tolerance. (The forest's ``robots_at_position`` divides the same count by the
  robots, so that the two agree whenever there are no more robots than labels.) ``formed_step`` is the first step
  with every one of them held in place;
- ``robots_serving``: the live robots whose reported label belongs to the tree, in any state but Free (a Free
  robot serves no tree) and with a firmware running.

A robot *belongs* to the tree it serves, and keeps belonging to it while it serves none (a Free robot that left its
label is still that tree's robot, so a robot that runs empty on its way back is blamed on the tree it left). A robot
that has served no tree yet belongs to none, except in a forest of one tree, where every robot is the tree's. Per tree
``min_soc`` is the lowest SoC of any robot while it belongs to the tree (a robot that ran empty included, robots a
fault took out left aside, as the forest's ``min_soc`` does), ``depleted`` counts the robots that ran empty while
they belonged to it, and ``exchanges`` the exchanges completed on a label of the tree. In a forest of one tree every
figure equals the forest's (``robots_at_position`` as said above).

Standard library only; the per-step figures are kept as counts and turned into shares for the summary.
"""

from __future__ import annotations

import math
from array import array
from bisect import bisect_left
from collections.abc import Collection, Sequence
from typing import Protocol

from agent.fsm import State
from deploy.experiment.stats import DIGITS, spread
from deploy.experiment.summary import TreeSummary, TreeWindow

FREE = int(State.FREE)
JOINED = int(State.JOINED)
NO_TREE = -1


class ForestLabels(Protocol):
    """What the per-tree measures need of the forest model (agent.forest.Forest provides it)."""

    @property
    def n_stations(self) -> int: ...

    @property
    def n_labels(self) -> int: ...  # the highest label N; labels run 0..N

    @property
    def stations_cm(self) -> Sequence[tuple[float, float]]: ...  # (x, y) of each station, station 0 at the origin

    def tree_of(self, label: int) -> int: ...  # the station whose tree ``label`` belongs to


class TreeMeasures:
    """The per-step measures of every tree of one run (module docstring), fed by the run's metrics."""

    def __init__(self, forest: ForestLabels, labels: Sequence[int], robots: int) -> None:
        n_trees = forest.n_stations
        self.n_trees = n_trees
        self.stations_cm = tuple(forest.stations_cm)
        self.tree_of_label = tuple(forest.tree_of(label) for label in range(forest.n_labels + 1))
        self.labels: tuple[tuple[int, ...], ...] = tuple(
            tuple(label for label in labels if self.tree_of_label[label] == tree) for tree in range(n_trees)
        )
        first = labels[0] if labels else 0
        self._index = tuple(tuple(label - first for label in members) for members in self.labels)  # in the flags
        self.steps = 0
        self.covered: list[array[int]] = [array("H") for _ in range(n_trees)]  # per tree, per step: labels covered
        self.occupied: list[array[int]] = [array("H") for _ in range(n_trees)]  # labels with a robot in place
        self.in_place: list[array[int]] = [array("H") for _ in range(n_trees)]  # labels held in place (Joined)
        self.serving: list[array[int]] = [array("H") for _ in range(n_trees)]  # robots serving the tree
        self.exchange_steps: list[list[int]] = [[] for _ in range(n_trees)]
        self.min_soc = [math.inf] * n_trees
        self.depleted = [0] * n_trees
        self.formed_step: list[int | None] = [None] * n_trees
        self.belongs = [0 if n_trees == 1 else NO_TREE] * robots  # per robot: its tree (module docstring)
        self._ran_empty: set[int] = set()  # robots (by index) already counted depleted
        self._serving_seen: tuple[tuple[int, ...], tuple[int, ...], tuple[bool, ...]] | None = None  # one tree's
        self._serving_count = 0  # robots serving it, for those states, labels and liveness

    def tree_of(self, label: int) -> int:
        """The tree of a reported label; NO_TREE for no label (or one outside the forest)."""
        return self.tree_of_label[label] if 0 <= label < len(self.tree_of_label) else NO_TREE

    def record(
        self,
        step: int,
        states: Sequence[int],
        labels: Sequence[int],
        alive: Sequence[bool],
        soc: Sequence[float],
        removed: Collection[int],
        covered: Sequence[bool],
        occupied: Sequence[bool],
        in_place: Collection[int],
        exchanged: Sequence[int],
    ) -> None:
        """One step: every robot's reported state and label, liveness and SoC (``removed``: indexes of robots a
        fault took out), the metrics' per-label flags (``covered``, ``occupied``, in pattern-label order), the
        labels held in place and the labels of the exchanges completed at this step."""
        self.steps += 1
        if self.n_trees == 1:
            self._record_one(step, states, labels, alive, soc, removed, covered, occupied, in_place, exchanged)
            return
        n_trees, belongs, tree_of = self.n_trees, self.belongs, self.tree_of_label
        n_labels = len(tree_of)
        serving = [0] * n_trees
        lowest = self.min_soc
        for i, state in enumerate(states):
            label = labels[i]
            if state > FREE and 0 <= label < n_labels and alive[i]:
                tree = tree_of[label]
                serving[tree] += 1
                belongs[i] = tree
            tree = belongs[i]  # a dead robot's SoC still counts, as in the forest's min_soc
            if tree != NO_TREE and soc[i] < lowest[tree] and i not in removed:
                lowest[tree] = soc[i]
        for i, is_alive in enumerate(alive):
            if not is_alive and i not in removed and i not in self._ran_empty:
                self._ran_empty.add(i)
                if belongs[i] != NO_TREE:
                    self.depleted[belongs[i]] += 1
        held = [0] * n_trees
        for label in in_place:
            held[tree_of[label]] += 1
        for label in exchanged:
            tree = self.tree_of(label)
            if tree != NO_TREE:
                self.exchange_steps[tree].append(step)
        for tree in range(n_trees):
            index = self._index[tree]
            self.covered[tree].append(sum(covered[j] for j in index))
            self.occupied[tree].append(sum(occupied[j] for j in index))
            self.in_place[tree].append(held[tree])
            self.serving[tree].append(serving[tree])
            if self.formed_step[tree] is None and index and held[tree] == len(index):
                self.formed_step[tree] = step

    def _record_one(
        self,
        step: int,
        states: Sequence[int],
        labels: Sequence[int],
        alive: Sequence[bool],
        soc: Sequence[float],
        removed: Collection[int],
        covered: Sequence[bool],
        occupied: Sequence[bool],
        in_place: Collection[int],
        exchanged: Sequence[int],
    ) -> None:
        """:meth:`record` for a forest of one tree, where every robot is the tree's: its figures are the forest's,
        counted as the metrics count them (a one-station run pays a few microseconds a step for its tree)."""
        self.covered[0].append(sum(covered))
        self.occupied[0].append(sum(occupied))
        self.in_place[0].append(len(in_place))
        seen = (tuple(states), tuple(labels), tuple(alive))  # most steps change no robot's state: count again only then
        if seen != self._serving_seen:
            n_labels = len(self.tree_of_label)
            self._serving_count = sum(
                1 for s, lab, a in zip(states, labels, alive, strict=True) if a and s > FREE and 0 <= lab < n_labels
            )
            self._serving_seen = seen
        self.serving[0].append(self._serving_count)
        kept = [level for i, level in enumerate(soc) if i not in removed] if removed else soc
        lowest = min(kept, default=math.inf)
        if lowest < self.min_soc[0]:
            self.min_soc[0] = lowest
        self.depleted[0] = len(alive) - sum(alive) - len(removed)
        if exchanged:
            self.exchange_steps[0].extend(step for _ in exchanged)
        if self.formed_step[0] is None and self._index[0] and len(in_place) == len(self._index[0]):
            self.formed_step[0] = step

    def window(self, tree: int, from_step: int) -> TreeWindow | None:
        """The tree's measures over the steps from ``from_step`` on (as the metrics chose it); None for a tree with
        no pattern label, or no step."""
        positions = len(self.labels[tree])
        steps = self.steps - from_step
        if positions == 0 or steps <= 0:
            return None
        occupied = self.occupied[tree][from_step:]
        exchanges = self.exchange_steps[tree]
        done = len(exchanges) - bisect_left(exchanges, from_step)
        return {
            "from_step": from_step,
            "steps": steps,
            "at_position": spread([count / positions for count in self.in_place[tree][from_step:]]),
            "labels_covered": spread([count / positions for count in self.covered[tree][from_step:]]),
            "all_labels_occupied": round(sum(count == positions for count in occupied) / steps, DIGITS),
            "robots_serving": spread([float(count) for count in self.serving[tree][from_step:]]),
            "exchanges_per_1000_steps": round(1000.0 * done / steps, 3),
        }

    def summary(self, from_step: int) -> list[TreeSummary]:
        """One entry per tree, in station order; the window from ``from_step`` on."""
        trees: list[TreeSummary] = []
        for tree in range(self.n_trees):
            x_cm, y_cm = self.stations_cm[tree]
            lowest = self.min_soc[tree]
            trees.append(
                {
                    "station": tree,
                    "station_x_cm": round(x_cm, 3),
                    "station_y_cm": round(y_cm, 3),
                    "positions": len(self.labels[tree]),
                    "labels": list(self.labels[tree]),
                    "robots_serving": self.serving[tree][-1] if self.steps else 0,
                    "formed_step": self.formed_step[tree],
                    "min_soc": None if math.isinf(lowest) else round(lowest, DIGITS),
                    "depleted": self.depleted[tree],
                    "exchanges": len(self.exchange_steps[tree]),
                    "window": self.window(tree, from_step),
                }
            )
        return trees
