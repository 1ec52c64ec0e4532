"""The /proc memory sampler: the figures parsed from status and smaps_rollup texts, and a live process sampled."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from deploy.tools.proc_memory import MIB, MemorySampler, rollup_bytes, status_bytes

STATUS = "Name:\tpython\nVmPeak:\t  900000 kB\nVmRSS:\t   51200 kB\nRssAnon:\t   20000 kB\n"
ROLLUP = (
    "55d0c0a00000-7ffd5e1f1000 ---p 00000000 00:00 0                          [rollup]\n"
    "Rss:               51200 kB\n"
    "Pss:               30720 kB\n"
    "Pss_Anon:          20000 kB\n"
    "Private_Clean:      1024 kB\n"
    "Private_Dirty:     19456 kB\n"
    "Shared_Clean:      30000 kB\n"
)


def test_status_gives_the_resident_memory_in_bytes() -> None:
    assert status_bytes(STATUS) == {"rss": 50 * MIB}
    assert status_bytes("Name:\tkthreadd\n") == {}  # a kernel thread maps nothing


def test_rollup_gives_proportional_and_private_memory_in_bytes() -> None:
    assert rollup_bytes(ROLLUP) == {"pss": 30 * MIB, "private": 20 * MIB}  # Pss_Anon is not Pss


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_live_process_is_sampled_and_a_gone_one_skipped() -> None:
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    gone_pid, own = int(gone.stdout), os.getpid()
    sampler = MemorySampler(period_s=0.01)
    sampler.watch([own, gone_pid])
    deadline = time.monotonic() + 10.0
    while not sampler.mib([own], "pss") and time.monotonic() < deadline:
        time.sleep(0.01)
    sampler.stop()
    (rss,), (pss,), (private,) = (sampler.mib([own], figure) for figure in ("rss", "pss", "private"))
    assert rss >= pss >= private > 0  # a page shared is counted whole, divided, then not at all
    assert sampler.mib([gone_pid]) == []
    assert sampler.pids == [own, gone_pid]
