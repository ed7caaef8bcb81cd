"""``jointlab check [--states N] [--seed S]``: cross-check the dynamics of MuJoCo, Pinocchio and the
analytic 2R model (exit 1 when a check fails).

``jointlab check --convergence [--quick] [--experiments a,b]``: run the shipped experiments (every
controller) for a ladder of plant integrations (integrator, substeps) against a converged
reference and print, per setting, the largest |Δq| over the runs, the worst run and the cost of a
control period as a ratio to one Euler ``mj_step``; then the cheapest setting within
``CONVERGENCE_BOUND`` on every experiment (exit 1 when the plant's default is not within it).
"""

from __future__ import annotations

import argparse
import sys

from jointlab.cli.flags import controllers_list, whole_number
from jointlab.errors import ConfigError


def register(sub) -> None:
    p = sub.add_parser("check", help="cross-check the dynamics of MuJoCo, Pinocchio and the analytic 2R model; "
                                     "--convergence: measure the plant's integration against a converged one")
    p.add_argument("--states", type=whole_number(1, 10**6), default=1000, help="random states per arm (default 1000)")
    p.add_argument("--seed", type=whole_number(0, 2**32 - 1), default=0, help="seed of the states and of the perturbed arm")
    p.add_argument("--convergence", action="store_true",
                   help="run the shipped experiments for a ladder of (integrator, substeps) against a converged reference "
                        "(RK4 x32, checked against RK4 x64) and print error and cost per setting (a few minutes)")
    p.add_argument("--quick", action="store_true",
                   help="with --convergence: a shorter ladder against RK4 x16, without the reference's own check")
    p.add_argument("--experiments", type=controllers_list, default=None, metavar="NAMES",
                   help="with --convergence: only these shipped experiments (names separated by commas)")
    p.set_defaults(handler=cmd_check)


def cmd_check(args: argparse.Namespace) -> int:
    if args.convergence:
        return cmd_convergence(args)
    if args.quick or args.experiments:
        raise ConfigError("--quick and --experiments go with --convergence")
    from jointlab.arm.params import ArmParams, perturb
    from jointlab.studies.crosscheck import cross_check, format_table

    nominal = ArmParams()
    arms = {"nominal": nominal, f"perturbed(n_r=0.5,seed={args.seed})": perturb(nominal, 0.5, args.seed)}
    rows = cross_check(arms, states=args.states, seed=args.seed)
    print(format_table(rows))
    failed = [r for r in rows if not r.passed]
    if failed:
        print(f"\n{len(failed)} of {len(rows)} checks FAILED", file=sys.stderr)
        return 1
    print(f"\nall {len(rows)} checks agree")
    return 0


def cmd_convergence(args: argparse.Namespace) -> int:
    from jointlab.experiments import EXPERIMENTS_DIR
    from jointlab.studies import convergence as cv

    names = cv.SHIPPED_EXPERIMENTS
    if args.experiments:
        for name in args.experiments:  # bare shipped names only: '..' or a path would read any file
            cv.shipped_file(name, EXPERIMENTS_DIR)
        names = tuple(args.experiments)
    kwargs = dict(ladder=cv.QUICK_LADDER, reference=cv.QUICK_REFERENCE, reference_check=None) if args.quick else {}
    ref = kwargs.get("reference", cv.REFERENCE)
    print(f"Convergence of the plant's integration: {len(names)} experiments against {cv.label(ref)}", flush=True)
    result = cv.study(names, echo=lambda line: print(line, flush=True), **kwargs)
    print()
    print(cv.format_report(result))
    default = result.result(cv.DEFAULT)
    return 0 if default is not None and default.converged(result.bound) else 1
