"""The report's claims on the nominal arm (sections 1, 2, 3.1, 4.2 and Figs. 1, 6-11).

Each ``judge_*`` takes the :class:`~jointlab.experiments.claims.common.Context` of one
``jointlab reproduce`` and returns the measured figures, the threshold, the verdict and why.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from jointlab.arm.params import ArmParams
from jointlab.experiments import units
from jointlab.experiments.claims.common import (BAND, FILE_GAINS, FINE_SUBSTEPS, INTEGRATION_BOUND, PP_DR_MEASURED,
                                                REACH_FRACTION, SPEC_TIME, ClaimSpec, Context, drive_limit, final_error,
                                                fmt, peak_torque, reach_time, rms, simulate_extra, spec, time_in_band,
                                                verdict)
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.sim import metrics

RULE_GAINS = ("the report's own gains by the unit rule (jointlab.experiments.units), in extra runs at "
              f"{FINE_SUBSTEPS} substeps a period; not retuned to the time the report states")


def _report_run(ctx: Context, exp_name: str, ctrl_type: str, gains: dict[str, Any], key: str, *, mismatch=False):
    """An extra run of ``exp_name`` with the report's gains (cached under ``key``)."""
    def make():
        res = ctx.results[exp_name]
        return simulate_extra(res.experiment, ctrl_type, gains, res.model, substeps=FINE_SUBSTEPS)
    return ctx.once(key, make)


def _stop(tr) -> dict[str, Any]:
    """Whether a run completed, and where it stopped: steps and the failure text."""
    return {"complete": bool(tr.complete), "rows": int(len(tr.t)), "failure": tr.failure or ""}


# --- Fig. 6, Fig. 1 ---------------------------------------------------------------------------------
def judge_free_evolution(ctx: Context) -> dict[str, Any]:
    tr = ctx.traj("free_evolution", "zero")
    tail = tr.q[tr.t >= tr.t[-1] - 5.0, 0]
    centre = 0.5 * (tail.max() + tail.min())
    ok = abs(centre + math.pi / 2) < 0.25 and tail.min() < -math.pi / 2 < tail.max()
    return dict(measured={"q1_low": tail.min(), "q1_high": tail.max(), "q1_centre": centre},
                threshold="q1 swings across -pi/2 over the last 5 s, centred on it within 0.25 rad",
                threshold_why="with F_v = 1 N m s/rad on ~20 kg m^2 the swing decays over minutes: within 10 s "
                              "the arm swings about the hanging pose rather than resting on it",
                verdict=verdict(ok), why=f"over the last 5 s q1 swings from {tail.min():.2f} to {tail.max():.2f} rad, "
                                          f"centred on {centre:.2f} rad (-pi/2 = -1.571)",
                gains="zero torque", figure="free_evolution/positions.png")


def judge_compensation_exact(ctx: Context) -> dict[str, Any]:
    tr = ctx.traj("model_compensation", "model_comp")
    drift = float(np.abs(tr.q - tr.q[0]).max())
    return dict(margin=INTEGRATION_BOUND - drift, measured={"drift_exact_model": drift},
                threshold=f"largest drift from the start over 2 s < {INTEGRATION_BOUND:g} rad",
                threshold_why="with the exact model u = n(q, dq) balances the arm at rest: it may move only by "
                              "the plant's integration error",
                verdict=verdict(drift < INTEGRATION_BOUND), why=f"the arm drifts {drift:.2g} rad in 2 s",
                gains="u = n(q, dq) from the exact model", figure="model_compensation/positions.png")


def judge_compensation_mismatch(ctx: Context) -> dict[str, Any]:
    tr = ctx.traj("model_compensation_mismatch", "model_comp")
    drift = float(np.abs(tr.q - tr.q[0]).max())
    return dict(measured={"drift_mismatched_model": drift},
                threshold="largest drift from the start over 2 s > 0.1 rad",
                threshold_why="a failed compensation lets the residual gravity move the arm visibly (0.1 rad is "
                              "several line widths on the report's figure)",
                verdict=verdict(drift > 0.1),
                why=f"with the n_r = 0.5 model (seed 1) the arm falls {drift:.3g} rad in 2 s; n_r = 0.5 is not the "
                    "report's 'small error', but the test needs only that the compensation fails",
                gains="u = n(q, dq) from the mismatched model", figure="model_compensation_mismatch/positions.png")


# --- C1: fbl within 100 iterations -------------------------------------------------------------------
def _fbl_gains(name: str) -> dict[str, float]:
    kp, kd = units.REPORT_GAINS[name].si
    return {"kp": kp, "kd": kd}


