"""``jointlab examples DIR [--force]``: copy the shipped examples (the tutorial notebook, the user
controllers ``user_ct.py`` and ``slotine_li.py`` with their experiment and sweep files) into DIR,
so that an installed wheel has them to run and edit."""

from __future__ import annotations

import argparse
import shutil
from importlib import resources
from pathlib import Path

from jointlab.errors import ConfigError

#: What the examples folder holds that is copied (no caches, no run folders).
PATTERNS = ("*.py", "*.toml", "*.ipynb")


def register(sub) -> None:
    p = sub.add_parser("examples", help="copy the example notebook and user controllers into DIR")
    p.add_argument("dir", type=Path, metavar="DIR", help="folder to copy them into (made if missing)")
    p.add_argument("--force", action="store_true", help="overwrite files of the same names in DIR")
    p.set_defaults(handler=cmd_examples)


def shipped_examples() -> list[Path]:
    """The shipped example files, sorted by name (from the package's data, in a checkout the
    repository's ``examples/``)."""
    folder = Path(str(resources.files("jointlab") / "_data" / "examples")).resolve()
    found = {p for pattern in PATTERNS for p in folder.glob(pattern) if p.is_file()}
    return sorted(found, key=lambda p: p.name)


def copy_examples(dest: Path, *, force: bool = False) -> list[Path]:
    """Copy :func:`shipped_examples` into ``dest`` (made if missing); the copied paths.

    Raises ConfigError (one line) if ``dest`` is a file, or already holds one of the names and
    ``force`` is false; nothing is copied then.
    """
    files = shipped_examples()
    if not files:
        raise ConfigError("examples: none found in the installed package; expected jointlab/_data/examples")
    if dest.exists() and not dest.is_dir():
        raise ConfigError(f"DIR: {str(dest)!r} is not a folder; expected a folder to copy the examples into")
    clash = [f.name for f in files if (dest / f.name).exists()]
    if clash and not force:
        raise ConfigError(f"DIR: {str(dest)!r} already holds {', '.join(clash)}; pass --force to overwrite them")
    dest.mkdir(parents=True, exist_ok=True)
    return [Path(shutil.copyfile(f, dest / f.name)) for f in files]


def cmd_examples(args: argparse.Namespace) -> int:
    copied = copy_examples(args.dir, force=args.force)
    for path in copied:
        print(path)
    print(f"\n{len(copied)} files in {args.dir}: try jointlab run {args.dir / 'slotine_li.toml'}, "
          f"or open {args.dir / 'tutorial.ipynb'} (pip install 'jointlab[notebook]')")
    return 0
