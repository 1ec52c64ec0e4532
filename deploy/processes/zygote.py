"""The zygote: a warm parent that forks ``swarmfw agent`` processes with the firmware and the bus code imported once.

A fresh interpreter per agent imports the compiled firmware, Zenoh's bindings, msgpack and the shell on its own, and
holds a private copy of every module object it made. The zygote (as Android's starts its apps) imports them once,
freezes its heap out of the garbage collector's reach (:func:`gc.freeze`, so that collections and refcount updates of
old objects do not write to the pages the children share), and forks each agent from there: the children share those
pages copy-on-write, and an agent starts without importing anything.

Theory of operation. The launcher (:class:`Zygote`, in the launcher's process) starts ``python -m
deploy.processes.zygote`` with one end of a ``SOCK_SEQPACKET`` socket pair. It asks for an agent with one message: the
``swarmfw agent`` arguments, the command line to show, the environment and the working directory, and the three file
descriptors that become the child's stdin, stdout and stderr (``SCM_RIGHTS``), so the launcher reads the agent's
stdout from a pipe of its own exactly as from a :class:`subprocess.Popen`. The zygote forks twice: the middle process
exits at once, so the agent is orphaned and the launcher, a child subreaper (``PR_SET_CHILD_SUBREAPER``), becomes
its parent. The launcher therefore waits for its agents, reads their exit status and signals them by pid as it does
the processes it starts itself (:class:`ForkedProcess`), and ``ps`` shows them as its children. The agent starts a
session of its own (``setsid``, as ``start_new_session``), takes the environment and directory it was given, shows
the ``swarmfw agent --id K ...`` command line it would have had (written over the zygote's argument area, which the
zygote is started with room for), and runs :func:`deploy.processes.agent.main` as ``swarmfw agent`` does; when it
returns, the interpreter exits normally (``atexit``, flushing, the same exit status).

Zenoh's runtime threads must never be forked: the zygote imports Zenoh's bindings (which start no thread) but never
opens a session, and stays single-threaded; each agent opens its own session after the fork. Forking needs Linux
(the subreaper, ``/proc``); elsewhere, or with ``SWARMFW_ZYGOTE=0`` or ``swarmfw run --no-zygote``, agents start as
fresh interpreters. The zygote exits when the launcher closes its end of the socket (or dies).
"""

from __future__ import annotations

import argparse
import array
import contextlib
import ctypes
import gc
import json
import os
import select
import signal
import socket
import subprocess
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from base.errors import run_command

ENV = "SWARMFW_ZYGOTE"
"""``SWARMFW_ZYGOTE=0`` starts every agent as a fresh interpreter."""
TITLE_ROOM = 4096
"""Bytes of command line the zygote is started with, so that each agent can show its own ``swarmfw agent ...``."""
MESSAGE_MAX = 1 << 20
PR_SET_CHILD_SUBREAPER = 36
PRELOAD = ("deploy.processes.agent", "agent.firmware", "agent.forest_firmware")
"""What an agent process imports: the shell (Zenoh's bindings, msgpack, the bus code) and both firmwares."""
START_TIMEOUT_S = 60.0
"""How long the zygote may take to import everything and answer its first request."""
STOP_GRACE_S = 3.0


def available() -> bool:
    """Whether this platform can fork agents from a zygote (Linux: fork, SCM_RIGHTS, a subreaper, ``/proc``)."""
    return sys.platform == "linux" and hasattr(os, "fork") and hasattr(socket, "send_fds")


def wanted(env: Mapping[str, str] | None = None) -> bool:
    """The default: the zygote where :func:`available`, unless ``SWARMFW_ZYGOTE=0``."""
    return (os.environ if env is None else env).get(ENV, "1").strip() != "0" and available()


WINDOW = 32
"""Requests the launcher sends before it reads their answers: the zygote forks the next agents while the earlier
ones start (one request at a time, each waited for, took 15-25 ms an agent on a loaded machine)."""


class ZygoteError(RuntimeError):
    """The zygote is gone or refused a request (the launcher then starts agents as fresh interpreters); ``started``:
    the pids of the agents of the batch it did fork."""

    def __init__(self, message: str, started: Sequence[int] = ()) -> None:
        super().__init__(message)
        self.started = list(started)


