"""The Zenoh launcher behind ``swarmfw run --transport zenoh``: one world process and one process per robot.

:func:`run_zenoh` writes the resolved scenario into the output directory, so every child loads exactly that file. It
picks a free loopback port and a fresh run id, so two runs on one machine never share a router or a key. By default it
writes the run's bus credentials too (:mod:`deploy.bus.bus_auth`). It then starts each process as its own OS process, in
its own session (``start_new_session``), the last line once for every robot K = 1..N::

    swarmfw world --run RUN --listen tcp/127.0.0.1:PORT --exit-with-parent --agent-exits-on-stdin --step-lines
                  --scenario OUT/scenario.toml --out OUT --clock C [--credentials FILE] [--rerun SPEC --rerun-every N]
    swarmfw agent --id 0 --station --run RUN --connect tcp/127.0.0.1:PORT --scenario ... [--credentials FILE] --clock C
    swarmfw agent --id K           --run RUN --connect tcp/127.0.0.1:PORT --scenario ... [--credentials FILE] --clock C

On Linux the agents are not started as fresh interpreters but forked, with exactly those command lines, by one warm
zygote process (:mod:`deploy.processes.zygote`) that imported the firmware and the bus code once; they are still this
process's children, signalled and waited for by pid (``swarmfw run --no-zygote`` or ``SWARMFW_ZYGOTE=0``: fresh
interpreters).

Theory of operation. A :class:`Supervisor` watches the children. The world's exit ends the run (0: outputs written). An
agent that dies does not: it is logged, the world stops its robot and goes on, and with ``restart_lost``
(``--restart-lost``) a fresh process takes its place. The supervisor also carries out the schedule's process faults
(SIGKILL, restart, SIGSTOP, SIGCONT, by pid), which the world asks for on its stdout at the step boundary they belong
to. It tells the world on its stdin when an agent process exits unscheduled (:class:`protocol.contract.ProcessExit`
lines): a robot whose liveliness goes away is only silent to the world until then, and lost once its process is gone.
Whatever happens (completion, a crash, Ctrl-C, SIGTERM to the launcher), a ``finally`` sends every child still running
SIGTERM, then SIGKILL after a grace period, by pid, and reaps it: no orphans. Should the launcher itself be killed
outright, the world notices that its parent is gone and stops, and the agents stop when the world's liveliness token
goes away. The agents' report lines (ticks, late ticks) are read from their stdout and added to the summary. Importing
the launcher loads no Zenoh: the children do the work (tests/test_layers.py).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import resource
import secrets
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import IO, Any, cast

from base.errors import SwarmfwError
from deploy.bus.bus_auth import RunCredentials, create_credentials
from deploy.config.scenario import Scenario, agent_ids, check_plugin, dump_scenario
from deploy.experiment import outputs, run_files
from deploy.experiment.summary import AgentExit, AgentReports, LauncherCounts, ZenohSummary, read_summary, zenoh_world
from deploy.processes import zygote as zygotes
from deploy.processes.zygote import AgentStart, ForkedProcess, Zygote, ZygoteError
from protocol.contract import (
    EXIT_BUS_LOST,
    AgentReport,
    ProcessExit,
    loopback_endpoint,
    parse_fault_request,
    parse_report,
    parse_world_step,
)

GRACE_S = 3.0
"""How long a child has between SIGTERM and SIGKILL."""

POLL_S = 0.05
WORLD_STOP_S = 20.0
"""How long a world told to stop (a stalled run) has to write its outputs before it is killed."""
STALL_S = 60.0
"""A world that has said no step for this long while it steps has stalled: the run is stopped (lockstep waits at most
``--deadline-s`` for a lagging agent, real time steps ten times a second)."""
START_S_PER_AGENT = 0.5
"""The world waits at least 60 s, and this long per agent, for every agent to come alive."""
LISTEN_TIMEOUT_S = 60.0
"""How long the world process may take to open its router before the run is given up."""


AGENT_MEMORY_MIB = 40
"""What one agent process needs, with margin (about 32 MiB measured): the capacity check's unit."""


