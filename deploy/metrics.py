"""What a run achieved, measured from the outside (neither the firmware nor the world sees any of it).

Theory of operation: part of the experiment layer (ARGoS's loop functions). After every world step the
:class:`deploy.experiment.Experiment` hands :meth:`Metrics.record` every robot's pose, liveness, reported
telemetry and gauge SoC, and it keeps:

- the SoC of every robot over time (the paper's Fig. 5), its minimum, and how many robots ran empty (``depleted``;
  a robot killed or emptied by an injected fault is not counted);
- which pattern labels are *in place*: held by a live robot whose telemetry says Joined with that label, within
  ``in_place_tolerance_cm`` of the label's true position (station position + ``tree.position_cm(label)``, in the
  world frame, whose x axis is the tree's shared reference direction);
- which pattern labels are *covered*: some live robot, in any state, is within ``network_tolerance_cm`` of the
  label's position; the *network is available* when every pattern label is covered (the paper's Fig. 7);
- completed *exchanges*: a robot's telemetry going from GoUp to Joined;
- ``formed_step``: the first step with every pattern label in place, and from it on the means of the share of
  robots in Joined, the share of labels in place, the share of labels covered, and the share of steps with the
  network available; when the pattern never forms, the same means are taken over the whole run
  (``metrics_from_step`` in the summary says which window was used: the formed step, or 0);
- after a robot is removed (:meth:`Metrics.disrupted`), ``healed_step``: the first step at which labels
  1..(live robots) are each held by a Joined robot within ``network_tolerance_cm`` (the swarm holds the tree's
  prefix again), and per step the share of live robots in Joined;
- ``trajectory_sha256``: SHA-256 over every robot's pose at every step, quantised to mm and mrad
  (``round(x_cm * 10)``, ``round(y_cm * 10)``, ``round(heading_rad * 1000)``), packed little-endian int32 in id
  order. Same seed, same firmware -> same digest.

The pattern labels are 1..K with K = min(robots, N): with fewer robots than labels the pattern to form is the
subtree of the first K labels (Algorithm 1 numbers labels so that every prefix is a subtree, cf. Corollary 1.1).

Imports the standard library and ``agent.fsm`` (the state numbers telemetry reports); never pymunk, numpy or the
firmware's logic.
"""

from __future__ import annotations

import hashlib
import math
import struct
from array import array
from collections.abc import Sequence
from typing import Protocol

from agent.fsm import State
from worldsim.params import WorldParams
from worldsim.world import RobotColumns

JOINED = int(State.JOINED)
GO_UP = int(State.GO_UP)


class PatternTree(Protocol):
    """What the world needs of the tree model (agent.tree.Tree provides it)."""

    @property
    def n_labels(self) -> int: ...  # the highest label N; labels run 0..N

    def position_cm(self, label: int) -> tuple[float, float]: ...


def pattern_labels(tree: PatternTree, robots: int) -> range:
    """The labels the robots are to hold: 1..min(robots, N)."""
    return range(1, min(robots, tree.n_labels) + 1)


