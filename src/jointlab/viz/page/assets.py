"""The files the page loads, all in ``DIR/_page/`` (relative links, nothing from the network):

* ``plotly-basic.min.js``: plotly.js's official basic partial bundle (trace types scatter, bar,
  pie; 1.2 MB against the full bundle's 4.8 MB), vendored in this package
  (``jointlab/viz/page/vendor/``, its README says where it comes from and how to update it),
  copied once and again only when the shipped copy differs in size; the page draws ``scatter``
  traces only (:mod:`.script`), and a test holds every trace type it draws to the bundle's;
* ``page.js``: the page's own script (:mod:`.script`);
* ``data-<anchor>.js``: each experiment's thinned series, ``window.JL_DATA["<anchor>"] = {...}``
  (a script, not JSON read by ``fetch``: browsers refuse ``fetch`` of ``file://`` pages);
* ``meta-<anchor>.json``: what the page's tables need from those series (peaks, flags, gaps) and
  the digest of the CSV and JSON files they were made from: a report written again over
  unchanged runs reuses both instead of reading every CSV again.

A ``plotly.min.js`` (the full bundle earlier versions of the page copied from the ``plotly``
package) left in ``_page/`` by such a version is removed when the page is written again.
"""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path
from typing import Any

from jointlab.errors import ConfigError
from jointlab.io.outputs import atomic_target, atomic_write_text
from jointlab.viz.page.script import SCRIPT

#: The folder beside index.html holding what the page loads.
ASSETS = "_page"
#: plotly.js's basic bundle, as vendored in this package and as written into ``_page/``.
PLOTLY = "plotly-basic.min.js"
#: The full bundle earlier pages loaded, removed from ``_page/`` when the page is written again.
OLD_PLOTLY = "plotly.min.js"
PAGE_SCRIPT = "page.js"
#: The plotly.js versions the page's script (:mod:`.script`) was written for and checked with.
PLOTLY_VERSIONS = ("4.1.1",)
#: The trace types the vendored basic bundle registers (plotly.js's ``lib/index-basic.js``).
BASIC_TRACES = ("scatter", "bar", "pie")

_HEADER = re.compile(r"plotly\.js \(basic - minified\) v(\d+\.\d+\.\d+)")


def plotly_source() -> Path | None:
    """The vendored plotly.js basic bundle (``jointlab/viz/page/vendor/plotly-basic.min.js``), or
    None when the installation lacks it (a broken install: the page is written, its plots are
    not drawn)."""
    try:
        from importlib.resources import files

        path = Path(str(files("jointlab.viz.page") / "vendor" / PLOTLY))
    except (ImportError, ModuleNotFoundError, TypeError):
        return None
    return path if path.is_file() else None


def bundle_version(path: str | Path) -> str:
    """The plotly.js version in the header comment of the basic bundle at ``path`` (its first
    lines read ``plotly.js (basic - minified) vX.Y.Z``). ConfigError (one line) if that comment is
    not there: the file is not plotly.js's basic bundle."""
    with open(path, "rb") as fh:
        head = fh.read(400).decode("utf-8", "replace")
    found = _HEADER.search(head)
    if found is None:
        raise ConfigError(f"{path}: no 'plotly.js (basic - minified) vX.Y.Z' comment in its first 400 bytes; "
                          "expected plotly.js's basic bundle (npm package plotly.js-basic-dist-min)")
    return found.group(1)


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
    """Write the page's scripts under ``root/_page``: its script, plotly.js's basic bundle, and for
    each anchor of ``data`` (payload, meta) its data file and meta record (the meta last: a data
    file without a current meta is made again next time). True when plotly.js is there (the plots
    can draw)."""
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
    old = folder / OLD_PLOTLY
    if old.is_file() and not old.is_symlink():  # the full bundle an earlier page loaded: nothing loads it now
        old.unlink()
    source, target = plotly_source(), folder / PLOTLY
    if source is None:
        return target.is_file()
    if not target.is_file() or target.stat().st_size != source.stat().st_size:
        with atomic_target(target) as tmp:
            shutil.copyfile(source, tmp)
            os.chmod(tmp, 0o644)
    return True
