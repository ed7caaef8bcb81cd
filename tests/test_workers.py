"""viz.workers: stop_pool ends exactly its own pool's workers, at once, by public means."""

from __future__ import annotations

import concurrent.futures
import concurrent.futures.process
import multiprocessing
import os
import time

import pytest

from jointlab.viz.workers import STOP_TIMEOUT, worker_pool

#: A task far longer than any test: only a stop can end it [s].
LONG = 120.0

#: How long a stopped pool may take, from the raise to the end of the block [s]: terminate,
#: join, and reap, with room for a loaded 2-core machine (the task alone would take LONG).
STOP_BOUND = 2 * STOP_TIMEOUT + 3.0


def _live_child_pids() -> set[int]:
    return {p.pid for p in multiprocessing.active_children()}


def _wait_running(future: concurrent.futures.Future, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not future.running():
        assert time.monotonic() < deadline, "the task never started"
        time.sleep(0.02)
    time.sleep(0.3)  # past the hand-over: the worker is in the task


class _Stop(Exception):
    pass


def test_stop_pool_ends_a_busy_worker_at_once():
    with pytest.raises(_Stop):
        with worker_pool(1) as pool:
            pid = pool.submit(os.getpid).result(timeout=60)
            busy = pool.submit(time.sleep, LONG)
            _wait_running(busy)
            start = time.monotonic()
            raise _Stop
    elapsed = time.monotonic() - start
    assert elapsed < STOP_BOUND, f"stop took {elapsed:.1f} s"
    assert pid not in _live_child_pids()
    assert busy.done()
    assert busy.cancelled() or isinstance(busy.exception(), concurrent.futures.process.BrokenProcessPool)


def test_stop_pool_ends_a_worker_still_starting():
    before = _live_child_pids()
    start = time.monotonic()
    with pytest.raises(_Stop):
        with worker_pool(1) as pool:
            pool.submit(time.sleep, LONG)  # spawns the worker, which is still importing when we stop
            raise _Stop
    elapsed = time.monotonic() - start
    assert elapsed < STOP_BOUND + 10.0, f"stop took {elapsed:.1f} s"  # includes the worker's start-up
    assert _live_child_pids() <= before


def test_stop_pool_leaves_another_pool_alone():
    """A second pool open at the same time keeps its workers, even those it spawns (one task at a
    time, as spawned pools do) while the stopped pool is open."""
    with worker_pool(2) as other:
        first = other.submit(os.getpid).result(timeout=60)
        with pytest.raises(_Stop):
            with worker_pool(1) as pool:
                mine = pool.submit(os.getpid).result(timeout=60)
                busy = pool.submit(time.sleep, LONG)
                # two tasks at once make the other pool start its second worker now
                waits = [other.submit(time.sleep, 1.0) for _ in range(2)]
                _wait_running(busy)
                for w in waits:
                    w.result(timeout=60)
                others = set(other.submit(os.getpid).result(timeout=60) for _ in range(8)) | {first}
                raise _Stop
        assert mine not in _live_child_pids()
        alive = _live_child_pids()
        assert others <= alive, f"the other pool lost workers {others - alive}"
        assert other.submit(sum, [1, 2, 3]).result(timeout=60) == 6
