"""Stand-ins for what a world shell is handed by Zenoh: a session that records what is published, and samples."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, cast

import zenoh


class Recorder:
    """A publisher that keeps every payload it is handed (and calls ``on_put`` with it, if set)."""

    def __init__(self) -> None:
        self.sent: list[bytes] = []
        self.on_put: Callable[[bytes], None] | None = None

    def put(self, payload: bytes) -> None:
        self.sent.append(payload)
        if self.on_put is not None:
            self.on_put(payload)


class Session:
    """What a shell asks of a Zenoh session: publishers, one recorder per key (a ``put`` goes to the key's too)."""

    def __init__(self) -> None:
        self.publishers: dict[str, Recorder] = {}

    def declare_publisher(self, key: str, **_options: Any) -> Recorder:
        return self.publishers.setdefault(key, Recorder())

    def put(self, key: str, payload: bytes) -> None:
        self.declare_publisher(key).put(payload)


@dataclass
class Payload:
    data: bytes

    def to_bytes(self) -> bytes:
        return self.data


@dataclass
class Sample:
    key_expr: str
    payload: Payload
    kind: zenoh.SampleKind


def arriving(key: str, data: bytes = b"", kind: zenoh.SampleKind = zenoh.SampleKind.PUT) -> zenoh.Sample:
    """What a Zenoh subscriber callback is handed (only the key, the payload and the kind are read)."""
    return cast(zenoh.Sample, Sample(key, Payload(data), kind))
