"""``jointlab report DIR``: write ``DIR/index.html``, a browsable page of a run folder (the
reproduction table, each experiment's summary, plots, videos side by side and run metadata)."""

from __future__ import annotations

import argparse
from pathlib import Path

from jointlab.cli.flags import hold_lock


def register(sub) -> None:
    p = sub.add_parser("report", help="write DIR/index.html, a browsable page of a run folder")
    p.add_argument("dir", type=Path, metavar="DIR", help="a run folder (jointlab run or reproduce --out)")
    p.set_defaults(handler=cmd_report)


def cmd_report(args: argparse.Namespace) -> int:
    from jointlab.viz.report import shown, write_report

    if args.dir.is_dir():  # (a missing folder is write_report's one-line error)
        hold_lock(args, args.dir, flag="DIR")
    print(shown(write_report(args.dir)))
    return 0
