"""``jointlab report DIR``: write ``DIR/index.html`` and the scripts it loads (``DIR/_page/``), a
page of a run folder that opens from disk: the findings table, each experiment's ranked
comparison with drive-limit flags, interactive time series with a time cursor shared with the
videos, the static figures and the run metadata (see :mod:`jointlab.viz.report`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from jointlab.cli.flags import hold_lock


def register(sub) -> None:
    p = sub.add_parser("report", help="write DIR/index.html (and DIR/_page/), an interactive page of a run folder")
    p.add_argument("dir", type=Path, metavar="DIR", help="a run folder (jointlab run or reproduce --out)")
    p.set_defaults(handler=cmd_report)


def cmd_report(args: argparse.Namespace) -> int:
    from jointlab.viz.report import shown, write_report

    if args.dir.is_dir():  # (a missing folder is write_report's one-line error)
        hold_lock(args, args.dir, flag="DIR")
    print(shown(write_report(args.dir)))
    return 0
