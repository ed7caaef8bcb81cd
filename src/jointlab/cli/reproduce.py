"""``jointlab reproduce [--out DIR]``: run the report's experiments (:data:`jointlab.experiments.REPORT_EXPERIMENTS`)
and write reproduction.md, plots, videos and the browsable page index.html (``--no-report``: not the page)."""

from __future__ import annotations

import argparse
import os

from jointlab.cli.flags import add_output_flags, hold_lock, output_dir
from jointlab.cli.media import plot_pool, write_media
from jointlab.experiments import EXPERIMENTS_DIR, REPORT_EXPERIMENTS


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="run the report's experiments and write reproduction.md")
    add_output_flags(p)
    p.add_argument("--no-report", action="store_true", help="skip the browsable page index.html")
    p.set_defaults(handler=cmd_reproduce)


def cmd_reproduce(args: argparse.Namespace) -> int:
    from jointlab.experiments.files import load_experiment
    from jointlab.experiments.reproduction import write_reproduction
    from jointlab.experiments.runner import estimate_output_bytes, format_summary, prepare, run_and_write

    exps = [load_experiment(EXPERIMENTS_DIR / f"{name}.toml") for name in REPORT_EXPERIMENTS]
    # One core fewer than the machine has: this process simulates meanwhile (at least one worker).
    # The figures' worker is the busier (its figures cost more CPU than the runs): the claims' work, the
    # authors' runs of their ladders included (one batch, after the claims' own runs), stays in this process.
    with plot_pool(args, workers=max(1, (os.cpu_count() or 1) - 1)) as plots:
        plots.warm()  # the workers import matplotlib while the plants and controllers are built
        prepared = [prepare(exp) for exp in exps]  # every check before the first output
        out = output_dir(args, needs_bytes=estimate_output_bytes(exps, video=not args.no_video))
        plots.cleanup += [out / e.name / "plots" for e in exps]
        for exp in exps:
            hold_lock(args, out / exp.name)
        results = {}
        for exp, ready in zip(exps, prepared):
            results[exp.name] = run_and_write(exp, out, prepared=ready)
            plots.submit(out / exp.name)  # drawn while the next experiment simulates
            print(f"\n{exp.name}: {exp.description}")
            print(format_summary(results[exp.name]))
        path = write_reproduction(results, out)  # the claims' extra runs, while the last figures draw
        write_media([out / e.name for e in exps], args)
    print(f"\nreproduction table: {path}")
    if not args.no_report:  # last: the page links what is written above
        from jointlab.viz.report import write_report

        print(f"report: {write_report(out)}")
    return 0