def judge_c1(ctx: Context) -> dict[str, Any]:
    _, code = _report_run(ctx, "regulation", "fbl", _fbl_gains("fbl_code"), "fbl_code")
    _, table = _report_run(ctx, "regulation", "fbl", _fbl_gains("fbl_table2"), "fbl_table2")
    file_tr = ctx.traj("regulation", "fbl")
    t_reach, t_band = reach_time(code), time_in_band(code, BAND)
    limit = drive_limit()
    measured = {
        "reach_time_code_gains": t_reach, "time_to_1mrad_code_gains": t_band, "peak_tau_m_code_gains": peak_torque(code),
        "table2_gains_run": _stop(table), "peak_tau_m_table2_gains": peak_torque(table),
        "reach_time_file_gains": reach_time(file_tr), "peak_tau_m_file_gains": peak_torque(file_tr),
        "drive_peak_torque": limit,
    }
    ok = bool(code.complete and t_reach <= SPEC_TIME)
    kp, kd = units.REPORT_GAINS["fbl_code"].si
    why = (f"at the gains the authors' code gives fbl, (0.05, 1) per ms = ({kp:g} 1/s^2, {kd:g} 1/s), fbl is "
           f"within {REACH_FRACTION:.0%} of the step from {t_reach * 1e3:.0f} ms on (1 mrad from {t_band * 1e3:.0f} ms). "
           "Table 2 prints (1, 3) on the FBL row; by the rule (1e6 1/s^2, 3e3 1/s) that loop is unstable when sampled "
           f"at 1 ms and leaves the bounded region at row {len(table.t)}: the pair is the authors' PD's (exp_main.m "
           "lines 71-75), the table's two rows are swapped. Not met by tuning: the file's fbl (a slower substitute, "
           "critically damped at 150 rad/s) is not what is judged. The torque it takes is not a drive's: peak |tau_m| "
           f"{peak_torque(code):.3g} N m against the realistic preset's {limit:g} N m")
    return dict(measured=measured, threshold=f"reach time (within {REACH_FRACTION:.0%} of the initial error) <= "
                f"{SPEC_TIME:g} s at the report's FBL gains by the unit rule",
                threshold_why="'within 100 iterations' at dt = 1 ms; 'reach' read as the textbook 2 % settling "
                              "band, what the report's figure can show",
                verdict=verdict(ok), why=why, gains=RULE_GAINS, figure="regulation/positions.png")


# --- C2: PD ------------------------------------------------------------------------------------------
def _pd_balance(ctx: Context, exp: str, label: str) -> float:
    """Largest relative residual of the static balance K_p e = g(q) at the end of the run."""
    res = ctx.results[exp]
    run = res.by_label()[label]
    tr, c = run.trajectory, run.controller
    g = ControllerModel.from_params(res.experiment.arm).gravity(tr.q[-1])
    return float(np.max(np.abs(np.asarray(c.kp) * tr.e[-1] - g) / np.abs(g)))


def judge_c2_offset(ctx: Context) -> dict[str, Any]:
    pd = ctx.traj("regulation", "pd")
    off = final_error(pd)
    balance = _pd_balance(ctx, "regulation", "pd")
    _, table = _report_run(ctx, "regulation", "pd", dict(zip(("kp", "kd"), units.REPORT_GAINS["pd_table2"].si)), "pd_table2")
    _, code = _report_run(ctx, "regulation", "pd", dict(zip(("kp", "kd"), units.REPORT_GAINS["pd_code"].si)), "pd_code")
    ok = bool(off.min() > BAND and balance < 0.02)
    return dict(margin=float(off.min()) - BAND, measured={"offset": off, "static_balance_residual": balance,
                          "offset_table2_gains": final_error(table) if table.complete else None,
                          "code_gains_run": _stop(code)},
                threshold=f"final |e| > {BAND:g} rad on both joints, and K_p e = g(q) at the end to 2 %",
                threshold_why="an offset is a steady error above the lab's 1 mrad band that gravity explains",
                verdict=verdict(ok),
                why=f"pd (the file's 500 N m/rad, 100 N m s/rad) settles {fmt(off)} rad off, the static balance "
                    f"K_p e = g(q) to {balance:.1%}. The report's PD gains carry an unstated torque unit: by the rule "
                    f"(1e6 N m) Table 2's (0.05, 1) leaves {fmt(final_error(table))} rad, the authors' code's (1, 3) "
                    f"leaves the bounded region at row {len(code.t)}; the offset g/K_p is what any reading gives",
                gains=FILE_GAINS, figure="regulation/pd_vs_pd_stiff.png")


