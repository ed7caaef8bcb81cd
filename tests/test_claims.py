"""The report's claims on the real experiments: claims.json as data, and the figures behind it.

The records (:mod:`jointlab.experiments.claims`) are checked as data: at least 18, unique ids, the
four labels only, every quote found in the report's text, reproduction.md rendered from the same
records. The figures are checked as physics: each test measures on the runs (or takes a figure of
an extra run from the records' ``measured``) and asserts it against a threshold written here, with
its reason: a static balance, a linear response, a sampled-data root, the plant's integration bound,
or the report's own statement. No test copies a verdict label from the output.

One set of runs (the shipped report experiments and the records' extra runs, about a minute on
two cores) is shared by the whole file.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq, fsolve

from jointlab.experiments import REPORT_EXPERIMENTS, units
from jointlab.experiments import reproduction as rp
from jointlab.experiments.claims import LABELS, ClaimSpec, Record, evaluate
from jointlab.experiments.claims import sliding as sm
from jointlab.experiments.claims.common import drive_limit
from jointlab.experiments.files import load_experiment
from jointlab.experiments.runner import run_experiment
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.sim.metrics import overshoot, rise_time, settling_time

from conftest import EXPERIMENTS, REPO

#: [rad] the band in which "stays at q_d" is judged (sim.metrics.SETTLING_BAND)
BAND = 1e-3
#: [rad] what the plant's integration may differ from a converged one: motion below it is not physics
INTEGRATION_BOUND = 1e-6
#: the report's "large factor" (Fig. 15: 0.5 -> 0.09 rad, 5.5x); 3x is taken as large
LARGE_FACTOR = 3.0
#: "almost the same behaviour": a relative change of the error figure up to this
SAME = 0.2
#: the report's text, where the shared work tree keeps it (not shipped with jointlab)
REPORT_TEXT = sorted((REPO.parent / "shared" / "seed").glob("*.txt"))


@pytest.fixture(scope="session")
def results():
    return {name: run_experiment(load_experiment(EXPERIMENTS / f"{name}.toml")) for name in REPORT_EXPERIMENTS}


@pytest.fixture(scope="session")
def written(results, tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    md = rp.write_reproduction(results, out)
    return json.loads((out / "claims.json").read_text()), md.read_text()


@pytest.fixture(scope="session")
def records(written):
    return {c["id"]: c for c in written[0]["claims"]}


def traj(results, exp, label):
    return results[exp].by_label()[label].trajectory


def final(tr):
    return np.abs(tr.e[-1])


def rms(tr):
    return np.sqrt(np.mean(tr.e**2, axis=0))


def rerun(results, exp_name, ctrl_type, gains, model):
    from jointlab.experiments.claims.common import simulate_extra

    return simulate_extra(results[exp_name].experiment, ctrl_type, gains, model)


# --- the records as data ----------------------------------------------------------------------------
FIELDS = ("id", "quote", "claim", "measured", "threshold", "threshold_why", "verdict", "why", "kind", "gains",
          "figure", "authors", "authors_why")


def test_claims_json_has_every_field_and_one_claim_per_row(written):
    doc, _ = written
    claims = doc["claims"]
    assert len(claims) >= 18
    ids = [c["id"] for c in claims]
    assert len(set(ids)) == len(ids)
    for c in claims:
        assert set(FIELDS) <= set(c), c["id"]
        assert c["verdict"] in LABELS, c
        assert len(" ".join(c["quote"].split())) >= 25, c["id"]
        assert c["claim"] and c["why"] and c["kind"], c["id"]
        assert c["verdict"] == "not decidable" or (c["threshold"] and c["threshold_why"] and c["measured"]), c["id"]
        assert c["authors"] is not None or c["authors_why"], c["id"]
    assert sum(doc["counts"].values()) == len(claims)


@pytest.mark.skipif(not REPORT_TEXT, reason="the report's text (../shared/seed/*.txt) is not beside this work tree")
def test_every_quote_is_the_report_s_words():
    text = " ".join(REPORT_TEXT[0].read_text().split())
    from jointlab.experiments.claims import CLAIMS

    for spec in CLAIMS:
        assert " ".join(spec.quote.split()) in text, (spec.id, spec.quote)


def test_the_table_is_rendered_from_the_records(written):
    doc, md = written
    for c in doc["claims"]:
        row = next(line for line in md.splitlines() if line.startswith(f"| {c['id']} |"))
        cells = [x.strip() for x in row.split(" | ")]
        assert cells[3].strip("*") == c["verdict"], row


def test_a_claim_whose_figure_cannot_be_computed_is_a_marked_row():
    def broken(ctx):
        return {"measured": ctx.traj("regulation", "no_such_run")}

    spec = ClaimSpec("X1", "the report's words, long enough to quote", "a claim", "measured comparison", broken)
    (rec,) = evaluate({}, claims=(spec,))
    assert rec.verdict == "not decidable"
    assert "could not be computed" in rec.why and "KeyError" in rec.why
    json.loads(rp.claims_json([rec]))  # and it is valid JSON


def test_an_authors_figure_that_cannot_be_computed_is_a_marked_field(monkeypatch):
    from jointlab.experiments.claims import authors

    def damaged(cache):
        raise ValueError("exp_reg_nom_pp.csv: row 7, column 3: expected a number")

    monkeypatch.setitem(authors.FIGURES, "X2", damaged)
    spec = ClaimSpec("X2", "the report's words, long enough to quote", "a claim", "measured comparison",
                     lambda ctx: {"measured": {"x": 1.0}, "threshold": "x > 0", "threshold_why": "w",
                                  "verdict": "reproduced", "why": "x = 1", "gains": "g"})
    (rec,) = evaluate({}, claims=(spec,))
    assert rec.verdict == "reproduced" and rec.authors is None
    assert "could not compute" in rec.authors_why and "row 7" in rec.authors_why


def test_a_record_takes_only_the_four_labels():
    with pytest.raises(ValueError, match="verdict 'holds'"):
        Record("X", "a quote long enough to pass the check", "c", {}, "", "", "holds", "", "", "")
    with pytest.raises(ValueError, match="shorter than 25"):
        Record("X", "too short", "c", {}, "", "", "reproduced", "", "", "")


def test_the_unit_rule_maps_by_time_dimension():
    g = units.REPORT_GAINS
    assert g["pp_er"].si == (-500.0, -400.0, -200.0, -600.0)
    assert g["fbl_code"].si == (5e4, 1e3) and g["fbl_table2"].si == (1e6, 3e3)
    assert g["phi"].si == (1e3, 1e3)
    assert units.si_pd(1.0, 3.0) == (1e6, 3e3)  # torque/rad x 1e6 N m; torque ms/rad x 1e6 x 1e-3
    assert units.si_pd(1.0, 3.0, torque=units.TORQUE_ALTERNATIVE) == (1e3, 3.0)


def test_every_report_run_completes(results):
    for name, res in results.items():
        for run in res.runs:
            assert run.trajectory.complete, (name, run.label, run.trajectory.failure)


# --- Figs. 6 and 1 ----------------------------------------------------------------------------------
def test_f6_free_evolution_swings_about_hanging(results):
    """The hanging pose q1 = -π/2 is the only stable equilibrium; with light friction the arm swings
    about it, losing amplitude."""
    tr = traj(results, "free_evolution", "zero")
    tail = tr.q[tr.t >= tr.t[-1] - 5.0, 0]
    head = tr.q[tr.t <= 5.0, 0]
    assert tail.min() < -np.pi / 2 < tail.max()
    assert abs(0.5 * (tail.min() + tail.max()) + np.pi / 2) < 0.25
    assert np.ptp(tail) < np.ptp(head)


def test_f1_model_compensation_holds_only_with_the_exact_model(results):
    ok = traj(results, "model_compensation", "model_comp")
    bad = traj(results, "model_compensation_mismatch", "model_comp")
    assert np.abs(ok.q - ok.q[0]).max() < INTEGRATION_BOUND
    assert np.abs(bad.q - bad.q[0]).max() > 0.1


# --- C1: fbl at the report's gains by the unit rule -------------------------------------------------------
def _zoh_double_integrator_roots(kp, kd, dt):
    """Roots of the sampled loop ë = u, u = -kp e - kd ė held over dt: z² + (kp dt²/2 + kd dt - 2) z + (kp dt²/2 - kd dt + 1)."""
    return np.roots([1.0, kp * dt**2 / 2 + kd * dt - 2.0, kp * dt**2 / 2 - kd * dt + 1.0])


def test_c1_fbl_at_the_authors_gains_reaches_as_its_linear_error_dynamics_predict(records):
    """With the exact model fbl's error obeys ë + k_d ė + k_p e = 0. At the code's (0.05, 1) per ms =
    (5e4 1/s², 1e3 1/s) the poles are real, p1,2 = -k_d/2 ± √(k_d²/4 - k_p); from e0 the error is
    e0 (p2 e^{p1 t} - p1 e^{p2 t})/(p2 - p1), which enters 2 % of e0 at t*; the torque held over each
    1 ms period shifts that by a few ms. The report: within 100 iterations."""
    kp, kd = units.REPORT_GAINS["fbl_code"].si
    r = math.sqrt(kd**2 / 4 - kp)
    p1, p2 = -kd / 2 + r, -kd / 2 - r
    t_star = brentq(lambda t: (p2 * math.exp(p1 * t) - p1 * math.exp(p2 * t)) / (p2 - p1) - 0.02, 1e-4, 1.0)
    m = records["C1"]["measured"]
    assert t_star - 0.005 <= m["reach_time_code_gains"] <= t_star + 0.005
    assert m["reach_time_code_gains"] <= 0.1


def test_c1_the_table_2_fbl_pair_is_unstable_when_sampled_and_diverges(records):
    """Table 2's FBL (1, 3) per ms = (1e6 1/s², 3e3 1/s): the sampled loop has a root outside the unit
    circle, so the run must leave the bounded region within a few periods."""
    kp, kd = units.REPORT_GAINS["fbl_table2"].si
    assert np.abs(_zoh_double_integrator_roots(kp, kd, 1e-3)).max() > 1.0
    assert np.abs(_zoh_double_integrator_roots(*units.REPORT_GAINS["fbl_code"].si, 1e-3)).max() < 1.0
    run = records["C1"]["measured"]["table2_gains_run"]
    assert not run["complete"] and run["rows"] <= 10
    assert records["C1"]["measured"]["peak_tau_m_code_gains"] > 100 * drive_limit()  # no drive gives it


# --- C2: PD ------------------------------------------------------------------------------------------
def test_c2a_pd_offset_is_the_static_gravity_balance(results):
    exp = results["regulation"].experiment
    truth = ControllerModel.from_params(exp.arm)
    run = results["regulation"].by_label()["pd"]
    pd = run.trajectory
    np.testing.assert_allclose(run.controller.kp * pd.e[-1], truth.gravity(pd.q[-1]), rtol=0.02)
    assert final(pd).min() > BAND


def test_c20_pd_does_not_converge_under_gravity_pd_g_does(results):
    """PD's convergence needs gravity compensation: pd_g (the same gains plus ĝ) ends at least ten
    times closer than pd's offset (it is still closing at 2 s)."""
    by = results["regulation"].by_label()
    assert final(by["pd"].trajectory).max() > BAND
    assert final(by["pd_g"].trajectory).max() < 0.1 * final(by["pd"].trajectory).min()


