"""Reading a module's imports with ``ast``, for the import rules (tests/test_layers.py, tests/test_import_claims.py).

Every import counts, also those under ``TYPE_CHECKING`` and inside functions; relative imports are left out.
"""

from __future__ import annotations

import ast

FIRST_PARTY = ("base", "protocol", "agent", "worldsim", "deploy")


def imported_modules(source: str) -> list[tuple[int, str]]:
    """(line, module) of every absolute import in ``source``; ``from p import m`` yields ``p.m`` for packages."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module is not None:
            if node.module in FIRST_PARTY:  # from protocol import radio -> protocol.radio
                found += [(node.lineno, f"{node.module}.{alias.name}") for alias in node.names]
            else:
                found.append((node.lineno, node.module))
    return found