def judge_c20_pd_converges(ctx: Context) -> dict[str, Any]:
    by = ctx.results["regulation"].by_label()
    pd, pd_g = by["pd"].trajectory, by["pd_g"].trajectory
    ok = bool(final_error(pd).max() < BAND)
    return dict(margin=BAND - float(final_error(pd).max()), measured={"final_pd": final_error(pd), "final_pd_g": final_error(pd_g)},
                threshold=f"pd's final |e| < {BAND:g} rad on both joints (convergence to q_d)",
                threshold_why="'the convergence of an output signal to a desired one': the error goes to the lab's band",
                verdict=verdict(ok),
                why=f"under gravity pd settles where K_p e = g(q), {fmt(final_error(pd))} rad from q_d (C2a); with "
                    f"gravity compensation (pd_g, beyond the report) the error is {fmt(final_error(pd_g))} rad at 2 s and "
                    "still closing (docs/errata.md, 18)",
                gains=FILE_GAINS, figure="regulation/positions.png")


def judge_c2_stiffer(ctx: Context) -> dict[str, Any]:
    by = ctx.results["regulation"].by_label()
    pd, stiff = by["pd"].trajectory, by["pd_stiff"].trajectory
    ov, ov_s = metrics.overshoot(pd.e), metrics.overshoot(stiff.e)
    t = stiff.t
    early = np.ptp(stiff.e[(t >= 0.5) & (t < 1.0)], axis=0)
    late = np.ptp(stiff.e[t >= 1.5], axis=0)
    oscillates = bool(ov_s.max() > ov.max() + BAND)
    stable = bool(stiff.complete and np.all(late < early))
    return dict(measured={"overshoot_pd": ov, "overshoot_pd_stiff": ov_s, "offset_pd": final_error(pd),
                          "offset_pd_stiff": final_error(stiff), "ripple_0.5_1s": early, "ripple_1.5_2s": late},
                threshold="4x K_p overshoots more than pd (by > 1 mrad); 'loss of stability': its ringing grows",
                threshold_why="oscillation shows as overshoot; a loss of stability as ringing that does not decay",
                verdict=verdict(oscillates, mechanism_refuted=stable),
                why=f"pd_stiff (4x K_p) overshoots {fmt(ov_s)} rad against pd's {fmt(ov)} and its offset shrinks to "
                    f"{fmt(final_error(stiff))} rad, but it does not lose stability: its peak-to-peak ringing falls "
                    f"from {fmt(early)} (0.5-1 s) to {fmt(late)} rad (1.5-2 s); with the same K_d the damping ratio "
                    "halves, which is what oscillates",
                gains=FILE_GAINS, figure="regulation/pd_vs_pd_stiff.png")


def judge_c2_pid(ctx: Context) -> dict[str, Any]:
    exp = ctx.experiment("regulation")
    s = spec(exp, "pid")
    _, long = ctx.once("pid_10s", lambda: simulate_extra(exp, s.type, s.gains, ctx.results["regulation"].model,
                                                         duration=10.0))
    pd_off = final_error(ctx.traj("regulation", "pd"))
    at_2 = np.abs(long.e[len(ctx.traj('regulation', 'pid').t) - 1])  # the file's last row (its 2 s)
    at_10 = final_error(long)
    ok = bool(long.complete and at_10.max() < BAND)
    return dict(margin=BAND - float(at_10.max()), measured={"pd_offset": pd_off, "pid_error_at_2s": at_2, "pid_error_at_10s": at_10},
                threshold=f"pid's |e| < {BAND:g} rad by 10 s on both joints",
                threshold_why="'solve a fixed error': the integral removes it in time; the report's 2 s horizon is "
                              "reported beside it",
                verdict=verdict(ok),
                why=f"pid (the file's kp 1000, ki 1000, kd 200 on the joint side; the report gives no PID gains) "
                    f"still has {fmt(at_2)} rad at 2 s, {fmt(at_10)} rad at 10 s, against pd's fixed {fmt(pd_off)}",
                gains="the file's pid (the report gives none)", figure="regulation/positions.png")


# --- C3: pp's offset and K_r ---------------------------------------------------------------------------
GEAR_SERIES = (4.0, 8.0, 16.0, 32.0)


