"""The report's claims under model mismatch (sections 3, 4.3 and 5; Figs. 12-14)."""

from __future__ import annotations

from typing import Any

import numpy as np

from jointlab.arm.params import perturb
from jointlab.experiments import models, units
from jointlab.experiments.claims.common import (BAND, FILE_GAINS, FINE_SUBSTEPS, INTEGRATION_BOUND, PP_DR_MEASURED,
                                                ClaimSpec, Context, final_error, fmt, rms, simulate_extra, spec, verdict)
from jointlab.model.pinocchio_model import ControllerModel

#: The last part of a regulation run whose error is the steady error [s].
STEADY_WINDOW = 1.0
#: The draws of C7f.
MISMATCH_SEEDS = tuple(range(10))
#: "Almost the same behavior": a relative change of the error figure up to this.
SAME_BEHAVIOUR = 0.2
#: The report's decentralized controllers (its Table 2 and LQR).
DECENTRALIZED = ("pp", "pp_dr", "pp_sm", "lqr")


def fbl_predicted_steady_error(ctx: Context) -> np.ndarray:
    """fbl's steady error under mismatch from the models alone [rad]: at rest fbl applies
    M̂(q)K_p e + ĝ(q) and the arm needs g(q), so e = K_p⁻¹ M̂(q)⁻¹ (g(q) − ĝ(q)) at q = q_d − e
    (fixed-point iteration; M̂, ĝ the controller's model, g the plant's arm)."""
    res = ctx.results["regulation_mismatch"]
    exp, belief = res.experiment, res.model
    truth = ControllerModel.from_params(exp.arm)
    kp = np.asarray(res.by_label()["fbl"].controller.kp, dtype=float)
    qd = np.asarray(exp.reference.sample(np.array([exp.duration])).q[0], dtype=float)
    e = np.zeros(exp.arm.n)
    for _ in range(20):
        q = qd - e
        e = np.linalg.solve(belief.mass_matrix(q), truth.gravity(q) - belief.gravity(q)) / kp
    return e


def steady_ripple(tr, window: float = STEADY_WINDOW) -> tuple[np.ndarray, float]:
    """Over the last ``window`` seconds: peak-to-peak error per joint [rad] and max |q̇| [rad/s]."""
    tail = tr.t >= tr.t[-1] - window
    return np.ptp(tr.e[tail], axis=0), float(np.abs(tr.dq[tail]).max())


def judge_c7_fbl_offset(ctx: Context) -> dict[str, Any]:
    fbl = ctx.traj("regulation_mismatch", "fbl")
    e = fbl.e[-1]
    predicted = fbl_predicted_steady_error(ctx)
    res = ctx.results["regulation_mismatch"]
    kp, kd = units.REPORT_GAINS["fbl_code"].si
    _, rule = ctx.once("fbl_code_mismatch", lambda: simulate_extra(res.experiment, "fbl", {"kp": kp, "kd": kd}, res.model,
                                                                   substeps=FINE_SUBSTEPS))
    ok = bool(np.abs(e).max() > BAND)
    return dict(margin=float(np.abs(e).max()) - BAND, measured={"final_error": e, "predicted_static_error": predicted,
                          "final_error_rule_gains": rule.e[-1] if rule.complete else None},
                threshold=f"fbl's final |e| > {BAND:g} rad (the band in which C1 calls q_d reached)",
                threshold_why="'does not reach the desired pose': an error a regulation is judged by",
                verdict=verdict(ok),
                why=f"fbl ends {fmt(e)} rad off, the static balance K_p^-1 M̂^-1 (g - ĝ) predicts {fmt(predicted)}: a real "
                    "steady offset, but inside 1 mrad and far inside what the report's figure shows; its size is "
                    f"1/K_p: at the report's FBL gains by the rule it is {fmt(rule.e[-1])} rad",
                gains=FILE_GAINS, figure="regulation_mismatch/positions.png")