def test_c2b_a_stiffer_pd_oscillates_but_its_ringing_decays(results):
    """4x K_p with the same K_d halves the damping ratio: more overshoot, a smaller offset, and a
    ringing that decays (a stable loop), not a loss of stability."""
    by = results["regulation"].by_label()
    pd, stiff = by["pd"].trajectory, by["pd_stiff"].trajectory
    assert np.all(final(stiff) < final(pd))
    assert overshoot(stiff.e).max() > overshoot(pd.e).max() + BAND
    t = stiff.t
    assert np.all(np.ptp(stiff.e[t >= 1.5], axis=0) < 0.5 * np.ptp(stiff.e[(t >= 0.5) & (t < 1.0)], axis=0))


def test_c2c_pid_removes_the_offset_given_time(results, records):
    m = records["C2c"]["measured"]
    assert max(m["pid_error_at_10s"]) < BAND < min(m["pd_offset"])
    at_2 = np.abs(traj(results, "regulation", "pid").e[-1])
    np.testing.assert_allclose(m["pid_error_at_2s"], at_2, rtol=1e-9, atol=1e-12)  # the same run, longer


# --- C3, C17, C19: pp -------------------------------------------------------------------------------
def test_c3a_pp_offset_is_the_static_balance_of_its_joint_stiffness(results):
    exp = results["regulation"].experiment
    truth = ControllerModel.from_params(exp.arm)
    run = results["regulation"].by_label()["pp"]
    c, t = run.controller, run.trajectory
    stiffness = c.K[np.arange(c.n), np.arange(c.n)] * c.gear**2
    np.testing.assert_allclose(stiffness * t.e[-1], truth.gravity(t.q[-1]), rtol=0.02)
    assert final(t).max() > BAND


