"""The report's findings, checked against the runs: ``claims.json`` and ``reproduction.md``.

:func:`evaluate` judges every claim of :mod:`jointlab.experiments.claims` on the results of the
report's experiments (and the extra runs a claim needs); :func:`write_reproduction` writes the
records as ``claims.json`` and renders ``reproduction.md`` from the same records, so that the
table cannot say what the data does not. Nothing here is tuned to make a claim hold, and no
controller is retuned to a time the report states: the report's gains enter through the unit
rule of :mod:`jointlab.experiments.units`.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

from jointlab.experiments.claims import CLAIMS, LABELS, Record, evaluate
from jointlab.experiments.claims.common import MARGIN_FACTOR, PP_DR_MEASURED, Results
from jointlab.io.outputs import atomic_write_text
from jointlab.sim import simulate  # the seam the benchmarks time (claims.common.simulate_extra calls it)

__all__ = ["CLAIMS", "LABELS", "PP_DR_MEASURED", "Record", "claims_json", "evaluate", "reproduction_markdown",
           "simulate", "write_reproduction"]

#: Where the report's text is quoted from (for the reader; the tests check every quote against it).
REPORT = "Trajectory Tracking Control via decentralized joint-level schemes (shared/seed/000_6761074674933269.txt)"


def _plant_text(results: Results) -> str:
    """How the runs' plant integrates a control period, from the experiments' ``[plant]`` tables."""
    opts = {(e.experiment.plant.integrator, e.experiment.plant.substeps, e.experiment.plant.control_period)
            for e in results.values()}
    if len(opts) != 1:
        return "plant integration as each experiment's [plant] table says"
    integrator, substeps, period = opts.pop()
    return (f"{period * 1e3:g} ms control period, the plant integrated with MuJoCo's {integrator} in {substeps} "
            f"substep{'s' if substeps != 1 else ''} a period")


def claims_json(records: list[Record], *, plant: str = "") -> str:
    """The records as JSON text: ``{"report", "plant", "counts", "claims": [...]}``."""
    counts = Counter(r.verdict for r in records)
    from jointlab.experiments.runner import versions

    doc = {"report": REPORT, "plant": plant, "unit_rule": "jointlab.experiments.units", "versions": versions(),
           "counts": {label: counts.get(label, 0) for label in LABELS}, "claims": [r.as_json() for r in records]}
    return json.dumps(doc, indent=1, ensure_ascii=False, allow_nan=False) + "\n"


def _cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def reproduction_markdown(records: list[Record], *, plant: str = "1 ms control period") -> str:
    """reproduction.md, rendered from the records (the same data as claims.json)."""
    counts = Counter(r.verdict for r in records)
    lines = [
        "# Reproduction of the report's findings",
        "",
        f"Each row is one claim of the report, judged by `jointlab.experiments.claims` on the runs in this folder "
        f"(MuJoCo plant, Pinocchio controller model; {plant}); `claims.json` beside this file holds the same "
        "records with every measured figure. Figures are under `<experiment>/plots/`.",
        "",
        "The report's numbers are read by one unit rule (`jointlab.experiments.units`: its time unit is the "
        "millisecond, each gain maps to SI by its time dimension). Where the rule's gain cannot run on a 1 ms "
        "loop the files run a stated substitute; no controller is retuned to a time the report states, and the "
        "claims on such a time (C1, C4b) are judged at the report's own gains by the rule.",
        "",
        "Verdicts: " + ", ".join(f"{label} {counts.get(label, 0)}" for label in LABELS) + f" (of {len(records)}).",
        "",
        "Moved by: the rungs of the claim's difference ladder (below) whose change moves the verdict its figure "
        "gives, from the authors' own loop to the continuous plant; \"none\" when no change does, empty where the "
        "authors' loop has no figure for the claim.",
        "",
        "| | the report | tested | verdict | moved by | why | threshold | gains | figure |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in records:
        verdict = r.verdict if r.verdict == "reproduced" else f"**{r.verdict}**"
        why = r.why
        if r.near_integration_error:
            why = (f"**decided by a margin of {r.margin:.2g} rad, below {MARGIN_FACTOR:g}× the runs' integration error "
                   f"({r.integration_error:.2g} rad)**: {why}")
        cells = [r.id, f"“{r.quote}”", r.claim, verdict, _moved(r), why, f"{r.threshold} ({r.threshold_why})", r.gains,
                 f"`{r.figure}`" if r.figure else ""]
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    errors = [r.integration_error for r in records if r.integration_error is not None]
    near = [r.id for r in records if r.near_integration_error]
    if errors:
        lines += ["", f"Integration: the largest one-period integration error measured on these runs is {max(errors):.2g} rad "
                  "(each run's JSON, `integration_error`: sampled periods re-integrated at 4× the substeps); each claim "
                  "is held against the largest of its own experiment's runs. "
                  + (f"Verdicts decided by less than {MARGIN_FACTOR:g}× that: {', '.join(near)}." if near else
                     f"No verdict with a position margin is decided by less than {MARGIN_FACTOR:g}× that.")]
    with_authors = [r.id for r in records if r.authors is not None]
    reasons = sorted({r.authors_why for r in records if r.authors is None})
    lines += ["", f"The authors' own loop: `authors` in claims.json holds the same figure for {len(with_authors)} of "
              f"the {len(records)} claims ({', '.join(with_authors) or 'none'})"
              + (f", computed on {next(r.authors_why for r in records if r.authors is not None)}" if with_authors else "")
              + "; the others say why not: " + "; ".join(reasons) + "."]
    lines += _ladder_sections(records)
    return "\n".join(lines) + "\n"


def _moved(r: Record) -> str:
    """The table's "moved by" cell: the rungs that move the verdict, "none", or "" without a ladder."""
    if not r.ladder:
        return ""
    moved = ", ".join(r.ladder["moved_by"]) or "none"
    return moved + (" (rungs not computed)" if any(e["verdict"] == "not decidable" for e in r.ladder["rungs"]) else "")