def judge_c7_micro(ctx: Context) -> dict[str, Any]:
    fbl = ctx.traj("regulation_mismatch", "fbl")
    ripple, speed = steady_ripple(fbl)
    res = ctx.results["regulation_mismatch"]
    kp, kd = units.REPORT_GAINS["fbl_code"].si
    _, rule = ctx.once("fbl_code_mismatch", lambda: simulate_extra(res.experiment, "fbl", {"kp": kp, "kd": kd}, res.model,
                                                                   substeps=FINE_SUBSTEPS))
    rule_ripple = steady_ripple(rule)[0] if rule.complete else None
    ok = bool(ripple.max() > INTEGRATION_BOUND)
    return dict(margin=float(ripple.max()) - INTEGRATION_BOUND,
                measured={"ripple_last_1s": ripple, "max_speed_last_1s": speed, "ripple_last_1s_rule_gains": rule_ripple},
                threshold=f"peak-to-peak error over the last {STEADY_WINDOW:g} s > {INTEGRATION_BOUND:g} rad",
                threshold_why="motion below the plant's integration bound is not physics",
                verdict=verdict(ok),
                why=f"over the last {STEADY_WINDOW:g} s fbl's error moves {fmt(ripple)} rad peak to peak, |q̇| <= "
                    f"{speed:.2g} rad/s: it rests (at the report's FBL gains by the rule: {fmt(rule_ripple)} rad). On the report's model, integrated to "
                    "convergence, fbl comes to rest",
                gains=FILE_GAINS, figure="regulation_mismatch/positions.png")


def judge_c7_pd(ctx: Context) -> dict[str, Any]:
    nom, mis = ctx.traj("regulation", "pd"), ctx.traj("regulation_mismatch", "pd")
    change = float(np.abs(nom.q - mis.q).max())
    return dict(measured={"trajectory_change": change}, threshold="max |q_mismatch - q_nominal| over the run = 0",
                threshold_why="pd reads no model: on the same plant its run must be the same bit for bit",
                verdict=verdict(change == 0.0), why=f"pd's trajectory moves by {change:.1g} rad",
                gains=FILE_GAINS, figure="regulation_mismatch/positions.png")


def judge_c7_pp(ctx: Context) -> dict[str, Any]:
    nom, mis = final_error(ctx.traj("regulation", "pp")), final_error(ctx.traj("regulation_mismatch", "pp"))
    change = float(abs(mis.max() - nom.max()) / nom.max())
    c_nom, c_mis = ctx.run("regulation", "pp").controller, ctx.run("regulation_mismatch", "pp").controller
    stiff = lambda c: c.K[np.arange(c.n), np.arange(c.n)] * c.gear**2  # noqa: E731  joint side [N m/rad]
    ok = change <= SAME_BEHAVIOUR
    return dict(measured={"offset_nominal": nom, "offset_mismatch": mis, "relative_change": change,
                          "stiffness_nominal": stiff(c_nom), "stiffness_mismatch": stiff(c_mis)},
                threshold=f"pp's max final |e| changes by <= {SAME_BEHAVIOUR:.0%} (pp designed on the believed model)",
                threshold_why="'almost the same behavior'; pp designed on the believed model as the report's (its code "
                              "places on a_r): designed on the nominal one it would be the nominal run, a tautology",
                verdict=verdict(ok),
                why=f"pp's offset moves {fmt(nom)} -> {fmt(mis)} rad ({change:.0%}): its law reads no model, but its "
                    f"design places poles on the believed M̄, so its joint stiffness is {fmt(stiff(c_mis))} N m/rad "
                    f"instead of {fmt(stiff(c_nom))}",
                gains=FILE_GAINS, figure="regulation_mismatch/positions.png")


def judge_c7_dr_file(ctx: Context) -> dict[str, Any]:
    pp = final_error(ctx.traj("regulation_mismatch", "pp"))
    dr = final_error(ctx.traj("regulation_mismatch", "pp_dr"))
    dm = final_error(ctx.traj("regulation_mismatch", PP_DR_MEASURED))
    ok = bool(max(dr.max(), dm.max()) > pp.max())
    return dict(measured={"final_pp": pp, "final_pp_dr": dr, "final_pp_dr_measured": dm},
                threshold="in the file's draw (n_r = 0.5, seed 1) pp_dr's final max |e| (either q̈) > pp's",
                threshold_why="'adding the error rejection term d produces undesirable effects' (Fig. 13), same poles",
                verdict=verdict(ok),
                why=f"final |e| pp {fmt(pp)}, pp_dr {fmt(dr)} (q̈_d), {fmt(dm)} rad (measured q̈): in this draw the d term "
                    "from the wrong model still helps",
                gains=FILE_GAINS, figure="regulation_mismatch/pp_vs_pp_dr.png")


