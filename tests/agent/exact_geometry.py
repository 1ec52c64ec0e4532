"""Exact integer geometry for checking Algorithm 1 on integer clouds: who sees whom, and squared distances."""

from __future__ import annotations

IntPoint = tuple[int, int]


def sees(a: IntPoint, b: IntPoint, cloud: list[IntPoint]) -> bool:
    """No cloud point strictly inside the segment ab, decided exactly on integers."""
    abx, aby = b[0] - a[0], b[1] - a[1]
    for q in cloud:
        aqx, aqy = q[0] - a[0], q[1] - a[1]
        if abx * aqy - aby * aqx == 0 and 0 < abx * aqx + aby * aqy < abx * abx + aby * aby:
            return False
    return True


def dist2(a: IntPoint, b: IntPoint) -> int:
    return (a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2
