"""``realism.md``: the realism ladder's verdicts, computed from a sweep's ``results.csv``.

A sweep over several plants (``[[plants]]``) writes this page beside its table. Every figure and
every verdict on it is computed here from the table's rows; nothing is typed by hand. A verdict is
given per arm, plant and controller, over the tasks (experiments) of that arm:

* **survives**: every task that met the tolerance on the first plant (the ideal twin, the plant the
  gains were tuned on) still meets it;
* **misses**: completes every task, but misses the tolerance in a task it met on the first plant;
* **diverges**: at least one task stopped early (state out of the bounded region, a non-finite
  torque, a controller error: the run's ``failure``).

The tolerance is the sweep file's (final |e| in rad); a run *meets* it when it completes and its
final |e| is at or below it. Each verdict is of one kind: measured, on MuJoCo, from the runs.

An arm is its joint count and its drive: tasks of the same joint count whose gear ratio (the
table's ``gear``) differs from the first one seen are their own arm (``2R, K_r = 100``), with their
own reference plant. :func:`drives_markdown` sets such drives side by side on the elastic plants:
the sampled-data bound of each drive's rotor, what the linear loop predicts and what MuJoCo did.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

#: The three verdicts, from best to worst.
VERDICTS = ("survives", "misses", "diverges")


@dataclass(frozen=True)
class RungVerdict:
    """One (arm, plant, controller) over the arm's tasks.

    Attributes:
        arm: the arm's label (``"2R"``, ``"7R"``: its joint count, from the table).
        plant, controller: names as in the table.
        verdict: one of :data:`VERDICTS`.
        tasks: how many tasks (experiments) of this arm the controller ran on this plant.
        met, met_ideal: tasks meeting the tolerance here, and on the first plant.
        diverged: tasks that stopped early, with the time of the stop [s] and why.
        lost: tasks met on the first plant and missed (or stopped) here.
        rms_ratio: the median over tasks of ‖rms e‖ here / on the first plant (None if not finite).
        saturated: the largest fraction of the run spent at a drive limit, over its tasks.
    """

    arm: str
    plant: str
    controller: str
    verdict: str
    tasks: int
    met: int
    met_ideal: int
    diverged: tuple[tuple[str, float, str], ...]
    lost: tuple[str, ...]
    rms_ratio: float | None
    saturated: float


def _joints(row: Mapping[str, Any]) -> int:
    """The arm's joint count from a row: its finite ``rms_e<i>`` columns."""
    n = 0
    while f"rms_e{n + 1}" in row:
        value = row[f"rms_e{n + 1}"]
        if not (isinstance(value, float) and math.isfinite(value)):
            break
        n += 1
    return n


def _gear(row: Mapping[str, Any]) -> float | None:
    value = row.get("gear")
    return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else None