def test_c3b_pp_offset_falls_with_gear_ratio_only_when_the_rotor_has_inertia(results, records):
    """Seen from the motor, M_m = J_m + M̄/K_r² and d ∝ 1/K_r: with J_m = 0 the same poles give the
    same joint-side loop and offset at every K_r; with J_m > 0 the rotor dominates and it falls."""
    m = records["C3b"]["measured"]
    assert np.all(np.diff(m["offset_with_jm"]) < 0)
    assert np.ptp(m["offset_no_jm"]) <= 0.01 * max(m["offset_no_jm"])
    assert m["offset_with_jm"][0] == pytest.approx(final(traj(results, "regulation", "pp")).max(), rel=1e-3)


def test_c17_at_the_same_poles_a_higher_gear_does_not_slow_the_loop(records):
    """The loop's speed is its poles': the time to 10 % error does not grow with K_r (it may shrink,
    the disturbance d ∝ 1/K_r being smaller)."""
    t10 = np.array(records["C17"]["measured"]["time_to_10pct"])
    assert t10[-1] <= 1.1 * t10[0]
    ceiling = np.array(records["C17"]["measured"]["joint_speed_ceiling"])
    np.testing.assert_allclose(ceiling * np.array(records["C17"]["measured"]["gears"]), ceiling[0] * 4.0)


def test_c19_the_report_s_pp_poles_cannot_be_sampled_at_its_dt(records):
    m = records["C19"]["measured"]
    assert m["max_abs_s_dt"] > 1.0
    for key in ("regulation_run", "tracking_run"):
        assert not m[key]["complete"] and m[key]["rows"] <= 10, m[key]
    assert m["file_poles_complete"]


# --- C4: pp_dr ---------------------------------------------------------------------------------------
def test_c4a_pp_dr_removes_the_offset_in_either_form(results):
    by = results["regulation"].by_label()
    assert by["pp_dr"].controller.acceleration == "reference"
    assert by[rp.PP_DR_MEASURED].controller.acceleration == "measured"
    for label in ("pp_dr", rp.PP_DR_MEASURED):
        assert final(by[label].trajectory).max() < 1e-5
    assert final(by["pp"].trajectory).max() > BAND


def test_c4b_at_the_report_s_pp_er_poles_pp_dr_leaves_the_bounded_region(records):
    m = records["C4b"]["measured"]
    assert m["report_poles"] == [-500.0, -400.0, -200.0, -600.0]
    assert not m["report_poles_run"]["complete"] and m["report_poles_run"]["rows"] <= 5
    assert 0.5 <= m["largest_running_scale"] < 1.0  # half of them runs (measured below), all of them does not
    assert m["reach_time_half_poles"] <= 0.1
    assert m["peak_tau_m_half_poles"] > 100 * drive_limit()


def test_c4b_the_file_s_poles_are_set_by_the_slowest_mode(results):
    """pp_dr shares pp's poles (slowest -11 1/s: a mode from π/2 needs ln(π/2 / 1e-3)/11 = 0.67 s to
    reach 1 mrad), far from 100 ms."""
    tr = traj(results, "regulation", "pp_dr")
    assert settling_time(tr.t, tr.e, BAND) > 0.5 * math.log((np.pi / 2) / BAND) / 11.0 > 0.15


