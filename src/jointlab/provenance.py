"""Where a generated document comes from: the command and the code that wrote it."""

from __future__ import annotations

import subprocess
from pathlib import Path

from jointlab import __version__


def source_commit() -> str:
    """The commit of the git checkout that holds this package (short hash, ``+changes`` when the
    code, the experiment files or the models differ from it), or ``jointlab <version>`` for an installed copy outside a checkout."""
    root = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                              text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no", "--", ".",
                                "../../experiments", "../../models"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return f"jointlab {__version__}"
    return f"{head}+changes" if dirty else head
