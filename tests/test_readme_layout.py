"""The README's project layout names every module of the packages, in the folder it is in (so it cannot go stale)."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("base", "protocol", "agent", "worldsim", "deploy")


def layout_block(readme: str) -> str:
    """The fenced block under the README's '## Project layout' heading."""
    section = readme.split("## Project layout", 1)[1]
    return section.split("```", 2)[1]


def listed_paths(block: str) -> set[str]:
    """Every ``.py`` path the layout lists: a folder line (``name/``) opens a folder at its indentation, and the
    first words of an entry line (``a.py, b.py   what they are``) name files in the folder of the indentation above."""
    folders: list[tuple[int, str]] = []
    found: set[str] = set()
    for line in block.splitlines():
        if not line.strip():
            continue
        indent = len(line) - len(line.lstrip())
        head = re.split(r"\s{2,}", line.strip(), maxsplit=1)[0]
        while folders and folders[-1][0] >= indent:
            folders.pop()
        parent = "/".join(name for _, name in folders)
        for word in (w.strip() for w in head.split(",")):
            if word.endswith("/"):
                folders.append((indent, word.rstrip("/")))
            elif word.endswith(".py"):
                found.add(f"{parent}/{word}" if parent else word)
    return found


def test_the_parser_reads_folders_and_files() -> None:
    block = "a/  the a\n  x.py, y.py   two\n  b/  the b\n    z.py  one\nc.py  top\n"
    assert listed_paths(block) == {"a/x.py", "a/y.py", "a/b/z.py", "c.py"}


def test_the_readme_layout_names_every_module() -> None:
    listed = listed_paths(layout_block((REPO / "README.md").read_text(encoding="utf-8")))
    modules = {
        path.relative_to(REPO).as_posix()
        for package in PACKAGES
        for path in (REPO / package).rglob("*.py")
        if path.name != "__init__.py"
    }
    assert sorted(modules - listed) == []
    assert sorted(listed - modules) == []
