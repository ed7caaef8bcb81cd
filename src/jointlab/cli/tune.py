"""``jointlab tune FILE.toml [--out DIR]``: LQR weights from a step specification (:mod:`jointlab.studies.tune`).

The file::

    name = "tune_lqr"
    [arm]                 optional ArmParams (the report's Table 1 when omitted)
    [step]                q_start = [...] [rad], size = [...] [rad]
    [spec]                settling_time [s], band [fraction of the step], overshoot [fraction],
                          peak_motor_torque [N·m] (number or per joint; on u = τ_m − d)
    [search]              scale_min, scale_max, grid, horizon [s], refine
    [verify]              duration [s], disturbance_rejection (default true)

Prints the spec-against-achieved table and writes it to DIR/tune.md and DIR/tune.json, with the
``[[controllers]]`` entry to paste into an experiment file. Exit code: 0 when every spec is met
on the linear model and on the plant; 1 otherwise, with the word INFEASIBLE when no weights in the
search box meet the spec on the linear model (the closest found is reported), or NOT MET ON PLANT
when the linear design meets it but the plant run does not. Bad files: exit 2 (ConfigError).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from jointlab.errors import ConfigError, ModelError
from jointlab.io.validate import read_toml
from jointlab.arm.params import ArmParams
from jointlab.cli.flags import output_dir


@dataclass(frozen=True)
class TuneConfig:
    name: str
    description: str
    arm: ArmParams
    spec: Any  # tune.TuneSpec
    options: Any  # tune.SearchOptions
    duration: float
    disturbance_rejection: bool


def parse_tune(data: Mapping[str, Any]) -> TuneConfig:
    """A tune document through the schema (:class:`jointlab.schema.kinds.TuneFile`): the [arm]
    first, then, with its joint count, the whole document."""
    from jointlab.schema.core import validate  # the schema where it is used: `jointlab --help` stays quick
    from jointlab.schema.kinds import TuneFile
    from jointlab.schema.sections import Arm
    from jointlab.studies.tune import SearchOptions, TuneSpec

    if not isinstance(data, Mapping):
        validate(TuneFile, data)
    arm = validate(Arm, data.get("arm", {}), where="arm").params()
    n = arm.n
    doc = validate(TuneFile, data, n=n)
    spec = TuneSpec(q_start=doc.step.q_start or (0.0,) * n, step=doc.step.size, settling_time=doc.spec.settling_time,
                    band=doc.spec.band, overshoot=doc.spec.overshoot, peak_motor_torque=doc.spec.peak_motor_torque)
    search = doc.search
    horizon = search.horizon if search.horizon is not None else max(2.0, 3 * spec.settling_time)
    options = SearchOptions(scale_min=search.scale_min, scale_max=search.scale_max, grid=search.grid, horizon=horizon,
                            refine=search.refine)
    duration = doc.verify.duration if doc.verify.duration is not None else options.horizon
    if duration < spec.settling_time:
        raise ConfigError(f"verify.duration: {duration:g} s is shorter than spec.settling_time = {spec.settling_time:g} s")
    return TuneConfig(name=doc.name, description=doc.description, arm=arm, spec=spec, options=options, duration=duration,
                      disturbance_rejection=doc.verify.disturbance_rejection)


def load_tune(path: str | Path) -> TuneConfig:
    path = Path(path)
    data, _ = read_toml(path, "tune")
    try:
        return parse_tune(data)
    except (ConfigError, ModelError) as exc:
        raise ConfigError(f"{path.name}: {exc}") from None


def status_of(result: Any, check: Any) -> str:
    """MET, INFEASIBLE (not met on the linear model) or NOT MET ON PLANT."""
    if not result.feasible:
        return "INFEASIBLE"
    return "MET" if bool(check.meets.all()) else "NOT MET ON PLANT"


def report(cfg: TuneConfig, result: Any, check: Any) -> tuple[str, dict[str, Any]]:
    """The spec-against-achieved table (markdown) and the JSON record."""
    from jointlab.studies.tune import lqr_gains_table

    spec = cfg.spec
    status = status_of(result, check)

    def fmt_t(v: float) -> str:
        return "never" if not math.isfinite(v) else f"{v:.3f}"

    lines = [
        f"# {cfg.name}: LQR weights from a specification", "",
        (cfg.description + "\n") if cfg.description else "",
        f"Step: q_start = {list(spec.q_start)} rad, Δq = {list(spec.step)} rad. Settling band ±{spec.band:g}·|Δq|. "
        "Linear model: the nominal decentralized model, sampled with a ZOH at 1 ms. Plant: MuJoCo, LQR "
        + ("with its disturbance term d̂ (nominal model), so no gravity offset; torque spec on u = τ_m − d̂"
           if check.disturbance_rejection else "without d̂: the gravity offset shows as the final error; torque spec on τ_m") + ".", "",
        "| joint | quantity | spec | linear model | plant | met (linear / plant) |", "|---|---|---|---|---|---|",
    ]
    lm, pm = result.linear, check.metrics
    lmeet, pmeet = result.linear.meets(spec), check.meets
    for i in range(spec.n):
        lines.append(f"| {i + 1} | settling time [s] | ≤ {spec.settling_time:g} | {fmt_t(lm.settling_time[i])} | "
                     f"{fmt_t(pm.settling_time[i])} | {_yn(lmeet[i, 0])} / {_yn(pmeet[i, 0])} |")
        lines.append(f"| {i + 1} | overshoot [%] | ≤ {100 * spec.overshoot:g} | {100 * lm.overshoot[i]:.2f} | "
                     f"{100 * pm.overshoot[i]:.2f} | {_yn(lmeet[i, 1])} / {_yn(pmeet[i, 1])} |")
        lines.append(f"| {i + 1} | peak motor torque u [N·m] | ≤ {spec.peak_motor_torque[i]:g} | {lm.peak_torque[i]:.3g} | "
                     f"{pm.peak_torque[i]:.3g} | {_yn(lmeet[i, 2])} / {_yn(pmeet[i, 2])} |")
        lines.append(f"| {i + 1} | peak total τ_m [N·m] (reported) | – | – | {check.peak_total_torque[i]:.3g} | – |")
        lines.append(f"| {i + 1} | final \\|e\\| [rad] (reported) | – | {lm.final_error[i]:.2e} | {pm.final_error[i]:.2e} | – |")
    gains = lqr_gains_table(result, disturbance_rejection=cfg.disturbance_rejection)
    poles = np.asarray(result.design.poles, complex)
    lines += [
        "", f"**{status}**" + ("" if status == "MET" else
                               " — the closest found is shown (worst normalized ratio per joint: "
                               + ", ".join(f"{r:.3g}" for r in result.ratio) + ")"), "",
        "Weights (Bryson's rule × scale): Q = diag(" + ", ".join(f"{v:.6g}" for v in result.Q) + ") on (q_m [rad], q̇_m [rad/s]), "
        "R = diag(" + ", ".join(f"{v:.6g}" for v in result.R) + ") on τ_m [N·m]; scales (α_q, α_v) per joint: "
        + "; ".join(f"({a:.4g}, {b:.4g})" for a, b in result.scales) + ".",
        "Closed-loop poles [1/s]: " + ", ".join(f"{p.real:.4g}{p.imag:+.4g}j" for p in sorted(poles, key=lambda p: (p.real, p.imag))) + ".",
        "", "Experiment-file entry:", "", "```toml", "[[controllers]]", 'type = "lqr"',
        f"Q = {gains['Q']}", f"R = {gains['R']}", f"disturbance_rejection = {str(gains['disturbance_rejection']).lower()}", "```", "",
    ]
    lines += [f"- {w}" for w in result.warnings]
    record = {
        "name": cfg.name, "status": status,
        "spec": {"q_start": list(spec.q_start), "step": list(spec.step), "settling_time": spec.settling_time, "band": spec.band,
                 "overshoot": spec.overshoot, "peak_motor_torque": list(spec.peak_motor_torque)},
        "Q": result.Q.tolist(), "R": result.R.tolist(), "scales": result.scales.tolist(), "bryson_Q": result.bryson_Q.tolist(),
        "K": np.asarray(result.design.K).tolist(), "poles": [[p.real, p.imag] for p in poles],
        "linear": result.linear.to_dict(), "plant": check.metrics.to_dict(), "plant_peak_total_torque": check.peak_total_torque.tolist(),
        "linear_meets": result.linear.meets(spec).tolist(), "plant_meets": check.meets.tolist(), "ratio": result.ratio.tolist(),
        "disturbance_rejection": check.disturbance_rejection, "plant_complete": check.complete, "warnings": result.warnings,
        "controller": {"type": "lqr", **gains},
    }
    return "\n".join(lines), record


def _yn(v: Any) -> str:
    return "yes" if bool(v) else "NO"


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("tune", help="choose LQR weights Q, R to meet a step specification; verify on the plant")
    p.add_argument("file", type=Path)
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/<timestamp>/)")
    p.add_argument("--force", action="store_true", help="write into an existing non-empty folder")
    p.set_defaults(handler=cmd_tune)


def run_tune(cfg: TuneConfig):
    from jointlab.studies.tune import tune_lqr, verify_on_plant

    result = tune_lqr(cfg.arm, cfg.spec, cfg.options)
    check = verify_on_plant(cfg.arm, result, cfg.spec, duration=cfg.duration, disturbance_rejection=cfg.disturbance_rejection)
    return result, check


def cmd_tune(args: argparse.Namespace) -> int:
    from jointlab.io.outputs import atomic_write_text, write_json

    cfg = load_tune(args.file)
    out = output_dir(args)
    result, check = run_tune(cfg)
    text, record = report(cfg, result, check)
    atomic_write_text(out / "tune.md", text)
    write_json(out / "tune.json", record)
    print(text)
    print(f"results in {out}")
    return 0 if record["status"] == "MET" else 1