# --- C5: LQR ----------------------------------------------------------------------------------------
def test_c5_lqr_weights_trade_speed_for_torque(results):
    by = results["lqr_study"].by_label()
    a, b, c = (by[k].trajectory for k in ("lqr_q1_r2", "lqr_q1_r1", "lqr_q1.5_r1"))
    t10 = [rise_time(t.t, t.e, 0.9) for t in (a, b, c)]
    peak = [np.abs(t.u).max() for t in (a, b, c)]
    assert t10[2] < t10[1] < t10[0]
    assert peak[0] < peak[1] < peak[2]
    assert min(final(t).max() for t in (a, b, c)) > BAND
    assert final(by["lqr_q1_r1_dr"].trajectory).max() < BAND


# --- C6: nominal tracking ---------------------------------------------------------------------------
def test_c6_nominal_tracking(results):
    by = results["tracking"].by_label()
    errs = {k: rms(r.trajectory).max() for k, r in by.items()}
    assert min(errs, key=errs.get) == "fbl"
    pp = rms(by["pp"].trajectory)
    assert pp[1] > pp[0]


def test_c21_a_faster_reference_costs_pp_more(records):
    """pp reacts only to the error: its tracking error grows with the reference's frequency, faster
    than fbl's, whose model supplies the acceleration the reference needs."""
    m = records["C21"]["measured"]
    pp, fbl = np.array(m["rms_max_joint_pp"]), np.array(m["rms_max_joint_fbl"])
    assert np.all(np.diff(pp) > 0)
    assert np.all(pp > 10 * fbl)


# --- C7: mismatched regulation ----------------------------------------------------------------------
def test_c7ab_fbl_misses_by_the_static_balance_of_its_model_error_without_oscillating(results, records):
    """At rest fbl applies M̂(q)K_p e + ĝ(q) and the arm needs g(q): the steady error solves that
    balance (from the controller's own law at rest). It is far above the integration bound yet
    inside 1 mrad, and nothing moves in the last second."""
    res = results["regulation_mismatch"]
    exp, run = res.experiment, res.by_label()["fbl"]
    truth = ControllerModel.from_params(exp.arm)
    qd = np.array(exp.reference.sample(np.array([0.0])).q[0])
    zero = np.zeros(exp.arm.n)
    ctrl = run.controller

    def residual(q):
        return ctrl.compute(0.0, q, zero, qd, zero, zero) * ctrl.gear - truth.gravity(q)

    q_eq = fsolve(residual, run.trajectory.q[-1] + 1e-3, xtol=1e-12)
    tr = run.trajectory
    np.testing.assert_allclose(tr.e[-1], qd - q_eq, rtol=1e-3, atol=INTEGRATION_BOUND)
    assert 100 * INTEGRATION_BOUND < np.abs(tr.e[-1]).max() < BAND
    tail = tr.t >= tr.t[-1] - 1.0
    assert np.ptp(tr.e[tail], axis=0).max() < INTEGRATION_BOUND
    np.testing.assert_allclose(records["C7a"]["measured"]["predicted_static_error"], qd - q_eq, rtol=1e-3,
                               atol=INTEGRATION_BOUND)
    assert max(records["C7b"]["measured"]["ripple_last_1s_rule_gains"]) < INTEGRATION_BOUND  # at the rule's gains too
    # the offset scales as 1/K_p: at the rule's gains (5e4 against the file's 22500) it is smaller
    assert np.abs(records["C7a"]["measured"]["final_error_rule_gains"]).max() < np.abs(tr.e[-1]).max()


def test_c7c_pd_does_not_see_the_mismatch(results):
    np.testing.assert_array_equal(traj(results, "regulation", "pd").q, traj(results, "regulation_mismatch", "pd").q)


def test_c7d_pp_designed_on_the_belief_changes_only_through_its_gains(results):
    """pp's law reads only its gains: designed on the nominal model it runs the nominal trajectory
    bit for bit on the same plant. Designed on the believed M̄ (as the report's code does) its
    stiffer gains move the offset by more than "almost the same"."""
    nom, mis = results["regulation"].by_label(), results["regulation_mismatch"].by_label()
    exp_m = results["regulation_mismatch"].experiment
    spec = next(s for s in exp_m.controllers if s.label == "pp")
    _, tr = rerun(results, "regulation_mismatch", "pp", spec.gains, ControllerModel.from_params(exp_m.arm))
    np.testing.assert_array_equal(tr.q, nom["pp"].trajectory.q)
    a, b = final(nom["pp"].trajectory).max(), final(mis["pp"].trajectory).max()
    assert abs(b - a) / a > SAME


def test_c7ef_the_d_term_from_a_wrong_model_helps_in_the_file_s_draw_and_can_hurt_in_others(results, records):
    pp = final(traj(results, "regulation_mismatch", "pp")).max()
    for label in ("pp_dr", rp.PP_DR_MEASURED):
        assert final(traj(results, "regulation_mismatch", label)).max() < pp
    d = records["C7f"]["measured"]["n_r_0.5"]
    assert max(d["pp_dr"], d[rp.PP_DR_MEASURED]) >= 1


def test_c7h_under_mismatch_pp_s_offset_also_falls_with_gear_ratio(results, records):
    m = records["C7h"]["measured"]
    assert np.all(np.diff(m["offset"]) < 0)
    # the series starts at the file's own run (4 s instead of 2 s: the same offset to 0.1 %)
    assert m["offset"][0] == pytest.approx(final(traj(results, "regulation_mismatch", "pp")).max(), rel=1e-3)


# --- C10-C15: mismatched tracking and the conclusion ----------------------------------------------------
def test_c10_fbl_s_early_error_is_smaller_with_the_heavier_belief(results):
    early = lambda tr: np.abs(tr.e[tr.t < 0.2]).max()  # noqa: E731
    assert early(traj(results, "tracking_mismatch", "fbl")) < early(traj(results, "tracking", "fbl"))