def _figure_text(figure) -> str:
    """A rung's figure in one line: name = value, numbers to 3 significant digits."""
    if figure is None:
        return ""

    def show(v):
        if isinstance(v, dict):
            return "{" + ", ".join(f"{k}: {show(x)}" for k, x in v.items()) + "}"
        if isinstance(v, list):
            return "[" + ", ".join(show(x) for x in v) + "]"
        if isinstance(v, bool) or v is None or isinstance(v, str):
            return str(v)
        return f"{v:.3g}"

    return "; ".join(f"{k} = {show(v)}" for k, v in figure.items())


def _ladder_sections(records: list[Record]) -> list[str]:
    """The per-claim ladders: one collapsible detail per claim that has one."""
    with_ladder = [r for r in records if r.ladder]
    if not with_ladder:
        return []
    lines = ["", "## The difference ladders", "",
             "For each claim the authors' loop computes (`authors` in claims.json), the same figure on their loop "
             "(`jointlab.witness`) changed one step at a time toward correct physics (each change added to the ones "
             "before: SI gravity, SI friction, the corrected gravity coefficient, no clamps, the K_r-consistent pp "
             "scaling, full coupling compensation in pp_er), then on the continuous plant: the converged MuJoCo runs "
             "the claim is judged on, at the gains its row names. Each rung's verdict is what its figure gives against "
             "the claim's threshold; a rung marked not decidable could not be computed, and says why. A change that "
             "does not touch the figure's controllers repeats the previous rung's runs (applies: no). `ladder` in "
             "claims.json holds every figure.", ""]
    for r in with_ladder:
        lad = r.ladder
        moved = ", ".join(lad["moved_by"]) or "no rung"
        lines += ["<details>", f"<summary>{r.id}: {_cell(r.claim)} — moved by {moved}</summary>", "",
                  f"Threshold on the figure: {_cell(lad['threshold'])}."
                  + (f" {_cell(lad['moved_by_why'])}." if lad["moved_by_why"] else ""), "",
                  "| rung | applies | verdict | figure | why |", "|---|---|---|---|---|"]
        for e in lad["rungs"]:
            lines.append("| " + " | ".join(_cell(c) for c in (e["rung"], "yes" if e["applies"] else "no", e["verdict"],
                                                              _figure_text(e["figure"]), e["why"])) + " |")
        lines += ["", "</details>", ""]
    return lines


def write_reproduction(results: Results, out_dir: Path) -> Path:
    """Judge every claim and write ``claims.json`` and ``reproduction.md`` into ``out_dir``;
    returns the path of reproduction.md."""
    records = evaluate(results)
    plant = _plant_text(results)
    atomic_write_text(Path(out_dir) / "claims.json", claims_json(records, plant=plant))
    return atomic_write_text(Path(out_dir) / "reproduction.md", reproduction_markdown(records, plant=plant))
