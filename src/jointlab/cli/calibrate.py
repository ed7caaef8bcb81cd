"""``jointlab calibrate FILE.toml [--out DIR] [--noise-study] [--payoff [--figure PATH]]``: identify an
arm's dynamics and write a calibrated URDF (the file's schema: :mod:`jointlab.studies.calibration.spec`).

Writes DIR/calibration.md, DIR/calibration.json, DIR/excitation.csv and the URDF (DIR/ and the
file's ``output.urdf``, which may lie outside DIR or replace a file only with ``--force``); ``--noise-study`` adds DIR/noise.md/.json, ``--payoff`` DIR/payoff.md/.json
and, with ``--figure PATH``, the before/after plot.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from jointlab.cli.flags import output_dir, precheck_toml


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("calibrate", help="identify an arm's dynamic parameters and write a calibrated URDF")
    p.add_argument("file", type=Path)
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/<timestamp>/)")
    p.add_argument("--force", action="store_true", help="write into an existing non-empty folder")
    p.add_argument("--noise-study", action="store_true", help="also run the file's [noise_study] (DIR/noise.md)")
    p.add_argument("--payoff", action="store_true", help="also rerun the file's [payoff] experiments (DIR/payoff.md)")
    p.add_argument("--figure", type=Path, default=None, help="with --payoff: write the before/after plot here (png/svg/pdf)")
    p.set_defaults(handler=cmd_calibrate)


def check_output_urdf(urdf: Path | None, args: argparse.Namespace) -> None:
    """The file's ``[output] urdf``, a second copy of the calibrated URDF, may leave ``--out`` or
    replace an existing file only with ``--force`` (ConfigError before any work otherwise)."""
    from jointlab.errors import ConfigError

    if urdf is None or args.force:
        return
    inside = args.out is not None and urdf.resolve().is_relative_to(args.out.resolve())
    if not inside:
        raise ConfigError(f"output.urdf: {str(urdf)!r} is outside --out {str(args.out or 'runs/<timestamp>')!r}; pass "
                          "--force to write it there too (the calibrated URDF is always written in --out)")
    if urdf.exists() or urdf.is_symlink():
        raise ConfigError(f"output.urdf: {str(urdf)!r} exists; pass --force to replace it")


def _user_failure(exc: BaseException, controller_type: Any):
    """The :class:`~jointlab.usercode.UserCodeError` for ``exc`` if the excitation's controller is a
    user's class whose own code raised it (exit 2: nothing is written yet), else None."""
    from jointlab.control import controller_class
    from jointlab.errors import JointlabError
    from jointlab.usercode import USER_ERRORS, from_user_code

    if not isinstance(exc, USER_ERRORS):
        return None
    try:
        cls = controller_class(controller_type, where="controller.type")
    except JointlabError:
        return None
    return from_user_code(exc, cls, where="controller", label=str(controller_type))


def cmd_calibrate(args: argparse.Namespace) -> int:
    precheck_toml(args.file, "calibration")  # a missing or malformed file fails before the heavy imports
    from jointlab.errors import ConfigError
    from jointlab.io.outputs import atomic_write_text, write_csv, write_json
    from jointlab.studies.calibration import (
        calibrate,
        calibrated_urdf,
        identification_markdown,
        identification_summary,
        load_calibration,
        noise_markdown,
        noise_study,
        payoff,
        payoff_figure,
        payoff_markdown,
    )

    cfg = load_calibration(args.file)
    if args.figure is not None and not args.payoff:
        raise ConfigError("--figure: only with --payoff")
    if args.figure is not None and args.figure.suffix not in (".png", ".svg", ".pdf"):
        raise ConfigError(f"--figure: expected a .png, .svg or .pdf path, got {str(args.figure)!r}")
    if args.payoff and not cfg.payoff:
        raise ConfigError(f"--payoff: {args.file.name} has no [payoff] table")
    if args.noise_study and not (cfg.noise_std or cfg.noise_counts):
        raise ConfigError(f"--noise-study: {args.file.name} has no [noise_study] std or counts_per_rev")
    check_output_urdf(cfg.urdf, args)
    existed = args.out is not None and args.out.exists()
    out = output_dir(args)
    try:
        result = calibrate(cfg)
    except BaseException as exc:  # nothing was written: do not leave an empty folder behind
        if not existed and out.is_dir() and not any(out.iterdir()):
            out.rmdir()
        user = _user_failure(exc, cfg.controller_type)
        if user is not None:  # the file's controller is the user's, and its code failed
            raise user from None
        raise
    summary = identification_summary(result)
    urdf_text = calibrated_urdf(result)
    urdf_name = cfg.urdf.name if cfg.urdf is not None else f"{cfg.name}.urdf"
    local_urdf = atomic_write_text(out / urdf_name, urdf_text)
    if cfg.urdf is not None and cfg.urdf.resolve() != local_urdf.resolve():
        atomic_write_text(cfg.urdf, urdf_text)
    traj = result.run.trajectory
    cols = {"t": traj.t}
    for name, arr in (("q", traj.q), ("dq", traj.dq), ("ddq", result.run.exact.ddq), ("tau", result.run.exact.tau)):
        for i in range(arr.shape[1]):
            cols[f"{name}{i + 1}"] = arr[:, i]
    write_csv(out / "excitation.csv", cols)
    write_json(out / "calibration.json", summary)
    text = identification_markdown(summary)
    atomic_write_text(out / "calibration.md", text)
    print(text)
    print(f"calibrated model: {local_urdf}" + (f" and {cfg.urdf.resolve()}" if cfg.urdf is not None else ""))
    if args.noise_study:
        rows = noise_study(cfg, result.run)
        write_json(out / "noise.json", rows)
        table = noise_markdown(rows, cfg.noise_controller)
        atomic_write_text(out / "noise.md", f"# Noise study of {cfg.name}\n\n" + table)
        print("\n" + table)
    if args.payoff:
        pay = payoff(cfg, local_urdf)
        write_json(out / "payoff.json", pay["rows"])
        table = payoff_markdown(pay["rows"])
        atomic_write_text(out / "payoff.md", f"# Payoff of {cfg.name}\n\n" + table)
        print("\n" + table)
        if args.figure is not None:
            print(f"figure: {payoff_figure(pay['traces'], args.figure)}")
    print(f"\nresults in {out}")
    return 0