def test_c11_pd_tracks_the_same_pp_does_not(results):
    np.testing.assert_array_equal(traj(results, "tracking", "pd").q, traj(results, "tracking_mismatch", "pd").q)
    a, b = rms(traj(results, "tracking", "pp")).max(), rms(traj(results, "tracking_mismatch", "pp")).max()
    assert abs(b - a) / a > SAME


def test_c12_pd_s_error_does_not_grow_along_the_chain(results):
    e = rms(traj(results, "tracking_mismatch", "pd"))
    assert e[0] > e[1]


def test_c14_c15_fbl_deteriorates_yet_tracks_best_with_mismatch(results):
    by = results["tracking_mismatch"].by_label()
    fbl = rms(by["fbl"].trajectory).max()
    assert fbl < min(rms(by[k].trajectory).max() for k in ("pp", "pp_dr", "pp_sm", "lqr"))
    assert fbl >= 2.0 * rms(traj(results, "tracking", "fbl")).max()


# --- C8, C9, C13: sliding mode ----------------------------------------------------------------------
def test_c8_the_sliding_term_is_bandwidth_and_matched_pp_does_as_well(results, records):
    """Inside the layer K_s sat(S, φ) = (K_s/φ)(γe + ė): extra linear gain. With φ = 1000 rad/s S
    never leaves it, so pp_sm is pp_dr at the in-layer poles (to rounding), and pp at those poles
    is not beaten by a large factor."""
    by = results["tracking_mismatch"].by_label()
    pp, smr = by["pp"].trajectory, by["pp_sm"].trajectory
    ctrl = by["pp_sm"].controller
    assert np.all(np.abs(smr.extras["s"]) < ctrl.phi)
    peak = lambda t: np.abs(t.e[:, 1]).max()  # noqa: E731
    assert peak(pp) / peak(smr) >= LARGE_FACTOR  # the printed factor, at the file's gains
    assert abs(peak(pp) - 0.5) < 0.15 and abs(peak(smr) - 0.09) < 0.03
    poles = sm.in_layer_poles(ctrl)
    names = ("poles", "design", "reference_scaling", "structure", "feedforward")
    base = {k: v for k, v in next(s for s in results["tracking_mismatch"].experiment.controllers
                                   if s.label == "pp_sm").gains.items() if k in names}
    model = results["tracking_mismatch"].model
    matched_pp, tr_pp = rerun(results, "tracking_mismatch", "pp", {**base, "poles": poles}, model)
    np.testing.assert_allclose(matched_pp.K, sm.in_layer_gain(ctrl), rtol=1e-9, atol=1e-9)
    _, tr_dr = rerun(results, "tracking_mismatch", "pp_dr", {**base, "poles": poles}, model)
    np.testing.assert_allclose(tr_dr.q, smr.q, rtol=0, atol=1e-9)
    assert peak(tr_pp) / peak(smr) < LARGE_FACTOR
    assert records["C8b"]["measured"]["peak_e2_pp_matched"] == pytest.approx(peak(tr_pp))


def test_c8a_the_report_s_pp_sm_poles_do_not_run_and_the_ratio_follows_k_s(records):
    m = records["C8a"]["measured"]
    assert not m["report_poles_run"]["complete"] and m["report_poles_run"]["rows"] <= 10
    ratios = [r for _, r in m["ratio_by_ks"]]
    assert max(ratios) / min(ratios) > 3.0  # the figure depends on a gain the report does not give


def test_c9_with_phi_in_the_report_s_units_the_layer_is_never_left(results, records):
    """φ = 1 rad/ms = 1000 rad/s. S = γe + ė starts at q̇_d(0) - q̇(0) = (10, 0) rad/s (eq. 27) and
    stays far inside for every (γ, K_s) tried."""
    run = results["tracking_mismatch"].by_label()["pp_sm"]
    tr, ctrl = run.trajectory, run.controller
    np.testing.assert_allclose(ctrl.phi, 1000.0)
    np.testing.assert_allclose(tr.extras["s"], ctrl.gamma * tr.e + (tr.dqd - tr.dq), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tr.extras["s"][0], [10.0, 0.0], atol=1e-9)
    assert np.abs(tr.extras["s"]).max() < 0.1 * ctrl.phi.min()
    m = records["C9"]["measured"]
    assert m["grid_max_s"] < ctrl.phi.min() and m["grid_largest_fraction_outside"] == 0.0
    assert m["phi_1_rad_per_s_outside_first_150ms"][0] > 0.5 and max(m["phi_1_rad_per_s_outside_after"]) > 0.05


def test_c13_pp_sm_s_torque_does_not_chatter_inside_the_layer(results):
    c = sm.chatter(traj(results, "tracking_mismatch", "pp_sm").u)
    assert c.max() < 0.2
    flip = np.tile([1.0, -1.0], 50)[:, None]  # a torque that reverses every period: the index's top
    assert sm.chatter(flip)[0] == 1.0


