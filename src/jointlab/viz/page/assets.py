"""The files the page loads, all in ``DIR/_page/`` (relative links, nothing from the network):

* ``plotly.min.js``: plotly.js as the ``plotly`` package ships it (``plotly/package_data``),
  copied once and again only when the installed copy differs in size;
* ``page.js``: the page's own script (:mod:`.script`);
* ``data-<anchor>.js``: each experiment's thinned series, ``window.JL_DATA["<anchor>"] = {...}``
  (a script, not JSON read by ``fetch``: browsers refuse ``fetch`` of ``file://`` pages);
* ``meta-<anchor>.json``: what the page's tables need from those series (peaks, flags, gaps) and
  the digest of the CSV and JSON files they were made from: a report written again over
  unchanged runs reuses both instead of reading every CSV again.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

from jointlab.errors import ConfigError
from jointlab.io.outputs import atomic_target, atomic_write_text
from jointlab.viz.page.script import SCRIPT

#: The folder beside index.html holding what the page loads.
ASSETS = "_page"
PLOTLY = "plotly.min.js"
PAGE_SCRIPT = "page.js"


def plotly_source() -> Path | None:
    """plotly.js shipped inside the installed ``plotly`` package, or None when it is not installed."""
    try:
        from importlib.resources import files

        path = Path(str(files("plotly") / "package_data" / PLOTLY))
    except (ImportError, ModuleNotFoundError, TypeError):
        return None
    return path if path.is_file() else None


def assets_dir(root: Path) -> Path:
    """``root/_page``, created; ConfigError (one line) if it is a link or not a folder."""
    folder = root / ASSETS
    if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
        kind = "a symbolic link" if folder.is_symlink() else "not a folder"
        raise ConfigError(f"{folder}: is {kind}, where jointlab report writes the page's scripts; remove or rename it")
    folder.mkdir(exist_ok=True)
    return folder


def _plain_target(path: Path) -> None:
    if path.is_symlink() or (path.exists() and not path.is_file()):
        raise ConfigError(f"{path}: is not a regular file, where jointlab report writes; remove or rename it")


def write_assets(root: Path, data: dict[str, tuple[dict[str, Any], dict[str, Any]]]) -> bool:
    """Write the page's scripts under ``root/_page``: its script, plotly.js, and for each anchor of
    ``data`` (payload, meta) its data file and meta record (the meta last: a data file without a
    current meta is made again next time). True when plotly.js is there (the plots can draw)."""
    folder = assets_dir(root)
    for name in (PLOTLY, PAGE_SCRIPT, *(f"{kind}-{a}.{ext}" for a in data for kind, ext in (("data", "js"), ("meta", "json")))):
        _plain_target(folder / name)
    if not (folder / PAGE_SCRIPT).is_file() or (folder / PAGE_SCRIPT).read_text(encoding="utf-8", errors="replace") != SCRIPT:
        atomic_write_text(folder / PAGE_SCRIPT, SCRIPT)
    for anchor, (payload, meta) in data.items():
        (folder / f"meta-{anchor}.json").unlink(missing_ok=True)
        text = json.dumps(payload, separators=(",", ":"), allow_nan=False)
        atomic_write_text(folder / f"data-{anchor}.js",
                          f"window.JL_DATA = window.JL_DATA || {{}};\nwindow.JL_DATA[{json.dumps(anchor)}] = {text};\n")
        atomic_write_text(folder / f"meta-{anchor}.json", json.dumps(meta, allow_nan=False))
    source, target = plotly_source(), folder / PLOTLY
    if source is None:
        return target.is_file()
    if not target.is_file() or target.stat().st_size != source.stat().st_size:
        with atomic_target(target) as tmp:
            shutil.copyfile(source, tmp)
            os.chmod(tmp, 0o644)
    return True