class Metrics:
    """Per-step measurements of one run and their summary."""

    def __init__(self, tree: PatternTree, params: WorldParams, robots: int) -> None:
        labels = pattern_labels(tree, robots)
        self.labels = labels
        self.label_positions = {label: tree.position_cm(label) for label in labels}
        self._positions = list(self.label_positions.values())
        self._robots = robots
        self._in_place2 = params.in_place_tolerance_cm**2
        self._network2 = params.network_tolerance_cm**2
        self._pack = struct.Struct(f"<{3 * robots}i").pack
        self._digest = hashlib.sha256()
        self.steps = 0
        self.soc: list[array[float]] = [array("d") for _ in range(robots)]  # per robot, per step
        self.in_place_fraction: array[float] = array("d")  # per step
        self.covered_fraction: array[float] = array("d")  # per step
        self.network_available: array[int] = array("b")  # per step, 0 or 1
        self.joined_live_fraction: array[float] = array("d")  # per step: share of live robots in Joined
        self.prefix_held: array[int] = array("b")  # per step: labels 1..live robots each held by a Joined robot
        self.disrupted_step: int | None = None  # the last step a robot was removed (killed, emptied, lost)
        self.min_soc = math.inf
        self.exchanges = 0
        self.formed_step: int | None = None
        self._previous_state = [-1] * robots
        self._formed_sums = _Sums()  # from the formed step on
        self._run_sums = _Sums()  # over every step (used when the pattern never forms)
        self.depleted = 0

    def record(self, step: int, robots: RobotColumns, removed: frozenset[int] = frozenset()) -> None:
        """Measure the world after ``step``; ``removed`` robots were taken out by a fault (not depleted)."""
        x_cm, y_cm, heading_rad = robots.x_cm, robots.y_cm, robots.heading_rad
        alive, states, labels, soc = robots.alive, robots.state, robots.label, robots.soc
        self.steps += 1
        rnd = round
        self._digest.update(
            self._pack(
                *[
                    value
                    for i in range(self._robots)
                    for value in (rnd(x_cm[i] * 10.0), rnd(y_cm[i] * 10.0), rnd(heading_rad[i] * 1000.0))
                ]
            )
        )
        joined = 0
        in_place: set[int] = set()
        held: set[int] = set()  # labels with a Joined holder within the coverage tolerance
        positions = self.label_positions
        tolerance2, network2 = self._in_place2, self._network2
        for i in range(self._robots):
            level = soc[i]
            self.soc[i].append(level)
            if level < self.min_soc and (not removed or robots.robot_id[i] not in removed):
                self.min_soc = level
            state = states[i]
            if state == JOINED and self._previous_state[i] == GO_UP:
                self.exchanges += 1
            self._previous_state[i] = state
            if not alive[i] or state != JOINED:
                continue
            joined += 1
            target = positions.get(labels[i])
            if target is not None:
                dx, dy = x_cm[i] - target[0], y_cm[i] - target[1]
                dist2 = dx * dx + dy * dy
                if dist2 <= tolerance2:
                    in_place.add(labels[i])
                if dist2 <= network2:
                    held.add(labels[i])
        live = sum(alive)
        self.depleted = len(alive) - live - len(removed)
        self.joined_live_fraction.append(joined / live if live else 0.0)
        prefix = min(live, len(positions))
        self.prefix_held.append(all(label in held for label in range(1, prefix + 1)))
        in_place_fraction = len(in_place) / len(positions) if positions else 1.0
        covered = self._covered(x_cm, y_cm, alive)
        covered_fraction = covered / len(positions) if positions else 1.0
        network = int(covered == len(positions))
        self.in_place_fraction.append(in_place_fraction)
        self.covered_fraction.append(covered_fraction)
        self.network_available.append(network)
        if self.formed_step is None and len(in_place) == len(positions):
            self.formed_step = step
        joined_fraction = joined / self._robots
        self._run_sums.add(joined_fraction, in_place_fraction, network, covered_fraction)
        if self.formed_step is not None:
            self._formed_sums.add(joined_fraction, in_place_fraction, network, covered_fraction)

    def _covered(self, x_cm: Sequence[float], y_cm: Sequence[float], alive: Sequence[bool]) -> int:
        """How many pattern labels have some live robot within the network tolerance."""
        tolerance2 = self._network2
        live = [(x_cm[i], y_cm[i]) for i in range(self._robots) if alive[i]]
        covered = 0
        for tx, ty in self._positions:
            for x, y in live:
                dx, dy = x - tx, y - ty
                if dx * dx + dy * dy <= tolerance2:
                    covered += 1
                    break
        return covered

    @property
    def trajectory_sha256(self) -> str:
        return self._digest.hexdigest()

    def disrupted(self, step: int) -> None:
        """A robot was removed at ``step``: the pattern has to heal from there."""
        self.disrupted_step = step

    @property
    def healed_step(self) -> int | None:
        """After the last removal: the first step with labels 1..(live robots) each held by a Joined robot within
        the coverage tolerance (the swarm holds the tree's prefix again); None if it never did (or nothing broke)."""
        start = self.disrupted_step
        if start is None:
            return None
        held = self.prefix_held
        return next((step for step in range(start, len(held)) if held[step]), None)

    def joined_live_mean(self, from_step: int) -> float | None:
        """The mean share of live robots in Joined over the steps from ``from_step`` on."""
        shares = self.joined_live_fraction[from_step:]
        return sum(shares) / len(shares) if shares else None

    def summary(self) -> dict[str, object]:
        """The run's figures; the means run from the formed step, or over the whole run if it never formed."""
        sums = self._formed_sums if self.formed_step is not None else self._run_sums
        return {
            "disrupted_step": self.disrupted_step,
            "healed_step": self.healed_step,
            "min_soc": None if math.isinf(self.min_soc) else round(self.min_soc, 6),
            "depleted": self.depleted,
            "formed_step": self.formed_step,
            "metrics_from_step": self.formed_step if self.formed_step is not None else 0,
            "joined_fraction_mean": sums.mean(sums.joined),
            "in_place_fraction_mean": sums.mean(sums.in_place),
            "network_available_fraction": sums.mean(sums.network),
            "covered_fraction_mean": sums.mean(sums.covered),
            "exchanges": self.exchanges,
            "trajectory_sha256": self.trajectory_sha256,
        }


class _Sums:
    """Running sums of the per-step shares over a window of steps."""

    __slots__ = ("covered", "in_place", "joined", "network", "steps")

    def __init__(self) -> None:
        self.steps = 0
        self.joined = self.in_place = self.covered = 0.0
        self.network = 0

    def add(self, joined: float, in_place: float, network: int, covered: float) -> None:
        self.steps += 1
        self.joined += joined
        self.in_place += in_place
        self.network += network
        self.covered += covered

    def mean(self, total: float) -> float | None:
        return total / self.steps if self.steps else None
