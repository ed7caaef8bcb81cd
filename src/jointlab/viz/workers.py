"""Worker processes for plots and videos that stop when the command stops.

:func:`worker_pool` is a spawned :class:`concurrent.futures.ProcessPoolExecutor` (no BLAS or GL
state inherited) whose workers ignore SIGINT: the command that owns them handles Ctrl-C and
SIGTERM. When the block raises (an interrupt, a failed task), the queued tasks are cancelled and
the running workers terminated at once, instead of waiting for every queued file; the temporary
files they were writing, which carry this command's owner token, are then removed from the
folders named in ``cleanup`` (and nobody else's).
"""

from __future__ import annotations

import atexit
import concurrent.futures
import contextlib
import multiprocessing
import os
import signal
import sys
import threading
from pathlib import Path
from typing import Iterator, Sequence

from jointlab.io.outputs import remove_own_temporaries

#: How long a terminated worker may take to exit [s] before it is killed.
STOP_TIMEOUT = 2.0


#: Exit code of a worker that ends because its command died.
ORPHAN_EXIT = 75


def _exit_with_parent() -> None:
    """Wait (in a daemon thread of a worker) until the parent command exits, then end the worker at
    once: its files would land in a folder whose lock died with the command."""
    parent = multiprocessing.parent_process()
    if parent is None:
        return
    parent.join()
    os._exit(ORPHAN_EXIT)


def _exit_now() -> None:
    """A worker's last act, when the pool has sent it away (its tasks done, its files closed and
    published, its threads joined): flush its standard streams and end the process without
    tearing the interpreter down. Tearing down what the figures and videos import (matplotlib,
    MuJoCo, pyarrow) took about a quarter of a second, and the command waited for it."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    os._exit(0)


def _ignore_sigint(nice: int = 0) -> None:
    """Worker initializer: Ctrl-C is the command's to handle (it then stops the pool); ``nice``
    lowers the worker's scheduling priority by that much; the worker ends when its command dies
    (even by SIGKILL), so no file is published into a folder the command no longer holds; once
    the pool lets it go, it ends without the interpreter's teardown (:func:`_exit_now`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    atexit.register(_exit_now)  # run after the worker's threads are joined, before the modules are torn down
    threading.Thread(target=_exit_with_parent, name="jointlab-parent-watch", daemon=True).start()
    if nice:
        try:
            os.nice(nice)
        except OSError:  # not permitted here: run at the command's priority
            pass


@contextlib.contextmanager
def worker_pool(jobs: int, *, cleanup: Sequence[str | Path] = (), nice: int = 0) -> Iterator[concurrent.futures.ProcessPoolExecutor]:
    """A pool of ``jobs`` spawned workers; on an exception in the block it is stopped at once
    (:func:`stop_pool`) and this command's temporary files under ``cleanup`` are removed.
    ``nice`` > 0 runs the workers at a lower priority than the command (work that should use
    the cores the command leaves idle, e.g. figures drawn while it simulates)."""
    pool = concurrent.futures.ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"),
                                                  initializer=_ignore_sigint, initargs=(nice,))
    try:
        yield pool
    except BaseException:
        stop_pool(pool)
        for folder in cleanup:
            remove_own_temporaries(folder)
        raise
    pool.shutdown(wait=True)


def stop_pool(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """Cancel ``pool``'s queued tasks and end its workers now (terminate, then kill)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(STOP_TIMEOUT)
        if process.is_alive():
            process.kill()
            process.join(STOP_TIMEOUT)
    # with its workers gone, the pool's manager thread ends at once: wait for it here, so that the
    # interpreter's exit neither wakes it through a closed pipe ("Exception ignored in
    # threading._shutdown ... Bad file descriptor") nor leaves its queues' semaphores unreleased
    # (the resource tracker's "leaked semaphore" warning)
    if not any(process.is_alive() for process in processes):
        pool.shutdown(wait=True, cancel_futures=True)
