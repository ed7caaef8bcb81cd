"""``jointlab sweep FILE.toml``: run a sweep file chunk by chunk, then write its table and plots."""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import sys
from pathlib import Path

from jointlab.cli.flags import PLOT_FORMATS, precheck_toml, whole_number


def register(subparsers) -> None:
    p = subparsers.add_parser("sweep", help="run a sweep file (grid of experiments, plants, controllers, n_r, seeds, K_r)")
    p.add_argument("file", type=Path, help="the sweep file (TOML)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/<timestamp>-<sweep name>/)")
    p.add_argument("--executor", default="local", help="local (default) or dask://HOST:PORT (pip install jointlab[cluster])")
    p.add_argument("--workers", type=whole_number(1, 1024), default=os.cpu_count() or 1,
                   help="local worker processes (default: the cores)")
    p.add_argument("--chunk-size", type=whole_number(1, 100_000), default=None,
                   help="runs per chunk (default: the runs shared among the workers, one chunk each, at most 64; "
                        "a resumed sweep keeps its own)")
    p.add_argument("--resume", action="store_true", help="run only the chunks missing from --out")
    p.add_argument("--yes", action="store_true", help="run a sweep larger than the safety bound (100,000 runs)")
    p.add_argument("--format", choices=PLOT_FORMATS, default="png", help="plot format")
    p.set_defaults(handler=cmd_sweep)


def cmd_sweep(args: argparse.Namespace) -> int:
    precheck_toml(args.file, "sweep")  # a missing or malformed file fails before the heavy imports
    from jointlab.errors import ConfigError
    from jointlab.studies.sweep import load_sweep, run_sweep
    from jointlab.viz.sweep_plots import plot_sweep

    sweep = load_sweep(args.file)
    if args.resume and args.out is None:
        raise ConfigError("--resume: name the folder to finish with --out")
    out = args.out or Path("runs") / f"{_dt.datetime.now().strftime('%Y%m%d-%H%M%S')}-{sweep.name}"
    check_scheduler(args.executor)  # before sweep.json or any folder exists
    args.output_folder = out
    outcome = run_sweep(sweep, out, executor=args.executor, workers=args.workers, chunk_size=args.chunk_size,
                        resume=args.resume, yes=args.yes)
    rate = f", {outcome.ran / outcome.wall_time:.1f} runs/s" if outcome.ran and outcome.wall_time > 0 else ""
    print(f"{sweep.name}: ran {outcome.ran} of {outcome.runs} runs in {outcome.wall_time:.1f} s{rate}"
          + (f"; {outcome.retried} chunks retried after a worker died" if outcome.retried else ""))
    print(outcome.results)
    if outcome.parquet is not None:
        print(outcome.parquet)
    for path in plot_sweep(sweep, outcome.results, out / "plots", fmt=args.format):
        print(path)
    say_failures(sweep, outcome.results)
    from jointlab.studies.realism_report import write_realism

    page = write_realism(sweep, outcome.results, out,
                         command=f"jointlab sweep {args.file} --out {out}")
    if page is not None:  # a sweep over plants: the ladder's verdicts, computed from results.csv
        print(page)
    failed = user_code_failures(outcome.results)
    if failed:
        print(f"jointlab: sweep: {failed} runs failed in the user's controller code (failure = user_code_error in "
              f"{outcome.results}); the other runs are complete", file=sys.stderr)
        return 1
    return 0


def say_failures(sweep, results: Path) -> None:
    """The line of diverged and missed runs per controller (stdout), and a warning (stderr) for
    each gain set that diverged in every draw."""
    from jointlab.studies.sweep import failure_summary, read_results

    line, warnings = failure_summary(read_results(results), sweep)
    print(line)
    for text in warnings:
        print(f"jointlab: sweep: warning: {text}", file=sys.stderr)


def user_code_failures(results: Path) -> int:
    """How many rows of a sweep's results.csv say ``failure = user_code_error``."""
    import csv

    from jointlab.studies.sweep import USER_CODE_FAILURE

    with open(results, newline="", encoding="utf-8") as fh:
        return sum(1 for row in csv.DictReader(fh) if row.get("failure") == USER_CODE_FAILURE)


#: How long the Dask scheduler's port may take to answer before the sweep gives up [s].
SCHEDULER_TIMEOUT = 5.0


def check_scheduler(executor: str) -> None:
    """For ``dask://HOST:PORT``, ConfigError unless something listens at HOST:PORT: a sweep whose
    scheduler is not there fails before it writes anything."""
    import socket

    from jointlab.errors import ConfigError
    from jointlab.studies.sweep import parse_executor

    kind, address = parse_executor(executor)
    if kind != "dask" or address is None:
        return
    host, _, port = address.removeprefix("tcp://").rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=SCHEDULER_TIMEOUT):
            pass
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
        raise ConfigError(f"--executor: no Dask scheduler at {executor} ({reason}); start one (dask scheduler) "
                          "or use --executor local") from None