def gear_series(ctx: Context) -> dict[str, Any]:
    """pp (the regulation file's gains) at K_r in :data:`GEAR_SERIES`, with J_m = 1e-2 kg m^2 and with
    J_m = 0, 4 s each: final max |e| [rad], time to 10 % error [s], peak |q̇| per run [rad/s]."""
    def make():
        exp = ctx.experiment("regulation")
        s = spec(exp, "pp")
        out: dict[str, Any] = {"gears": list(GEAR_SERIES)}
        for key, rotor in (("with_jm", None), ("no_jm", 0.0)):
            offs, t10, speed = [], [], []
            for g in GEAR_SERIES:
                arm = exp.arm.replace(gear_ratios=(g,) * exp.arm.n)
                if rotor is not None:
                    arm = arm.replace(rotor_inertias=(rotor,) * exp.arm.n)
                _, tr = simulate_extra(exp, s.type, s.gains, ControllerModel.from_params(arm), arm=arm, duration=4.0)
                offs.append(float(final_error(tr).max()))
                t10.append(float(metrics.rise_time(tr.t, tr.e, 0.9)))
                speed.append(float(np.abs(tr.dq).max()))
            out[f"offset_{key}"], out[f"time_to_10pct_{key}"], out[f"peak_speed_{key}"] = offs, t10, speed
        return out
    return ctx.once("gear_series", make)


def judge_c3_offset(ctx: Context) -> dict[str, Any]:
    run = ctx.run("regulation", "pp")
    tr, c = run.trajectory, run.controller
    off = final_error(tr)
    g = ControllerModel.from_params(ctx.experiment("regulation").arm).gravity(tr.q[-1])
    stiffness = c.K[np.arange(c.n), np.arange(c.n)] * c.gear**2
    balance = float(np.max(np.abs(stiffness * tr.e[-1] - g) / np.abs(g)))
    ok = bool(off.max() > BAND and balance < 0.02)
    return dict(margin=float(off.max()) - BAND, measured={"offset_pp": off, "offset_pd": final_error(ctx.traj("regulation", "pd")),
                          "static_balance_residual": balance},
                threshold=f"pp's final |e| > {BAND:g} rad on a joint, and K_r^2 K_p,m e = g(q) at the end to 2 %",
                threshold_why="'very similar to the PD': a steady gravity offset like pd's",
                verdict=verdict(ok),
                why=f"pp settles {fmt(off)} rad off (pd {fmt(final_error(ctx.traj('regulation', 'pd')))}); its joint "
                    f"stiffness K_r^2 K_p,m balances gravity to {balance:.1%}. At the report's PP poles by the rule "
                    "pp does not run at all (claim C19)",
                gains=FILE_GAINS, figure="regulation/positions.png")


def judge_c3_gear(ctx: Context) -> dict[str, Any]:
    gs = gear_series(ctx)
    with_jm, no_jm = np.array(gs["offset_with_jm"]), np.array(gs["offset_no_jm"])
    falls = bool(np.all(np.diff(with_jm) < 0))
    flat = bool(np.ptp(no_jm) <= 0.05 * no_jm.max())
    return dict(measured={"gears": gs["gears"], "offset_with_jm": with_jm, "offset_no_jm": no_jm},
                threshold="pp's max final |e| falls at every step K_r = 4, 8, 16, 32 (same poles, J_m = 1e-2 kg m^2); "
                          "the report's model (M_m without J_m) refuted if the offset is flat (within 5 %) with J_m = 0",
                threshold_why="the claim is a monotone trend; its mechanism is the report's eq. 11-13 model",
                verdict=verdict(falls, mechanism_refuted=flat),
                why=f"with J_m = 1e-2 kg m^2 the offset falls {fmt(with_jm)} rad; with J_m = 0, the report's "
                    f"M_m = K_r^-1 M̄ K_r^-1, it is {fmt(no_jm)} rad at every K_r: the same poles scale the gains with "
                    "M_m ∝ 1/K_r^2 while d ∝ 1/K_r, so the joint-side offset cannot change. It falls only because the "
                    "rotor's J_m, which the report's M_m leaves out, dominates as K_r grows",
                gains=FILE_GAINS + "; extra runs of 4 s", figure="regulation/positions.png")