@dataclass(frozen=True)
class AgentStart:
    """One agent to fork: it runs ``swarmfw`` ``command`` (``["agent", ...]``), shows ``argv`` as its command line
    and has the three descriptors as its stdin, stdout and stderr (``env`` None: this process's environment)."""

    argv: Sequence[str]
    command: Sequence[str]
    stdin: int
    stdout: int
    stderr: int
    env: Mapping[str, str] | None = None


# --- the launcher's side ---------------------------------------------------------------------------------------------


class ForkedProcess:
    """An agent the zygote forked, now a child of this process: the part of :class:`subprocess.Popen` the launcher
    uses (``pid``, ``returncode``, ``poll``, ``wait``, ``send_signal``, the pipes)."""

    def __init__(self, pid: int, argv: Sequence[str], stdin: IO[bytes] | None, stdout: IO[bytes] | None) -> None:
        self.pid = pid
        self.args = list(argv)
        self.stdin = stdin
        self.stdout = stdout
        self.stderr: IO[bytes] | None = None
        self.returncode: int | Any = None  # None while it runs; typed as Popen's, so callers treat both alike
        self._lock = threading.Lock()
        self._pidfd: int | None = None
        with contextlib.suppress(OSError, AttributeError):  # no pidfd: wait() polls instead
            self._pidfd = os.pidfd_open(pid)

    def poll(self) -> int | None:
        with self._lock:
            if self.returncode is None:
                try:
                    done, status = os.waitpid(self.pid, os.WNOHANG)
                except ChildProcessError:  # not ours to wait for: it was never reparented here
                    done, status = self.pid, 255 << 8
                if done == self.pid:
                    self.returncode = os.waitstatus_to_exitcode(status)
                    if self._pidfd is not None:
                        os.close(self._pidfd)
                        self._pidfd = None
            return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        deadline = None if timeout is None else time.monotonic() + timeout
        while (code := self.poll()) is None:
            left = 0.05 if deadline is None else min(deadline - time.monotonic(), 0.05)
            if left <= 0.0:
                raise subprocess.TimeoutExpired(self.args, timeout or 0.0)
            pidfd = self._pidfd
            if pidfd is None:
                time.sleep(min(left, 0.01))
            else:
                with contextlib.suppress(OSError, ValueError):  # closed by a concurrent poll: look again
                    select.select([pidfd], [], [], left)
        return code

    def send_signal(self, signum: int) -> None:
        if self.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signum)


_subreaper_lock = threading.Lock()
_subreaper_users = 0


def _subreaper(on: bool) -> None:
    """Make this process the parent of the zygote's orphans while any :class:`Zygote` is up (counted)."""
    global _subreaper_users
    with _subreaper_lock:
        _subreaper_users += 1 if on else -1
        if _subreaper_users == (1 if on else 0):
            libc = ctypes.CDLL(None, use_errno=True)
            if libc.prctl(PR_SET_CHILD_SUBREAPER, int(on), 0, 0, 0) != 0:
                raise OSError(ctypes.get_errno(), "prctl(PR_SET_CHILD_SUBREAPER)")