def arm_labels(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Each row's arm: ``"<n>R"``, or ``"<n>R, K_r = <gear>"`` when its gear ratio differs from the
    first row's of the same joint count (a second drive on the same arm). The joint count is the
    experiment's: the most finite ``rms_e<i>`` columns over its rows (a run stopped at its first
    step has none)."""
    joints: dict[Any, int] = {}
    for row in rows:
        joints[row["experiment"]] = max(joints.get(row["experiment"], 0), _joints(row))
    first: dict[int, float | None] = {}
    out = []
    for row in rows:
        n, gear = joints[row["experiment"]], _gear(row)
        first.setdefault(n, gear)
        same = gear is None or first[n] is None or gear == first[n]
        out.append(f"{n}R" if same else f"{n}R, K_r = {gear:g}")
    return out


def _rows(columns: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    keys = list(columns)
    count = len(columns[keys[0]]) if keys else 0
    return [{k: columns[k][i] for k in keys} for i in range(count)]


def _meets(row: Mapping[str, Any], tolerance: float) -> bool:
    final = row["final_error"]
    return bool(row["complete"]) and isinstance(final, float) and final <= tolerance


def verdicts(columns: Mapping[str, Sequence[Any]], *, tolerance: float, plants: Sequence[str]) -> list[RungVerdict]:
    """The verdict of every (arm, plant, controller) of a results table (columns by name, as
    :func:`jointlab.studies.sweep.read_results` gives), ``plants`` in the sweep's order (the first
    is the reference plant)."""
    rows = _rows(columns)
    if not rows:
        return []
    base = plants[0]
    cells: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    labels = arm_labels(rows)
    for row, arm in zip(rows, labels):
        cells[(arm, str(row["plant"]), str(row["controller"]))].append({**row, "arm": arm})
    out = []
    order = list(dict.fromkeys(labels))
    arms = sorted(order, key=lambda a: (int(a.split("R")[0]), order.index(a)))
    controllers = list(dict.fromkeys(str(c) for c in columns["controller"]))
    for arm in arms:
        for plant in plants:
            for ctrl in controllers:
                here = cells.get((arm, plant, ctrl))
                if not here:
                    continue
                ideal = {r["experiment"]: r for r in cells.get((arm, base, ctrl), [])}
                out.append(_verdict(arm, plant, ctrl, here, ideal, tolerance))
    return out


def _verdict(arm, plant, ctrl, here, ideal, tolerance) -> RungVerdict:
    met_ideal = {e for e, r in ideal.items() if _meets(r, tolerance)}
    met = {r["experiment"] for r in here if _meets(r, tolerance)}
    diverged = tuple((r["experiment"], float(r["fail_time"]), str(r["failure"])) for r in here if not r["complete"])
    lost = tuple(sorted(met_ideal - met))
    ratios = []
    for r in here:
        ref = ideal.get(r["experiment"])
        if ref is not None and r["complete"] and ref["rms_e"] > 0 and math.isfinite(r["rms_e"]):
            ratios.append(r["rms_e"] / ref["rms_e"])
    ratios.sort()
    median = None
    if ratios:
        mid = len(ratios) // 2
        median = ratios[mid] if len(ratios) % 2 else 0.5 * (ratios[mid - 1] + ratios[mid])
    sat = [r["saturated"] for r in here if isinstance(r["saturated"], float) and math.isfinite(r["saturated"])]
    verdict = "diverges" if diverged else ("misses" if lost else "survives")
    return RungVerdict(arm, plant, ctrl, verdict, len(here), len(met), len(met_ideal), diverged, lost, median,
                       max(sat, default=0.0))


def _ratio(v: float | None) -> str:
    return "—" if v is None else f"{v:.3g}×"


def realism_markdown(columns: Mapping[str, Sequence[Any]], *, tolerance: float, plants: Sequence[str],
                     command: str, commit: str, plant_notes: Mapping[str, str] | None = None,
                     predictions: Sequence["Prediction"] = (), drives: Sequence["Drive"] = ()) -> str:
    """The page: its first line names ``command`` and ``commit``; then the counts per plant and arm,
    and every (arm, plant, controller) verdict with the figures that decide it."""
    vs = verdicts(columns, tolerance=tolerance, plants=plants)
    runs = len(next(iter(columns.values()), []))
    arms = list(dict.fromkeys(v.arm for v in vs))
    lines = [
        f"<!-- written by `{command}` at jointlab {commit}: every figure and verdict below is computed from "
        "results.csv by jointlab.studies.realism_report -->",
        "# The realism ladder: which controllers survive a real arm",
        "",
        f"{runs} runs: every controller on {len(plants)} plants ({', '.join(f'`{p}`' for p in plants)}), "
        f"on the {' and '.join(arms)} arms. The first plant, `{plants[0]}`, is the reference: the plant the gains "
        "were tuned on. A run **meets the tolerance** when it completes and its final |e| is at most "
        f"{tolerance:g} rad (the sweep file's `tolerance`: the error a regulation task should end within, "
        "well above the plant's integration error and the encoders' resolution).",
        "",
        "Verdicts, per arm, plant and controller over the arm's tasks (kind: measured on MuJoCo, from "
        "`results.csv`): **survives**: every task met on the reference plant is still met; **misses**: "
        "every task completes, but one met on the reference plant is missed; **diverges**: a task stopped "
        "early (the run's `failure`).",
        "",
        "## Counts",
        "",
        "| plant | " + " | ".join(f"{a}: survives | {a}: misses | {a}: diverges" for a in arms) + " |",
        "|---|" + "---:|" * (3 * len(arms)),
    ]
    for plant in plants:
        cells = []
        for arm in arms:
            here = [v for v in vs if v.arm == arm and v.plant == plant]
            cells += [str(sum(v.verdict == k for v in here)) + f" of {len(here)}" if k == "survives" else
                      str(sum(v.verdict == k for v in here)) for k in VERDICTS]
        lines.append(f"| `{plant}` | " + " | ".join(cells) + " |")
    for plant in plants[1:]:
        lines += ["", f"## `{plant}`", ""]
        if plant_notes and plant in plant_notes:
            lines += [plant_notes[plant], ""]
        for arm in arms:
            here = [v for v in vs if v.arm == arm and v.plant == plant]
            if not here:
                continue
            groups = {k: [v.controller for v in here if v.verdict == k] for k in VERDICTS}
            summary = "; ".join(f"{k}: {', '.join(c) if c else 'none'}" for k, c in groups.items())
            lines += [f"**{arm}.** {summary}.", ""]
            lines += ["| controller | verdict | met here / on the reference | median ‖rms e‖ ratio to the reference "
                      "| largest saturated fraction | what decides it |", "|---|---|---:|---:|---:|---|"]
            for v in here:
                lines.append(f"| {v.controller} | {v.verdict} | {v.met} / {v.met_ideal} of {v.tasks} | "
                             f"{_ratio(v.rms_ratio)} | {v.saturated:.2f} | {_why(v)} |")
            lines.append("")
    lines += predictions_markdown(predictions)
    lines += drives_markdown(drives, columns, predictions, tolerance=tolerance)
    return "\n".join(lines).rstrip() + "\n"


def _why(v: RungVerdict) -> str:
    if v.diverged:
        return "; ".join(f"{e}: stopped at t = {t:.3f} s ({why})" for e, t, why in v.diverged).replace("|", "\\|")
    if v.lost:
        return "missed " + ", ".join(v.lost)
    return "every task met on the reference is met"


def write_realism(sweep: Any, results: Any, out: Any, *, command: str) -> Any:
    """``out/realism.md`` from the table at ``results`` (a sweep over its plants, the first the
    reference), with the elastic rungs' predictions; returns its path, or None when the sweep has a
    single plant (no ladder to judge)."""
    from pathlib import Path

    from jointlab.io.outputs import atomic_write_text
    from jointlab.provenance import source_commit
    from jointlab.studies.sweep import read_results

    if len(sweep.plants) < 2:
        return None
    columns = read_results(results)
    preds = elastic_predictions(sweep)
    text = realism_markdown(columns, tolerance=sweep.tolerance, plants=list(sweep.plants), command=command,
                            commit=source_commit(), predictions=preds, drives=sweep_drives(sweep))
    return atomic_write_text(Path(out) / "realism.md", text)


# --- where theory predicts the verdict: the elastic rungs' linear sampled-data loop ------------------
@dataclass(frozen=True)
class Prediction:
    """One regulation task on one elastic plant: the linear sampled-data loop's spectral radius at
    the law's rest point (jointlab.analysis.linear_loop; > 1: unstable), beside what MuJoCo did."""

    plant: str
    experiment: str
    controller: str
    control_period: float
    spectral_radius: float
    measured_stable: bool | None