def check_capacity(processes: int) -> None:
    """A one-line error if this machine cannot hold ``processes`` processes (memory, process and file limits)."""
    need_mib = processes * AGENT_MEMORY_MIB
    available_mib = _available_memory_mib()
    if available_mib is not None and need_mib > available_mib:
        raise SwarmfwError(
            f"{processes} processes need about {need_mib / 1024:.1f} GiB; this machine has "
            f"{available_mib / 1024:.1f} GiB available (at most {int(available_mib // AGENT_MEMORY_MIB)} processes)"
        )
    procs_soft, _ = resource.getrlimit(resource.RLIMIT_NPROC)
    if procs_soft != resource.RLIM_INFINITY and processes > procs_soft:
        raise SwarmfwError(f"{processes} processes exceed this user's process limit ({procs_soft}, ulimit -u)")
    files_soft, _ = resource.getrlimit(resource.RLIMIT_NOFILE)
    if files_soft != resource.RLIM_INFINITY and 2 * processes + 64 > files_soft:
        raise SwarmfwError(
            f"{processes} processes need about {2 * processes + 64} open files; the limit is {files_soft} (ulimit -n)"
        )


def _available_memory_mib() -> float | None:
    try:
        for line in Path("/proc/meminfo").read_text(encoding="ascii").splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        return None
    return None


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now (the kernel's choice)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


def new_run_id() -> str:
    """A run id no other run on this machine uses: launcher pid plus random hex."""
    return f"r{os.getpid()}-{secrets.token_hex(4)}"


def swarmfw_command() -> list[str]:
    """How to start a ``swarmfw`` subcommand so that ``ps`` shows ``swarmfw agent --id K``."""
    script = Path(sys.executable).parent / "swarmfw"
    if script.exists():
        return [sys.executable, str(script)]
    which = shutil.which("swarmfw")
    if which is not None:
        return [sys.executable, which]
    return [sys.executable, "-m", "deploy.cli"]


@dataclass(frozen=True)
class RunLayout:
    """Everything the command lines of one run share (``auth``: the run's bus credentials, None for an open bus)."""

    run: str
    port: int
    scenario_path: Path
    out_dir: Path
    clock: str
    auth: RunCredentials | None = None
    stations: int = 1  # agents 0..stations-1 run the station firmware

    @property
    def endpoint(self) -> str:
        return loopback_endpoint(self.port)

    def world_argv(self, *, progress: bool = False, extra: Sequence[str] = ()) -> list[str]:
        argv = [*swarmfw_command(), "world", "--run", self.run, "--listen", self.endpoint, "--exit-with-parent"]
        argv += ["--agent-exits-on-stdin", "--step-lines"]
        argv += ["--scenario", str(self.scenario_path), "--out", str(self.out_dir), "--clock", self.clock]
        if progress:
            argv.append("--progress")
        if self.auth is not None:
            argv += ["--credentials", str(self.auth.world)]
        return [*argv, *extra]

    def monitor_command(self) -> str:
        """The ``swarmfw monitor`` command line that watches this run in a Rerun viewer."""
        login = [] if self.auth is None else ["--credentials", str(self.auth.monitor)]
        argv = ["swarmfw", "monitor", "--run", self.run, "--connect", self.endpoint, *login, "--rerun", "spawn"]
        return shlex.join(argv)

    def agent_argv(self, robot_id: int, extra: Sequence[str] = ()) -> list[str]:
        argv = [*swarmfw_command(), "agent", "--id", str(robot_id)]
        if robot_id < self.stations:
            argv.append("--station")
        argv += ["--run", self.run, "--connect", self.endpoint, "--scenario", str(self.scenario_path)]
        if self.auth is not None:
            argv += ["--credentials", str(self.auth.robot(robot_id))]
        return [*argv, "--clock", self.clock, *extra]


@dataclass
class Child:
    name: str
    popen: subprocess.Popen[bytes] | ForkedProcess  # an agent the zygote forked is a ForkedProcess
    stdout_lines: list[str] = field(default_factory=list)
    reader: threading.Thread | None = None
    on_line: Callable[[str], None] | None = None  # called with each stdout line as it comes (reader thread)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def tell(self, line: str) -> None:
        """Write one line on the child's stdin (a pipe); a child that has gone or closed it is not told."""
        stdin = self.popen.stdin
        if stdin is None:
            return
        with contextlib.suppress(OSError, ValueError):
            stdin.write(line.encode("utf-8") + b"\n")
            stdin.flush()


class ProcessGroup:
    """The processes of one run. :meth:`stop_all` (also on leaving the ``with``) leaves none of them running.

    ``zygote`` (None: :func:`deploy.processes.zygote.wanted`, i.e. unless ``SWARMFW_ZYGOTE=0``): the agents
    (``spawn(..., fork=True)``) are forked by one warm zygote process instead of each starting an interpreter. They
    are this process's children either way, waited for and signalled by pid."""

    def __init__(self, grace_s: float = GRACE_S, *, zygote: bool | None = None) -> None:
        self.children: list[Child] = []
        self._grace_s = grace_s
        self._use_zygote = zygotes.wanted() if zygote is None else zygote and zygotes.available()
        self.zygote: Zygote | None = None

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.stop_all()

    @property
    def pids(self) -> list[int]:
        return [child.pid for child in self.children]

    def spawn(
        self,
        name: str,
        argv: Sequence[str],
        *,
        capture_stdout: bool = False,
        stderr: IO[bytes] | int | None = None,
        env: dict[str, str] | None = None,
        on_line: Callable[[str], None] | None = None,
        pipe_stdin: bool = False,
        fork: bool = False,
    ) -> Child:
        """Start ``argv`` in its own session; with ``capture_stdout`` its stdout lines are kept in memory (and
        handed to ``on_line`` as they come); with ``pipe_stdin`` its stdin is a pipe (:meth:`Child.tell`).

        ``fork``: ``argv`` is a ``swarmfw agent`` command line, which the zygote forks when there is one (an agent
        has no stdin and no ``on_line``: with either, it starts as a fresh interpreter)."""
        if fork and not pipe_stdin and on_line is None:
            return self.spawn_agents([(name, argv)], capture_stdout=capture_stdout, stderr=stderr, env=env)[0]
        popen = subprocess.Popen(
            list(argv),
            stdin=subprocess.PIPE if pipe_stdin else subprocess.DEVNULL,
            stdout=subprocess.PIPE if capture_stdout else subprocess.DEVNULL,
            stderr=stderr,
            start_new_session=True,
            env=env,
        )
        return self._add(name, popen, capture_stdout, on_line)

    def spawn_agents(
        self,
        agents: Sequence[tuple[str, Sequence[str]]],
        *,
        capture_stdout: bool = False,
        stderr: IO[bytes] | int | None = None,
        env: dict[str, str] | None = None,
    ) -> list[Child]:
        """Start each (name, ``swarmfw agent`` argv) as :meth:`spawn` does, stdin ``/dev/null``: forked by the zygote,
        all asked for at once, when there is one (else, or for those it did not start, fresh interpreters)."""
        forked: list[ForkedProcess] = []
        if self._use_zygote and (stderr is None or (isinstance(stderr, int) and stderr >= 0)):
            forked = self._forked([argv for _, argv in agents], capture_stdout, -1 if stderr is None else stderr, env)
        started = zip(agents, forked, strict=False)  # the zygote may have forked only the first ones
        children = [self._add(name, popen, capture_stdout, None) for (name, _), popen in started]
        for name, argv in agents[len(forked) :]:
            children.append(self.spawn(name, argv, capture_stdout=capture_stdout, stderr=stderr, env=env))
        return children

    def _add(
        self,
        name: str,
        popen: subprocess.Popen[bytes] | ForkedProcess,
        capture_stdout: bool,
        on_line: Callable[[str], None] | None,
    ) -> Child:
        child = Child(name, popen, on_line=on_line)
        if capture_stdout:
            child.reader = threading.Thread(target=_read_lines, args=(child,), name=f"{name}-stdout", daemon=True)
            child.reader.start()
        self.children.append(child)
        return child

    def start_zygote(self, env: Mapping[str, str] | None = None, scenario: Path | None = None) -> None:
        """Start the zygote now, if this group forks its agents (its imports then overlap the world's start-up);
        ``scenario``: the run's scenario file, which it reads once for all agents."""
        if self._use_zygote and self.zygote is None:
            self.zygote = Zygote(env, scenario)

    def _forked(
        self, argvs: Sequence[Sequence[str]], capture_stdout: bool, stderr: int, env: Mapping[str, str] | None
    ) -> list[ForkedProcess]:
        """Agents forked by the zygote, in order, with the pipes Popen would give them (``stderr`` -1: this
        process's). Fewer if the zygote is gone: this group then starts fresh interpreters, and says so once."""
        try:
            self.start_zygote(env)
        except OSError as err:
            print(f"swarmfw: cannot start the zygote ({err}); agents start as fresh interpreters", file=sys.stderr)
            self._use_zygote = False
            return []
        assert self.zygote is not None
        starts: list[AgentStart] = []
        ours: list[int] = []  # this process's end of each agent's stdout pipe (-1: /dev/null)
        with contextlib.ExitStack() as theirs:  # the agents' ends: closed here once the zygote has them
            for argv in argvs:
                stdin = os.open(os.devnull, os.O_RDONLY)
                theirs.callback(os.close, stdin)
                stdout_r, stdout_w = os.pipe() if capture_stdout else (-1, os.open(os.devnull, os.O_WRONLY))
                theirs.callback(os.close, stdout_w)
                ours.append(stdout_r)
                command = list(argv)[len(swarmfw_command()) :]
                starts.append(AgentStart(argv, command, stdin, stdout_w, 2 if stderr < 0 else stderr, env))
            try:
                pids = self.zygote.spawn(starts)
            except ZygoteError as err:
                pids = err.started
                print(f"swarmfw: {err}; agents start as fresh interpreters", file=sys.stderr, flush=True)
                self._use_zygote = False
        for fd in ours[len(pids) :]:
            if fd >= 0:
                os.close(fd)
        return [
            ForkedProcess(pid, argv, None, os.fdopen(fd, "rb") if fd >= 0 else None)
            for pid, argv, fd in zip(pids, argvs, ours, strict=False)
        ]

    def first_failed(self, among: Sequence[Child] | None = None) -> Child | None:
        """A child that has exited with a non-zero status or by a signal (an agent told to stop exits with 0)."""
        for child in self.children if among is None else among:
            code = child.popen.poll()
            if code is not None and code != 0:
                return child
        return None

    def wait_all(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for every child to exit by itself; True if they all did."""
        deadline = time.monotonic() + timeout_s
        for child in self.children:
            left = deadline - time.monotonic()
            try:
                child.popen.wait(max(left, 0.0))
            except subprocess.TimeoutExpired:
                return False
        return True

    def stop_all(self) -> None:
        """SIGTERM every child still running, SIGKILL those left after the grace period, reap them all."""
        for child in self.children:
            if child.popen.poll() is None:
                _signal(child.pid, signal.SIGTERM)
                _signal(child.pid, signal.SIGCONT)  # a paused child handles its SIGTERM only once it runs
        deadline = time.monotonic() + self._grace_s
        for child in self.children:
            left = deadline - time.monotonic()
            with contextlib.suppress(subprocess.TimeoutExpired):
                child.popen.wait(max(left, 0.0))
        for child in self.children:
            if child.popen.poll() is None:
                _signal(child.pid, signal.SIGKILL)
        for child in self.children:
            child.popen.wait()
            if child.popen.stdin is not None:
                with contextlib.suppress(OSError):
                    child.popen.stdin.close()
            if child.reader is not None:
                child.reader.join(timeout=1.0)
            if child.popen.stdout is not None:
                child.popen.stdout.close()
        if self.zygote is not None:  # last: it forks restarts until the end
            self.zygote.close(self._grace_s)
            self.zygote = None

    def reports(self) -> list[AgentReport]:
        found = []
        for child in self.children:
            for line in child.stdout_lines:
                report = parse_report(line)
                if report is not None:
                    found.append(report)
        return found


def _read_lines(child: Child) -> None:
    stream = child.popen.stdout
    if stream is None:
        return
    for raw in stream:
        line = raw.decode("utf-8", errors="replace").rstrip("\n")
        child.stdout_lines.append(line)
        if child.on_line is not None:
            child.on_line(line)


def _signal(pid: int, signum: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, signum)


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """Treat SIGTERM like Ctrl-C while a run is up, so that the ``finally`` clauses tear it down."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(_signum: int, _frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def start_run(
    group: ProcessGroup,
    layout: RunLayout,
    robots: int,
    *,
    progress: bool = False,
    world_extra: Sequence[str] = (),
    world_stderr: IO[bytes] | int | None = None,
    agent_extra: Mapping[int, Sequence[str]] | None = None,
    restart_lost: bool = False,
    marks: dict[str, float] | None = None,
) -> tuple[Child, list[Child], Supervisor]:
    """Start the world, then the stations 0..S-1 (S: ``layout.stations``) and the ``robots`` robots after them;
    return (world, agents, their supervisor).

    ``agent_extra`` maps a robot id to arguments appended to that agent's command line. The supervisor carries
    out the fault requests the world prints on stdout and watches the agents (``restart_lost``: restart the dead).
    ``marks`` gets the ``time.monotonic()`` at which the world listened (``listening``) and every agent was started
    (``started``).
    """
    env = dict(os.environ)
    env.setdefault("RERUN_ANALYTICS", "0")
    supervisor = Supervisor(group, layout, env, restart_lost=restart_lost)
    world = group.spawn(
        "world",
        layout.world_argv(progress=progress, extra=world_extra),
        stderr=world_stderr,
        capture_stdout=True,
        on_line=supervisor.on_world_line,
        pipe_stdin=True,
    )
    supervisor.world = world
    group.start_zygote(env, layout.scenario_path)  # it imports the firmware while the world opens its router
    wait_listening(world, layout.port)
    marks = {} if marks is None else marks
    marks["listening"] = time.monotonic()
    extra = agent_extra or {}
    agents = supervisor.spawn_agents({rid: extra.get(rid, ()) for rid in range(layout.stations + robots)})
    marks["started"] = time.monotonic()
    return world, agents, supervisor


def wait_listening(world: Child, port: int, timeout_s: float = LISTEN_TIMEOUT_S) -> None:
    """Block until the world's router accepts TCP connections on ``port`` (agents then connect at once)."""
    deadline = time.monotonic() + timeout_s
    while True:
        code = world.popen.poll()
        if code is not None:
            raise SwarmfwError(f"the world process exited before listening (exit status {code})")
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return
        except OSError:
            if time.monotonic() > deadline:
                raise SwarmfwError(f"the world process did not listen on port {port} within {timeout_s:g} s") from None
            time.sleep(POLL_S)


class Supervisor:
    """Keeps a run going whatever happens to its agent processes.

    It carries out the world's fault requests (:func:`protocol.contract.parse_fault_request` lines on the world's
    stdout): SIGKILL, a fresh process with the same command line, SIGSTOP, SIGCONT, each by pid. An agent that exits
    unscheduled is logged and the run goes on (the world stops its robot); with ``restart_lost`` it is started again, as
    a supervisor would. Either way the world hears of the exit on its stdin first
    (:class:`protocol.contract.ProcessExit`), so that it counts the robot lost. Every process it starts joins the run's
    :class:`ProcessGroup`, so the teardown stops it by pid like the others.
    """

    def __init__(
        self, group: ProcessGroup, layout: RunLayout, env: dict[str, str], *, restart_lost: bool = False
    ) -> None:
        self._group = group
        self._layout = layout
        self._env = env
        self._restart_lost = restart_lost
        self._lock = threading.Lock()
        self.agents: dict[int, Child] = {}
        self.world: Child | None = None  # told of every unscheduled agent exit on its stdin
        self._expected: set[int] = set()  # pids killed on purpose
        self._noticed: set[int] = set()  # pids whose exit was already dealt with
        self.exited: list[AgentExit] = []  # unscheduled exits: robot, exit status
        self.restarted_lost = 0
        self.requests: Counter[str] = Counter()
        self.world_step: int | None = None  # the step the world last said it was at
        self._world_step_s = 0.0  # when (time.monotonic)
        self.world_done = False  # its steps are over: it writes its outputs

    def spawn_agent(self, robot_id: int, extra: Sequence[str] = ()) -> Child:
        return self.spawn_agents({robot_id: extra})[0]

    def spawn_agents(self, extras: Mapping[int, Sequence[str]]) -> list[Child]:
        """Start the agents ``extras`` names (each with those extra arguments), all asked for at once."""
        batch = [(f"agent {rid}", self._layout.agent_argv(rid, extra)) for rid, extra in extras.items()]
        children = self._group.spawn_agents(batch, capture_stdout=True, env=self._env)
        self.agents.update(zip(extras, children, strict=True))
        return children

    def on_world_line(self, line: str) -> None:
        """A line of the world's stdout (reader thread): carry out a fault request, or note the step it is at."""
        step = parse_world_step(line)
        if step is not None:
            with self._lock:
                if isinstance(step, int):
                    self.world_step, self._world_step_s = step, time.monotonic()
                else:
                    self.world_done = True
            return
        request = parse_fault_request(line)
        if request is None:
            return
        action, robot_id = request
        with self._lock:
            child = self.agents.get(robot_id)
            self.requests[action] += 1
            if action in ("kill", "restart") and child is not None and child.popen.poll() is None:
                self._expected.add(child.pid)
                _signal(child.pid, signal.SIGKILL)
                child.popen.wait()
            if action == "restart":
                self.spawn_agent(robot_id)
            elif action == "pause" and child is not None:
                _signal(child.pid, signal.SIGSTOP)
            elif action == "resume" and child is not None:
                _signal(child.pid, signal.SIGCONT)

    def poll(self) -> None:
        """Notice agents that exited unscheduled; restart them when asked to."""
        with self._lock:
            for robot_id, child in list(self.agents.items()):
                code = child.popen.poll()
                if code is None or child.pid in self._noticed or child.pid in self._expected:
                    continue
                self._noticed.add(child.pid)
                if self.world is not None:  # the world counts a robot lost only once its process is gone
                    self.world.tell(ProcessExit(robot_id, child.pid, code).line())
                if code == 0:  # told to stop (the world is done): not news
                    continue
                self.exited.append({"robot": robot_id, "status": code})
                if code == EXIT_BUS_LOST:  # its session lost the world: the world ends the run, the launcher says why
                    continue
                what = f"signal {-code}" if code < 0 else f"status {code}"
                print(f"swarmfw: agent {robot_id} exited ({what}); the run goes on", file=sys.stderr, flush=True)
                if self._restart_lost:
                    self.spawn_agent(robot_id)
                    self.restarted_lost += 1

    def stalled(self, stall_s: float) -> int | None:
        """The step the world has been at for more than ``stall_s`` while stepping; None if it is not stalled
        (or has not started stepping, or is done)."""
        with self._lock:
            if self.world_step is None or self.world_done or time.monotonic() - self._world_step_s <= stall_s:
                return None
            return self.world_step

    def summary(self) -> LauncherCounts:
        return {
            "agents_exited": self.exited,
            "agents_restarted_lost": self.restarted_lost,
            "fault_requests": dict(sorted(self.requests.items())),
        }


class WorldStalled(SwarmfwError):
    """The world said no step for longer than the stall bound while stepping (:meth:`Supervisor.stalled`)."""

    def __init__(self, step: int, stall_s: float) -> None:
        super().__init__(f"stalled: the world said no step for {stall_s:g} s after step {step}")
        self.step = step


def supervise(world: Child, supervisor: Supervisor, stall_s: float = STALL_S) -> int:
    """Return the world's exit status once it has exited with 0, or with ``EXIT_BUS_LOST`` (it ended the run, its
    summary marked incomplete, as an agent lost its bus session); raise :class:`SwarmfwError` if the world failed,
    :class:`WorldStalled` if it stalled while stepping (it is still running then). Agents that die do not end the
    run."""
    while True:
        code = world.popen.poll()
        if code is not None:
            supervisor.poll()
            if code not in (0, EXIT_BUS_LOST):
                raise SwarmfwError(f"the world process failed (exit status {code}); see its messages above")
            return code
        supervisor.poll()
        step = supervisor.stalled(stall_s)
        if step is not None:
            raise WorldStalled(step, stall_s)
        time.sleep(POLL_S)


def stop_world(world: Child, wait_s: float = WORLD_STOP_S) -> None:
    """SIGTERM (and SIGCONT: a paused process handles it only once it runs) to the world, and wait up to ``wait_s``
    for it to write its outputs and exit; the group's teardown kills it after that."""
    if world.popen.poll() is None:
        _signal(world.pid, signal.SIGTERM)
        _signal(world.pid, signal.SIGCONT)
        with contextlib.suppress(subprocess.TimeoutExpired):
            world.popen.wait(wait_s)


def stalled_summary(
    path: Path, stall: WorldStalled, reports: Sequence[AgentReport], launcher: LauncherCounts, secure: bool
) -> None:
    """After a stall: the summary the world wrote when told to stop, with the agents' and the launcher's counts as
    any run's and marked with the stall; or, if it wrote none (it was killed), what the launcher knows: incomplete,
    why, the last step the world said it was at."""
    try:
        whole = run_summary(path, reports, launcher, secure)
    except SwarmfwError:  # none, or not a whole one
        summary: dict[str, Any] = {"complete": False, "stop_reason": str(stall), "steps_done": stall.step}
        outputs.write_summary(path, cast(ZenohSummary, summary))
        return
    whole["complete"], whole["stop_reason"] = False, str(stall)
    outputs.write_summary(path, whole)


def run_summary(path: Path, reports: Sequence[AgentReport], launcher: LauncherCounts, secure: bool) -> ZenohSummary:
    """The world's summary at ``path`` with the agents' reports and the launcher's counts added (not written)."""
    return {**zenoh_world(read_summary(path)), **agent_reports(reports), "launcher": launcher, "bus_auth": secure}


def stopped_early(step: int, steps: int, reason: object, out_dir: Path) -> SwarmfwError:
    """The one line a run the machine could not hold ends with."""
    return SwarmfwError(
        f"the run stopped at step {step} of {steps}: {reason}; what was recorded is in {out_dir} (summary marked "
        "incomplete)"
    )


def write_scenario(scenario: Scenario, path: Path) -> None:
    """Write the resolved scenario where the children read it."""
    path.write_text(dump_scenario(scenario), encoding="utf-8")


def agent_reports(reports: Sequence[AgentReport]) -> AgentReports:
    """The agents' own counts (ticks, late ticks, CPU and firmware seconds, all agents together), for the summary."""
    ticks = sum(report.ticks for report in reports)
    late = sum(report.late_ticks for report in reports)
    rejected: Counter[str] = Counter()
    radio: Counter[str] = Counter()
    outputs_rejected: Counter[str] = Counter()
    for report in reports:
        rejected.update(report.rejected)
        radio.update(report.radio_rejected)
        outputs_rejected.update(report.firmware_rejected)
    return {
        "agent_reports": len(reports),
        "agent_ticks": ticks,
        "agent_late_ticks": late,
        "agent_late_fraction": late / ticks if ticks else 0.0,
        "agent_cpu_s": round(sum(report.cpu_s for report in reports), 3),
        "agent_firmware_s": round(sum(report.firmware_s for report in reports), 3),
        "agent_stop_reasons": dict(sorted(Counter(report.stop_reason for report in reports).items())),
        "agent_rejected": dict(sorted(rejected.items())),
        "codec_rejected": dict(sorted(radio.items())),  # radio frames the firmwares dropped, by reason
        "firmware_rejected": dict(sorted(outputs_rejected.items())),  # a plug-in's outputs dropped, by reason
    }


def run_zenoh(
    scenario: Scenario,
    out_dir: Path,
    progress: bool = False,
    *,
    clock: str | None = None,
    world_extra: Sequence[str] = (),
    on_start: Callable[[Sequence[int]], None] | None = None,
    rerun: str | None = None,
    rerun_every: int = 1,
    agent_extra: Mapping[int, Sequence[str]] | None = None,
    secure: bool = True,
    zygote: bool | None = None,
    timings: dict[str, float] | None = None,
    stall_s: float = STALL_S,
) -> ZenohSummary:
    """Run ``scenario`` with every robot its own process over Zenoh; return the summary (also in summary.json).

    ``secure`` (the default) gives the run fresh per-process credentials and the router's access control
    (:mod:`deploy.bus.bus_auth`, files in ``OUT/bus-auth/``); without it the bus is open to anyone on loopback.

    ``clock`` overrides the scenario's; ``world_extra`` is appended to the world's command line; ``on_start`` is
    called with the pids of every process of the run once they are all started. ``rerun`` (a ``--rerun`` SPEC)
    has the world process show the run in Rerun, every ``rerun_every`` steps; ``agent_extra`` maps a robot id to
    arguments appended to that agent's command line. ``zygote`` False starts every agent as a fresh interpreter
    (None: unless ``SWARMFW_ZYGOTE=0``, a zygote forks them; :mod:`deploy.processes.zygote`). ``timings`` gets the
    seconds from this call until the world listened (``listening_s``; its first step follows once every agent is
    alive, ``start_wait_s`` later) and until every agent process was started (``started_s``). A world that says no
    step for ``stall_s`` while it steps is stopped, and the run ends with one line (:class:`WorldStalled`).
    """
    called = time.monotonic()
    out_dir = Path(out_dir)
    agents = agent_ids(scenario)
    check_capacity(len(agents) + 1)
    check_plugin(scenario)  # a bad plug-in is one line before any process starts
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / run_files.SCENARIO_FILE).touch()
    except OSError as err:
        raise SwarmfwError(f"cannot write outputs to {out_dir}: {err.strerror or err}") from None
    scenario_path = out_dir / run_files.SCENARIO_FILE
    if clock is not None:
        scenario = dataclasses.replace(scenario, clock=clock)
    scenario = dataclasses.replace(scenario, transport="zenoh")
    write_scenario(scenario, scenario_path)
    run = new_run_id()
    auth = create_credentials(run, agents, out_dir) if secure else None
    layout = RunLayout(run, free_port(), scenario_path, out_dir, scenario.clock, auth, len(agents) - scenario.robots)
    # many agent processes take a while to start on a small machine; world_extra may still override this
    start_timeout_s = max(60.0, START_S_PER_AGENT * len(agents))
    viz_args = [] if rerun is None else ["--rerun", rerun, "--rerun-every", str(rerun_every)]
    world_extra = ["--start-timeout-s", f"{start_timeout_s:g}", *viz_args, *world_extra]
    summary_path = out_dir / run_files.SUMMARY_FILE
    summary_path.unlink(missing_ok=True)
    marks: dict[str, float] = {}
    with _sigterm_raises(), ProcessGroup(zygote=zygote) as group:
        world, _, supervisor = start_run(
            group,
            layout,
            scenario.robots,
            progress=progress,
            world_extra=world_extra,
            agent_extra=agent_extra,
            restart_lost=scenario.restart_lost,
            marks=marks,
        )
        if timings is not None:
            timings.update({f"{name}_s": round(mark - called, 3) for name, mark in marks.items()})
        print(f"swarmfw run: watch it live with: {layout.monitor_command()}", file=sys.stderr, flush=True)
        if on_start is not None:
            on_start(group.pids)
        try:
            world_status = supervise(world, supervisor, stall_s)
        except WorldStalled as stall:
            stop_world(world)  # told to stop, it writes what it recorded if it still can
            group.stop_all()
            stalled_summary(summary_path, stall, group.reports(), supervisor.summary(), secure)
            raise stopped_early(stall.step, scenario.steps, stall, out_dir) from None
        group.wait_all(GRACE_S)  # agents leave on the world's stop; give them time to report
    if not summary_path.exists():
        raise SwarmfwError(f"the world process wrote no {summary_path}")
    summary = run_summary(summary_path, group.reports(), supervisor.summary(), secure)
    outputs.write_summary(summary_path, summary)
    if world_status == EXIT_BUS_LOST:
        raise stopped_early(summary["steps_done"], scenario.steps, summary.get("stop_reason"), out_dir)
    return summary
