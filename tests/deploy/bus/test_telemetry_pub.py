"""The world's telemetry publisher: no reader, no records; a stuck reader never holds a step up (drops, counted)."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from deploy.bus import telemetry_pub
from deploy.bus.telemetry_pub import TelemetryPublisher
from protocol.telemetry import SceneRecord, StepRecord, Target, decode
from tests.helpers.processes import wait_until

SCENE = SceneRecord("t", 10, 0.1, 8.5, 8.0, 10.0, 30.0, 1, (1,), (Target(1, 0, 0.0, 0.0),))


def record(step: int) -> StepRecord:
    return StepRecord(step, (1,), (0.0,), (0.0,), (0.0,), (0,), (-1,), (1.0,), (True,), (), (), 0.0, False, ())


class Link:
    """A stand-in publisher: puts land in ``sent``; while ``stuck`` is clear each put waits (a reader stuck)."""

    def __init__(self, matching: bool) -> None:
        self.matching_status = type("Status", (), {"matching": matching})()  # only ``.matching`` is read
        self.on_matching: Callable[[Any], None] | None = None
        self.sent: list[bytes] = []
        self.flowing = threading.Event()
        self.flowing.set()

    def declare_matching_listener(self, handler: Callable[[Any], None]) -> Any:
        self.on_matching = handler
        return self

    def put(self, data: bytes) -> None:
        self.flowing.wait()
        self.sent.append(data)

    def undeclare(self) -> None:
        return None


class Session:
    def __init__(self, link: Link) -> None:
        self.link = link

    def declare_publisher(self, key: str, **_: Any) -> Link:
        return self.link


def publisher(link: Link) -> TelemetryPublisher:
    pub = TelemetryPublisher(Session(link), "run")  # type: ignore[arg-type]
    pub.start(SCENE)
    return pub


def test_without_a_reader_no_record_is_wanted_or_sent() -> None:
    link = Link(matching=False)
    pub = publisher(link)
    assert not pub.wants()
    pub.log(record(0))
    pub.close()
    assert link.sent == [] and pub.stats() == {"published": 0, "dropped": 0}


def test_a_reader_gets_the_scene_first_then_every_record_in_order() -> None:
    link = Link(matching=False)
    pub = publisher(link)
    assert link.on_matching is not None
    link.on_matching(type("Status", (), {"matching": True})())  # a monitor subscribes
    assert pub.wants()
    for step in range(5):
        pub.log(record(step))
    pub.close()
    got = [decode(data) for data in link.sent]
    assert got[0] == SCENE and [r.step for r in got[1:] if isinstance(r, StepRecord)] == list(range(5))


def test_a_stuck_reader_never_blocks_a_step_records_are_dropped_and_counted(monkeypatch: Any) -> None:
    monkeypatch.setattr(telemetry_pub, "QUEUE_RECORDS", 8)
    monkeypatch.setattr(telemetry_pub, "CLOSE_TIMEOUT_S", 0.5)
    link = Link(matching=True)
    link.flowing.clear()  # every put waits: the link to the reader is stuck
    pub = publisher(link)
    for step in range(100):
        pub.log(record(step))  # returns at once, every time (a blocked log would hang this test)
    dropped = pub.stats()["dropped"]
    assert 100 - 8 - 1 <= dropped <= 100 - 8  # the queue holds 8; the sender thread may hold one more
    link.flowing.set()
    assert wait_until(lambda: len(link.sent) == 1 + 100 - dropped, 10.0)  # the scene and every queued record
    pub.log(record(100))
    pub.close()
    steps = [r for r in (decode(data) for data in link.sent) if isinstance(r, StepRecord)]
    assert steps[-1].step == 100 and sum(r.dropped for r in steps) == dropped  # the gap is announced
