"""``jointlab boundaries FILE --out DIR [--executor local|dask://HOST:PORT]``: stability boundaries,
predicted on the linear sampled-data model and bracketed on MuJoCo (docs/boundaries.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from jointlab.cli.flags import precheck_toml


def register(sub) -> None:
    p = sub.add_parser("boundaries", help="predict stability boundaries and bracket them on MuJoCo (a boundaries file)")
    p.add_argument("file", type=Path, help="the boundaries file (TOML), e.g. experiments/boundaries.toml")
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/<timestamp>/)")
    p.add_argument("--force", action="store_true", help="write into an existing non-empty folder")
    p.add_argument("--executor", default="local", help="local (default) or dask://HOST:PORT (pip install jointlab[cluster])")
    p.set_defaults(handler=cmd_boundaries)


def cmd_boundaries(args: argparse.Namespace) -> int:
    precheck_toml(args.file, "boundaries")  # a missing or malformed file fails before the heavy imports
    from jointlab.analysis.files import load_rows
    from jointlab.analysis.output import check_study, write_study
    from jointlab.cli.flags import output_dir
    from jointlab.cli.sweep import check_scheduler
    from jointlab.studies.sweep import parse_executor

    parse_executor(args.executor)
    study = load_rows(args.file)
    check_study(study)  # every row built, every feature checked: before any output
    check_scheduler(args.executor)
    out = output_dir(args)
    command = f"jointlab boundaries {args.file} --out {out}" + ("" if args.executor == "local" else f" --executor {args.executor}")
    rows = write_study(study, out, executor=args.executor, command=command)
    near = sum(r["within_10pct"] for r in rows)
    print(f"{study.name}: {near} of {len(rows)} predictions within 10 % of their measured brackets")
    print(f"results in {out} (boundaries.json, boundaries.md, boundaries.png, {len(rows)} rows' bracketing files)")
    return 0
