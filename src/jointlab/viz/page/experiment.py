"""The interactive part of one experiment's section: its runs' series (:mod:`.series`), their
drive flags (:mod:`.drives`, :mod:`.compare`), the comparison table and the plot containers the
page's script fills.

A run whose CSV is missing or cannot be read is a marked gap beside the plots (its row of the
table stays, from ``summary.csv``); it never stops the page.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import html
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from jointlab.viz.page.compare import Flag, comparison_table, flags_for
from jointlab.viz.page.drives import limits_for
from jointlab.viz.page.series import SeriesError, payload, read_series

#: Interactive figures: data key -> heading.
FIGURES = {"q": "joint positions q and targets q_d [rad]", "e": "tracking errors e = q_d − q [rad]",
           "u": "motor torques τ_m [N·m]", "speed": "motor speeds K_r·q̇ [rad/s]"}
#: Static figures the interactive ones replace (shown as links, not drawn again).
REPLACED = ("positions", "errors", "torques")


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


#: Bumped when the data files' layout changes (a cached file of another version is rewritten).
DATA_VERSION = 1


@dataclass
class Interactive:
    """What an experiment's section gets: ``data`` for ``_page/data-<anchor>.js`` (None when no run
    could be read, or when the file there is still current: ``cached``), ``meta`` (the small
    record beside it, ``_page/meta-<anchor>.json``), the HTML of the comparison block and of the
    plots, the gaps."""

    data: dict[str, Any] | None
    meta: dict[str, Any]
    cached: bool
    compare_html: str
    plots_html: str
    gaps: list[str] = field(default_factory=list)


def summary_rows(text: str | None) -> list[dict[str, str]] | None:
    """``summary.csv`` text as rows (column -> text), or None if it is not a readable table."""
    if text is None:
        return None
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error:
        return None
    if not rows or not rows[0] or rows[0][0] != "controller":
        return None
    return [dict(zip(rows[0], r)) for r in rows[1:] if r]


def _stat(path: Path) -> list[int] | None:
    try:
        st = path.stat()
    except OSError:
        return None
    return [st.st_size, st.st_mtime_ns]


def source_key(exp_dir: Path, names: list[str]) -> str:
    """A digest of what an experiment's data file is made from: each run's CSV and JSON (size and
    modification time) and :data:`DATA_VERSION`."""
    parts = [DATA_VERSION, [[n, _stat(exp_dir / f"{n}.csv"), _stat(exp_dir / f"{n}.json")] for n in names]]
    return hashlib.sha256(json.dumps(parts).encode("utf-8")).hexdigest()


def cached_meta(cache: Path | None, anchor: str, key: str) -> dict[str, Any] | None:
    """The meta record of ``anchor`` under ``cache`` if it was made from the same sources (``key``)
    and its data file is there; None otherwise (also for anything unreadable)."""
    if cache is None:
        return None
    meta_path, data_path = cache / f"meta-{anchor}.json", cache / f"data-{anchor}.js"
    try:
        if meta_path.is_symlink() or data_path.is_symlink() or not data_path.is_file() or meta_path.stat().st_size > 1 << 22:
            return None
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    if not isinstance(meta, dict) or meta.get("key") != key:
        return None
    return meta


def _compute(exp_dir: Path, root: Path, names: list[str], by_name: dict[str, Any], *, colour: Callable[[str], str],
             inside: Callable[[Path, Path], bool]) -> tuple[dict[str, Any] | None, dict[str, Any]]:
    """(the data file's payload or None, the meta record) from the runs' CSVs."""
    payload_runs, gaps, flags, speeds, limits_seen = [], [], {}, {}, None
    t0 = math.inf
    for name in names:
        path = exp_dir / f"{name}.csv"
        if not inside(path, root):
            gaps.append(f"{name}.csv: missing (the run's series are not drawn)")
            continue
        try:
            series = read_series(path)
        except SeriesError as exc:
            gaps.append(str(exc))
            continue
        limits = limits_for(by_name.get(name, {}), series.n)
        peaks = {"u": series.peak("u"), "dq": series.peak("dq")}
        run_flags = flags_for(peaks, limits)
        flags[name] = [dataclasses.asdict(f) for f in run_flags]
        if limits.gear is not None and peaks["dq"] is not None and len(limits.gear) == series.n:
            speeds[name] = float(np.nanmax(peaks["dq"] * np.asarray(limits.gear)))
        if limits_seen is None and (limits.torque or limits.speed):
            limits_seen = limits
        if np.isfinite(series.t[0]):
            t0 = min(t0, float(series.t[0]))
        payload_runs.append({"name": name, "colour": colour(name), "gear": list(limits.gear) if limits.gear else None,
                             "flags": {f.what: True for f in run_flags}, "n": series.n, "data": payload(series)})
    if len({r["n"] for r in payload_runs}) > 1:  # one layout per experiment: runs of another joint count are a gap
        n0 = payload_runs[0]["n"]
        gaps += [f"{r['name']}: {r['n']} joints, the first run has {n0} (not drawn beside it)" for r in payload_runs if r["n"] != n0]
        payload_runs = [r for r in payload_runs if r["n"] == n0]
    data = None
    if payload_runs:
        data = {"n": payload_runs[0]["n"], "t0": t0 if math.isfinite(t0) else 0.0, "runs": payload_runs,
                "limits": {"torque": list(limits_seen.torque) if limits_seen and limits_seen.torque else None,
                           "speed": list(limits_seen.speed) if limits_seen and limits_seen.speed else None}}
    keys = [k for k in FIGURES if k != "speed" or any(r["gear"] and "dq" in r["data"] for r in payload_runs)] if data else []
    meta = {"flags": flags, "speeds": speeds, "gaps": gaps, "keys": keys,
            "limits_source": limits_seen.source if limits_seen else ""}
    return data, meta


def interactive(exp_dir: Path, root: Path, anchor: str, runs: list[dict[str, Any]], rows: list[dict[str, str]] | None,
                *, colour: Callable[[str], str], inside: Callable[[Path, Path], bool], compact: Callable[[Any], str],
                cache: Path | None = None) -> Interactive:
    """The interactive part of the section of ``exp_dir`` (see the module's docstring).

    Args:
        runs: the per-run JSON objects (with ``_name``), in summary order.
        rows: the ``summary.csv`` rows, or None without a readable summary.
        cache: ``DIR/_page`` when it is there: a data file made from the same sources is reused.
    """
    names = [r["_name"] for r in runs] if runs else [row.get("controller", "") for row in rows or []]
    key = source_key(exp_dir, names)
    meta = cached_meta(cache, anchor, key)
    data, cached = None, meta is not None
    if meta is None:
        data, meta = _compute(exp_dir, root, names, {r["_name"]: r for r in runs}, colour=colour, inside=inside)
        meta["key"] = key
    flags = {name: [Flag(**f) for f in fl] for name, fl in meta["flags"].items()}
    compare = (comparison_table(rows, anchor=anchor, colours={n: colour(n) for n in names}, motor_speed=meta["speeds"],
                                flags=flags) if rows else "")
    # one figure of every key's panels (the page's script draws them as subplots on linked time axes)
    plots = ([f'<figure class="ts"><figcaption>{_e(" · ".join(FIGURES[k] for k in meta["keys"]))}</figcaption>'
              f'<div class="tsplot" data-exp="{_e(anchor)}" data-keys="{_e(" ".join(meta["keys"]))}"></div></figure>']
             if meta["keys"] else [])
    if meta["keys"]:
        drives = (f'Red dotted lines: drive limits, motor side ({_e(meta["limits_source"])}). '
                  if meta["limits_source"] else "")
        plots.append(f'<p class="note">{drives}Click a plot to move the cursor and seek the videos; drag to zoom '
                     "(double-click: all); click a legend entry to hide a controller in every panel.</p>")
    gap_html = "".join(f'<p class="note gap"><strong class="no">Not drawn:</strong> {_e(compact(g))}</p>' for g in meta["gaps"])
    has_data = bool(meta["keys"])
    return Interactive(data=data if has_data else None, meta=meta, cached=cached and has_data, compare_html=compare,
                       plots_html="".join(plots) + gap_html, gaps=list(meta["gaps"]))