def elastic_predictions(sweep: Any) -> list[Prediction]:
    """The prediction of every (elastic plant, regulation task, controller) of ``sweep`` (a
    :class:`~jointlab.studies.sweep.Sweep`), beside the measured outcome: the same run on MuJoCo
    (its plant, gains, start and duration) judged by the summary's ``stable`` column
    (:func:`jointlab.analysis.stability.run_verdict`: a run that stays bounded but keeps
    oscillating is not stable)."""
    import dataclasses

    from jointlab.analysis import linear_loop
    from jointlab.analysis.stability import run_verdict
    from jointlab.experiments.runner import prepare
    from jointlab.sim import simulate
    from jointlab.sim.references import Constant

    out = []
    for pi, plant_name in enumerate(sweep.plants):
        for ei, exp in enumerate(sweep.experiments):
            opts = sweep.plant_options[ei][pi] if sweep.plant_options else None
            if opts is None or not opts.elastic or not isinstance(exp.reference, Constant) or not _linear(opts):
                continue
            prepared = prepare(dataclasses.replace(exp, plant=opts))
            q_d = np.asarray(exp.reference.sample(np.zeros(1)).q[0])
            for ctype in sweep.controllers[ei]:
                ctrl = next((c for label, c, _ in prepared.built if label == ctype), None) or \
                    next((c for _, c, _ in prepared.built if c.name == ctype), None)
                if ctrl is None:
                    continue
                loop = linear_loop(ctrl, prepared.plant, q_d=q_d, margins=False)
                with np.errstate(all="ignore"):
                    run = simulate(prepared.plant, ctrl, exp.reference, duration=sweep.duration or exp.duration,
                                   q0=np.array(exp.q0), dq0=np.array(exp.dq0))[0]
                out.append(Prediction(plant_name, exp.name, ctype, opts.control_period, float(loop.spectral_radius),
                                      bool(run_verdict(run)["stable"])))
    return out


