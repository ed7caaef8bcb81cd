"""``jointlab run FILE.toml|NAME [--controllers a,b] [--out DIR]``: run one experiment file (or a
shipped experiment by name, e.g. ``regulation``), write its outputs, plots and videos."""

from __future__ import annotations

import argparse
from pathlib import Path

from jointlab.cli.flags import add_output_flags, controllers_list, hold_lock, output_dir, precheck_toml
from jointlab.cli.media import plot_pool, write_media
from jointlab.errors import printable


def register(sub) -> None:
    p = sub.add_parser("run", help="run one experiment file (or a shipped experiment by name)")
    p.add_argument("file", type=Path, help="an experiment file, or the name of a shipped one (e.g. regulation)")
    p.add_argument("--controllers", type=controllers_list, default=None, help="only these controllers, e.g. pp,pp_sm")
    add_output_flags(p)
    p.set_defaults(handler=cmd_run)


def cmd_run(args: argparse.Namespace) -> int:
    from jointlab.experiments import experiment_file

    source = experiment_file(args.file)
    precheck_toml(source, "experiment")  # a missing or malformed file fails before MuJoCo and Pinocchio load
    with plot_pool(args) as plots:
        plots.warm()  # the figure workers import matplotlib while the experiment is loaded, checked and run
        from jointlab.experiments.files import load_experiment

        exp = load_experiment(source)
        if args.controllers:
            exp = exp.select(args.controllers)
        from jointlab.experiments.runner import estimate_output_bytes, format_summary, prepare, run_and_write

        prepared = prepare(exp)  # every check (reference, models, gains, poles) before the first output
        out = output_dir(args, needs_bytes=estimate_output_bytes([exp], video=not args.no_video))
        plots.cleanup.append(out / exp.name / "plots")
        hold_lock(args, out / exp.name)
        result = run_and_write(exp, out, prepared=prepared)
        print(f"{exp.name}: {printable(exp.description)}")
        print(format_summary(result))
        write_media([out / exp.name], args)
    print(f"\nresults in {out / exp.name}")
    return 0