def judge_c17_gear_slower(ctx: Context) -> dict[str, Any]:
    gs = gear_series(ctx)
    t10 = np.array(gs["time_to_10pct_with_jm"])
    ratio = float(t10[-1] / t10[0])
    from jointlab.plant.presets import preset

    w_m = float(np.max(preset("realistic", arm=ArmParams()).values["speed_limit"].value))
    ceiling = [w_m / g for g in gs["gears"]]
    slower = ratio > 1.1
    return dict(measured={"gears": gs["gears"], "time_to_10pct": t10, "ratio_32_to_4": ratio,
                          "peak_joint_speed": gs["peak_speed_with_jm"], "joint_speed_ceiling": ceiling},
                threshold="pp's time to 10 % error grows by > 10 % from K_r = 4 to 32 (same poles)",
                threshold_why="'at the price of slower response times': the same loop answering slower",
                verdict=verdict(slower),
                why=f"at the same poles the time to 10 % error is {fmt(t10)} s for K_r = {gs['gears']}: the loop's "
                    "speed is set by its poles, not by K_r. K_r slows the arm only through the drive, which the "
                    f"report does not model: a motor of the realistic preset ({w_m:g} rad/s) caps the joint at "
                    f"{fmt(ceiling)} rad/s, against the {fmt(gs['peak_speed_with_jm'])} rad/s these runs reach",
                gains=FILE_GAINS + "; extra runs of 4 s on the ideal plant", figure="regulation/positions.png")


# --- C4: pp_dr -------------------------------------------------------------------------------------
def judge_c4_rejects(ctx: Context) -> dict[str, Any]:
    by = ctx.results["regulation"].by_label()
    pp, dr, dm = by["pp"].trajectory, by["pp_dr"].trajectory, by[PP_DR_MEASURED].trajectory
    ok = bool(max(final_error(dr).max(), final_error(dm).max()) < BAND < final_error(pp).max())
    return dict(margin=min(BAND - max(float(final_error(dr).max()), float(final_error(dm).max())), float(final_error(pp).max()) - BAND),
                measured={"final_pp": final_error(pp), "final_pp_dr": final_error(dr),
                          "final_pp_dr_measured": final_error(dm)},
                threshold=f"pp_dr's final |e| < {BAND:g} rad (either q̈), pp's > {BAND:g} rad, at the same poles",
                threshold_why="the d term against the same loop without it: only the added term differs",
                verdict=verdict(ok),
                why=f"final |e|: pp {fmt(final_error(pp))}, pp_dr {fmt(final_error(dr))} (q̈_d in d), "
                    f"{fmt(final_error(dm))} rad (eq. 12's measured q̈, low-passed): with the exact model d̂ is the "
                    "exact gravity at rest. At the report's PP_ER poles by the rule pp_dr does not run (C4b)",
                gains=FILE_GAINS, figure="regulation/pp_vs_pp_dr.png")


def _pp_er_scaled(ctx: Context, c: float):
    poles = [c * p for p in units.REPORT_GAINS["pp_er"].si]
    return _report_run(ctx, "regulation", "pp_dr", {"poles": poles}, f"pp_er_x{c:.6g}")[1]


def largest_running_scale(ctx: Context, *, lo: float = 0.05, hi: float = 1.0, steps: int = 6) -> float:
    """The largest factor c (bisection in [lo, hi], ``steps`` halvings) by which the report's PP_ER
    poles can be multiplied and pp_dr still completes the nominal regulation."""
    if _pp_er_scaled(ctx, hi).complete:
        return hi
    if not _pp_er_scaled(ctx, lo).complete:
        return float("nan")
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _pp_er_scaled(ctx, mid).complete else (lo, mid)
    return lo


def judge_c4_time(ctx: Context) -> dict[str, Any]:
    report = _pp_er_scaled(ctx, 1.0)
    c = largest_running_scale(ctx)
    at_c = _pp_er_scaled(ctx, c) if math.isfinite(c) else None
    half = _pp_er_scaled(ctx, 0.5)
    file_tr = ctx.traj("regulation", "pp_dr")
    limit = drive_limit()
    measured = {
        "report_poles": list(units.REPORT_GAINS["pp_er"].si), "report_poles_run": _stop(report),
        "reach_time_report_poles": reach_time(report) if report.complete else None,
        "peak_tau_m_report_poles": peak_torque(report),
        "largest_running_scale": c, "reach_time_at_largest_scale": reach_time(at_c) if at_c is not None else None,
        "peak_tau_m_at_largest_scale": peak_torque(at_c) if at_c is not None else None,
        "reach_time_half_poles": reach_time(half), "time_to_1mrad_half_poles": time_in_band(half, BAND),
        "peak_tau_m_half_poles": peak_torque(half),
        "reach_time_file_poles": reach_time(file_tr), "time_to_1mrad_file_poles": time_in_band(file_tr, BAND),
        "peak_tau_m_file_poles": peak_torque(file_tr), "drive_peak_torque": limit,
    }
    ok = bool(report.complete and reach_time(report) <= SPEC_TIME)
    why = (f"at the report's PP_ER poles by the rule ({fmt(units.REPORT_GAINS['pp_er'].si)} 1/s) pp_dr leaves the "
           f"bounded region (|q̇| > 1000 rad/s) at row {len(report.t)}, with peak |tau_m| "
           f"{peak_torque(report):.3g} N m. The largest fraction of those poles that runs is "
           f"{c:.3g}; at half of them pp_dr is within 2 % from {reach_time(half) * 1e3:.0f} ms (1 mrad from "
           f"{time_in_band(half, BAND) * 1e3:.0f} ms) with peak |tau_m| {peak_torque(half):.3g} N m; at the file's "
           f"poles (pp's, slowest -11 1/s) from {reach_time(file_tr):.2f} s. Every one of these torques is beyond a "
           f"drive's: the realistic preset gives {limit:g} N m. Not retuned: the verdict is at the report's poles")
    return dict(measured=measured, threshold=f"at the report's PP_ER poles by the rule pp_dr completes and its reach "
                f"time (2 % of the step) is <= {SPEC_TIME:g} s",
                threshold_why="'within 100 iterations' at dt = 1 ms, at the poles the report gives for this "
                              "controller (Table 2, PP_ER)",
                verdict=verdict(ok), why=why, gains=RULE_GAINS, figure="regulation/pp_vs_pp_dr.png")


