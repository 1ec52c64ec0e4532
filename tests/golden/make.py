"""``python -m tests.golden.make [NAME ...]``: run the pinned runs (default: all) and write their references.

Run it only when a change moves robots on purpose, and update the ``trajectory_sha256`` constants the tests pin
with the digests it prints (and say why in the commit).
"""

from __future__ import annotations

import sys

from tests.golden.cases import CASES, case, reference_path, run_recorded
from tests.golden.trajectory import encode, trajectory_sha256


def main(argv: list[str]) -> int:
    names = argv or list(CASES)
    unknown = [name for name in names if name not in CASES]
    if unknown:
        print(f"unknown run {unknown[0]!r}: choose from {', '.join(CASES)}", file=sys.stderr)
        return 2
    for name in names:
        summary, trajectory = run_recorded(case(name))
        digest = trajectory_sha256(trajectory)
        if digest != summary["trajectory_sha256"]:
            raise AssertionError(f"{name}: the recorded poses are not what trajectory_sha256 digests")
        path = reference_path(name)
        path.parent.mkdir(parents=True, exist_ok=True)
        blob = encode(trajectory)
        path.write_bytes(blob)
        steps, robots, _ = trajectory.shape
        print(f"{name}: {steps} steps x {robots} robots, {len(blob)} bytes in {path.name}, trajectory_sha256 {digest}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