def test_a_verdict_decided_within_ten_times_the_integration_error_is_marked():
    """The runs' measured integration error (plant.accuracy) against each claim's position margin."""
    from types import SimpleNamespace

    from jointlab.plant.accuracy import IntegrationError

    error = IntegrationError(periods=10, refine=4, worst_q=1e-9, median_q=1e-12, worst_dq=1e-7, median_dq=1e-10,
                             worst_period=0)
    run = SimpleNamespace(integration=error)
    results = {"regulation": SimpleNamespace(runs=[run], by_label=lambda: {})}

    def judged(margin):
        return lambda ctx: dict(margin=margin, measured={"x": 1.0}, threshold="x > 0", threshold_why="a test",
                                verdict="reproduced", why="because", gains="files")

    close = ClaimSpec("X2", "the report's words, long enough to quote", "a claim", "measured comparison", judged(5e-9))
    clear = ClaimSpec("X3", "the report's words, long enough to quote", "a claim", "measured comparison", judged(1e-7))
    timed = ClaimSpec("X4", "the report's words, long enough to quote", "a claim", "measured comparison", judged(None))
    recs = evaluate(results, claims=(close, clear, timed))
    assert [r.near_integration_error for r in recs] == [True, False, False]
    assert all(r.integration_error == 1e-9 for r in recs)
    md = rp.reproduction_markdown(recs)
    assert "below 10× the runs' integration error" in md.split("| X2 |")[1].split("\n")[0]
    assert "X2" in md.split("Integration:")[1]


def test_every_report_run_states_its_integration_error_within_the_convergence_bound(results):
    from jointlab.plant.options import CONVERGENCE_BOUND

    for name, res in results.items():
        for run in res.runs:
            assert run.integration is not None and run.integration.periods >= 20, (name, run.label)
            if run.trajectory.complete:
                assert run.integration.worst_q < CONVERGENCE_BOUND, (name, run.label, run.integration)


# --- the difference ladder: the authors' loop to the continuous plant, one change at a time -------------
def _ladder(records, cid):
    lad = records[cid]["ladder"]
    assert lad is not None, cid
    return {e["rung"]: e for e in lad["rungs"]}, lad


def test_every_claim_the_authors_loop_computes_has_a_whole_ladder(records):
    from jointlab.experiments.claims.ladder import CONTINUOUS, rung_names

    with_authors = [c for c in records.values() if c["authors"] is not None]
    assert len(with_authors) >= 18
    for c in records.values():
        lad = c["ladder"]
        if c["authors"] is None:
            assert lad is None, c["id"]
            continue
        names = [e["rung"] for e in lad["rungs"]]
        assert names == list(rung_names()) and names[-1] == CONTINUOUS, c["id"]
        assert lad["rungs"][0]["figure"] == c["authors"], c["id"]  # the first rung is the authors' own map
        previous = None
        for e in lad["rungs"]:
            assert e["verdict"] in LABELS[:1] + LABELS[2:], (c["id"], e)
            if e["verdict"] == "not decidable":
                assert e["why"] and e["figure"] is None, (c["id"], e["rung"])
                continue
            if previous is not None:
                # a rung is in moved_by exactly when its verdict differs from the last decided rung's
                assert (e["rung"] in lad["moved_by"]) == (e["verdict"] != previous["verdict"]), (c["id"], e["rung"])
            previous = e
        assert set(lad["moved_by"]) <= set(names), c["id"]


def test_the_continuous_rung_is_the_claim_s_own_figure_on_the_runs(results, records):
    """The last rung's figure is the claim's measured one (to 1e-12 relative: the same runs), and the
    verdict it gives against the ladder's threshold is the claim's own where the claim is decided by
    its figure alone."""
    rungs, _ = _ladder(records, "C6a")
    np.testing.assert_allclose(rungs["continuous plant"]["figure"]["rms_pp"], rms(traj(results, "tracking", "pp")),
                               rtol=1e-12)
    rungs, _ = _ladder(records, "C15")
    nom, mis = rms(traj(results, "tracking", "fbl")).max(), rms(traj(results, "tracking_mismatch", "fbl")).max()
    np.testing.assert_allclose(rungs["continuous plant"]["figure"]["ratio"], mis / nom, rtol=1e-12)
    rungs, _ = _ladder(records, "C1")
    np.testing.assert_allclose(rungs["continuous plant"]["figure"]["reach_time"],
                               records["C1"]["measured"]["reach_time_code_gains"], rtol=1e-12)
    for c in records.values():
        if c["ladder"] and c["verdict"] in ("reproduced", "not reproduced"):
            assert c["ladder"]["rungs"][-1]["verdict"] == c["verdict"], c["id"]


def _authors_static_offset(kp: float, g0: float) -> np.ndarray:
    """pd's static offset on the authors' 2R at q_d = (π/2, -π/2): K_p e = g(q_d - e) [rad], their units."""
    from jointlab.witness import model as wm

    a = wm.coefficients(wm.AuthorsArm(), g0)
    qd = np.array([np.pi / 2, -np.pi / 2])
    return np.abs(fsolve(lambda e: kp * e - wm.gravity(a, qd - e), np.zeros(2), xtol=1e-14))


def test_the_gravity_offsets_are_moved_by_si_gravity_as_the_static_balance_predicts(records):
    """Their g0 = 0.00981 m/ms² is 9810 m/s²: pd's offset K_p⁻¹ g(q) is a thousand times too large. On
    their loop pd (K_p = 1 in their units) ends where K_p e = g(q_d - e); at SI gravity that offset falls
    below the 1 mrad band. So SI gravity is the first change that moves C2a, and with it C3a and C4a (pp's
    offset, which pp_dr is to reject, falls inside the band too); the continuous plant moves them back only
    because the files' substitute gains are softer than the rule's (their PD: 1e6 N m/rad)."""
    from jointlab.witness import model as wm

    rungs, lad = _ladder(records, "C2a")
    for rung, g0 in (("authors", wm.G0_AUTHORS), ("SI gravity", wm.G0_SI)):
        predicted = _authors_static_offset(1.0, g0)
        np.testing.assert_allclose(rungs[rung]["figure"]["offset"], predicted, rtol=0.02)
        assert rungs[rung]["figure"]["static_balance_residual"] < 0.02
    assert min(_authors_static_offset(1.0, wm.G0_AUTHORS)) > BAND > max(_authors_static_offset(1.0, wm.G0_SI))
    for cid in ("C2a", "C3a", "C4a"):
        assert _ladder(records, cid)[1]["moved_by"][0] == "SI gravity", cid
    rungs, _ = _ladder(records, "C3a")
    assert max(rungs["SI gravity"]["figure"]["offset_pp"]) < BAND < max(rungs["authors"]["figure"]["offset_pp"])


