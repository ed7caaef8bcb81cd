"""``boundaries.json`` rows, the page rendered from them (docs/boundaries.md) and its figure.

:func:`json_row` makes one row of ``boundaries.json`` from a row's prediction and bracket;
:func:`markdown` renders the whole page from those rows (the explanation of the model in
:mod:`jointlab.analysis.page`, the table and its findings from the data); :func:`figure` draws
predicted against measured.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

from jointlab.analysis.boundaries import Boundary

#: How far a prediction may lie outside its measured bracket and still agree [fraction].
AGREEMENT = 0.10

#: Why a prediction lands outside its bracket on the stable side (the measurement's lean).
STABLE_SIDE = ("a run must lose 10 % of its envelope over its window to count as stable, so runs just inside the "
               "edge, which decay more slowly than that, are counted unstable: the measured edge leans to the "
               "stable side")
UNSTABLE_SIDE = ("the linear model leaves out what damps the arm beyond it (the sampled law's nonlinearity, "
                 "gravity's sine, the Coriolis terms): the plant holds a little past the model's edge")


def _num(v: float | None) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)


def json_row(spec: Any, predicted: Boundary, measured: Boundary, stable_file: str | None, unstable_file: str | None) -> dict:
    """One row of boundaries.json (paths relative to the output folder)."""
    row = {
        "row": spec.name, "controller": spec.controller, "arm": spec.arm, "feature": spec.feature, "unit": predicted.unit,
        "lo": spec.lo, "hi": spec.hi,
        "predicted": _num(predicted.value) if predicted.found else None,
        "stable_value": _num(measured.stable_value), "unstable_value": _num(measured.unstable_value),
        "stable": stable_file, "unstable": unstable_file,
        "inside": bool(predicted.found and measured.found and measured.contains(predicted.value)),
        "within_10pct": bool(predicted.found and measured.found and measured.contains(predicted.value, rel=AGREEMENT)),
        "trials": [[v, s, _num(g)] for v, s, g in measured.trials],
        "note": "",
    }
    notes = []
    if not measured.found:
        notes.append(f"MuJoCo: {measured.note}")
    if not predicted.found:
        notes.append(f"linear model: {predicted.note}")
    if predicted.found and measured.found and not row["inside"]:
        p, a, b = predicted.value, measured.stable_value, measured.unstable_value
        lo, hi = sorted((a, b))
        off = (lo - p) / lo if p < lo else (p - hi) / hi
        # beyond the unstable end: MuJoCo turned unstable before the model's edge (the measurement is
        # the stricter); beyond the stable end: MuJoCo held past it
        side = "unstable" if abs(p - b) < abs(p - a) else "stable"
        notes.append(f"predicted {p:.4g} {predicted.unit} lies {100 * off:.2g} % outside the bracket, beyond its {side} end: "
                     + (STABLE_SIDE if side == "unstable" else UNSTABLE_SIDE))
    row["note"] = "; ".join(notes)
    return row


def _fmt(v: Any) -> str:
    return "—" if v is None else f"{v:.4g}"


def table(rows: Sequence[dict]) -> str:
    """The predicted-against-measured table, as markdown."""
    lines = ["| row | controller | arm | feature | predicted | measured stable | measured unstable | inside | within 10 % | files |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        files = " / ".join(f"`{p}`" for p in (r["stable"], r["unstable"]) if p) or "—"
        lines.append(f"| {r['row']} | {r['controller']} | {r['arm']} | {r['feature']} [{r['unit']}] | {_fmt(r['predicted'])} | "
                     f"{_fmt(r['stable_value'])} | {_fmt(r['unstable_value'])} | {'yes' if r['inside'] else 'no'} | "
                     f"{'yes' if r['within_10pct'] else 'no'} | {files} |")
    return "\n".join(lines)


def findings(rows: Sequence[dict]) -> str:
    """The counts and the notes of the rows, in words."""
    bracketed = [r for r in rows if r["stable_value"] is not None and r["predicted"] is not None]
    near = sum(r["within_10pct"] for r in rows)
    inside = sum(r["inside"] for r in rows)
    features = sorted({r["feature"] for r in rows})
    controllers = sorted({r["controller"] for r in rows})
    arms = sorted({r["arm"] for r in rows})
    out = [f"{len(rows)} rows ({len(features)} features: {', '.join(features)}; {len(controllers)} controllers: "
           f"{', '.join(controllers)}; arms: {', '.join(arms)}): {len(bracketed)} bracketed and predicted, "
           f"{inside} predictions inside their measured bracket, {near} of {len(rows)} "
           f"({100 * near / max(len(rows), 1):.0f} %) within 10 % of it."]
    noted = [r for r in rows if r["note"]]
    if noted:
        out += ["", "Notes, row by row:", ""] + [f"- {r['row']}: {r['note']}" for r in noted]
    return "\n".join(out)


def figure(rows: Sequence[dict], path: Path) -> Path:
    """Predicted against measured (the bracket's geometric middle, the bracket as an error bar),
    log axes, the diagonal and its ±10 % band; saved at ``path`` (matplotlib, Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 5.6))
    markers = dict(zip(("delay_periods", "control_period", "gain_scale", "joint_stiffness", "velocity_cutoff_hz",
                        "acceleration_cutoff_hz"), "osD^vP"))
    lo_all, hi_all = math.inf, 0.0
    for feature in markers:
        pts = [r for r in rows if r["feature"] == feature and r["predicted"] and r["stable_value"] and r["unstable_value"]]
        if not pts:
            continue
        # each feature in its own unit, divided by its row's measured middle: the ratio axis carries
        xs, ys, lo, hi = [], [], [], []
        for r in pts:
            a, b = sorted((r["stable_value"], r["unstable_value"]))
            mid = math.sqrt(a * b)
            xs.append(mid)
            ys.append(r["predicted"])
            lo.append(mid - a)
            hi.append(b - mid)
            lo_all, hi_all = min(lo_all, a, r["predicted"]), max(hi_all, b, r["predicted"])
        unit = pts[0]["unit"]
        ax.errorbar(xs, ys, xerr=[lo, hi], fmt=markers[feature], ms=6, capsize=3, label=f"{feature} [{unit}]")
    if hi_all > 0:
        grid = [lo_all / 1.5, hi_all * 1.5]
        ax.plot(grid, grid, "k-", lw=0.8, label="predicted = measured")
        ax.fill_between(grid, [g * (1 - AGREEMENT) for g in grid], [g * (1 + AGREEMENT) for g in grid], color="0.85",
                        label="±10 %")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("measured on MuJoCo (bracket, its geometric middle marked)")
    ax.set_ylabel("predicted by the linear sampled-data model")
    ax.set_title("Stability boundaries, each in its feature's unit")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="upper left")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def markdown(rows: Sequence[dict], *, command: str, commit: str, figure_path: str = "boundaries.png",
             measured: dict | None = None) -> str:
    """The whole page: its first line names the command and commit, then the explanation of the
    model (:mod:`jointlab.analysis.page`), the table and findings from ``rows``, the figure."""
    from jointlab.analysis import page

    cost = ""
    if measured:
        cost = (f"\n\nThe bisection ran {measured['trials']} trials in {measured['steps']} steps as {measured['batches']} "
                f"batches (largest {measured['largest_batch']} runs); {measured['wall_s']:.1f} s in all, of which "
                f"{measured['batch_s']:.1f} s in the batches, and beside them, in a worker process, {measured['predict_s']:.1f} s "
                "predicting.")
    return (f"*Written by `{command}` at commit {commit}, from its boundaries.json (not by hand).*\n\n"
            + page.INTRO.format(command=command)
            + "\n\n## Predicted against measured\n\n" + page.TABLE_INTRO.format(command=command) + "\n\n"
            + table(rows) + "\n\n" + findings(rows) + cost + f"\n\n![predicted against measured]({figure_path})\n\n"
            + page.OUTRO)


def render_docs(folder: Path, page: Path, media: Path) -> Path:
    """docs/boundaries.md from a ``jointlab boundaries`` output folder: its boundaries.json and
    cost.json (the command and commit that wrote them), the figure copied to ``media`` and linked
    from the page's folder. ``python -m jointlab.analysis.report DIR`` does this for the repository."""
    import json
    import os
    import shutil

    folder = Path(folder)
    rows = json.loads((folder / "boundaries.json").read_text())
    cost = json.loads((folder / "cost.json").read_text())
    media.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(folder / "boundaries.png", media)
    link = os.path.relpath(media, page.parent)
    text = markdown(rows, command=cost["command"], commit=cost["commit"], figure_path=link, measured=cost)
    page.write_text(text)
    return page


if __name__ == "__main__":  # pragma: no cover
    import sys

    from jointlab.bench.suite import REPO

    print(render_docs(Path(sys.argv[1]), REPO / "docs" / "boundaries.md", REPO / "media" / "boundaries.png"))
