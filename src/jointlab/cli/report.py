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
    p.add_argument("--claims", action="store_true",
                   help="also judge the report's claims computable from the runs in DIR (no new simulations), "
                        "written to DIR/claims-light.json and shown on the page; the others are listed as not computable here")
    p.set_defaults(handler=cmd_report)


def cmd_report(args: argparse.Namespace) -> int:
    from jointlab.viz.report import shown, write_report

    if args.dir.is_dir():  # (a missing folder is write_report's one-line error)
        hold_lock(args, args.dir, flag="DIR")
    if args.claims and args.dir.is_dir():
        write_light_claims(args.dir)
    print(shown(write_report(args.dir)))
    return 0


def write_light_claims(root: Path) -> None:
    """``root/claims-light.json`` (see :mod:`jointlab.viz.page.claims`), and one line saying what it holds."""
    from jointlab.errors import ConfigError
    from jointlab.io.outputs import write_json
    from jointlab.viz.page.claims import LIGHT, light_claims
    from jointlab.viz.report import experiment_dirs, shown

    target = root / LIGHT
    if target.is_symlink() or (target.exists() and not target.is_file()):
        raise ConfigError(f"{shown(target)}: is not a regular file, where jointlab report --claims writes; remove or rename it")
    data = light_claims(root, experiment_dirs(root))
    write_json(target, data)
    counts = ", ".join(f"{v} {k}" for k, v in data["counts"].items() if v)
    print(f"claims: {len(data['claims'])} computable here ({counts or 'none'}); "
          f"{len(data['not_computable'])} not computable here -> {shown(target)}")