def test_the_free_swing_is_moved_by_si_friction_as_the_hanging_modes_say(records):
    """Fig. 6 on their loop: their D = 1 kg m²/ms (1000 N m s/rad) with their gravity damps the swing
    within 0.1 s (the arm rests on -π/2 for the last 5 s); with SI gravity the same D overdamps the
    hanging arm (every mode real: it creeps, never crossing -π/2); with F_v = 1 N m s/rad every mode
    oscillates and decays over seconds: the swing of the report's figure. The modes are those of the
    linearized hanging arm, M ë + D ė + (∂g/∂q) e = 0, in their units."""
    from jointlab.witness import model as wm

    def modes(g0, friction):
        a = wm.coefficients(wm.AuthorsArm(), g0)
        qh, h = np.array([-np.pi / 2, 0.0]), 1e-7
        K = np.column_stack([(wm.gravity(a, qh + h * e) - wm.gravity(a, qh - h * e)) / (2 * h) for e in np.eye(2)])
        M = wm.mass_matrix(a, qh)
        A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(M, K), -np.linalg.solve(M, friction * np.eye(2))]])
        return np.linalg.eigvals(A)  # [1/ms]

    theirs, si_g, si_f = modes(wm.G0_AUTHORS, 1.0), modes(wm.G0_SI, 1.0), modes(wm.G0_SI, 1e-3)
    assert 1.0 / np.abs(theirs.real).min() < 100.0           # slowest decay < 100 ms: at rest long before the last 5 s
    assert np.all(np.abs(si_g.imag) == 0.0)                  # overdamped: no swing across -π/2
    assert np.all(np.abs(si_f.imag) > 0) and 1.0 / np.abs(si_f.real).max() > 1000.0  # swings, decaying over > 1 s
    rungs, lad = _ladder(records, "F6")
    assert lad["moved_by"] == ["SI friction"]
    assert np.ptp([rungs["authors"]["figure"][k] for k in ("q1_low", "q1_high")]) < 1e-6
    assert rungs["SI gravity"]["figure"]["q1_low"] > -np.pi / 2
    assert rungs["SI friction"]["figure"]["q1_high"] - rungs["SI friction"]["figure"]["q1_low"] > 0.5


def test_pd_under_mismatch_is_moved_only_by_the_continuous_plant(records, results):
    """Their mismatch changes the plant's friction too (D_r = D - diag(n_r/5, -n_r/5), exp_main.m), so
    their pd, which reads no model, still moves; jointlab's mismatch is the controller's model alone,
    and pd's run is the nominal one bit for bit."""
    rungs, lad = _ladder(records, "C7c")
    change = {name: e["figure"]["trajectory_change"] for name, e in rungs.items()}
    assert all(change[name] > 0.0 for name in list(rungs)[:-1])
    # SI friction scales D and the mismatch's ±n_r/5 by 1e-3: pd's change falls by more than 100x
    assert change["authors"] > 0.05 and change["SI friction"] < change["authors"] / 100
    assert lad["moved_by"] == ["continuous plant"]
    assert np.array_equal(traj(results, "regulation", "pd").q, traj(results, "regulation_mismatch", "pd").q)


def test_c4b_no_rung_moves_it_the_consistent_scaling_makes_the_sampled_loop_diverge(records):
    """Their pp_er reaches the 2 % band in about 0.12 s because their scaling x = N⁻¹(q - q_d) makes the
    loop 16x softer than placed (test_witness). With x = N (q - q_d) the placed gains are the real ones,
    but they are designed on the diagonal M̄: on the coupled arm the velocity feedback per step is
    M(q)⁻¹K_d dt, and semi-implicit Euler at their dt = 1 ms damps q̇ by (1 - λ dt) a step, stable only for
    λ dt < 2. At the start (q2 = 0) λ dt is 0.4 with their scaling and 6 with the consistent one, so
    that rung's run leaves the bounded region within a few rows; the verdict stays "not reproduced" on every
    rung, as on MuJoCo at the report's poles by the rule (C4b)."""
    from jointlab import witness
    from jointlab.witness import model as wm

    def damping_per_step(corrections):
        a = wm.coefficients(wm.AuthorsArm(), wm.G0_SI, corrected_gravity=True)
        z = np.zeros(2)
        torque = lambda dq: witness.controller_torque("pp_er", z, dq, z, z, z, z, z, corrections=corrections)  # noqa: E731
        # at q = 0 (sin q2 = 0) d has no Coriolis term: its gravity part cancels in the difference
        Kd = np.column_stack([torque(z) - torque(e) for e in np.eye(2)])  # their units, dt = 1 ms
        return np.linalg.eigvals(np.linalg.solve(wm.mass_matrix(a, np.zeros(2)), Kd)).real.max()

    C = witness.Corrections
    assert damping_per_step(C(True, True, True, True)) < 2.0 < damping_per_step(C(True, True, True, True, True))
    rungs, lad = _ladder(records, "C4b")
    assert rungs["authors"]["figure"]["reach_time_pp_er"] > 0.1
    consistent = rungs["K_r-consistent pp scaling"]["figure"]
    assert consistent["reach_time_pp_er"] is None and consistent["diverged_row"] is not None
    assert not records["C4b"]["measured"]["report_poles_run"]["complete"]
    assert lad["moved_by"] == []


