"""The comparison table of one experiment: its controllers ranked by ‖rms e‖ (or peak error,
effort, peak torque, chosen on the page), each relative to a baseline chosen on the page, with
units in every header and flags where a run's peak motor torque or speed exceeds its drives
(:mod:`.drives`).

The table is written sorted by ‖rms e‖ against the first controller of ``summary.csv``; the
page's script re-sorts it and recomputes the ratio column from each row's ``data-*`` values.
Columns that say nothing for this experiment are left out (stable / complete / failure when every
run is stable / complete; the motor speed when no gear ratio is known); a settling-time column
that would be empty is a sentence under the table instead.
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from jointlab.viz.page.drives import Limits

#: Settling band of ``summary.csv``'s settling_time [rad] (jointlab.sim.metrics.SETTLING_BAND).
SETTLING_BAND = 1e-3

#: Metrics a table can be ranked by: key -> (label, unit).
RANKINGS = {
    "rms": ("‖rms e‖", "rad"),
    "max_error": ("peak |e|", "rad"),
    "effort": ("effort ∫‖τ_m‖² dt", "N²·m²·s"),
    "peak_torque": ("peak |τ_m|", "N·m"),
}


@dataclass(frozen=True)
class Flag:
    """A run's peak beyond its drive: what ("torque" / "speed"), the peak and the limit [N·m or
    rad/s, motor side], the joint (1-based) and the source of the limit."""

    what: str
    peak: float
    limit: float
    joint: int
    source: str

    def text(self) -> str:
        unit = "N·m" if self.what == "torque" else "rad/s"
        return (f"peak motor {self.what} {self.peak:.3g} {unit} on joint {self.joint} is {self.peak / self.limit:.3g}× "
                f"the drive's {self.limit:.3g} {unit} ({self.source})")


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _float(text: Any) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def fmt(value: float) -> str:
    """A number to 4 significant digits ("—" for NaN)."""
    if math.isnan(value):
        return "—"
    if not math.isfinite(value):
        return f"{value:g}"
    return f"{value:.4g}"


def flags_for(peaks: Mapping[str, np.ndarray | None], limits: Limits) -> list[Flag]:
    """The :class:`Flag` s of one run from its per-joint peaks: ``peaks["u"]`` motor torque [N·m],
    ``peaks["dq"]`` joint speed [rad/s] (turned motor side through the gear ratios)."""
    out = []
    checks = (("torque", peaks.get("u"), limits.torque, None),
              ("speed", peaks.get("dq"), limits.speed, limits.gear))
    for what, peak, limit, gear in checks:
        if peak is None or limit is None or len(peak) != len(limit) or (what == "speed" and gear is None):
            continue
        motor = np.asarray(peak, float) * (np.asarray(gear, float) if gear is not None else 1.0)
        ratio = np.where(np.isfinite(motor), motor / np.asarray(limit, float), 0.0)
        j = int(np.argmax(ratio))
        if ratio[j] > 1.0:
            out.append(Flag(what, float(motor[j]), float(limit[j]), j + 1, limits.source))
    return out


def _norm_rms(row: Mapping[str, str]) -> float:
    parts = [_float(v) for k, v in row.items() if k.startswith("rms_e") and k[5:].isdigit()]
    return math.sqrt(sum(p * p for p in parts)) if parts else math.nan


def _sort_key(value: float) -> tuple[int, float]:
    return (1, 0.0) if math.isnan(value) else (0, value)


def comparison_table(rows: Sequence[Mapping[str, str]], *, anchor: str, colours: Mapping[str, str],
                     motor_speed: Mapping[str, float], flags: Mapping[str, list[Flag]]) -> str:
    """HTML of the comparison block (controls, table, notes) of one experiment.

    Args:
        rows: ``summary.csv`` rows as mappings (column -> text).
        anchor: the experiment's anchor (ids of the controls).
        colours: controller -> hex colour (the plots').
        motor_speed: controller -> peak motor speed max_j |K_r,j q̇_j| [rad/s] (NaN if unknown).
        flags: controller -> its :class:`Flag` s.
    """
    if not rows:
        return '<p class="note">summary.csv has no rows.</p>'
    values = []
    for row in rows:
        name = row.get("controller", "")
        values.append({
            "name": name, "type": row.get("type", ""), "rms": _norm_rms(row), "max_error": _float(row.get("max_error")),
            "final_error": _float(row.get("final_error")), "settling_time": _float(row.get("settling_time")),
            "effort": _float(row.get("effort")), "peak_torque": _float(row.get("peak_torque")),
            "speed": float(motor_speed.get(name, math.nan)),
            "stable": row.get("stable", ""), "complete": row.get("complete", ""), "failure": row.get("failure", ""),
        })
    baseline = values[0]
    ordered = sorted(values, key=lambda v: _sort_key(v["rms"]))
    show_settling = any(not math.isnan(v["settling_time"]) for v in values)
    show_speed = any(not math.isnan(v["speed"]) for v in values)
    show_stable = any(v["stable"].lower() not in ("true", "") for v in values)
    show_complete = any(v["complete"].lower() not in ("true", "") for v in values)
    show_failure = any(v["failure"] for v in values)
    header = ['<th title="rank by the chosen metric, smallest first">#</th>', "<th>controller</th>", "<th>type</th>",
              '<th title="√(Σ_i rms(e_i)²) over the joints">‖rms e‖ [rad]</th>',
              f'<th class="ratio" title="the ranking metric over the baseline\'s">÷ {_e(baseline["name"])} [–]</th>',
              "<th>peak |e| [rad]</th>", "<th>final |e| [rad]</th>"]
    if show_settling:
        header.append(f'<th title="the time after which every joint\'s |e| stays within {SETTLING_BAND * 1e3:g} mrad '
                      f'to the end of the run">settling time to {SETTLING_BAND * 1e3:g} mrad [s]</th>')
    header += ['<th title="∫‖τ_m‖² dt over the run, motor side">effort ∫‖τ_m‖² dt [N²·m²·s]</th>',
               '<th title="max over joints and time of |τ_m|, motor side">peak |τ_m| [N·m]</th>']
    if show_speed:
        header.append('<th title="max over joints and time of |K_r·q̇|, motor side">peak motor speed [rad/s]</th>')
    if show_stable:
        header.append("<th>stable</th>")
    if show_complete:
        header.append("<th>complete</th>")
    if show_failure:
        header.append("<th>failure</th>")
    body = []
    for rank, v in enumerate(ordered, start=1):
        base = baseline["rms"]
        ratio = v["rms"] / base if base and not math.isnan(base) else math.nan
        run_flags = {f.what: f for f in flags.get(v["name"], [])}
        data = " ".join(f'data-{k.replace("_", "-")}="{v[k]!r}"' for k in ("rms", "max_error", "effort", "peak_torque"))
        colour = colours.get(v["name"], "#777777")
        cells = [f'<td class="num rank">{rank}</td>',
                 f'<td><span class="swatch" style="background:{_e(colour)}"></span>{_e(v["name"])}</td>',
                 f"<td>{_e(v['type'])}</td>", f'<td class="num">{fmt(v["rms"])}</td>',
                 f'<td class="num ratio">{fmt(ratio)}</td>',
                 f'<td class="num">{fmt(v["max_error"])}</td>', f'<td class="num">{fmt(v["final_error"])}</td>']
        if show_settling:
            st = v["settling_time"]
            cells.append(f'<td class="num">{fmt(st)}</td>' if not math.isnan(st)
                         else f'<td class="num" title="not within {SETTLING_BAND * 1e3:g} mrad by the end">not settled</td>')
        cells.append(f'<td class="num">{fmt(v["effort"])}</td>')
        for key, what in (("peak_torque", "torque"), ("speed", "speed")):
            if key == "speed" and not show_speed:
                continue
            flag = run_flags.get(what)
            if flag is not None:
                cells.append(f'<td class="num over" title="{_e(flag.text())}">{fmt(v[key])} '
                             f'<span class="flag">⚠ {flag.peak / flag.limit:.3g}× drive</span></td>')
            else:
                cells.append(f'<td class="num">{fmt(v[key])}</td>')
        if show_stable:
            cells.append(f"<td>{_e(v['stable'])}</td>")
        if show_complete:
            cells.append(f"<td>{_e(v['complete'])}</td>")
        if show_failure:
            cells.append(f"<td>{_e(v['failure'])}</td>")
        body.append(f'<tr data-name="{_e(v["name"])}" {data}>' + "".join(cells) + "</tr>")
    options = "".join(f'<option value="{k}"{" selected" if k == "rms" else ""}>{_e(label)} [{_e(unit)}]</option>'
                      for k, (label, unit) in RANKINGS.items())
    names = "".join(f'<option value="{_e(v["name"])}"{" selected" if v is baseline else ""}>{_e(v["name"])}</option>'
                    for v in values)
    controls = (f'<div class="controls"><label>rank by <select data-role="metric">{options}</select></label> '
                f'<label>relative to <select data-role="baseline">{names}</select></label></div>')
    notes = []
    if not show_settling:
        notes.append(f"Settling time (every joint's |e| within {SETTLING_BAND * 1e3:g} mrad to the end of the run): "
                     "no run of this experiment settles by its end, so the column is left out.")
    hidden = [what for what, shown in (("stable", show_stable), ("complete", show_complete)) if not shown]
    if hidden:
        notes.append("Every run is " + " and ".join(hidden) + " (column" + ("s" if len(hidden) > 1 else "") + " left out).")
    flagged = [(name, f) for name, fl in flags.items() for f in fl]
    for name, f in flagged:
        unit = "N·m" if f.what == "torque" else "rad/s"
        notes.append(f'<span class="over">⚠ {_e(name)}</span>: peak motor {f.what} {f.peak:.3g} {unit} (joint {f.joint}), '
                     f"{f.peak / f.limit:.3g}× the drive's {f.limit:.3g} {unit}.")
    if flagged:
        notes.append(f"Drive limits: {_e(flagged[0][1].source)}.")
    notes_html = "".join(f'<p class="note">{n}</p>' for n in notes)
    return (f'<div class="compare" data-exp="{_e(anchor)}">{controls}<table class="compare"><thead><tr>{"".join(header)}'
            f'</tr></thead><tbody>{"".join(body)}</tbody></table>{notes_html}</div>')
