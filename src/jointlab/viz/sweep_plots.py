"""Figures of a sweep's results table (matplotlib Agg, imported on the first figure; files written atomically).

* robustness (an n_r axis, one value or more): per experiment, one panel per controller with
  box plots of the tracking error (‖rms e‖ over joints) against n_r, and one figure of the fraction
  of runs that diverged or missed the tolerance against n_r, one line per controller; also drawn,
  from the table's n_r column, for a sweep whose axes call for no other figure (every grid has plots);
* gain axes (``"<controller>.<gain>"``): per experiment and key, ‖rms e‖ and final |e| against the
  gain's values, one curve per controller (and per value of that controller's other swept gains):
  the median of the completed runs at each value with a band from their smallest to their largest
  (the spread of the draws: n_r, seeds, K_r), a value where every run diverged marked ✕ at the top,
  one where some did labelled with the count (``{experiment}-gain-{key}``);
* gear trade-off (a K_r axis with more than one value): per experiment, final |e|, ‖rms e‖, peak
  |tau_m| and peak motor speed K_r|q̇| against K_r on log axes, one line per controller (the
  median over seeds); the title states what the data show for each controller, measured from the
  table, not assumed;
* plant heat maps (a ``[[plants]]`` axis with more than one plant): one panel per experiment,
  controllers × plants, the colour the median ‖rms e‖ (``plants-heatmap``) or final |e|
  (``plants-final-error-heatmap``), log scale shared by every panel, each cell labelled with it; a diverged run greys its cell and marks it ✕ (with the count when a cell holds
  several runs), a run that missed the tolerance frames it in red.

With several plants, the robustness and gear figures are drawn per experiment and plant
(``{experiment}-{plant}-...``).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from jointlab.checks import is_number
from jointlab.viz.plots import colour_for, fitted_title, new_figure, save_figure
from jointlab.studies.sweep import Sweep, gain_text, read_results

if TYPE_CHECKING:
    from matplotlib.figure import Figure

GEAR_METRICS = (
    ("final_error", "final |e| [rad]"),
    ("rms_e", "‖rms e‖ [rad]"),
    ("peak_torque", "peak |τ_m| [N·m]"),
    ("peak_motor_speed", "peak motor speed K_r|q̇| [rad/s]"),
)


def _title(fig, text: str, *, fontsize: float = 12.0) -> None:
    """A suptitle each of whose lines is wrapped to the figure's width (never clipped at its sides)."""
    width = fig.get_size_inches()[0]
    fig.suptitle("\n".join(fitted_title(line, width, fontsize=fontsize) for line in text.split("\n")), fontsize=fontsize)


def _select(cols: dict[str, list[Any]], **where: Any) -> np.ndarray:
    mask = np.ones(len(cols["run"]), dtype=bool)
    for key, value in where.items():
        mask &= np.asarray([v == value for v in cols[key]])
    return mask


def _labels(cols: dict[str, list[Any]], experiment: str) -> list[str]:
    seen: list[str] = []
    for e, c in zip(cols["experiment"], cols["controller"]):
        if e == experiment and c not in seen:
            seen.append(c)
    return seen


