"""Zenoh session configuration (the JSON5 files in ``deploy/bus/zenoh/`` and command-line overrides), and life cycle.

The world opens a **router** session from ``deploy/bus/zenoh/router.json5``, and every firmware process a **client**
session from ``deploy/bus/zenoh/client.json5``. Both files turn multicast scouting and gossip off, so a session only
ever talks to the endpoints it is given. A user points processes elsewhere by editing a file, passing another file
(``--zenoh-config``), or overriding the endpoints (``--listen`` for the world, ``--connect`` for an agent).
:func:`session_config` is the one place that turns those into a ``zenoh.Config``, and :func:`open_session` opens it,
turning Zenoh's failure into one line for the user.

Also here, the life cycle every process shares:

- :data:`RUNTIME_ENV`, the small Zenoh thread budget every process runs with (one worker thread, the other runtimes
  handed over to it). So hundreds of agent processes do not each start a dozen threads, and the world's Zenoh threads do
  not take turns at its interpreter with its step loop and its radio flusher;
- :class:`StopFlag`, which SIGTERM/SIGINT, the world's stop and failures set;
- :func:`close_session`, which every process calls in a ``finally`` (an open session hangs the interpreter at exit);
- :func:`direct_callback`, the subscriber handler of the busy keys, run on the Zenoh thread itself.
"""

from __future__ import annotations

import ctypes
import json
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Literal

import zenoh

from base.errors import SwarmfwError

Role = Literal["router", "client"]

CONFIG_DIR = Path(__file__).resolve().parent / "zenoh"
"""Where ``router.json5`` and ``client.json5`` live."""

DEFAULT_PORT = 7447
"""The port in the shipped files (a launcher run overrides it with a free one)."""

RUNTIME_ENV = (
    "(app: (worker_threads: 1), rx: (handover: app), tx: (handover: app), acc: (handover: app), net: (handover: app))"
)
"""Value of the ``ZENOH_RUNTIME`` variable for firmware processes and the world: one Zenoh worker thread for
everything. (The world's router too: its Zenoh callbacks hold the interpreter anyway, one at a time, and with the
default runtime's several threads at 200 real-time agents 31 % of its sends to the agents were late against 8.5 %
with one, its late steps 0.67 % against 0.33 %.)"""

_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|unixsock-stream)/.+$")


def config_path(role: Role) -> Path:
    """The shipped JSON5 file for ``role``."""
    return CONFIG_DIR / f"{role}.json5"


def session_config(
    role: Role,
    *,
    config_file: Path | None = None,
    listen: Sequence[str] | None = None,
    connect: Sequence[str] | None = None,
) -> zenoh.Config:
    """Build the Zenoh configuration of a ``role`` session from its JSON5 file and the given overrides.

    ``config_file`` replaces the shipped file; ``listen`` / ``connect`` replace the file's endpoint lists. The
    mode is always ``role`` and multicast scouting always off, whatever the file says.
    """
    path = config_path(role) if config_file is None else config_file
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise SwarmfwError(f"cannot read Zenoh config {path}: {err.strerror}") from None
    try:
        config = zenoh.Config.from_json5(text)
    except zenoh.ZError as err:
        raise SwarmfwError(f"bad Zenoh config {path}: {_first_line(err)}") from None
    config.insert_json5("mode", json.dumps(role))
    config.insert_json5("scouting/multicast/enabled", "false")
    if listen is not None:
        config.insert_json5("listen/endpoints", json.dumps(_checked(listen, "--listen")))
    if connect is not None:
        config.insert_json5("connect/endpoints", json.dumps(_checked(connect, "--connect")))
    return config


def open_session(config: zenoh.Config, what: str) -> zenoh.Session:
    """Open a session; a failure (port taken, router unreachable) becomes a :class:`SwarmfwError` about ``what``."""
    try:
        return zenoh.open(config)
    except zenoh.ZError as err:
        raise SwarmfwError(f"cannot open the Zenoh session ({what}): {_first_line(err)}") from None