class Zygote:
    """The launcher's handle of one zygote process: :meth:`spawn` an agent, :meth:`close` to stop it."""

    def __init__(self, env: Mapping[str, str] | None = None, scenario: Path | None = None) -> None:
        self._lock = threading.Lock()
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self._sock: socket.socket | None = ours
        _subreaper(True)
        self._subreaper = True
        fd = str(theirs.fileno())
        argv = [sys.executable, "-P", "-m", "deploy.processes.zygote", "--fd", fd]
        argv += [] if scenario is None else ["--scenario", str(scenario)]
        argv.append(" " * TITLE_ROOM)
        try:
            self.popen = subprocess.Popen(
                argv,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                pass_fds=[theirs.fileno()],
                start_new_session=True,
                env=None if env is None else dict(env),
            )
        except BaseException:
            self.close()
            raise
        finally:
            theirs.close()

    @property
    def pid(self) -> int:
        return self.popen.pid

    def spawn(self, starts: Sequence[AgentStart]) -> list[int]:
        """Fork an agent for each of ``starts``; their pids in order, each by then a child of this process."""
        pids: list[int] = []
        with self._lock:
            sock = self._sock
            if sock is None:
                raise ZygoteError("the zygote is stopped")
            sock.settimeout(START_TIMEOUT_S)  # the first answer waits for the zygote's imports
            for first in range(0, len(starts), WINDOW):
                window = starts[first : first + WINDOW]
                try:
                    for start in window:
                        socket.send_fds(sock, [_request(start)], [start.stdin, start.stdout, start.stderr])
                    for _ in window:
                        pids.append(self._answer(sock.recv(MESSAGE_MAX), pids))
                except OSError as err:
                    raise ZygoteError(f"the zygote is gone ({err})", pids) from None
        return pids

    def _answer(self, reply: bytes, pids: list[int]) -> int:
        if not reply:
            raise ZygoteError(f"the zygote is gone (exit status {self.popen.poll()})", pids)
        answer: dict[str, Any] = json.loads(reply)
        if "pid" not in answer:
            raise ZygoteError(f"the zygote could not start an agent: {answer.get('error')}", pids)
        return int(answer["pid"])

    def close(self, grace_s: float = STOP_GRACE_S) -> None:
        """Stop the zygote (its agents run on): close its socket, SIGKILL it by pid after ``grace_s``, reap it."""
        with self._lock:
            if self._sock is not None:
                self._sock.close()
                self._sock = None
        popen = getattr(self, "popen", None)
        if popen is not None:
            try:
                popen.wait(grace_s)
            except subprocess.TimeoutExpired:
                popen.kill()
                popen.wait()
        if self._subreaper:
            self._subreaper = False
            _subreaper(False)


def _request(start: AgentStart) -> bytes:
    env = dict(os.environ if start.env is None else start.env)
    request = {"command": list(start.command), "title": list(start.argv), "env": env, "cwd": os.getcwd()}
    return json.dumps(request).encode("utf-8")


# --- the zygote's side -----------------------------------------------------------------------------------------------


def set_title(argv: Sequence[str]) -> None:
    """Show ``argv`` as this process's command line (``/proc/PID/cmdline``, ``ps``), cut to the room there is.

    The kernel reads the command line from the process's argument area (``arg_start``..``arg_end`` in
    ``/proc/self/stat``); the interpreter has copied its arguments out of it, so it may be written over. The area
    keeps its last byte 0, so that the kernel shows exactly the area (the rest is padding: empty arguments)."""
    try:
        fields = Path("/proc/self/stat").read_text(encoding="ascii").rsplit(")", 1)[1].split()
        start, end = int(fields[45]), int(fields[46])  # fields 48 and 49 of proc(5), counted from the state (3)
    except (OSError, ValueError, IndexError):
        return
    size = end - start
    if size <= 1:
        return
    text = "\0".join(argv).encode("utf-8", errors="replace")[: size - 1]
    ctypes.memmove(start, text.ljust(size, b"\0"), size)


def _become(request: Mapping[str, Any], fds: Sequence[int]) -> None:
    """In the forked agent: its own session, descriptors, environment, directory and command line."""
    os.setsid()
    for target, fd in enumerate(fds):
        os.dup2(fd, target)
    for fd in fds:
        if fd > 2:
            os.close(fd)
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])
    title: list[str] = request["title"]
    set_title(title)
    sys.argv = title[1:]
    # the import path of `python SCRIPT` (its real directory first) or `python -m MODULE` (the working directory);
    # the zygote itself runs with -P, so that no directory of its own start leads the path
    if len(title) > 1:
        sys.path.insert(0, os.getcwd() if title[1] == "-m" else os.path.dirname(os.path.realpath(title[1])))


