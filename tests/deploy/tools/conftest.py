"""Fixtures of the tools' tests."""

from __future__ import annotations

import pytest

from deploy.tools import bench


@pytest.fixture
def no_benchmarks(monkeypatch: pytest.MonkeyPatch) -> None:
    """``swarmfw bench`` may run no measurement in this test: each one fails it."""

    def ran(*_args: object, **_options: object) -> None:
        raise AssertionError("a benchmark ran")

    for name in ("bench_lockstep", "bench_lockstep_wide", "bench_realtime", "bench_scale"):
        monkeypatch.setattr(bench, name, ran)
