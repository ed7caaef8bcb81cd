"""Worker processes for plots and videos that stop when the command stops.

:func:`worker_pool` is a spawned :class:`concurrent.futures.ProcessPoolExecutor` (no BLAS or GL
state inherited) whose workers ignore SIGINT: the command that owns them handles Ctrl-C and
SIGTERM. When the block raises (an interrupt, a failed task), the queued tasks are cancelled and
the running workers terminated at once, instead of waiting for every queued file; the temporary
files they were writing, which carry this command's owner token, are then removed from the
folders named in ``cleanup`` (and nobody else's). The workers are found by public means: each
announces its PID to its own pool (:class:`WorkerRoll`).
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
    tearing the interpreter down. A figure worker's teardown (matplotlib and pyarrow loaded) took
    0.22-0.27 s at the end of every command that drew figures, and the command waited for it."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    os._exit(0)


def _ignore_sigint(nice: int = 0, roll: "WorkerRoll | None" = None) -> None:
    """Worker initializer: Ctrl-C is the command's to handle (it then stops the pool); ``nice``
    lowers the worker's scheduling priority by that much; the worker ends when its command dies
    (even by SIGKILL), so no file is published into a folder the command no longer holds; once
    the pool lets it go, it ends without the interpreter's teardown (:func:`_exit_now`). With a
    ``roll`` (:class:`WorkerRoll`), the worker announces its PID to its pool, and ends at once if
    the pool was stopped while it was starting."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    atexit.register(_exit_now)  # run after the worker's threads are joined, before the modules are torn down
    if roll is not None:
        roll.announce()
    threading.Thread(target=_exit_with_parent, name="jointlab-parent-watch", daemon=True).start()
    if nice:
        try:
            os.nice(nice)
        except OSError:  # not permitted here: run at the command's priority
            pass


class WorkerRoll:
    """The PIDs of one pool's workers, as each worker announces its own (public means only).

    Each worker's initializer writes ``os.getpid()`` into a :class:`multiprocessing.SimpleQueue`
    of the pool's spawn context (given to it through ``initargs``) and then reads a
    :class:`multiprocessing.Event`, ``stopped``: a worker still starting up when the pool is
    stopped either has written its PID before :meth:`stop` drains the queue (then it is found) or
    sees ``stopped`` set and ends itself. Only PIDs of live children of this process
    (:func:`multiprocessing.active_children`) are ever signalled, so a PID the system has reused
    is never touched.

    This route is preferred to a snapshot of :func:`multiprocessing.active_children` taken before
    the pool is made: a spawned ``ProcessPoolExecutor`` starts its workers one task at a time, so
    any other pool open at the same time (another :func:`worker_pool`, a sweep's or the
    boundaries' executor, a user's own) would add the workers it starts meanwhile to the
    difference, and stopping one pool would kill the other's. Here each pool knows only the
    workers that wrote into its own queue (tests/test_workers.py holds both to this).
    """

    def __init__(self, context: multiprocessing.context.BaseContext) -> None:
        self.queue = context.SimpleQueue()
        self.stopped = context.Event()
        self._pids: set[int] = set()

    def announce(self) -> None:
        """In a worker: write this process's PID; end the worker now if the pool was stopped."""
        self.queue.put(os.getpid())  # a pipe write, done before ``stopped`` is read
        if self.stopped.is_set():
            os._exit(0)

    def stop(self) -> list[multiprocessing.process.BaseProcess]:
        """In the command: tell workers still starting to end, and return the live processes
        among the workers that announced themselves."""
        self.stopped.set()
        while not self.queue.empty():
            self._pids.add(int(self.queue.get()))
        return [process for process in multiprocessing.active_children() if process.pid in self._pids]

    def close(self) -> None:
        """Release the queue's pipe ends (the semaphores go with the objects)."""
        with contextlib.suppress(OSError, AttributeError):
            self.queue.close()


@contextlib.contextmanager
def worker_pool(jobs: int, *, cleanup: Sequence[str | Path] = (), nice: int = 0) -> Iterator[concurrent.futures.ProcessPoolExecutor]:
    """A pool of ``jobs`` spawned workers; on an exception in the block it is stopped at once
    (:func:`stop_pool`, which finds exactly this pool's workers through a :class:`WorkerRoll`) and
    this command's temporary files under ``cleanup`` are removed. ``nice`` > 0 runs the workers
    at a lower priority than the command (work that should use the cores the command leaves
    idle, e.g. figures drawn while it simulates)."""
    context = multiprocessing.get_context("spawn")
    roll = WorkerRoll(context)
    pool = concurrent.futures.ProcessPoolExecutor(max_workers=jobs, mp_context=context,
                                                  initializer=_ignore_sigint, initargs=(nice, roll))
    try:
        try:
            yield pool
        except BaseException:
            stop_pool(pool, roll)
            for folder in cleanup:
                remove_own_temporaries(folder)
            raise
        pool.shutdown(wait=True)
    finally:
        roll.close()


def stop_pool(pool: concurrent.futures.ProcessPoolExecutor, roll: WorkerRoll | None = None) -> None:
    """Cancel ``pool``'s queued tasks and end its workers now (terminate, then kill after
    :data:`STOP_TIMEOUT` [s]).

    ``roll`` is the :class:`WorkerRoll` the pool's initializer announces its workers to (as
    :func:`worker_pool` sets it up); without one the workers cannot be found by public means: the
    queued tasks are then cancelled and the running ones left to finish.

    The workers are ended before the pool is shut down: the pool then sees them gone, fails their
    futures, ends any worker still starting and closes its queues, and ``shutdown(wait=True)``
    waits for that (a ``shutdown(wait=False)`` first would drop the pool's handle on its manager
    thread, and a later ``shutdown(wait=True)`` would wait for nothing). No queued task can start
    meanwhile: the announced workers are being ended, and a worker still starting ends in its
    initializer (``roll.stopped``), before it takes a task.
    """
    if roll is None:
        pool.shutdown(wait=False, cancel_futures=True)
        return
    processes = roll.stop()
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
    pool.shutdown(wait=not any(process.is_alive() for process in processes), cancel_futures=True)
