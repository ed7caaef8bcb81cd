"""The report's sliding-mode claims (sections 3.2 and 4.3, Figs. 15-16)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from jointlab.control import controller_class
from jointlab.experiments import units
from jointlab.experiments.claims.common import (FILE_GAINS, FINE_SUBSTEPS, ClaimSpec, Context, fmt, simulate_extra,
                                                spec, verdict)

#: The report's "large factor" (Fig. 15: 0.5 -> 0.09 rad, 5.5x); 3x is taken as large.
LARGE_FACTOR = 3.0
#: How far a printed number may be from ours and still be "the same" (the report reads peaks off a figure).
PRINTED_TOLERANCE = 0.3
#: The (γ [1/s], K_s [N m]) grid C9 tries at the file's φ: the report gives neither.
SLIDING_GAMMAS = (10.0, 100.0, 1000.0)
SLIDING_KS = (300.0, 3.0e4, 3.0e5)
#: pp_sm's robust term as the former files had it: φ = 1 read as 1 rad/s, with K_s = 300 N m.
FORMER_SLIDING = {"phi": 1.0, "ks": 300.0}


def in_layer_gain(ctrl) -> np.ndarray:
    """pp_sm's state gain inside the boundary layer (|S| <= φ) [motor side]: there K_s sat(S, φ) =
    (K_s/φ)(γe + ė) on joint errors, i.e. K + [diag(K_s γ/(φ K_r)), diag(K_s/(φ K_r))] on (q_m, q̇_m)."""
    n = ctrl.n
    K = np.array(ctrl.K, dtype=float)
    K[np.arange(n), np.arange(n)] += ctrl.ks * ctrl.gamma / (ctrl.phi * ctrl.gear)
    K[np.arange(n), n + np.arange(n)] += ctrl.ks / (ctrl.phi * ctrl.gear)
    return K


def in_layer_poles(ctrl) -> list:
    """The closed-loop poles of pp_sm's linear model inside the layer, joint by joint (2 per joint,
    complex ones as [re, im]) [1/s]."""
    n, lin, K = ctrl.n, ctrl.linear, in_layer_gain(ctrl)
    off = K.copy()
    for i in range(n):
        off[i, [i, n + i]] = 0.0
    if np.any(off != 0.0):
        raise ValueError("in_layer_poles: pp_sm's gain couples the joints; expected structure = per_joint")
    out: list = []
    for i in range(n):
        idx = [i, n + i]
        a, b = lin.A[np.ix_(idx, idx)], lin.B[np.ix_(idx, [i])]
        for s in sorted(np.linalg.eigvals(a - b @ K[[i]][:, idx]), key=lambda z: (z.imag, z.real)):
            out.append(float(s.real) if s.imag == 0 else [float(s.real), float(s.imag)])
    return out


def matched_bandwidth(ctx: Context) -> dict[str, Any]:
    """pp and pp_dr with the poles of pp_sm's in-layer loop, on tracking_mismatch: peak |e2| [rad],
    how far pp_dr's run is from pp_sm's [rad], and how far pp's gain is from pp_sm's in-layer gain."""
    def make():
        res = ctx.results["tracking_mismatch"]
        exp, sm = res.experiment, res.by_label()["pp_sm"]
        poles = in_layer_poles(sm.controller)
        s = spec(exp, "pp_sm")
        out: dict[str, Any] = {"poles": poles}
        for kind in ("pp", "pp_dr"):
            names = {f.name for f in dataclasses.fields(controller_class(kind).gains_type)}
            gains = {k: v for k, v in s.gains.items() if k in names}
            ctrl, tr = simulate_extra(exp, kind, {**gains, "poles": poles}, res.model)
            out[kind] = float(np.abs(tr.e[:, 1]).max())
            if kind == "pp_dr":
                out["pp_dr_vs_pp_sm"] = float(np.abs(tr.q - sm.trajectory.q).max())
            else:
                out["gain_match"] = float(np.abs(ctrl.K - in_layer_gain(sm.controller)).max())
        return out
    return ctx.once("matched_bandwidth", make)


def sliding_phases(tr, phi: np.ndarray, split: float = 0.15) -> tuple[np.ndarray, np.ndarray]:
    """Per joint, the fraction of time |S| > φ (the robust term saturated) before and after ``split`` [s]."""
    outside = np.abs(tr.extras["s"]) > phi
    early = tr.t < split
    return outside[early].mean(axis=0), outside[~early].mean(axis=0)


def sliding_grid(ctx: Context, *, gammas=SLIDING_GAMMAS, ks_values=SLIDING_KS) -> dict[tuple[float, float], dict[str, Any]]:
    """pp_sm on tracking_mismatch at the file's φ for every (γ, K_s): complete, max |S| per joint
    [rad/s], fractions of time outside the layer before/after 150 ms, peak |e2| [rad]."""
    def make():
        res = ctx.results["tracking_mismatch"]
        exp, s = res.experiment, spec(res.experiment, "pp_sm")
        out = {}
        for gamma in gammas:
            for ks in ks_values:
                ctrl, tr = simulate_extra(exp, "pp_sm", {**s.gains, "gamma": gamma, "ks": ks}, res.model)
                before, after = sliding_phases(tr, np.asarray(ctrl.phi))
                out[(gamma, ks)] = {"complete": tr.complete, "max_s": np.abs(tr.extras["s"]).max(axis=0),
                                    "before": before, "after": after, "peak_e2": float(np.abs(tr.e[:, 1]).max())}
        return out
    return ctx.once(f"sliding_grid_{gammas}_{ks_values}", make)


def _peaks(ctx: Context) -> tuple[float, float]:
    by = ctx.results["tracking_mismatch"].by_label()
    return (float(np.abs(by["pp"].trajectory.e[:, 1]).max()), float(np.abs(by["pp_sm"].trajectory.e[:, 1]).max()))


def judge_c8_numbers(ctx: Context) -> dict[str, Any]:
    pk_pp, pk_sm = _peaks(ctx)
    res = ctx.results["tracking_mismatch"]
    s = spec(res.experiment, "pp_sm")
    poles = list(units.REPORT_GAINS["pp_sm"].si)
    _, report = ctx.once("pp_sm_report", lambda: simulate_extra(res.experiment, "pp_sm", {**s.gains, "poles": poles},
                                                                res.model, substeps=FINE_SUBSTEPS))
    gamma = float(np.asarray(res.by_label()["pp_sm"].controller.gamma)[0])
    grid = sliding_grid(ctx, gammas=(gamma,))
    series = [[ks, pk_pp / g["peak_e2"]] for (_, ks), g in sorted(grid.items()) if g["complete"]]
    close = abs(pk_pp - 0.5) <= PRINTED_TOLERANCE * 0.5 and abs(pk_sm - 0.09) <= PRINTED_TOLERANCE * 0.09
    spread = max(r for _, r in series) / min(r for _, r in series)
    decidable = bool(report.complete)
    label = verdict(bool(close and pk_pp / pk_sm >= LARGE_FACTOR)) if decidable else "not decidable"
    return dict(measured={"peak_e2_pp": pk_pp, "peak_e2_pp_sm": pk_sm, "ratio": pk_pp / pk_sm,
                          "report_pp_sm_poles": poles, "report_poles_run": {"complete": bool(report.complete),
                                                                            "rows": int(len(report.t))},
                          "ratio_by_ks": series},
                threshold=f"peak |e2| within {PRINTED_TOLERANCE:.0%} of the printed 0.5 rad (pp) and 0.09 rad (pp_sm), "
                          f"ratio >= {LARGE_FACTOR:g}, at gains the report determines",
                threshold_why="the report reads its peaks off Fig. 15; 30 % is what reading a figure allows",
                verdict=label,
                why=f"the report's numbers do not fix this figure: its PP_SM poles by the rule "
                    f"({fmt(poles)} 1/s) leave the bounded region at row {len(report.t)}, and it gives no γ or K_s, on "
                    f"which the ratio depends ({', '.join(f'K_s {ks:g} N m: {r:.2g}x' for ks, r in series)}, a spread "
                    f"of {spread:.1f}x). At the file's substitute gains the peaks are pp {pk_pp:.3g} rad, pp_sm "
                    f"{pk_sm:.3g} rad ({pk_pp / pk_sm:.2g}x), the printed pair; C8b shows what makes the factor",
                gains=FILE_GAINS + "; the report's PP_SM poles by the rule in an extra run", figure="tracking_mismatch/pp_vs_pp_sm.png")


def judge_c8_attribution(ctx: Context) -> dict[str, Any]:
    pk_pp, pk_sm = _peaks(ctx)
    m = matched_bandwidth(ctx)
    by = ctx.results["tracking_mismatch"].by_label()
    gamma = float(np.asarray(by["pp_sm"].controller.gamma)[0])
    grid = sliding_grid(ctx, gammas=(gamma,))
    series = [(ks, pk_pp / g["peak_e2"]) for (_, ks), g in sorted(grid.items()) if g["complete"]]
    ratio = m["pp"] / pk_sm
    poles = ", ".join(fmt(p) for p in m["poles"])
    return dict(measured={"in_layer_poles": m["poles"], "peak_e2_pp_matched": m["pp"], "peak_e2_pp_dr_matched": m["pp_dr"],
                          "pp_dr_matched_vs_pp_sm": m["pp_dr_vs_pp_sm"], "ratio_matched": ratio,
                          "ratio_by_ks": [[ks, r] for ks, r in series]},
                threshold=f"pp_sm still beats pp by >= {LARGE_FACTOR:g}x when pp has pp_sm's in-layer poles",
                threshold_why="the same bandwidth: only the sliding term differs (DESIGN: separate confounders)",
                verdict=verdict(ratio >= LARGE_FACTOR),
                why=f"with φ = 1000 rad/s |S| never leaves the layer, so K_s sat(S, φ) is the linear gain (K_s/φ)(γe + ė): "
                    f"pp_sm is pp_dr at faster poles ({poles} 1/s; pp_dr there runs within {m['pp_dr_vs_pp_sm']:.1g} rad "
                    f"of pp_sm). pp at those poles peaks at {m['pp']:.3g} rad ({ratio:.2g}x pp_sm's): the factor is "
                    f"bandwidth, and follows K_s/φ ({', '.join(f'K_s {ks:g}: {r:.2g}x' for ks, r in series)})",
                gains=FILE_GAINS, figure="tracking_mismatch/pp_vs_pp_sm.png")


def judge_c9_phases(ctx: Context) -> dict[str, Any]:
    res = ctx.results["tracking_mismatch"]
    run = res.by_label()["pp_sm"]
    phi = np.asarray(run.controller.phi)
    before, after = sliding_phases(run.trajectory, phi)
    grid = sliding_grid(ctx)
    grid_max = max(float(g["max_s"].max()) for g in grid.values() if g["complete"])
    grid_out = max(float(max(g["before"].max(), g["after"].max())) for g in grid.values() if g["complete"])
    s = spec(res.experiment, "pp_sm")
    ctrl1, tr1 = ctx.once("former_sliding", lambda: simulate_extra(res.experiment, "pp_sm", {**s.gains, **FORMER_SLIDING},
                                                                   res.model))
    before1, after1 = sliding_phases(tr1, np.asarray(ctrl1.phi))
    ok = bool(np.all(after < 0.05) and np.any(before > 0.5))
    return dict(measured={"phi": phi, "max_s": np.abs(run.trajectory.extras["s"]).max(axis=0), "outside_first_150ms": before,
                          "outside_after": after, "grid_max_s": grid_max, "grid_largest_fraction_outside": grid_out,
                          "phi_1_rad_per_s_outside_first_150ms": before1, "phi_1_rad_per_s_outside_after": after1},
                threshold="|S| > φ for more than half of the first 150 ms on a joint, and less than 5 % of the time after",
                threshold_why="Fig. 16 shows the first 150 iterations: a discontinuous phase, then equivalent control",
                verdict=verdict(ok),
                why=f"with φ = 1 rad/ms = 1000 rad/s |S| stays below {grid_max:.3g} rad/s for every γ in "
                    f"{list(SLIDING_GAMMAS)} 1/s and K_s in {list(SLIDING_KS)} N m: the layer is never left, there is no "
                    f"discontinuous phase. Read as 1 rad/s (the number without its unit) S is outside {fmt(before1)} of "
                    f"the first 150 ms and {fmt(after1)} afterwards: no clean split either",
                gains=FILE_GAINS + "; φ by the unit rule", figure="tracking_mismatch/sliding.png")


def chatter(u: np.ndarray) -> np.ndarray:
    """Per joint, the fraction of control periods where the torque's increment changes sign: 0 for a
    smooth torque, near 1 for one that flips every period."""
    du = np.diff(u, axis=0)
    return np.mean(np.sign(du[1:]) * np.sign(du[:-1]) < 0, axis=0)


def judge_c13_oscillating(ctx: Context) -> dict[str, Any]:
    by = ctx.results["tracking_mismatch"].by_label()
    c_sm, c_pp = chatter(by["pp_sm"].trajectory.u), chatter(by["pp"].trajectory.u)
    ok = bool(c_sm.max() > 0.2 and c_sm.max() > 2 * c_pp.max())
    return dict(measured={"chatter_pp_sm": c_sm, "chatter_pp": c_pp},
                threshold="pp_sm's torque increment flips sign in > 20 % of the periods on a joint, and > 2x pp's",
                threshold_why="'an highly oscillating input': chattering shows as a torque that reverses every few periods",
                verdict=verdict(ok),
                why=f"fraction of periods where Δtau_m reverses: pp_sm {fmt(c_sm)}, pp {fmt(c_pp)}: inside the layer the "
                    "robust term is linear in S, so it adds no chattering",
                gains=FILE_GAINS + "; φ by the unit rule", figure="tracking_mismatch/pp_vs_pp_sm.png")


CLAIMS = (
    ClaimSpec("C8a", "SM reduces the evolution error on the second joint from peaks of 0.5 rads to 0.09 rads",
              "mismatched tracking: pp's peak q2 error is about 0.5 rad, pp_sm's about 0.09 rad", "measured comparison",
              judge_c8_numbers),
    ClaimSpec("C8b", "The control law presented in Eq. 23 highly reduces the external disturbance affecting the system",
              "the sliding term is what cuts the error (pp at the same bandwidth does not)", "measured comparison at "
              "matched bandwidth", judge_c8_attribution),
    ClaimSpec("C9", "The SM controller applies discontinuous control throughout the initial phase of the simulation until "
              "the sliding surface's norm reaches", "pp_sm saturates early, then stays inside the layer",
              "measured comparison", judge_c9_phases),
    ClaimSpec("C13", "this control introduces an highly oscillating input",
              "pp_sm's torque oscillates (chatters)", "measured comparison", judge_c13_oscillating),
)