def judge_c7_dr_helps(ctx: Context) -> dict[str, Any]:
    pp = final_error(ctx.traj("regulation_mismatch", "pp"))
    dr = final_error(ctx.traj("regulation_mismatch", "pp_dr"))
    ok = bool(dr.max() < pp.max())
    return dict(measured={"final_pp": pp, "final_pp_dr": dr},
                threshold="in the file's draw pp_dr's final max |e| < pp's (same poles)",
                threshold_why="'applying error rejection further reduces offset errors', under mismatch",
                verdict=verdict(ok),
                why=f"final |e| pp {fmt(pp)}, pp_dr {fmt(dr)} rad: the report says this and, two sentences on, that the "
                    "d term 'produces undesirable effects' in the same experiment (C7e): the file's draw agrees with this one",
                gains=FILE_GAINS, figure="regulation_mismatch/pp_vs_pp_dr.png")


#: The gear ratios of C7h.
MISMATCH_GEARS = (4.0, 8.0, 16.0, 32.0)


def judge_c7_gear_mismatch(ctx: Context) -> dict[str, Any]:
    def make():
        res = ctx.results["regulation_mismatch"]
        exp = res.experiment
        s = spec(exp, "pp")
        offs = []
        for g in MISMATCH_GEARS:
            arm = exp.arm.replace(gear_ratios=(g,) * exp.arm.n)
            model = ControllerModel.from_params(models.mismatched_arm(arm, exp.mismatch)[0])  # the file's draw
            offs.append(float(final_error(simulate_extra(exp, s.type, s.gains, model, arm=arm, duration=4.0)[1]).max()))
        return offs
    offs = np.array(ctx.once("gear_series_mismatch", make))
    falls = bool(np.all(np.diff(offs) < 0))
    return dict(measured={"gears": list(MISMATCH_GEARS), "offset": offs},
                threshold="under mismatch pp's max final |e| falls at every step K_r = 4, 8, 16, 32 (same poles, 4 s)",
                threshold_why="'Choosing higher gear ratios K_r ... further reduces offset errors', with model mismatch",
                verdict=verdict(falls),
                why=f"pp designed on the believed model (n_r = 0.5, seed 1, each K_r on both sides): offsets {fmt(offs)} "
                    "rad; as in the nominal case (C3b) the fall comes from the rotor inertia J_m",
                gains=FILE_GAINS + "; extra runs of 4 s", figure="regulation_mismatch/positions.png")


def draws(ctx: Context, n_r: float) -> dict[str, int]:
    """Over :data:`MISMATCH_SEEDS` at ``n_r``: how many end pp_dr (each form) worse than pp at the same
    poles (a diverged run counts as worse), and how many diverged."""
    def make():
        exp = ctx.experiment("regulation")
        labels = ("pp_dr", PP_DR_MEASURED)
        out = {**dict.fromkeys(labels, 0), **{f"{label}_diverged": 0 for label in labels}}
        for seed in MISMATCH_SEEDS:
            model = ControllerModel.from_params(perturb(exp.arm, n_r, seed))
            s = spec(exp, "pp")
            pp = final_error(simulate_extra(exp, s.type, s.gains, model)[1]).max()
            for label in labels:
                s = spec(exp, label)
                tr = simulate_extra(exp, s.type, s.gains, model)[1]
                out[f"{label}_diverged"] += not tr.complete
                out[label] += bool(not tr.complete or final_error(tr).max() > pp)
        return out
    return ctx.once(f"draws_{n_r:g}", make)


def judge_c7_dr_draws(ctx: Context) -> dict[str, Any]:
    d5, d10 = draws(ctx, 0.5), draws(ctx, 1.0)
    worse = max(d5["pp_dr"], d5[PP_DR_MEASURED])
    return dict(measured={"draws": len(MISMATCH_SEEDS), "n_r_0.5": d5, "n_r_1": d10},
                threshold=f"pp_dr (either q̈) ends worse than pp in at least one of {len(MISMATCH_SEEDS)} draws at n_r = 0.5",
                threshold_why="'may determine a more extensive error': a possibility, at the report's n_r",
                verdict=verdict(worse >= 1),
                why=f"worse in {d5['pp_dr']}/{len(MISMATCH_SEEDS)} (q̈_d) and {d5[PP_DR_MEASURED]}/{len(MISMATCH_SEEDS)} "
                    f"(measured q̈) draws at n_r = 0.5, {d10['pp_dr']} and {d10[PP_DR_MEASURED]} at n_r = 1 "
                    f"({d10['pp_dr_diverged'] + d10[PP_DR_MEASURED + '_diverged']} diverged); not in the file's own draw (C7e)",
                gains=FILE_GAINS + "; extra runs over seeds 0-9", figure="regulation_mismatch/pp_vs_pp_dr.png")


