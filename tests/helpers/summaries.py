"""summary.json under test: what breaks its schema, and which summary files swarmfw wrote.

swarmfw writes a summary only through :func:`deploy.experiment.outputs.write_summary`, always in the one form of
:func:`deploy.experiment.summary.dump_summary`; a file in any other form (a test's hand-made one, broken on
purpose) is not swarmfw's, and :func:`problems_under` leaves it alone.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

from jsonschema import Draft202012Validator
from jsonschema.exceptions import ValidationError, best_match

from deploy.experiment.run_files import SUMMARY_FILE
from deploy.experiment.summary import dump_summary, summary_schema

VALIDATOR = Draft202012Validator(summary_schema())


def schema_problem(data: object) -> str | None:
    """How ``data`` breaks the summary's schema (the most telling way, one line); None if it is valid.

    Where no alternative fits (no kind of summary, neither a window nor null), the problem is the one of the
    alternative with the fewest problems."""
    error = best_match(VALIDATOR.iter_errors(data))
    while error is not None and error.validator == "anyOf" and error.context:
        by_alternative: dict[object, list[ValidationError]] = defaultdict(list)
        for inner in error.context:
            by_alternative[inner.relative_schema_path[0]].append(inner)
        closest = min(by_alternative.values(), key=len)
        error = best_match(closest)
    return None if error is None else f"{error.json_path}: {error.message}"


def written_by_swarmfw(path: Path) -> bool:
    """Whether ``path`` is in the one form swarmfw writes a summary in."""
    text = path.read_text(encoding="utf-8")
    try:
        return text == dump_summary(json.loads(text))
    except ValueError:
        return False


def problems_under(root: Path) -> list[str]:
    """Every summary.json under ``root`` that swarmfw wrote and the schema refuses: its path and the problem."""
    found = []
    for path in sorted(root.rglob(SUMMARY_FILE)):
        if written_by_swarmfw(path):
            problem = schema_problem(json.loads(path.read_text(encoding="utf-8")))
            if problem is not None:
                found.append(f"{path}: {problem}")
    return found