def judge_c19_pp_stable(ctx: Context) -> dict[str, Any]:
    poles = list(units.REPORT_GAINS["pp"].si)
    _, reg = _report_run(ctx, "regulation", "pp", {"poles": poles}, "pp_report_reg")
    _, trk = _report_run(ctx, "tracking", "pp", {"poles": poles}, "pp_report_trk")
    file_ok = all(ctx.run(e, "pp").trajectory.complete for e in ("regulation", "tracking"))
    ok = bool(reg.complete and trk.complete)
    dt = ctx.experiment("regulation").plant.control_period
    return dict(measured={"report_poles": poles, "max_abs_s_dt": max(abs(p) for p in poles) * dt,
                          "regulation_run": _stop(reg), "tracking_run": _stop(trk), "file_poles_complete": file_ok},
                threshold="pp at the report's PP poles by the rule completes both nominal experiments",
                threshold_why="'guarantees stability': a stable loop keeps the state bounded",
                verdict=verdict(ok),
                why=f"poles of {fmt(poles)} 1/s have |s| dt up to {max(abs(p) for p in poles) * dt:.2g} at the report's "
                    f"own dt = 1 ms: sampled, the loop is unstable; it leaves the bounded region at row {len(reg.t)} "
                    f"(regulation) and {len(trk.t)} (tracking). Negative real parts guarantee stability of the "
                    "continuous loop only. The files' substitute poles (x10 of the printed numbers, not the rule) run",
                gains=RULE_GAINS, figure="tracking/positions.png")


# --- C5: LQR ----------------------------------------------------------------------------------------
def _lqr_figures(ctx: Context) -> dict[str, Any]:
    by = ctx.results["lqr_study"].by_label()
    trs = [by[k].trajectory for k in ("lqr_q1_r2", "lqr_q1_r1", "lqr_q1.5_r1")]
    return {"settings": ["(Q, R) = (1, 2)", "(1, 1)", "(1.5, 1)"],
            "time_to_10pct": [float(metrics.rise_time(t.t, t.e, 0.9)) for t in trs],
            "peak_tau_m": [peak_torque(t) for t in trs], "final_max_error": [float(final_error(t).max()) for t in trs]}


LQR_GAINS = ("the file's Q = w diag(1e4, 1e4, 10, 10), R = r with the report's (w, r): its unit weights carry no "
             "unit or shape, only their ratios (jointlab.experiments.units)")


def judge_c5_q(ctx: Context) -> dict[str, Any]:
    f = _lqr_figures(ctx)
    t, p = f["time_to_10pct"], f["peak_tau_m"]
    ok = t[2] < t[1] and p[2] > p[1]
    return dict(measured=f, threshold="(1.5, 1) against (1, 1): shorter time to 10 % error and larger peak |tau_m|",
                threshold_why="'reach the desired pose quickly at the cost of higher control terms'",
                verdict=verdict(ok), why=f"time to 10 % error {fmt(t[1])} -> {fmt(t[2])} s, peak |tau_m| {fmt(p[1])} -> "
                                         f"{fmt(p[2])} N m", gains=LQR_GAINS, figure="lqr_study/lqr_weights.png")