# --- tracking with mismatch -----------------------------------------------------------------------
#: The initial phase of the tracking runs [s].
INITIAL = 0.2


def judge_c10_fbl_initial(ctx: Context) -> dict[str, Any]:
    nom, mis = ctx.traj("tracking", "fbl"), ctx.traj("tracking_mismatch", "fbl")
    early = lambda tr: float(np.abs(tr.e[tr.t < INITIAL]).max())  # noqa: E731
    late = float(np.abs(mis.e[mis.t >= mis.t[-1] - 0.5]).max())
    larger, decays = early(mis) > early(nom), late < early(mis)
    return dict(measured={"peak_error_first_0.2s_nominal": early(nom), "peak_error_first_0.2s_mismatch": early(mis),
                          "peak_error_last_0.5s_mismatch": late},
                threshold=f"mismatched fbl's peak |e| in the first {INITIAL:g} s > nominal fbl's, and > its peak in the "
                          "last 0.5 s",
                threshold_why="'larger oscillations in the initial phase ... that gradually decreases'",
                verdict=verdict(bool(larger and decays)),
                why=f"peak |e| over the first {INITIAL:g} s: {early(nom):.3g} rad nominal, {early(mis):.3g} rad "
                    f"mismatched; over the last 0.5 s {late:.3g} rad",
                gains=FILE_GAINS, figure="tracking_mismatch/errors.png")


def _same_tracking(ctx: Context, label: str) -> dict[str, Any]:
    nom, mis = rms(ctx.traj("tracking", label)), rms(ctx.traj("tracking_mismatch", label))
    change = float(abs(mis.max() - nom.max()) / nom.max())
    ok = change <= SAME_BEHAVIOUR
    return dict(measured={"rms_nominal": nom, "rms_mismatch": mis, "relative_change": change},
                threshold=f"{label}'s max-joint RMS error changes by <= {SAME_BEHAVIOUR:.0%} from nominal to mismatched tracking",
                threshold_why="'maintaining the same evolution shown in the nominal experiment'",
                verdict=verdict(ok),
                why=f"{label} RMS error {fmt(nom)} -> {fmt(mis)} rad ({change:.0%})" + (
                    "; pp's design on the believed M̄ changes its gains" if label == "pp" else ": it reads no model"),
                gains=FILE_GAINS, figure="tracking_mismatch/errors.png")


def judge_c11_pd(ctx: Context) -> dict[str, Any]:
    return _same_tracking(ctx, "pd")


def judge_c11_pp(ctx: Context) -> dict[str, Any]:
    return _same_tracking(ctx, "pp")


def judge_c12_chain(ctx: Context) -> dict[str, Any]:
    by = ctx.results["tracking_mismatch"].by_label()
    errs = {k: rms(by[k].trajectory) for k in ("fbl", "pd", "pp")}
    grows = {k: bool(v[1] > v[0]) for k, v in errs.items()}
    return dict(measured={"rms_per_joint": errs, "q2_exceeds_q1": grows},
                threshold="RMS error on q2 > on q1 for each of Fig. 14's fbl, pd and pp",
                threshold_why="'an increase in the error's norm along the chain of joints'",
                verdict=verdict(all(grows.values())),
                why="RMS per joint " + ", ".join(f"{k} {fmt(v)}" for k, v in errs.items()) + " rad. The report's cause "
                    "(errors propagating along the chain) is not tested here: q2's reference is also twice as fast",
                gains=FILE_GAINS, figure="tracking_mismatch/errors.png")


def judge_c14_decentralized(ctx: Context) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for exp, fig in (("tracking", rms), ("tracking_mismatch", rms)):
        by = ctx.results[exp].by_label()
        out[exp] = {k: float(fig(by[k].trajectory).max()) for k in ("fbl", *DECENTRALIZED) if k in by}
    mis, nom = out["tracking_mismatch"], out["tracking"]
    best = min(DECENTRALIZED, key=lambda k: mis[k])
    sensitivity = {k: mis[k] / nom[k] for k in mis}
    ok = mis[best] < mis["fbl"]
    return dict(measured={"rms_max_joint_nominal": nom, "rms_max_joint_mismatch": mis, "mismatch_over_nominal": sensitivity},
                threshold="under mismatch (tracking) the best decentralized controller's max-joint RMS error < fbl's",
                threshold_why="'a better response to model mismatches': what each approach delivers with the wrong model",
                verdict=verdict(ok),
                why=f"with mismatch fbl tracks to {mis['fbl']:.3g} rad RMS, the best decentralized ({best}) to "
                    f"{mis[best]:.3g} rad. The decentralized ones are less sensitive (error ratio mismatched/nominal "
                    + ", ".join(f"{k} {v:.2g}" for k, v in sensitivity.items()) + "), but start far worse",
                gains=FILE_GAINS, figure="tracking_mismatch/errors.png")