def _linear(opts: Any) -> bool:
    """Whether the linear sampled-data model holds the plant: no torque limit, dry friction or
    encoder steps (which it leaves out: they bound or quantize what the linear loop would do)."""
    return opts.torque_limit is None and opts.coulomb is None and opts.encoder_counts is None


def predictions_markdown(preds: Sequence[Prediction]) -> list[str]:
    """The section of realism.md that sets the elastic rungs' predictions beside the runs."""
    if not preds:
        return []
    agree = [p for p in preds if p.measured_stable is not None and (p.spectral_radius < 1.0) == p.measured_stable]
    known = [p for p in preds if p.measured_stable is not None]
    lines = ["", "## Where theory predicts the verdict: the elastic rungs", "",
             "The encoder of an elastic drive reads the rotor. Above the spring's frequency the motor's loop sees the "
             "rotor alone, and a sampled velocity loop on an inertia J is stable only while its velocity gain k_d "
             "keeps k_d·dt/J below about 2: a bound of sampled-data feedback at this control period, not of the "
             "spring (continuous-time feedback on the rotor is stable at every gain). The prediction below is the "
             "spectral radius ρ of the whole linear sampled-data loop (arm linearized at the law's rest point, the "
             "two-mass drives, zero-order hold, the law's own gains: `jointlab.analysis.linear_loop`, "
             "docs/boundaries.md); ρ < 1 predicts stable. Elastic plants with torque limits, dry friction or "
             "encoder steps are left out: the linear model does not hold them. Measured: the same run on MuJoCo judged by the summary's "
             "`stable` column (its error and speed envelope decays; a bounded oscillation is not stable). Kind: "
             "prediction by analysis, measurement on MuJoCo.", "",
             f"Prediction and run agree in {len(agree)} of {len(known)} cases.", "",
             "| plant | control period [ms] | task | controller | predicted ρ | predicted | measured | agree |",
             "|---|---:|---|---|---:|---|---|---|"]
    for p in preds:
        predicted = "stable" if p.spectral_radius < 1.0 else "unstable"
        measured = "—" if p.measured_stable is None else ("stable" if p.measured_stable else "unstable")
        ok = "—" if p.measured_stable is None else ("yes" if (p.spectral_radius < 1.0) == p.measured_stable else "**no**")
        lines.append(f"| `{p.plant}` | {p.control_period * 1e3:g} | {p.experiment} | {p.controller} | "
                     f"{p.spectral_radius:.4f} | {predicted} | {measured} | {ok} |")
    return lines


# --- two drives on one arm: the report's K_r = 4 beside a real arm's reduction ----------------------
#: The plant keys that belong to one motor (motor-side limits and resolution): a preset written for
#: one drive's motor does not describe another drive's.
MOTOR_KEYS = ("torque_limit", "speed_limit", "encoder_counts")


@dataclass(frozen=True)
class Drive:
    """One drive of a planar arm in a sweep.

    Attributes:
        label: the arm's label in the table (:func:`arm_labels`).
        joints: joint count.
        gear: K_r (the first joint's) [-].
        rotor_inertia: J_m, motor side (the first joint's) [kg·m²].
        tasks: the drive's nominal regulation tasks (constant reference, no mismatch): experiment names.
        elastic: the sweep's elastic plants and their control periods [s], in sweep order.
        motor_bound: the plants whose options carry :data:`MOTOR_KEYS` (written for one motor).
    """

    label: str
    joints: int
    gear: float
    rotor_inertia: float
    tasks: tuple[str, ...]
    elastic: tuple[tuple[str, float], ...]
    motor_bound: tuple[str, ...]

    @property
    def reflected(self) -> float:
        """K_r²·J_m, the rotor's inertia at the joint [kg·m²]."""
        return self.gear**2 * self.rotor_inertia