def use_small_runtime() -> None:
    """Give this process's Zenoh runtime a single worker thread, unless the user set ``ZENOH_RUNTIME`` already.

    Must run before the first session is opened (Zenoh reads the variable once).
    """
    os.environ.setdefault("ZENOH_RUNTIME", RUNTIME_ENV)


def _checked(endpoints: Sequence[str], flag: str) -> list[str]:
    out = list(endpoints)
    for endpoint in out:
        if not _ENDPOINT.match(endpoint):
            raise SwarmfwError(f"{flag} {endpoint!r} is not a Zenoh endpoint (expected e.g. tcp/127.0.0.1:7447)")
    return out


def _first_line(err: Exception) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


class StopFlag:
    """Set once when the process should wind down: by SIGTERM/SIGINT, by the world's stop, or by a failure.

    The signal handler only stores the reason (no lock is taken inside a handler); loops poll :meth:`wait` with a
    short timeout, so a signal is acted on within ``poll_s``. Not shorter: every slice is a wake-up, and a wake-up
    is not free (on a small virtual machine a bare ``time.sleep(0.01)`` loop costs 80-170 us of CPU a wake-up);
    at 50 ms, 200 idle-looking real-time agents woke 4,000 times a second for nothing.
    """

    def __init__(self, poll_s: float = 0.25) -> None:
        self._poll_s = poll_s
        self._event = threading.Event()
        self._signal_reason: str | None = None
        self._reason: str | None = None

    @property
    def reason(self) -> str | None:
        """Why the process stops (``None`` while it should go on)."""
        return self._reason if self._reason is not None else self._signal_reason

    def is_set(self) -> bool:
        return self._signal_reason is not None or self._event.is_set()

    def set(self, reason: str) -> None:
        """Ask the process to stop (from any thread, never from a signal handler)."""
        if self._reason is None:
            self._reason = reason
        self._event.set()

    def wait(self, timeout_s: float) -> bool:
        """Sleep up to ``timeout_s`` (in slices of ``poll_s``) or until set; return :meth:`is_set`."""
        deadline = time.monotonic() + timeout_s
        while not self.is_set():
            left = deadline - time.monotonic()
            if left <= 0.0:
                break
            self._event.wait(min(left, self._poll_s))
        return self.is_set()

    def install_signal_handlers(self) -> None:
        """SIGTERM and SIGINT set the flag instead of killing the process (main thread only)."""

        def handler(signum: int, _frame: object) -> None:
            self._signal_reason = signal.Signals(signum).name

        signal.signal(signal.SIGTERM, handler)
        signal.signal(signal.SIGINT, handler)


def close_session(session: zenoh.Session) -> None:
    """Close a session (undeclaring everything it declared); without this the interpreter hangs at exit.

    A close that times out (a router with hundreds of sessions still winding down) is said in one line on stderr:
    the process has done its work and exits as it would have."""
    try:
        session.close()  # type: ignore[no-untyped-call]
    except zenoh.ZError as err:
        print(f"swarmfw: closing the Zenoh session: {_first_line(err)}", file=sys.stderr, flush=True)


def direct_callback(callback: Callable[[zenoh.Sample], None]) -> zenoh.handlers.Callback[zenoh.Sample]:
    """``callback`` as a subscriber handler that runs on the Zenoh thread which received the sample.

    By default zenoh-python hands every sample over to one Python thread of its own: a thread switch, with its
    futex traffic, per sample. Run directly on a Zenoh thread, each call would make a fresh Python thread state
    and drop it on return (CPython 3.11 maps and unmaps the frame stack of each one: two system calls and a TLB
    shootdown across the cores per sample). So the first call on each Zenoh thread takes one more hold on that
    thread's state (``PyGILState_Ensure``) and never gives it back: the state then lives as long as the thread.
    """
    pinned: set[int] = set()

    def call(sample: zenoh.Sample) -> None:
        thread = threading.get_ident()
        if thread not in pinned:
            ctypes.pythonapi.PyGILState_Ensure()
            pinned.add(thread)
        callback(sample)

    return zenoh.handlers.Callback(call, indirect=False)