def test_a_damaged_or_missing_authors_log_is_a_marked_rung_not_a_traceback(tmp_path, monkeypatch):
    """The claims read the authors' logs through jointlab.witness.logs_folder(): a damaged identification
    log (the mismatch runs' a_r) makes every rung that needs it "not decidable" with the file's error, a
    missing one likewise; the nominal rungs and the record itself are still computed."""
    import shutil

    from jointlab import witness
    from jointlab.experiments.claims import CLAIMS
    from jointlab.witness import logs as witness_logs

    specs = tuple(s for s in CLAIMS if s.id in ("C1", "C7a", "C15"))
    for damage, match in ((lambda d: (d / "exp_track_real_fbl.csv.gz").write_bytes(b"\x1f\x8bnot gzip"),
                           "exp_track_real_fbl: damaged gzip data"),
                          (lambda d: (d / "exp_reg_real_fbl.csv.gz").unlink(), "exp_reg_real_fbl: no such shipped log")):
        data = tmp_path / f"data{len(list(tmp_path.iterdir()))}"
        shutil.copytree(witness.logs_folder(), data)
        damage(data)
        monkeypatch.setattr(witness_logs, "logs_folder", lambda: data)
        recs = {r.id: r for r in evaluate({}, claims=specs)}  # no MuJoCo results: the records are marked too
        assert all(r.verdict == "not decidable" and "could not be computed" in r.why for r in recs.values())
        assert recs["C1"].ladder["rungs"][0]["verdict"] == "reproduced"  # nominal fbl needs no a_r
        for cid in ("C7a", "C15"):
            rec = recs[cid]
            assert rec.authors is None and match in rec.authors_why, cid
            first = rec.ladder["rungs"][0]
            assert first["verdict"] == "not decidable" and match in first["why"], cid
            assert rec.ladder["rungs"][-1]["verdict"] == "not decidable"
            assert "\n" not in first["why"]
        json.loads(rp.claims_json(list(recs.values())))
        md = rp.reproduction_markdown(list(recs.values()))
        assert match in md


def test_the_table_names_what_moves_each_verdict(written):
    doc, md = written
    for c in doc["claims"]:
        row = next(line for line in md.splitlines() if line.startswith(f"| {c['id']} |"))
        cell = row.split(" | ")[4]
        if c["ladder"] is None:
            assert cell.strip() == "", c["id"]
        else:
            assert cell.startswith(", ".join(c["ladder"]["moved_by"]) or "none"), (c["id"], cell)
            assert f"<summary>{c['id']}:" in md


def test_no_rung_moves_c1_fbl_cancels_what_the_rungs_change(records):
    """With the exact model fbl cancels gravity, friction and coupling, so its error obeys the same
    linear difference equation on every rung of the authors' loop (their clamps never bind at these
    gains): the reach time is the same to the row, and the continuous plant's is within the 5 ms the
    zero-order hold shifts it (C1's test)."""
    rungs, lad = _ladder(records, "C1")
    times = [e["figure"]["reach_time"] for e in lad["rungs"][:-1]]
    assert max(times) - min(times) < 1e-12
    assert all(e["figure"]["first_clamped_row"] is None for e in lad["rungs"][:-1])
    assert abs(rungs["continuous plant"]["figure"]["reach_time"] - times[0]) <= 0.005
    assert lad["moved_by"] == []


def test_a_run_shared_by_several_claims_runs_once():
    """C15 and C10 both read fbl's nominal and mismatched tracking: after C15's ladder, C10's adds no run."""
    from jointlab.experiments.claims import authors, ladder

    loop = authors.Loop()
    ladder.claim_ladder("C15", loop, measured=None)
    runs = len(loop.runs)
    assert runs > 0
    ladder.claim_ladder("C10", loop, measured=None)
    assert len(loop.runs) == runs


def test_extra_runs_on_one_plant_share_it_and_give_a_fresh_plant_s_bits():
    """Within one evaluation the extra runs on the same robot, arm and [plant] table share one built
    plant; each run resets it, so a run after another (here fbl at the rule's gains, too fast for 1 ms) is the run on
    a new plant, bit for bit; another arm gets its own plant, and nothing is shared outside."""
    import dataclasses

    from jointlab.experiments import models
    from jointlab.experiments.claims import common

    exp = dataclasses.replace(load_experiment(EXPERIMENTS / "regulation.toml"), duration=0.3)
    model = models.controller_model(exp)
    pd = next(s for s in exp.controllers if s.type == "pd")
    fresh = common.simulate_extra(exp, pd.type, pd.gains, model)[1]
    built = []
    real = models.plant
    try:
        models.plant = lambda e: built.append(e) or real(e)
        with common.plants_of_one_evaluation():
            common.simulate_extra(exp, "fbl", {"kp": 5e4, "kd": 1e3}, model)
            again = common.simulate_extra(exp, pd.type, pd.gains, model)[1]
            heavier = dataclasses.replace(exp.arm, masses=tuple(2 * m for m in exp.arm.masses))
            common.simulate_extra(exp, pd.type, pd.gains, model, arm=heavier)
        common.simulate_extra(exp, pd.type, pd.gains, model)
    finally:
        models.plant = real
    assert len(built) == 3  # one for the shared arm, one for the heavier arm, one outside the block
    np.testing.assert_array_equal(again.q, fresh.q)
    np.testing.assert_array_equal(again.u, fresh.u)