def sweep_drives(sweep: Any) -> list[Drive]:
    """The drives of ``sweep``'s planar arms, labelled as :func:`arm_labels` labels the table's rows;
    empty unless some joint count has more than one drive."""
    from jointlab.sim.references import Constant

    first: dict[int, float] = {}
    found: dict[str, dict[str, Any]] = {}
    for ei, exp in enumerate(sweep.experiments):
        arm = exp.arm if exp.robot is None else None
        if arm is None:
            continue
        gear, rotor = float(arm.gear_ratios[0]), float(arm.rotor_inertias[0])
        first.setdefault(arm.n, gear)
        label = f"{arm.n}R" if gear == first[arm.n] else f"{arm.n}R, K_r = {gear:g}"
        entry = found.setdefault(label, {"joints": arm.n, "gear": gear, "rotor": rotor, "tasks": [], "ei": ei})
        if isinstance(exp.reference, Constant) and exp.mismatch is None:
            entry["tasks"].append(exp.name)
    counts = defaultdict(int)
    for e in found.values():
        counts[e["joints"]] += 1
    out = []
    for label, e in found.items():
        if counts[e["joints"]] < 2:
            continue
        opts = sweep.plant_options[e["ei"]] if sweep.plant_options else ()
        elastic = tuple((name, o.control_period) for name, o in zip(sweep.plants, opts) if o.elastic)
        bound = tuple(name for name, o in zip(sweep.plants, opts) if any(getattr(o, k) is not None for k in MOTOR_KEYS))
        out.append(Drive(label, e["joints"], e["gear"], e["rotor"], tuple(e["tasks"]), elastic, bound))
    return out


def drives_markdown(drives: Sequence[Drive], columns: Mapping[str, Sequence[Any]], predictions: Sequence[Prediction],
                    *, tolerance: float) -> list[str]:
    """The section of realism.md that sets an arm's drives side by side on the elastic plants: each
    drive's reflected rotor inertia and the sampled-data bound on a velocity gain it allows, the
    linear loop's prediction and MuJoCo's outcome on the drive's nominal regulation tasks."""
    if not drives:
        return []
    from jointlab.arm.params import ArmParams

    report = ArmParams()
    rows = _rows(columns)
    lines = []
    for n in dict.fromkeys(d.joints for d in drives):
        group = [d for d in drives if d.joints == n]
        names = ", ".join(f"K_r = {d.gear:g} with J_m = {d.rotor_inertia:g} kg·m² (K_r²J_m = {d.reflected:.3g} kg·m²)"
                          for d in group)
        lines += ["", f"## {n}R: the drives side by side on the elastic plants", "",
                  f"The {n}R runs on {len(group)} drives: {names}."]
        for d in group:
            if n == report.n and d.gear == report.gear_ratios[0] and d.rotor_inertia == report.rotor_inertias[0]:
                lines[-1] += (f" K_r = {d.gear:g} is the report's drive, unlike real arms of this size, whose reductions "
                              "are 50 to 160 (the iiwa 14's 160) and whose motor loop sees mostly the reflected rotor.")
        lines[-1] += (" On an elastic plant the encoder reads the rotor, and a sampled velocity loop on it is stable only "
                      "while k_d·dt/(K_r²J_m) stays below about 2: the bound 2K_r²J_m/dt on a joint-side velocity gain "
                      "grows with the reflected inertia. Below, each drive's nominal regulation tasks on each elastic "
                      "plant: the controllers the linear sampled-data loop predicts unstable (ρ ≥ 1), those whose run "
                      "stopped early on MuJoCo, and those that met the tolerance (results.csv).")
        other = list(dict.fromkeys(p for d in group[1:] for p in d.motor_bound))
        if other:
            lines[-1] += (" The motor keys of the presets (torque and speed limits, encoder) are written for the report's "
                          f"motor: on {', '.join(f'`{p}`' for p in other)} the other drives run with that motor's limits, "
                          "not their own, and their verdicts there are not a real drive's.")
        lines += ["", "| plant | control period [ms] | drive | K_r²J_m [kg·m²] | bound 2K_r²J_m/dt [N·m·s/rad] | "
                  "predicted unstable | diverged on MuJoCo | met the tolerance |", "|---|---:|---|---:|---:|---|---|---|"]
        for plant, dt in group[0].elastic:
            for d in group:
                preds = [p for p in predictions if p.plant == plant and p.experiment in d.tasks]
                mine = [r for r in rows if str(r["plant"]) == plant and r["experiment"] in d.tasks]
                unstable = sorted({p.controller for p in preds if p.spectral_radius >= 1.0})
                stopped = sorted({str(r["controller"]) for r in mine if not r["complete"]})
                met = sorted({str(r["controller"]) for r in mine if _meets(r, tolerance)})
                show = lambda xs: ", ".join(xs) if xs else "none"  # noqa: E731
                predicted = show(unstable) if preds else "— (the linear model does not hold this plant)"
                lines.append(f"| `{plant}` | {dt * 1e3:g} | {d.label} | {d.reflected:.3g} | {2 * d.reflected / dt:.3g} | "
                             f"{predicted} | {show(stopped)} | {show(met)} |")
    return lines
