"""The interactive part of one experiment's section: its runs' series (:mod:`.series`), their
drive flags (:mod:`.drives`, :mod:`.compare`), the comparison table and the plot containers the
page's script fills.

A run whose CSV is missing or cannot be read is a marked gap beside the plots (its row of the
table stays, from ``summary.csv``); it never stops the page.
"""

from __future__ import annotations

import csv
import html
import io
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from jointlab.viz.page.compare import comparison_table, flags_for
from jointlab.viz.page.drives import limits_for
from jointlab.viz.page.series import SeriesError, payload, read_series

#: Interactive figures: data key -> heading.
FIGURES = {"q": "joint positions q and targets q_d [rad]", "e": "tracking errors e = q_d − q [rad]",
           "u": "motor torques τ_m [N·m]", "speed": "motor speeds K_r·q̇ [rad/s]"}
#: Static figures the interactive ones replace (shown as links, not drawn again).
REPLACED = ("positions", "errors", "torques")


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


@dataclass
class Interactive:
    """What an experiment's section gets: ``data`` for ``_page/data-<anchor>.js`` (None when no run
    could be read), the HTML of the comparison block and of the plots, the gaps."""

    data: dict[str, Any] | None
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


def interactive(exp_dir: Path, root: Path, anchor: str, runs: list[dict[str, Any]], rows: list[dict[str, str]] | None,
                *, colour: Callable[[str], str], inside: Callable[[Path, Path], bool], compact: Callable[[Any], str]) -> Interactive:
    """The interactive part of the section of ``exp_dir`` (see the module's docstring).

    Args:
        runs: the per-run JSON objects (with ``_name``), in summary order.
        rows: the ``summary.csv`` rows, or None without a readable summary.
    """
    names = [r["_name"] for r in runs] if runs else [row.get("controller", "") for row in rows or []]
    by_name = {r["_name"]: r for r in runs}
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
        flags[name] = run_flags
        if limits.gear is not None and peaks["dq"] is not None and len(limits.gear) == series.n:
            speeds[name] = float(np.nanmax(peaks["dq"] * np.asarray(limits.gear)))
        if limits_seen is None and (limits.torque or limits.speed):
            limits_seen = limits
        t0 = min(t0, float(series.t[0]) if np.isfinite(series.t[0]) else t0)
        payload_runs.append({"name": name, "colour": colour(name), "gear": list(limits.gear) if limits.gear else None,
                             "flags": {f.what: True for f in run_flags}, "n": series.n, "data": payload(series)})
    n_values = {r["n"] for r in payload_runs}
    if len(n_values) > 1:  # one layout per experiment: runs of another joint count are a gap
        n0 = payload_runs[0]["n"]
        gaps += [f"{r['name']}: {r['n']} joints, the first run has {n0} (not drawn beside it)" for r in payload_runs if r["n"] != n0]
        payload_runs = [r for r in payload_runs if r["n"] == n0]
    data = None
    if payload_runs:
        data = {"n": payload_runs[0]["n"], "t0": t0 if math.isfinite(t0) else 0.0, "runs": payload_runs,
                "limits": {"torque": list(limits_seen.torque) if limits_seen and limits_seen.torque else None,
                           "speed": list(limits_seen.speed) if limits_seen and limits_seen.speed else None},
                "limits_source": limits_seen.source if limits_seen else ""}
    compare = (comparison_table(rows, anchor=anchor, colours={n: colour(n) for n in names}, motor_speed=speeds, flags=flags)
               if rows else "")
    plots = []
    if data is not None:
        keys = [k for k in FIGURES if k != "speed" or any(r["gear"] and "dq" in r["data"] for r in payload_runs)]
        for key in keys:
            plots.append(f'<figure class="ts"><figcaption>{_e(FIGURES[key])}</figcaption>'
                         f'<div class="tsplot" data-exp="{_e(anchor)}" data-key="{key}"></div></figure>')
        if data["limits_source"]:
            plots.append(f'<p class="note">Red dotted lines: drive limits, motor side ({_e(data["limits_source"])}). '
                         "Click a plot to move the cursor and seek the videos; drag to zoom (double-click: all); "
                         "click a legend entry to hide a controller in every plot.</p>")
    gap_html = "".join(f'<p class="note gap"><strong class="no">Not drawn:</strong> {_e(compact(g))}</p>' for g in gaps)
    return Interactive(data=data, compare_html=compare, plots_html="".join(plots) + gap_html, gaps=gaps)

