"""The plots and videos that ``run`` and ``reproduce`` draw after their runs (``--format``,
``--no-video``); a machine that cannot render skips the videos with one line.

The figures are drawn in worker processes (:class:`jointlab.viz.plots.PlotPool`) that the command
starts before its simulations (:func:`plot_pool`): an experiment's figures are drawn while the next
experiment simulates, and the workers' start-up (matplotlib's import) overlaps the first one.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path


#: How much lower the figure workers' priority is than the command's.
PLOT_NICE = 5


def plot_pool(args: argparse.Namespace, exp_dirs: list[Path] = (), *, workers: int | None = None):
    """A :class:`~jointlab.viz.plots.PlotPool` of ``workers`` processes (default one per core) for ``exp_dirs``,
    kept on ``args`` so that :func:`write_media` waits for it instead of drawing again. Use it as
    a context manager around the runs and :func:`write_media`; folders whose plots/ an
    interruption should clean may be added to its ``cleanup`` list later."""
    from jointlab.viz.plots import PlotPool

    # nice: the simulations are the critical path; the figures take the cores they leave idle
    workers = (os.cpu_count() or 1) if workers is None else workers
    pool = PlotPool(workers, fmt=args.format, cleanup=[d / "plots" for d in exp_dirs], nice=PLOT_NICE)
    args.plot_pool = pool
    return pool


def write_media(exp_dirs: list[Path], args: argparse.Namespace) -> None:
    """The figures of ``exp_dirs`` (those not yet given to the command's :func:`plot_pool`), then,
    unless ``--no-video``, their videos."""
    from jointlab.errors import RenderError
    from jointlab.viz.plots import plot_directories

    pool = getattr(args, "plot_pool", None)
    if pool is not None:
        missing = [d for d in exp_dirs if d not in pool.submitted]
        for d in missing:
            pool.submit(d, parts=max(1, pool.workers // len(missing)))
        pool.close()  # every figure drawn, the workers ended before the videos start
    else:
        plot_directories(exp_dirs, fmt=args.format, jobs=os.cpu_count() or 1)
    if args.no_video:
        return
    from jointlab.viz.video import render_directories

    try:
        render_directories(exp_dirs, jobs=os.cpu_count() or 1)
    except RenderError as exc:
        print(f"jointlab: videos skipped: {exc}", file=sys.stderr)