def judge_c15_fbl_deteriorates(ctx: Context) -> dict[str, Any]:
    nom, mis = float(rms(ctx.traj("tracking", "fbl")).max()), float(rms(ctx.traj("tracking_mismatch", "fbl")).max())
    ratio = mis / nom
    return dict(measured={"rms_nominal": nom, "rms_mismatch": mis, "ratio": ratio},
                threshold="fbl's max-joint RMS tracking error at least doubles with mismatch",
                threshold_why="'behaves ideally if there is no mismatch, while it gradually deteriorates'",
                verdict=verdict(ratio >= 2.0), why=f"fbl RMS {nom:.3g} -> {mis:.3g} rad ({ratio:.2g}x)",
                gains=FILE_GAINS, figure="tracking_mismatch/errors.png")


CLAIMS = (
    ClaimSpec("C7a", "troller does not reach the desired pose",
              "mismatched regulation: fbl ends outside the 1 mrad band", "static balance", judge_c7_fbl_offset),
    ClaimSpec("C7b", "is affected by rapid micro oscillations during the simulation's entire duration",
              "mismatched regulation: fbl micro-oscillates at rest", "measured comparison", judge_c7_micro),
    ClaimSpec("C7c", "PD is not affected by the model's mismatch, given its model-free nature",
              "pd's regulation is the same with the mismatched model", "measured comparison", judge_c7_pd),
    ClaimSpec("C7d", "This reasoning also applies to the PP controller's case.",
              "pp (designed on the believed model) regulates almost as in the nominal case", "measured comparison",
              judge_c7_pp),
    ClaimSpec("C7g", "applying error rejection further reduces offset errors",
              "mismatched regulation: pp_dr ends closer to q_d than pp", "measured comparison", judge_c7_dr_helps),
    ClaimSpec("C7h", "Choosing higher gear ratios K_r for the robot manipulator",
              "mismatched regulation: pp's offset falls as K_r grows", "measured trend", judge_c7_gear_mismatch),
    ClaimSpec("C7e", "Figure 13 shows this exact behavior in which adding the error rejection term d produces "
              "undesirable effects", "in the file's draw pp_dr ends worse than pp", "measured comparison",
              judge_c7_dr_file),
    ClaimSpec("C7f", "may determine a more extensive error if an error rejection term is applied",
              "over draws at n_r = 0.5 pp_dr can end worse than pp", "over draws", judge_c7_dr_draws),
    ClaimSpec("C10", "The FBL controller shows even larger oscillations in the initial phase of the experiment that "
              "gradually decreases", "mismatched tracking: fbl's early error is larger and then decays",
              "measured comparison", judge_c10_fbl_initial),
    ClaimSpec("C11a", "The experiment further confirms PD and PP's behaviors, maintaining the same evolution shown in the "
              "nominal experiment", "pd tracks as in the nominal case", "measured comparison", judge_c11_pd),
    ClaimSpec("C11b", "The experiment further confirms PD and PP's behaviors, maintaining the same evolution shown in the "
              "nominal experiment", "pp tracks almost as in the nominal case", "measured comparison", judge_c11_pp),
    ClaimSpec("C12", "shows an increase in the error's norm along the chain of joints",
              "mismatched tracking: the error on q2 exceeds that on q1", "measured comparison", judge_c12_chain),
    ClaimSpec("C14", "a decentralized approach seems to have a better response to model mismatches with respect to a "
              "centralized one", "with mismatch a decentralized controller tracks better than fbl",
              "measured comparison", judge_c14_decentralized),
    ClaimSpec("C15", "the FBL centralized controller behaves ideally if there is no mismatch, while it gradually "
              "deteriorates in the opposite case", "fbl's tracking error grows with mismatch", "measured comparison",
              judge_c15_fbl_deteriorates),
)