def judge_c5_r(ctx: Context) -> dict[str, Any]:
    f = _lqr_figures(ctx)
    t, p = f["time_to_10pct"], f["peak_tau_m"]
    ok = t[0] > t[1] and p[0] < p[1]
    return dict(measured=f, threshold="(1, 2) against (1, 1): smaller peak |tau_m| and longer time to 10 % error",
                threshold_why="'reduces the control term norm at the cost of slower convergence'",
                verdict=verdict(ok), why=f"peak |tau_m| {fmt(p[1])} -> {fmt(p[0])} N m, time to 10 % error {fmt(t[1])} -> "
                                         f"{fmt(t[0])} s", gains=LQR_GAINS, figure="lqr_study/lqr_weights.png")


def judge_c5_none(ctx: Context) -> dict[str, Any]:
    f = _lqr_figures(ctx)
    dr = final_error(ctx.traj("lqr_study", "lqr_q1_r1_dr"))
    ok = min(f["final_max_error"]) > BAND
    return dict(measured={**f, "final_with_d_term": dr},
                threshold=f"every setting's final max |e| > {BAND:g} rad",
                threshold_why="'neither of the experiments reaches the desired pose': each keeps an offset",
                verdict=verdict(ok),
                why=f"final max |e| {fmt(f['final_max_error'])} rad; with the d term (lqr_q1_r1_dr, not in the report's "
                    f"study) {fmt(dr)} rad, as the report's 'no error rejection' explains",
                gains=LQR_GAINS, figure="lqr_study/lqr_weights.png")


# --- C6: nominal tracking ---------------------------------------------------------------------------
def judge_c6_pp_joints(ctx: Context) -> dict[str, Any]:
    pp = rms(ctx.traj("tracking", "pp"))
    return dict(measured={"rms_pp": pp}, threshold="pp's RMS error on q2 > on q1",
                threshold_why="'q_2 controlled via PP, is subject to larger errors than q_1'",
                verdict=verdict(bool(pp[1] > pp[0])),
                why=f"pp RMS error per joint {fmt(pp)} rad; q2's reference is twice as fast (eq. 27: 20 rad/s "
                    "against 10 rad/s, four times the acceleration)", gains=FILE_GAINS, figure="tracking/errors.png")


def judge_c6_fbl_best(ctx: Context) -> dict[str, Any]:
    by = ctx.results["tracking"].by_label()
    errs = {k: float(rms(r.trajectory).max()) for k, r in by.items()}
    best = min(errs, key=errs.get)
    second = sorted(errs.values())[1]
    return dict(measured={"rms_max_joint": errs}, threshold="fbl has the smallest max-joint RMS error of all controllers",
                threshold_why="'the FBL controller perform with minimum error' (Fig. 11)",
                verdict=verdict(best == "fbl"),
                why=f"fbl {errs['fbl']:.3g} rad, the next best {second:.3g} rad ({min(e for k, e in errs.items() if k != 'fbl') / errs['fbl']:.0f}x)",
                gains=FILE_GAINS, figure="tracking/errors.png")


#: Frequency factors of eq. 27's reference for C21.
SPEEDS = (0.5, 1.0, 2.0)


def judge_c21_faster_reference(ctx: Context) -> dict[str, Any]:
    import dataclasses

    from jointlab.sim.references import Sinusoid

    def make():
        res = ctx.results["tracking"]
        exp = res.experiment
        ref = exp.reference
        if not isinstance(ref, Sinusoid):
            raise ValueError(f"tracking's reference is a {type(ref).__name__}, expected eq. 27's Sinusoid")
        out: dict[str, list[float]] = {"pp": [], "fbl": []}
        for f in SPEEDS:
            faster = dataclasses.replace(exp, reference=dataclasses.replace(ref, omega=tuple(f * w for w in ref.omega)))
            for label in out:
                s = spec(exp, label)
                out[label].append(float(rms(simulate_extra(faster, s.type, s.gains, res.model)[1]).max()))
        return out
    m = ctx.once("speed_series", make)
    pp, fbl = np.array(m["pp"]), np.array(m["fbl"])
    grows = bool(np.all(np.diff(pp) > 0))
    return dict(measured={"frequency_factor": list(SPEEDS), "rms_max_joint_pp": pp, "rms_max_joint_fbl": fbl},
                threshold="pp's max-joint RMS error grows at every step of eq. 27's frequencies x (0.5, 1, 2)",
                threshold_why="read as faster oscillation, as the sentence's 'high speeds require very low ... reductions' "
                              "needs; 'higher oscillation periods' says the opposite (slower)",
                verdict=verdict(grows),
                why=f"pp RMS {fmt(pp)} rad, fbl {fmt(fbl)} rad at x{list(SPEEDS)} of eq. 27's frequencies: pp (a "
                    f"decentralized loop that only reacts to the error) stays {fmt(pp / fbl)} times fbl's error; both grow",
                gains=FILE_GAINS + "; extra runs", figure="tracking/errors.png")


