"""Flag types and checks shared by several commands: whole numbers, sizes, controller lists, and
the output folder (``--out``/``--force``), checked before any work starts.

Command modules import this module, never :mod:`jointlab.cli.main` (which imports them).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import shutil
from pathlib import Path

from jointlab.errors import ConfigError
from jointlab.io.lock import LOCK_IN_FOLDER, check_ancestors, lock_folder

#: Plot formats every command that draws accepts.
PLOT_FORMATS = ("png", "svg", "pdf")


def whole_number(lo: int = 1, hi: int = 10**7):
    """An argparse type: a whole number from ``lo`` to ``hi`` (argparse names the flag in the error)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"expected a whole number from {lo} to {hi}, got {value}")
        return value

    return parse


def size(text: str) -> tuple[int, int]:
    """An argparse type: ``WIDTHxHEIGHT`` [pixels], each side from 16 to 4096."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 640x480, got {text!r}") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise argparse.ArgumentTypeError(f"expected each side from 16 to 4096 pixels, got {text!r}")
    return w, h


def controllers_list(text: str) -> list[str]:
    """An argparse type: controller names separated by commas (at least one)."""
    names = [s.strip() for s in text.split(",") if s.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected names separated by commas, got {text!r}")
    return names


def add_output_flags(p: argparse.ArgumentParser) -> None:
    """``--out``, ``--force``, ``--no-video`` and ``--format``: the outputs of run and reproduce."""
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/<timestamp>/)")
    p.add_argument("--force", action="store_true", help="write into an existing non-empty folder")
    p.add_argument("--no-video", action="store_true", help="skip the videos")
    p.add_argument("--format", choices=PLOT_FORMATS, default="png", help="plot format")


def output_dir(args: argparse.Namespace, *, needs_bytes: int = 0) -> Path:
    """Create (or accept) the output folder ``args.out`` (default runs/<timestamp>/), lock it for
    this command, check that it is writable and has room for about ``needs_bytes``; all before any
    work starts.

    A folder another jointlab command is writing into is refused; so is, with ``--force``, a folder
    holding a symbolic link (writing through it would put files outside ``--out``). Sets
    ``args.output_folder`` (what an interruption reports); the lock is released when the command
    ends (:func:`release_locks`). Raises ConfigError naming --out.
    """
    from jointlab.io.outputs import symlink_inside

    out = args.out or Path("runs") / _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    check_ancestors(out)  # nothing is created inside a folder another command holds
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out: {str(out)!r} exists and is not a folder")
    existed = out.is_dir()
    if existed:
        hold_lock(args, out)
        if any(p.name != LOCK_IN_FOLDER for p in out.iterdir()):
            if not args.force:
                raise ConfigError(f"--out: {str(out)!r} is not empty; pass --force to write into it")
            link = symlink_inside(out)
            if link is not None and link != out:
                raise ConfigError(f"--out: {str(link)!r} is a symbolic link; jointlab writes only inside --out, so it "
                                  "does not write into a folder holding links (remove it, or choose another --out)")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".jointlab-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ConfigError(f"--out: cannot write to {str(out)!r}: {exc.strerror}") from None
    if not existed:
        hold_lock(args, out)
    free = shutil.disk_usage(out).free
    if needs_bytes and free < needs_bytes:
        raise ConfigError(
            f"--out: {str(out)!r} has {free / 1e6:.0f} MB free; this job writes about {needs_bytes / 1e6:.0f} MB"
        )
    args.output_folder = out
    return out


def writable_file(path: Path, *, flag: str) -> Path:
    """Check, before any work, that a file can be written at ``path`` (its folder exists and takes
    a new file; ``path`` is not a folder); ConfigError naming ``flag`` otherwise."""
    import tempfile

    if path.is_dir():
        raise ConfigError(f"{flag}: {str(path)!r} is a folder; expected a file path")
    folder = path.parent
    if not folder.is_dir():
        raise ConfigError(f"{flag}: cannot write {str(path)!r}: no folder {str(folder)!r}")
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=f".{path.name}.", suffix=".probe"):
            pass
    except OSError as exc:
        raise ConfigError(f"{flag}: cannot write {str(path)!r}: {exc.strerror or exc}") from None
    return path


def precheck_toml(path: Path, kind: str) -> None:
    """Read ``path`` as a ``kind`` file ("experiment", "sweep", ...) before the command imports its
    heavy modules (MuJoCo, Pinocchio, matplotlib): a missing, unreadable or malformed file is the
    same one-line ConfigError the full reader gives, at the cost of a light start-up."""
    from jointlab.io.validate import read_toml

    read_toml(Path(path), kind)


def precheck_folder(path: Path) -> None:
    """ConfigError, before the heavy imports, unless ``path`` is a folder (an experiment's outputs)."""
    if not Path(path).is_dir():
        raise ConfigError(f"{path}: not a directory; expected an experiment output folder")


def hold_lock(args: argparse.Namespace, folder: Path, *, flag: str = "--out") -> None:
    """Lock ``folder`` for this command (ConfigError if another command writes into it) until
    :func:`release_locks`; a folder this command already holds is not locked twice."""
    held = args.__dict__.setdefault("locks", [])
    if any(lock.folder == Path(folder) for lock in held):
        return
    held.append(lock_folder(folder, getattr(args, "command", None) or "command", flag=flag))


def release_locks(args: argparse.Namespace) -> None:
    """Release every lock :func:`hold_lock` took for this command."""
    for lock in reversed(args.__dict__.pop("locks", [])):
        lock.release()


def check_no_links(folder: Path, *, flag: str) -> None:
    """ConfigError if ``folder`` (a folder a command writes into, e.g. ``plots/``) is or holds a
    symbolic link: writes would land outside the folder the user named."""
    from jointlab.io.outputs import symlink_inside

    link = symlink_inside(folder)
    if link is not None:
        raise ConfigError(f"{flag}: {str(link)!r} is a symbolic link; jointlab writes only inside the run folder, "
                          "so it does not write through links (remove it)")
