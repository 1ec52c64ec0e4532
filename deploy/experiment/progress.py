"""Progress while a run steps: a redrawn bar on a terminal, or a log line about every second.

:class:`Progress` is called with the number of steps done after every step, and decides itself when to draw: the bar at
most every :data:`BAR_PERIOD_S`, log lines every :data:`LINE_PERIOD_S`. So callers pay a clock read per step and nothing
else. The bar (``swarmfw run`` on a terminal) redraws one line on stderr; the lines (``swarmfw world --progress``) suit
a log that several processes share.
"""

from __future__ import annotations

import time
from typing import Literal, TextIO

BAR_PERIOD_S = 0.1
LINE_PERIOD_S = 1.0
BAR_WIDTH = 30


class Progress:
    """Steps done out of ``total``, drawn as a bar or as lines prefixed with ``prefix``."""

    def __init__(
        self,
        total: int,
        stream: TextIO,
        *,
        enabled: bool = True,
        style: Literal["bar", "lines"] = "bar",
        prefix: str = "",
    ) -> None:
        self.total = total
        self._stream = stream
        self._enabled = enabled
        self._style = style
        self._prefix = prefix
        self._period_s = BAR_PERIOD_S if style == "bar" else LINE_PERIOD_S
        self._start_s = time.monotonic()
        self._next_s = self._start_s if style == "bar" else self._start_s + self._period_s

    def update(self, done: int) -> None:
        if not self._enabled:
            return
        now_s = time.monotonic()
        if now_s < self._next_s and done < self.total:
            return
        self._next_s = now_s + self._period_s
        rate = done / (now_s - self._start_s) if now_s > self._start_s else 0.0
        if self._style == "bar":
            share = done / self.total if self.total else 1.0
            filled = int(share * BAR_WIDTH)
            bar = "#" * filled + "." * (BAR_WIDTH - filled)
            self._stream.write(f"\r[{bar}] {share:6.1%} {done}/{self.total} steps {rate:7.0f} steps/s")
        else:
            self._stream.write(f"{self._prefix}step {done}/{self.total} ({rate:,.0f} steps/s)\n")
        self._stream.flush()

    def close(self) -> None:
        if self._enabled and self._style == "bar":
            self._stream.write("\n")
            self._stream.flush()
