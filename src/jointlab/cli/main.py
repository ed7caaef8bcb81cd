"""The ``jointlab`` command line: the parser assembled from one module per command, one-line
errors and signal handling.

Every user error (bad flag, bad file, bad gain) ends in one line ``jointlab: error: ...`` and exit
code 2, never a traceback. Each command module (``jointlab.cli.<command>``) has
``register(subparsers)``, which adds its parser with light imports only (heavy ones go inside the
handler) and sets ``handler=fn`` with ``set_defaults``; the handler takes the parsed arguments and
returns the exit code. The flag types they share are in :mod:`jointlab.cli.flags`.
"""

from __future__ import annotations


import argparse
import shutil  # noqa: F401  (tests patch ``jointlab.cli.main.shutil.disk_usage``)
import signal
import sys
from pathlib import Path
from typing import Sequence

from jointlab.cli import bench, boundaries, calibrate, check, examples, plot, report, reproduce, run, sweep, tune, video
from jointlab.cli.flags import hold_lock, release_locks
from jointlab.errors import JointlabError, one_line
from jointlab.usercode import user_code_cause
from jointlab.io.outputs import claim_ownership
from jointlab.experiments import EXPERIMENTS_DIR, REPORT_EXPERIMENTS  # noqa: F401  (kept importable from here)

#: The command modules, in the order ``jointlab --help`` lists them. Add a line per command.
COMMANDS = (check, run, reproduce, report, plot, video, calibrate, tune, sweep, boundaries, bench, examples)


class Terminated(BaseException):
    """Raised in the main thread when the process receives SIGTERM (handled like Ctrl-C)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _raise_terminated(signum, frame):  # noqa: ARG001
    raise Terminated(signum)


def _kept_files(folder: Path | None) -> tuple[int, int]:
    """(complete files kept, stray temporary files removed) under ``folder``. Only this command's
    temporary files (its own and its workers', marked with its owner token) are removed: another
    process writing under the same folder keeps its own."""
    from jointlab.io.outputs import is_own_temporary

    if folder is None or not folder.is_dir():
        return 0, 0
    kept = removed = 0
    for path in folder.rglob("*"):
        if path.is_symlink() or not path.is_file():
            continue
        if is_own_temporary(path.name):
            path.unlink(missing_ok=True)  # a temporary file a killed worker could not remove
            removed += 1
        elif not path.name.startswith("."):
            kept += 1
    return kept, removed


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2) instead of usage dumps."""

    def error(self, message: str):  # noqa: D401
        self.exit(2, f"jointlab: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="jointlab", description="Joint-space control of robot arms on MuJoCo, modelled by Pinocchio.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for command in COMMANDS:
        command.register(sub)
    return parser


def _interrupted(args: argparse.Namespace, name: str, code: int) -> int:
    folder = getattr(args, "output_folder", None) or getattr(args, "folder", None)
    kept, removed = _kept_files(Path(folder) if folder else None)
    where = f" under {folder}" if folder else ""
    tail = f", removed {removed} temporary" if removed else ""
    print(f"jointlab: interrupted by {name}; kept {kept} complete files{where}{tail}; rerun (sweeps: --resume) to finish",
          file=sys.stderr)
    return code


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point. Exit codes: 0 done, 1 failed checks, an I/O error or a user's law that crashed
    mid-run, 2 bad input (a user's controller code that fails before any output included),
    130 interrupted (SIGINT), 143 terminated (SIGTERM)."""
    args = build_parser().parse_args(argv)
    claim_ownership()  # temporary files of this command and its workers carry this pid
    previous = None
    try:
        previous = signal.signal(signal.SIGTERM, _raise_terminated)
    except ValueError:  # not the main thread (e.g. called from a worker): leave signals alone
        pass
    try:
        if args.command == "sweep" and args.out is not None and args.out.resolve().parent.is_dir():
            hold_lock(args, args.out)  # here: the sweep's own module makes and checks its folder
        return args.handler(args)
    except JointlabError as exc:
        user = user_code_cause(exc)  # a user's controller failed: the summary line, then the user's frames
        frames = "\n" + user.frames.rstrip("\n") if user is not None and user.frames else ""
        print(f"jointlab: error: {one_line(str(exc))}{frames}", file=sys.stderr)
        return user.exit_code if user is not None else 2
    except KeyboardInterrupt:
        return _interrupted(args, "SIGINT", 130)
    except Terminated:
        return _interrupted(args, "SIGTERM", 143)
    except OSError as exc:
        where = f" {exc.filename}" if exc.filename else ""
        print(f"jointlab: error: cannot write{where}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    except SystemExit as exc:  # no command exits this way: code it ran (a user's) called sys.exit
        print(f"jointlab: error: the command was ended by SystemExit({exc.code!r}) raised by code it ran; "
              "its outputs may be incomplete", file=sys.stderr)
        return 1
    finally:
        release_locks(args)
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