def robustness_figures(cols: dict[str, list[Any]], experiment: str, tolerance: float, *,
                       over: str = "seeds") -> dict[str, Figure]:
    """Box plots of ‖rms e‖ against n_r per controller, and failure fractions against n_r; ``over``
    names what each box pools (the seeds, and the swept gains of a sweep with gain axes)."""
    labels = _labels(cols, experiment)
    n_r = np.asarray(cols["n_r"], float)
    err = np.asarray(cols["rms_e"], float)
    diverged = np.asarray(cols["diverged"], bool)
    missed = np.asarray(cols["missed"], bool)
    levels = sorted(set(n_r[_select(cols, experiment=experiment)]))
    ncol = min(3, len(labels))
    nrow = -(-len(labels) // ncol)
    box = new_figure(figsize=(4.2 * ncol, 3.2 * nrow), layout="constrained")
    axes = box.subplots(nrow, ncol, squeeze=False, sharey=True)
    for ax, label in zip(axes.flat, labels):
        base = _select(cols, experiment=experiment, controller=label)
        data = [err[base & (n_r == lv) & ~diverged] for lv in levels]
        ax.boxplot([d if d.size else [np.nan] for d in data], positions=range(len(levels)), widths=0.6,
                   patch_artist=True, boxprops=dict(facecolor=colour_for(label), alpha=0.5), showfliers=True)
        ax.set_xticks(range(len(levels)), [f"{lv:g}" for lv in levels])
        ax.set_title(label, color=colour_for(label))
        ax.set_yscale("log")
        ax.set_xlabel("n_r")
        ax.grid(True, alpha=0.3)
        for j, d in enumerate(data):
            lost = int((base & (n_r == levels[j]) & diverged).sum())
            if lost:
                ax.annotate(f"{lost} div.", (j, 1.0), xycoords=("data", "axes fraction"), ha="center", va="top", fontsize=7, color="red")
    for ax in axes[:, 0]:
        ax.set_ylabel("‖rms e‖ [rad] (completed runs)")
    for ax in axes.flat[len(labels):]:
        ax.set_visible(False)
    _title(box, f"{experiment}: tracking error against model mismatch n_r (one box per n_r, over {over})")

    frac = new_figure(figsize=(9, 3.6), layout="constrained")
    a1, a2 = frac.subplots(1, 2, sharey=True)
    for label in labels:
        base = _select(cols, experiment=experiment, controller=label)
        div = [diverged[base & (n_r == lv)].mean() for lv in levels]
        mis = [missed[base & (n_r == lv)].mean() for lv in levels]
        a1.plot(levels, div, "o-", color=colour_for(label), label=label, gid=label)
        a2.plot(levels, mis, "o-", color=colour_for(label), label=label, gid=label)
    a1.set_title("diverged")
    a2.set_title(f"missed (diverged or final |e| > {tolerance:g} rad)")
    for ax in (a1, a2):
        ax.set_xlabel("n_r")
        ax.set_ylim(-0.03, 1.03)
        ax.grid(True, alpha=0.3)
    a1.set_ylabel("fraction of runs")
    a2.legend(fontsize=8)
    _title(frac, f"{experiment}: failures against model mismatch n_r")
    return {f"{experiment}-error-vs-nr": box, f"{experiment}-failures-vs-nr": frac}


def _trend(k: np.ndarray, y: np.ndarray) -> float:
    """Ratio y(K_r max) / y(K_r min) (NaN-aware)."""
    ok = np.isfinite(y) & (y > 0)
    if ok.sum() < 2:
        return float("nan")
    return float(y[ok][np.argmax(k[ok])] / y[ok][np.argmin(k[ok])])


def gear_findings(cols: dict[str, list[Any]], experiment: str) -> dict[str, dict[str, float]]:
    """Per controller and metric, the ratio of its median at the largest K_r to that at the smallest."""
    out: dict[str, dict[str, float]] = {}
    for label in _labels(cols, experiment):
        k, series = gear_series(cols, experiment, label)
        out[label] = {m: _trend(k, y) for m, y in series.items()}
    return out


def gear_series(cols: dict[str, list[Any]], experiment: str, label: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """K_r values and, per metric, the median over the other axes (diverged runs: NaN)."""
    base = _select(cols, experiment=experiment, controller=label)
    gear = np.asarray(cols["gear"], float)
    complete = np.asarray(cols["complete"], bool)
    ks = np.array(sorted(set(gear[base])))
    series = {}
    for metric, _ in GEAR_METRICS:
        vals = np.asarray(cols[metric], float)
        series[metric] = np.array([
            np.median(vals[base & (gear == k) & complete]) if (base & (gear == k) & complete).any() else np.nan for k in ks
        ])
    return ks, series


def gear_figure(cols: dict[str, list[Any]], experiment: str) -> Figure:
    """Each metric against K_r on log axes, one line per controller; the title reports the trend."""
    fig = new_figure(figsize=(11, 8.5), layout="constrained")
    axes = fig.subplots(2, 2).ravel()
    for label in _labels(cols, experiment):
        ks, series = gear_series(cols, experiment, label)
        for ax, (metric, ylabel) in zip(axes, GEAR_METRICS):
            ax.plot(ks, series[metric], "o-", color=colour_for(label), label=label, gid=label, markersize=3)
            ax.set_ylabel(ylabel)
    for ax in axes:
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("gear ratio K_r (J_m fixed)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    findings = gear_findings(cols, experiment)
    lines = []
    for label, f in findings.items():
        lines.append(f"{label}: final|e| ×{f['final_error']:.2g}, rms ×{f['rms_e']:.2g}, "
                     f"motor speed ×{f['peak_motor_speed']:.2g}")
    _title(fig, f"{experiment}: change from the smallest to the largest K_r (median over runs)\n" + "\n".join(lines), fontsize=9)
    return fig


def _subset(cols: dict[str, list[Any]], mask: np.ndarray) -> dict[str, list[Any]]:
    return {k: [v for v, keep in zip(vals, mask) if keep] for k, vals in cols.items()}


def _ordered(values: Sequence[Any]) -> list[Any]:
    return list(dict.fromkeys(values))


#: The colour scale of a heat map starts at this fraction of the tolerance (or at its smallest value).
FLOOR = 1e-3
#: Metrics a heat map may show: column -> colour-bar label.
HEATMAP_METRICS = {"rms_e": "‖rms e‖ [rad]", "final_error": "final |e| [rad]"}


def heatmap_cells(cols: dict[str, list[Any]], experiment: str, labels: Sequence[str], plants: Sequence[str],
                  metric: str = "rms_e") -> dict[str, np.ndarray]:
    """Per (controller, plant) of ``experiment``: the median ``metric`` of its completed runs (NaN if
    none), and the counts of runs, diverged runs and missed runs; arrays of shape (controllers, plants)."""
    err = np.asarray(cols[metric], float)
    diverged = np.asarray(cols["diverged"], bool)
    missed = np.asarray(cols["missed"], bool)
    shape = (len(labels), len(plants))
    out = {"value": np.full(shape, np.nan), "runs": np.zeros(shape, int), "diverged": np.zeros(shape, int),
           "missed": np.zeros(shape, int)}
    for i, label in enumerate(labels):
        for j, plant in enumerate(plants):
            cell = _select(cols, experiment=experiment, controller=label, plant=plant)
            ok = cell & ~diverged & np.isfinite(err)
            out["runs"][i, j] = int(cell.sum())
            out["diverged"][i, j] = int((cell & diverged).sum())
            out["missed"][i, j] = int((cell & missed).sum())
            if ok.any():
                out["value"][i, j] = float(np.median(err[ok]))
    return out


def plant_heatmap(cols: dict[str, list[Any]], experiments: Sequence[str], plants: Sequence[str], tolerance: float,
                  *, title: str = "", metric: str = "rms_e") -> Figure:
    """Controllers × plants per experiment (one panel each), coloured by ``metric`` (a key of
    :data:`HEATMAP_METRICS`, median over the cell's completed runs) on one log scale shared by the
    panels; ✕ on grey: diverged; red frame: missed (diverged or final |e| > ``tolerance``)."""
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Rectangle

    cells, labels = {}, {}
    for exp in experiments:
        labels[exp] = _labels(cols, exp)
        cells[exp] = heatmap_cells(cols, exp, labels[exp], plants, metric)
    values = np.concatenate([c["value"].ravel() for c in cells.values()])
    values = values[np.isfinite(values) & (values > 0)]
    lo, hi = (float(values.min()), float(values.max())) if values.size else (1e-3, 1.0)
    lo = max(lo, FLOOR * tolerance)  # errors far below the tolerance share the darkest colour
    norm = LogNorm(vmin=lo, vmax=max(hi, lo * 10), clip=True)
    ncol = min(4, len(experiments))
    nrow = -(-len(experiments) // ncol)
    width = max(3.0, 0.48 * len(plants) + 1.3)
    height = max(2.4, 0.27 * max(len(v) for v in labels.values()) + 1.4)
    fig = new_figure(figsize=(width * ncol + 1.2, height * nrow + 1.0), layout="constrained")
    axes = fig.subplots(nrow, ncol, squeeze=False)
    image = None
    for ax, exp in zip(axes.flat, experiments):
        c, rows = cells[exp], labels[exp]
        shown = np.ma.masked_invalid(np.where(c["value"] > 0, c["value"], np.nan))
        image = ax.imshow(shown, cmap="viridis", norm=norm, aspect="auto", interpolation="nearest")
        for i in range(len(rows)):
            for j in range(len(plants)):
                runs, div, mis, v = c["runs"][i, j], c["diverged"][i, j], c["missed"][i, j], c["value"][i, j]
                if runs == 0:
                    continue
                if div == runs:  # every run diverged: no error to colour
                    ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, facecolor="0.55", edgecolor="none"))
                text = "" if not np.isfinite(v) else f"{v:.2g}"
                if div:
                    text = "✕" if runs == 1 else (text + "\n" if text else "") + f"✕{div}/{runs}"
                dark = np.isfinite(v) and norm(v) < 0.55
                ax.text(j, i, text, ha="center", va="center", fontsize=6,
                        color="white" if (dark or div == runs) else "black")
                if mis:
                    ax.add_patch(Rectangle((j - 0.46, i - 0.46), 0.92, 0.92, fill=False, edgecolor="red", linewidth=1.3))
        ax.set_xticks(range(len(plants)), plants, rotation=45, ha="right", fontsize=7)
        ax.set_yticks(range(len(rows)), rows, fontsize=7)
        ax.set_title(exp, fontsize=9)
    for ax in axes.flat[len(experiments):]:
        ax.set_visible(False)
    if image is not None:
        bar = fig.colorbar(image, ax=axes, shrink=0.8, pad=0.01)
        bar.set_label(f"{HEATMAP_METRICS[metric]} (median of completed runs)")
    _title(fig, (title + "\n" if title else "") + f"colour: {HEATMAP_METRICS[metric]}; ✕ on grey: diverged; red frame: missed "
                 f"(diverged or final |e| > {tolerance:g} rad)", fontsize=9)
    return fig


def _is_number(value: Any) -> bool:
    return is_number(value)


def _matches(column: list[Any], value: Any) -> np.ndarray:
    """Rows of a gain column (as :func:`read_results` gives it) that hold ``value``."""
    if _is_number(value):
        col = np.asarray([float(v) if _is_number(v) else np.nan for v in column])
        return np.isclose(col, float(value), rtol=1e-12, atol=0.0)
    text = gain_text(value)
    return np.asarray([v == text for v in column])


def _present(column: list[Any]) -> np.ndarray:
    return np.asarray([not (_is_number(v) and np.isnan(v)) for v in column])


def gain_series(cols: dict[str, list[Any]], experiment: str, key: str, values: Sequence[Any], label: str,
                metric: str, where: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Per value of the gain axis ``key``: the median, smallest and largest ``metric`` of the
    completed runs of ``label`` on ``experiment`` (NaN where none), and the counts of runs and of
    diverged runs; ``where`` narrows the rows (a value of the controller's other gains)."""
    base = _select(cols, experiment=experiment, controller=label)
    if where is not None:
        base &= where
    vals = np.asarray(cols[metric], float)
    complete = np.asarray(cols["complete"], bool)
    diverged = np.asarray(cols["diverged"], bool)
    out = {k: np.full(len(values), np.nan) for k in ("median", "low", "high")}
    out["runs"] = np.zeros(len(values), int)
    out["diverged"] = np.zeros(len(values), int)
    for j, value in enumerate(values):
        rows = base & _matches(cols[key], value)
        ok = rows & complete & np.isfinite(vals)
        out["runs"][j] = int(rows.sum())
        out["diverged"][j] = int((rows & diverged).sum())
        if ok.any():
            out["median"][j] = float(np.median(vals[ok]))
            out["low"][j], out["high"][j] = float(vals[ok].min()), float(vals[ok].max())
    return out


GAIN_METRICS = (("rms_e", "‖rms e‖ [rad]"), ("final_error", "final |e| [rad]"))
_STYLES = ("-", "--", ":", "-.")


def gain_figure(cols: dict[str, list[Any]], experiment: str, key: str, values: Sequence[Any], other_keys: Sequence[str],
                tolerance: float) -> Figure | None:
    """‖rms e‖ and final |e| against the gain axis ``key`` for every controller of ``experiment``
    it varies (None if it varies none): the median over the runs at each value and a band from
    their smallest to their largest; one curve per value of the controller's other swept gains
    (``other_keys``); ✕ at the top: every run at that value diverged."""
    from matplotlib.transforms import blended_transform_factory

    mine = _select(cols, experiment=experiment) & _present(cols[key])
    labels = [c for c in _labels(cols, experiment) if (mine & _select(cols, controller=c)).any()]
    if not labels:
        return None
    numeric = all(_is_number(v) for v in values)
    x = np.asarray([float(v) for v in values]) if numeric else np.arange(len(values), dtype=float)
    log_x = numeric and len(values) > 1 and x.min() > 0 and x.max() / x.min() >= 10
    fig = new_figure(figsize=(11, 4.2), layout="constrained")
    axes = fig.subplots(1, 2)
    for label in labels:
        rows = mine & _select(cols, controller=label)
        others = [k for k in other_keys if _present(cols[k])[rows].any()]
        combos = list(dict.fromkeys(tuple(cols[k][i] for k in others) for i in np.flatnonzero(rows)))
        for n_combo, combo in enumerate(combos):
            where = np.ones(len(cols["run"]), dtype=bool)
            for k, v in zip(others, combo):
                where &= np.asarray([c == v for c in cols[k]])
            name = label + (" (" + ", ".join(f"{k} = {_short(v)}" for k, v in zip(others, combo)) + ")" if others else "")
            style = _STYLES[n_combo % len(_STYLES)]
            for ax, (metric, _) in zip(axes, GAIN_METRICS):
                ser = gain_series(cols, experiment, key, values, label, metric, where)
                colour = colour_for(label)
                ax.plot(x, ser["median"], marker="o", linestyle=style, color=colour, label=name, gid=name, markersize=4)
                ax.fill_between(x, ser["low"], ser["high"], color=colour, alpha=0.15, linewidth=0)
                top = blended_transform_factory(ax.transData, ax.transAxes)
                for j in np.flatnonzero(ser["diverged"]):
                    lost, runs = int(ser["diverged"][j]), int(ser["runs"][j])
                    text = "✕" if lost == runs else f"{lost}/{runs} div."
                    ax.text(x[j], 0.97 - 0.06 * n_combo, text, transform=top, ha="center", va="top", fontsize=8,
                            color=colour)
    for ax, (metric, ylabel) in zip(axes, GAIN_METRICS):
        ax.set_ylabel(ylabel + " (median, range of the runs)")
        ax.set_xlabel(key)
        if any(line.get_ydata().size and np.nanmin(np.r_[line.get_ydata(), np.inf]) > 0 for line in ax.get_lines()):
            ax.set_yscale("log")
        if log_x:
            ax.set_xscale("log")
        if not numeric:
            ax.set_xticks(x, [_short(gain_text(v)) for v in values], rotation=20, ha="right", fontsize=7)
        ax.grid(True, which="both", alpha=0.3)
    axes[1].axhline(tolerance, color="0.4", linewidth=0.8, linestyle="--")
    axes[1].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"{experiment}: {key}; ✕ = every run at that value diverged (dashed: tolerance {tolerance:g} rad)", fontsize=9)
    return fig


def _short(value: Any, width: int = 24) -> str:
    text = f"{value:g}" if _is_number(value) else str(value)
    return text if len(text) <= width else text[: width - 1] + "…"


def _file_part(key: str) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9_.-]", "_", key)


def plot_sweep(sweep: Sweep, results: str | Path, out_dir: str | Path, *, fmt: str = "png") -> list[Path]:
    """Every figure the sweep's axes call for, written to ``out_dir``; returns the paths."""
    cols = read_results(results)
    out_dir = Path(out_dir)
    paths: list[Path] = []
    experiments: Sequence[str] = [e.name for e in sweep.experiments]
    plants: Sequence[str] = list(sweep.plants)
    for exp in experiments:
        figs: dict[str, Figure] = {}
        for plant in plants:
            sub = cols if len(plants) == 1 else _subset(cols, _select(cols, plant=plant))
            stem = exp if len(plants) == 1 else f"{exp}-{plant}"
            drawn = len(figs)
            if sweep.gear_ratios is not None and len(sweep.gear_ratios) > 1:
                figs[f"{stem}-gear-tradeoff"] = gear_figure(sub, exp)
            for key, values in sweep.gain_axes:
                fig = gain_figure(sub, exp, key, values, [k for k in sweep.gain_keys if k != key], sweep.tolerance)
                if fig is not None:
                    figs[f"{stem}-gain-{_file_part(key)}"] = fig
            if sweep.n_r is not None or (len(figs) == drawn and len(plants) == 1):  # every grid draws something
                over = "seeds and swept gains" if sweep.gain_axes else "seeds"
                figs.update({k.replace(exp, stem, 1): v for k, v in
                             robustness_figures(sub, exp, sweep.tolerance, over=over).items()})
        for name, fig in figs.items():
            paths.append(save_figure(fig, out_dir / f"{name}.{fmt}", fmt))
    if len(plants) > 1:
        for metric, stem in (("rms_e", "plants-heatmap"), ("final_error", "plants-final-error-heatmap")):
            fig = plant_heatmap(cols, experiments, plants, sweep.tolerance, metric=metric,
                                title=f"{sweep.name}: controllers × plants, {HEATMAP_METRICS[metric]}")
            paths.append(save_figure(fig, out_dir / f"{stem}.{fmt}", fmt))
    return paths
