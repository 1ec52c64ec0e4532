"""The run's event log: FSM transitions, robots running empty, the pattern forming, and injected faults.

After every step :meth:`EventLog.observe` compares every robot's reported state and liveness with the previous step's.
It appends an :class:`Event` for each change, and one when the pattern first forms. Whoever injects a fault or notices a
lost agent adds its own with :meth:`EventLog.add`. The Rerun view draws the events of each step
(:meth:`EventLog.since`), and the experiment writes them all to events.csv. Texts read as a person would say them: ``R3
Joined -> UpAsking, L5``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from agent.fsm import NO_LABEL, STATE_NAMES, State

DEPLETED_NAME = "Depleted"

INFO = "INFO"
WARN = "WARN"


def state_name(state: int, names: Mapping[int, str] | None = None) -> str:
    """The name of a state value: the one ``names`` (a plug-in's) gives it, else the paper's (``state N`` for a value
    no state has)."""
    if names is not None and state in names:
        return names[state]
    try:
        return STATE_NAMES[State(state)]
    except ValueError:
        return f"state {state}"


@dataclass(frozen=True, slots=True)
class Event:
    """Something that happened after a step: ``kind`` is transition, depleted, formed, fault, lost or rejoined."""

    step: int
    kind: str
    robot: int  # -1 when no single robot is concerned
    text: str
    level: str = INFO


class EventLog:
    """Every event of a run, in order."""

    def __init__(
        self,
        robot_ids: Sequence[int],
        states: Sequence[int],
        alive: Sequence[bool],
        state_names: Mapping[int, Mapping[int, str]] | None = None,
    ) -> None:
        """``state_names``: robot id -> the names its firmware gives its states (robots not in it: the paper's)."""
        self.robot_ids = tuple(robot_ids)
        self._names = [None if state_names is None else state_names.get(robot_id) for robot_id in self.robot_ids]
        self.events: list[Event] = []
        self._state = list(states)
        self._alive = list(alive)
        self._formed = False
        self._read = 0

    def add(self, event: Event) -> None:
        self.events.append(event)

    def observe(
        self,
        step: int,
        states: Sequence[int],
        labels: Sequence[int],
        alive: Sequence[bool],
        formed_step: int | None,
        silenced: frozenset[int] = frozenset(),
    ) -> None:
        """Compare the robots after ``step`` with the step before; ``silenced`` robots died by an injected fault."""
        previous, was_alive, add, named = self._state, self._alive, self.events.append, self._names
        for i, robot_id in enumerate(self.robot_ids):
            state = states[i]
            if state != previous[i]:
                label = labels[i]
                where = "no label" if label == NO_LABEL else f"L{label}"
                add(
                    Event(
                        step,
                        "transition",
                        robot_id,
                        f"R{robot_id} {state_name(previous[i], named[i])} -> {state_name(state, named[i])}, {where}",
                    )
                )
                previous[i] = state
            if was_alive[i] and not alive[i]:
                was_alive[i] = False
                if robot_id not in silenced:
                    add(Event(step, "depleted", robot_id, f"R{robot_id} depleted: its battery ran empty", WARN))
        if not self._formed and formed_step is not None:
            self._formed = True
            add(Event(step, "formed", -1, "pattern formed: every pattern label is in place"))

    def since(self) -> list[Event]:
        """The events added since the last call."""
        fresh = self.events[self._read :]
        self._read = len(self.events)
        return fresh