CLAIMS = (
    ClaimSpec("F6", "Free evolution of the manipulator. Notice q1 drops on",
              "with zero torque the arm falls and swings about q1 = -pi/2", "measured comparison", judge_free_evolution),
    ClaimSpec("F1a", "in the ideal case in which the dynamic model is fully known without uncertainties, the "
              "manipulator carries its task successfully",
              "u = n(q, dq) with the exact model holds the arm still", "static balance", judge_compensation_exact),
    ClaimSpec("F1b", "by introducing a small error in the robot's parameters, the nonlinear compensation fails",
              "u = n(q, dq) with a mismatched model lets the arm fall", "measured comparison", judge_compensation_mismatch),
    ClaimSpec("C1", "in the case of Feedback Linearization control, the robot can correctly reach the desired "
              "configuration within 100 iterations",
              "nominal regulation: fbl is within 2 % of the step within 100 ms", "time spec at the report's gains", judge_c1),
    ClaimSpec("C2a", "in the case of PD control, the robot reaches a stable pose characterized by an offset error",
              "pd settles with a steady gravity offset", "static balance", judge_c2_offset),
    ClaimSpec("C20", "PD control guarantees global stability and so the convergence of an output signal to a desired one",
              "pd converges to q_d", "measured comparison", judge_c20_pd_converges),
    ClaimSpec("C2b", "implies a loss of stability, thus producing oscillatory behaviors at joint levels",
              "a larger K_p makes pd oscillate (and, by the report, lose stability)", "measured comparison",
              judge_c2_stiffer),
    ClaimSpec("C2c", "it is possible to solve a fixed error like the one shown by inserting an integral component "
              "inside the control", "pid removes pd's fixed offset", "measured comparison", judge_c2_pid),
    ClaimSpec("C3a", "reaches a situation very similar to the PD, characterized by an offset error on the joints",
              "pp settles with a gravity offset like pd's", "static balance", judge_c3_offset),
    ClaimSpec("C3b", "the norm of the error can be minimized by choosing higher transmission reductions K_r on the joints",
              "pp's offset falls as K_r grows", "measured trend and its mechanism", judge_c3_gear),
    ClaimSpec("C17", "at the price of slower response times",
              "a higher K_r slows the closed-loop response", "measured trend", judge_c17_gear_slower),
    ClaimSpec("C19", "The overall system, choosing real negative part poles, guarantees stability and good joints "
              "trajectory tracking", "pp at the report's poles is stable", "stability at the report's gains",
              judge_c19_pp_stable),
    ClaimSpec("C4a", "Figure 8 shows how the controller entirely rejects the joints' error",
              "pp_dr removes pp's offset (same poles)", "measured comparison", judge_c4_rejects),
    ClaimSpec("C4b", "reaches the desired pose within 100 iterations, thus reaching capabilities comparable to the FBL "
              "controller", "pp_dr at the report's PP_ER poles is within 2 % of the step within 100 ms",
              "time spec at the report's gains", judge_c4_time),
    ClaimSpec("C5a", "by increasing weights on Q, the robot aims to reach the desired pose quickly at the cost of higher "
              "control terms", "lqr: more weight on Q is faster with larger torque", "measured comparison", judge_c5_q),
    ClaimSpec("C5b", "increasing R reduces the control term norm at the cost of slower convergence",
              "lqr: more weight on R uses less torque and is slower", "measured comparison", judge_c5_r),
    ClaimSpec("C5c", "Due to small transmission reductions and no error rejection, neither of the experiments reaches "
              "the desired pose", "lqr without the d term keeps an offset in every setting", "measured comparison",
              judge_c5_none),
    ClaimSpec("C6a", "notice how q_2 controlled via PP, is subject to larger errors than q_1",
              "nominal tracking: pp's error on q2 exceeds that on q1", "measured comparison", judge_c6_pp_joints),
    ClaimSpec("C21", "higher oscillation periods imply increasing difficulties for decentralized approaches",
              "a faster tracking reference costs the decentralized pp more error", "measured trend",
              judge_c21_faster_reference),
    ClaimSpec("C6b", "whereas the FBL controller perform with minimum error",
              "nominal tracking: fbl has the smallest error", "measured comparison", judge_c6_fbl_best),
)
