"""What the launcher, the world process and the agent processes agree on, in one small module without Zenoh.

The key expressions live in :mod:`protocol.keys`; the other conventions the processes of a Zenoh run share live here.
They are the payload the world puts on ``keys.control`` when a run is over, and the one-line report an agent prints on
stdout when it stops, which the launcher merges into the summary. The report's ``radio_rejected`` are the firmware's
rejected radio frames by reason (:func:`radio_rejected`); an in-process run adds them up into the summary's
``codec_rejected``. Also here are the default wall-clock length of a real-time tick and the loopback endpoint a launched
run listens on. So are the request lines the world prints for the launcher to carry out a fault on an agent process
(kill, restart, pause, resume), and the lines the launcher writes on the world's stdin when an agent process it started
has exited by itself (robot, pid, exit status): only then is a robot whose liveliness went away gone. An agent that lost
its bus session exits with :data:`EXIT_BUS_LOST`, and the world then ends the run. While it steps, the world prints the
step it is at about once a second (:func:`world_step_line`): the launcher stops a world that has stalled. The launcher
takes these from here, never from the process modules, so importing it loads no Zenoh (tests/test_layers.py).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import Any

PERIOD_S = 0.1
"""One control tick of wall-clock time in real-time mode, unless the scenario's ``world.step_s`` says otherwise."""

STOP_PAYLOAD = b"stop"
"""What the world publishes on ``keys.control`` when a run is over."""

FAULT_REQUEST_PREFIX = "swarmfw-fault-request "
"""A line on the world's stdout asking the launcher to act on an agent process: kill, restart, pause, resume."""

FAULT_ACTIONS = ("kill", "restart", "pause", "resume")

AGENT_EXIT_PREFIX = "swarmfw-agent-exit "
"""A line on the world's stdin: an agent process the launcher started has exited (robot, pid, exit status)."""

EXIT_BUS_LOST = 3
"""The exit status of a process whose bus session lost the run: an agent that gave up on the world's liveliness
token before the world said stop, and the world, which then ends the run (summary marked incomplete). On one machine
that is overload (processes starved past the Zenoh lease); a robot's death is a fault of the schedule, never this."""

WORLD_STEP_PREFIX = "swarmfw-world-step "
"""A line on the world's stdout while it steps, about once a second: the step it is at (the launcher's sign of life
from the step loop itself: a world that prints none for long has stalled). ``swarmfw-world-step done`` once the steps
are over (it then writes its outputs, which may take a while)."""

WORLD_STEPS_DONE = "done"

REPORT_PREFIX = "swarmfw-agent-report "
"""An agent's last stdout line starts with this, followed by its :class:`AgentReport` as JSON."""


@dataclass
class AgentReport:
    """What one firmware process did: printed as its last line on stdout."""

    robot_id: int
    clock: str
    ticks: int = 0
    late_ticks: int = 0
    decode_errors: int = 0
    rejected: dict[str, int] = dataclasses.field(default_factory=dict)  # envelopes dropped, by reason
    radio_rejected: dict[str, int] = dataclasses.field(default_factory=dict)  # radio frames the firmware dropped
    firmware_rejected: dict[str, int] = dataclasses.field(default_factory=dict)  # a plug-in's outputs dropped
    cpu_s: float = 0.0  # process CPU time from the first sensor envelope to the stop
    firmware_s: float = 0.0  # wall time inside Firmware.tick
    stop_reason: str = ""

    def line(self) -> str:
        return REPORT_PREFIX + json.dumps(dataclasses.asdict(self), sort_keys=True)


def radio_rejected(controller: object) -> dict[str, int]:
    """The radio frames a controller's codec rejected, by reason (``RemoteProtocolError.reason``): the firmware's
    ``stats.rejected``; empty for a controller that keeps no such stats (a test double)."""
    rejected = getattr(getattr(controller, "stats", None), "rejected", None)
    return dict(rejected) if isinstance(rejected, dict) else {}


def fault_request_line(action: str, robot_id: int) -> str:
    """``swarmfw-fault-request {"action": "kill", "robot": 3}``."""
    if action not in FAULT_ACTIONS:
        raise ValueError(f"unknown fault action {action!r}")
    return FAULT_REQUEST_PREFIX + json.dumps({"action": action, "robot": robot_id}, sort_keys=True)


def parse_fault_request(line: str) -> tuple[str, int] | None:
    """(action, robot) of a fault request line, or None if the line is not one."""
    if not line.startswith(FAULT_REQUEST_PREFIX):
        return None
    try:
        fields = json.loads(line[len(FAULT_REQUEST_PREFIX) :])
        action, robot = fields["action"], fields["robot"]
    except (ValueError, TypeError, KeyError):
        return None
    if action not in FAULT_ACTIONS or not isinstance(robot, int) or isinstance(robot, bool):
        return None
    return action, robot


@dataclass(frozen=True)
class ProcessExit:
    """An agent process that exited unscheduled: its robot, its pid, its exit status (negative: the signal)."""

    robot: int
    pid: int
    status: int

    def line(self) -> str:
        """``swarmfw-agent-exit {"pid": 4242, "robot": 3, "status": -9}``."""
        return AGENT_EXIT_PREFIX + json.dumps(dataclasses.asdict(self), sort_keys=True)


def world_step_line(step: int | None) -> str:
    """``swarmfw-world-step 120``; ``swarmfw-world-step done`` for None (the steps are over)."""
    return WORLD_STEP_PREFIX + (WORLD_STEPS_DONE if step is None else str(step))


def parse_world_step(line: str) -> int | str | None:
    """The step in a world step line, ``"done"`` once the steps are over, or None if the line is not one."""
    if not line.startswith(WORLD_STEP_PREFIX):
        return None
    value = line[len(WORLD_STEP_PREFIX) :].strip()
    if value == WORLD_STEPS_DONE:
        return value
    return int(value) if value.isdigit() else None


def parse_agent_exit(line: str) -> ProcessExit | None:
    """The agent exit in a line of the world's stdin, or None if the line is not one."""
    if not line.startswith(AGENT_EXIT_PREFIX):
        return None
    try:
        fields = json.loads(line[len(AGENT_EXIT_PREFIX) :])
        values = fields["robot"], fields["pid"], fields["status"]
    except (ValueError, TypeError, KeyError):
        return None
    if not all(isinstance(value, int) and not isinstance(value, bool) for value in values):
        return None
    return ProcessExit(*values)


def loopback_endpoint(port: int) -> str:
    """``tcp/127.0.0.1:PORT``: where a launcher run's world listens and its agents connect."""
    return f"tcp/127.0.0.1:{port}"


def parse_report(line: str) -> AgentReport | None:
    """The report in one line of an agent's stdout, or ``None`` if the line is not a report."""
    if not line.startswith(REPORT_PREFIX):
        return None
    try:
        fields: dict[str, Any] = json.loads(line[len(REPORT_PREFIX) :])
        return AgentReport(**fields)
    except (ValueError, TypeError):
        return None
