"""A section of a file (such as the README) that a tool writes between two marker lines, and nothing else of it.

``swarmfw sweep --readme`` and ``swarmfw bench --readme`` each own one such section, with markers of their own
(:class:`Markers`). :meth:`Markers.check` runs before any work, so a file without its markers is a one-line error
with nothing measured; :meth:`Markers.rewrite` replaces what stands between them and keeps the rest of the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from base.errors import SwarmfwError


@dataclass(frozen=True, slots=True)
class Markers:
    """The two lines that enclose one tool's section."""

    begin: str
    end: str

    def check(self, path: Path) -> str:
        """The file's text, if it has :attr:`begin` once, then :attr:`end` once (else a one-line error)."""
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as err:
            raise SwarmfwError(f"{path}: cannot read: {err.strerror or err}") from None
        begin, end = self.begin, self.end
        if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
            raise SwarmfwError(f"{path}: expected the line {begin} once, then the line {end} once")
        return text

    def rewrite(self, path: Path, section: str) -> None:
        """Replace what stands between the two markers of ``path`` with ``section``."""
        text = self.check(path)
        head, rest = text.split(self.begin)
        _, tail = rest.split(self.end)
        path.write_text(f"{head}{self.begin}\n{section}{self.end}{tail}", encoding="utf-8")