def serve(sock: socket.socket) -> Mapping[str, Any] | None:
    """Fork an agent for each request until the launcher closes the socket (None); in a forked agent, its request.

    Requests that wait are read and forked before the earlier ones are answered, so that the middle processes run
    side by side; the answers go back in the order of the requests."""
    pending: deque[tuple[int, int] | str] = deque()  # (middle pid, its pid pipe) or an error, in request order
    while True:
        if len(pending) >= WINDOW:
            _answer(sock, pending.popleft())
            continue
        try:
            flags = socket.MSG_DONTWAIT if pending else 0
            message, fds = _receive(sock, flags)
        except BlockingIOError:
            _answer(sock, pending.popleft())
            continue
        except ConnectionError:
            message, fds = b"", []
        if not message:
            while pending:
                with contextlib.suppress(OSError):
                    _answer(sock, pending.popleft())
            return None
        request = json.loads(message)
        if len(fds) != 3 or request.get("command", [None])[0] != "agent":
            for fd in fds:
                os.close(fd)
            pending.append("a request is an agent command line and three descriptors")
            continue
        forked = _fork(sock, request, fds)
        if isinstance(forked, tuple):
            pending.append(forked)
        else:
            return forked


def _receive(sock: socket.socket, flags: int) -> tuple[bytes, list[int]]:
    """One request and its descriptors (``socket.recv_fds`` would drop ``flags``: Python 3.11 does not pass them on)."""
    fds = array.array("i")
    message, ancillary, _flags, _address = sock.recvmsg(MESSAGE_MAX, socket.CMSG_LEN(3 * fds.itemsize), flags)
    for level, kind, data in ancillary:
        if level == socket.SOL_SOCKET and kind == socket.SCM_RIGHTS:
            fds.frombytes(data[: len(data) - len(data) % fds.itemsize])
    return message, list(fds)


def _fork(sock: socket.socket, request: Mapping[str, Any], fds: Sequence[int]) -> tuple[int, int] | Mapping[str, Any]:
    """Fork the middle process, which forks the agent and exits: (the middle's pid, the pipe it writes the agent's
    pid to) in the zygote; the request in the agent."""
    pid_r, pid_w = os.pipe()
    middle = os.fork()
    if middle == 0:
        os.close(pid_r)
        try:
            child = os.fork()
            if child == 0:
                os.close(pid_w)
                sock.close()
                _become(request, fds)
                return request
            os.write(pid_w, str(child).encode("ascii"))
        except BaseException:
            traceback.print_exc()
            os._exit(1)
        os._exit(0)
    os.close(pid_w)
    for fd in fds:
        os.close(fd)
    return middle, pid_r


def _answer(sock: socket.socket, forked: tuple[int, int] | str) -> None:
    """Reap the middle process (its agent is then the launcher's child) and send the agent's pid back."""
    if isinstance(forked, str):
        sock.send(json.dumps({"error": forked}).encode("utf-8"))
        return
    middle, pid_r = forked
    os.waitpid(middle, 0)
    pid_text = os.read(pid_r, 32)  # written before the middle exited (no waiting for the agent to close its end)
    os.close(pid_r)
    reply = {"pid": int(pid_text)} if pid_text else {"error": "the fork failed"}
    sock.send(json.dumps(reply).encode("utf-8"))


def run_agent(command: Sequence[str]) -> int:
    """``swarmfw agent ARGS`` as :func:`deploy.cli.main` runs it: a user error is one line and exit status 2."""
    from deploy.processes import agent

    return run_command(command[0], agent.main, command[1:])


def main(argv: Sequence[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m deploy.processes.zygote", description=__doc__)
    parser.add_argument("--fd", type=int, required=True, help="this end of the launcher's socket pair")
    parser.add_argument("--scenario", type=Path, help="the run's scenario file, read once for every agent")
    parser.add_argument("room", nargs="?", help="padding: room for the agents' command lines")
    args = parser.parse_args(argv)
    sock = socket.socket(fileno=args.fd)
    set_title(["swarmfw", "zygote"])
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the launcher's to handle; it closes the socket
    for module in PRELOAD:
        __import__(module)
    if args.scenario is not None:
        from deploy.processes import agent

        agent.preload_scenario(args.scenario)
    gc.collect()
    gc.freeze()  # every object so far is shared with the agents: the collector must not touch (write) it
    request = serve(sock)
    if request is None:
        return 0
    signal.signal(signal.SIGINT, signal.default_int_handler)  # an agent's own, as in a fresh interpreter
    return run_agent(request["command"])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
