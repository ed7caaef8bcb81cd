"""The authors' own loop as a witness (jointlab.witness): the port replays their logs, and the
findings about their code are computed from the port and the logs, not copied from a run."""

from __future__ import annotations

import gzip
import shutil

import numpy as np
import pytest

from jointlab import witness
from jointlab.arm import analytic
from jointlab.arm.params import ArmParams
from jointlab.errors import ConfigError, JointlabError
from jointlab.witness import logs as witness_logs
from jointlab.witness import model as wmodel
from jointlab.witness.loop import controller_torque, loop_poles

#: The replay target the issue states as reachable for pd, fbl, pp, pp_er and the free evolution [rad].
REPLAY_TOL = 3e-13

#: Nominal logs (and fbl's mismatch regulation) that the whole free run reproduces to REPLAY_TOL.
FREE_RUN_LOGS = ["exp_free", "exp_gravity_nom", "exp_reg_nom_pd", "exp_reg_nom_fbl", "exp_reg_nom_pp", "exp_reg_nom_pp_er",
                 "exp_reg_nom_pp_sm", "exp_reg_nom_lqr", "exp_reg_real_fbl"]


def _first_clamped_row(table) -> int:
    return int(np.flatnonzero(np.any(np.abs(table.u) >= wmodel.U_LIMIT, axis=1))[0])


# ---------------------------------------------------------------------------------------------
# Replaying the authors' logs
# ---------------------------------------------------------------------------------------------
SHIPPED = sorted(set(FREE_RUN_LOGS) | {"exp_reg_real_pp_sm", "exp_track_real_fbl", "exp_gravity_real"})


def test_the_shipped_logs_are_the_expected_ones():
    assert set(witness.shipped_logs()) == set(SHIPPED)


def test_the_licence_and_attribution_ship_with_the_logs():
    data = witness.logs_folder()
    notice = (data / "NOTICE").read_text()
    assert "RickyMexx/ttc-decentralized" in notice and "Apache License" in notice
    assert "Apache License" in (data / "LICENSE-ttc-decentralized").read_text()


@pytest.mark.parametrize("name", FREE_RUN_LOGS)
def test_the_port_replays_a_whole_log_from_rest(name):
    r = witness.replay(name, mode="free")
    assert r.rows == 2000
    assert r.max_q <= REPLAY_TOL, f"{name}: max |Δq| {r.max_q:.2e} rad at row {r.worst_row}"


@pytest.mark.parametrize("name", SHIPPED)
def test_the_port_replays_every_row_of_every_shipped_log(name):
    """One iteration from each logged row reproduces the next row: this holds even where the
    whole run is too sensitive to replay from rest (the pp_sm mismatch regulation)."""
    r = witness.replay(name, mode="row")
    assert r.max_q <= REPLAY_TOL, f"{name}: max |Δq| {r.max_q:.2e} rad at row {r.worst_row}"
    assert r.max_all <= 1e-12, f"{name}: largest column difference {r.max_all:.2e}"


def test_fbl_mismatch_tracking_replays_to_the_precision_of_the_identified_a_r():
    """The controller's a_r is identified from the logs (MATLAB's rng(42) normrnd has no Python
    twin); its least-squares error (~1e-13 relative) grows over 2000 tracking rows, so this whole
    run replays to 1e-9 rad, not 3e-13."""
    r = witness.replay("exp_track_real_fbl", mode="free")
    assert r.max_q <= 1e-9


def test_gravity_compensation_holds_only_on_the_exact_model():
    """The report's Fig. 1 (exp_gravity_nom_real.m, u = n(q, q̇) at q_d = 0): on the exact model the
    arm stays at q = 0; with their small mismatch (n_r = 0.001; the coefficients the log's
    compensation used are identified from it) it drifts away, and the port follows the whole log."""
    held = witness.run("gravity", experiment="hold")
    assert np.abs(held.q).max() <= 1e-15
    assert np.abs(witness.load_log("exp_gravity_nom").q).max() == 0.0
    drift = witness.replay("exp_gravity_real", mode="free")
    assert drift.max_q <= 1e-10
    assert np.abs(witness.load_log("exp_gravity_real").q).max() > 1.0


def test_the_pp_sm_mismatch_run_is_too_sensitive_to_replay_from_rest():
    """exp_reg_real_pp_sm hits the ±2π and ±5.01 clamps within 15 rows; there a one-ulp change of
    the friction moves the port against itself by as much as the port differs from the log,
    while the same change leaves the nominal pp run within 1e-12 rad: the free-run difference
    is the run's sensitivity, not a port error (its row replay is within 3e-13)."""
    ulp = witness.AuthorsArm(D=(np.nextafter(1.0, 2.0), 1.0))
    base = witness.run("pp_sm", mismatch=True)
    moved = witness.run("pp_sm", mismatch=True, arm=ulp)
    self_spread = np.abs(base.q - moved.q).max()
    against_log = witness.replay("exp_reg_real_pp_sm", mode="free").max_q
    assert self_spread > 1e-6
    assert against_log < 100 * self_spread
    calm = np.abs(witness.run("pp").q - witness.run("pp", arm=ulp).q).max()
    assert calm < 1e-12


def test_the_mismatch_coefficients_are_identified_consistently():
    a_r = witness.mismatch_coefficients()
    a = witness.coefficients(witness.AuthorsArm())
    assert witness.identification_residual() < 1e-12
    assert np.abs(a_r - a).max() > 0.1  # a real mismatch
    # each fbl log alone gives the same a_r
    for name in witness_logs.IDENTIFICATION_LOGS:
        Phi, y = witness_logs._fbl_regressor(witness.load_log(name), witness.log_spec(name).gains)
        alone, *_ = np.linalg.lstsq(Phi, y, rcond=None)
        np.testing.assert_allclose(alone, a_r, rtol=1e-10, atol=0)


def test_a_log_written_with_other_gains_does_not_replay():
    """The replay can fail: exp_reg_nom_pp_sm under HEAD's γ = (1, 1.1), φ = (0.6, 0.5)."""
    spec = witness.log_spec("exp_reg_nom_pp_sm")
    other = witness.LogSpec(spec.name, spec.controller, spec.experiment, spec.mismatch,
                            witness.AuthorsGains(gamma_sm=(1.0, 1.1), phi_sm=(0.6, 0.5)))
    assert witness.replay("exp_reg_nom_pp_sm", spec=other).max_q > 0.1


# ---------------------------------------------------------------------------------------------
# The port's model against the analytic 2R
# ---------------------------------------------------------------------------------------------
def test_the_corrected_port_model_is_the_analytic_2r_in_other_units():
    """With SI gravity and the corrected gravity coefficient, the port's M, C q̇, g, read in SI
    (time ms → s), are jointlab's analytic 2R without rotors; the authors' own coefficients
    differ in a5 only on the report's arm (g m2 l2 = 2 g m2 d2; a4's two forms coincide there)."""
    arm = witness.AuthorsArm()
    params = ArmParams(rotor_inertias=(0.0, 0.0))
    a = wmodel.coefficients(arm, wmodel.G0_SI, corrected_gravity=True)
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 2)
        dq_si = rng.uniform(-3, 3, 2)
        dq_ms = dq_si * wmodel.SECOND_PER_MS
        np.testing.assert_allclose(wmodel.mass_matrix(a, q), analytic.mass_matrix(params, q), rtol=1e-12)
        np.testing.assert_allclose(wmodel.coriolis_matrix(a, q, dq_ms) @ dq_ms * wmodel.NM_PER_UNIT,
                                   analytic.coriolis(params, q, dq_si), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(wmodel.gravity(a, q) * wmodel.NM_PER_UNIT, analytic.gravity(params, q),
                                   rtol=1e-12, atol=1e-9)
    theirs = wmodel.coefficients(arm, wmodel.G0_SI)
    np.testing.assert_allclose(theirs[:4], a[:4], rtol=1e-15)
    assert theirs[4] == pytest.approx(2 * a[4], rel=1e-15)


def test_si_arrays_are_the_raw_ones_converted():
    r = witness.run("fbl", experiment="tracking")
    assert r.t[1] - r.t[0] == pytest.approx(1e-3)
    np.testing.assert_array_equal(r.q, r.raw.q)
    np.testing.assert_allclose(r.dq, r.raw.dq * 1e3, rtol=1e-15)
    np.testing.assert_allclose(r.ddq, r.raw.ddq * 1e6, rtol=1e-15)
    np.testing.assert_allclose(r.u, r.raw.u * 1e6, rtol=1e-15)
    assert r.q.shape == r.dq.shape == r.u.shape == (2000, 2)


@pytest.mark.parametrize("corrections", [witness.Corrections(), witness.Corrections(corrected_gravity=True, no_clamps=True)])
def test_without_torque_the_arm_falls_to_hang_down(corrections):
    """Free evolution (the report's Fig. 6): with their 1000-fold gravity and friction the arm falls
    and comes to rest hanging straight down, q = (−π/2, 0), within the 2 s."""
    r = witness.run("free", corrections=corrections)
    assert r.q[5, 0] < 0
    np.testing.assert_allclose(r.q[-1], [-np.pi / 2, 0.0], atol=1e-6)
    np.testing.assert_allclose(r.dq[-1], 0.0, atol=1e-6)


# ---------------------------------------------------------------------------------------------
# MATLAB's place, and the findings about the authors' code
# ---------------------------------------------------------------------------------------------
def _identified_gain(name: str) -> np.ndarray:
    """K from a pp or pp_er log by least squares: u_{k+1}/N = −K x_k (+ d_k), on unclamped rows."""
    t = witness.load_log(name)
    spec = witness.log_spec(name)
    q, dq, qd = t.q[:-1], t.dq[:-1], t.qd[1:]
    x = np.column_stack([(q - qd) / 4, dq / 4])
    um = t.u[1:] / 4
    if spec.controller == "pp_er":
        # with q_d = q and q̇_d = q̇ the state x is 0 and the law's torque is N d
        z = np.zeros(2)
        Nd = [controller_torque("pp_er", q[k], dq[k], t.ddq[k], q[k], dq[k], z, z) for k in range(len(q))]
        um = um - np.array(Nd) / 4
    free = np.all(np.abs(t.u[1:]) < 5, axis=1)
    Kt, *_ = np.linalg.lstsq(-x[free], um[free], rcond=None)
    return Kt.T


@pytest.mark.parametrize("name, poles", [("exp_reg_nom_pp", "poles_pp"), ("exp_reg_nom_pp_er", "poles_pp_er")])
def test_the_port_places_poles_as_matlab_did(name, poles):
    """The gain identified from the log is the port's (decoupled) gain; python-control's place gives
    the same spectrum with a coupled gain that is not MATLAB's."""
    import control

    gains = witness.AuthorsGains()
    a = witness.coefficients(witness.AuthorsArm())
    A, B = witness.state_space(a, np.diag([4.0, 4.0]), np.eye(2))
    requested = np.sort(getattr(gains, poles))
    K = witness.place_authors(A, B, getattr(gains, poles))
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(A - B @ K).real), requested, atol=1e-12)
    np.testing.assert_allclose(_identified_gain(name), K, atol=1e-9)
    K_pc = np.asarray(control.place(A, B, getattr(gains, poles)))
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(A - B @ K_pc).real), requested, atol=1e-9)
    assert np.abs(K_pc - K).max() > 1e-2


def test_pp_feeds_the_wrong_scaling_so_its_poles_are_not_the_placed_ones():
    """pp designs on M_m = N⁻¹M̄N⁻¹ but feeds x = N⁻¹(q − q_d): joint 1 ends at −0.119 ± 0.331j per ms,
    not at the placed −1.1, −1.8; fed x = N (q − q_d) the loop has the placed poles."""
    theirs = loop_poles("pp")
    np.testing.assert_allclose(theirs[0], [-0.119 - 0.331j, -0.119 + 0.331j], atol=1e-3)
    consistent = loop_poles("pp", corrections=witness.Corrections(kr_consistent_pp=True))
    placed = witness.AuthorsGains().poles_pp
    np.testing.assert_allclose(np.sort(consistent.real.ravel()), np.sort(placed), atol=1e-12)
    np.testing.assert_allclose(consistent.imag, 0, atol=1e-12)
    # the factor is N² = 16 on the gain: the real pair's product is the placed product / 16
    assert np.prod(theirs[0]).real == pytest.approx(np.prod(consistent[0]).real / 16, rel=1e-12)


def _semi_implicit_radius(pair) -> float:
    """Spectral radius of q̈ = −b q − a q̇ stepped as the port does (q̇ += q̈ dt, q += q̇ dt, dt = 1 ms),
    for the continuous pair s² + a s + b = (s − p1)(s − p2)."""
    a, b = -(pair[0] + pair[1]).real, (pair[0] * pair[1]).real
    step = np.array([[1 - b, 1 - a], [-b, 1 - a]])  # (q, q̇) → (q + q̇⁺, q̇⁺), q̇⁺ = q̇ − a q̇ − b q
    return float(np.abs(np.linalg.eigvals(step)).max())


def test_their_scaling_is_what_keeps_pp_and_lqr_stable_at_their_step():
    """At dt = 1 ms pp's placed poles (|s| dt up to 1.8) and lqr's (up to 3.2) are beyond what the sampled loop holds: with
    the K_r-consistent scaling the sampled pair's spectral radius is above 1, the port's loop
    without clamps diverges within a few rows, and with the clamps u sits on ±5 for most rows;
    their N⁻¹ scaling divides the gain by N² = 16 and keeps every radius below 1."""
    consistent = witness.Corrections(kr_consistent_pp=True)
    unclamped = witness.Corrections(kr_consistent_pp=True, no_clamps=True)
    for controller in ("pp", "lqr"):
        theirs = witness.run(controller)
        assert theirs.diverged_row is None
        assert max(_semi_implicit_radius(p) for p in loop_poles(controller)) < 1
        assert max(_semi_implicit_radius(p) for p in loop_poles(controller, corrections=consistent)) > 1
        assert witness.run(controller, corrections=unclamped).diverged_row is not None
        clamped = witness.run(controller, corrections=consistent).clamped.any(axis=1).mean()
        assert clamped > 0.5 > theirs.clamped.any(axis=1).mean()


def test_pp_er_compensates_the_coupling_terms_by_one_quarter():
    """pp_er's d uses q̇ and q̈ where eq. 12 has q̇_m = K_r q̇, q̈_m = K_r q̈: its coupling part
    (d minus the gravity term) is exactly 1/K_r = ¼ of eq. 12's."""
    rng = np.random.default_rng(3)
    z = np.zeros(2)
    for _ in range(5):
        q, dq, ddq = rng.uniform(-2, 2, 2), rng.uniform(-0.5, 0.5, 2), rng.uniform(-0.5, 0.5, 2)
        # q_d = q, q̇_d = q̇: x = 0, so the torque is N d; at q̇ = q̈ = 0 it is N d's gravity part
        grav = controller_torque("pp_er", q, z, z, q, z, z, z)
        theirs = controller_torque("pp_er", q, dq, ddq, q, dq, z, z) - grav
        full = controller_torque("pp_er", q, dq, ddq, q, dq, z, z,
                                 corrections=witness.Corrections(full_coupling=True)) - grav
        np.testing.assert_allclose(theirs, full / 4, rtol=1e-12, atol=1e-15)
        assert np.abs(full).max() > 1e-3


def test_the_u_clamp_binds_on_pd_at_row_3():
    r = witness.run("pd")
    assert r.first_clamped_row() == _first_clamped_row(witness.load_log("exp_reg_nom_pd"))
    assert r.first_clamped_row() == 2  # the third row: the second torque the law computes
    assert r.diverged_row is None
    # without the clamps nothing cuts u, and their pd (1, 3) per step is unstable: the run stops
    free = witness.run("pd", corrections=witness.Corrections(no_clamps=True))
    assert not free.clamped.any()
    assert free.diverged_row is not None and free.diverged_row < 50
    assert np.all(np.isnan(free.q[free.diverged_row:]))
    assert np.all(np.isfinite(free.q[: free.diverged_row]))


def test_the_u_clamp_binds_on_pp_sm_under_mismatch_as_often_as_in_the_log():
    r = witness.run("pp_sm", mismatch=True)
    logged = int(np.any(np.abs(witness.load_log("exp_reg_real_pp_sm").u) >= wmodel.U_LIMIT, axis=1).sum())
    ours = int(r.clamped.any(axis=1).sum())
    assert ours == logged
    assert ours > len(r.t) // 3  # it binds for most of the run


def test_exp_main_has_the_pd_and_fbl_gains_the_report_table_swaps():
    """exp_main.m lines 71–75: FBL (0.05, 1), PD (1, 3). The report's Table 2 (and so
    experiments/regulation.toml's header) prints (1, 3) for FBL and (0.05, 1) for PD; their logs
    replay only with exp_main.m's assignment."""
    for name, swapped in (("exp_reg_nom_pd", {"kp_pd": 0.05, "kd_pd": 1.0}),
                          ("exp_reg_nom_fbl", {"kp_fbl": 1.0, "kd_fbl": 3.0})):
        spec = witness.log_spec(name)
        assert witness.replay(name).max_q <= REPLAY_TOL
        other = witness.LogSpec(spec.name, spec.controller, spec.experiment, spec.mismatch,
                                witness.AuthorsGains(**swapped))
        assert witness.replay(name, spec=other).max_q > 0.1


def test_the_tracking_reference_is_the_code_s_not_eq_27():
    """Eq. 27 prints q̇_d2 = −(1/50) sin(i/50); the logs' reference advances by −0.5e-2 sin(i/50)."""
    t = witness.load_log("exp_track_real_fbl")
    i = np.arange(1, len(t))
    step = np.diff(t.qd, axis=0)
    np.testing.assert_allclose(step[:, 0], 1e-2 * np.cos(i / 100), atol=1e-13)
    np.testing.assert_allclose(step[:, 1], -0.5e-2 * np.sin(i / 50), atol=1e-13)
    assert np.abs(step[:, 1] + np.sin(i / 50) / 50).max() > 1e-2


# ---------------------------------------------------------------------------------------------
# The difference ladder
# ---------------------------------------------------------------------------------------------
def test_the_ladder_changes_one_thing_at_a_time():
    rungs = witness.ladder("pp")
    assert [r.name for r in rungs] == [name for name, _, _ in witness.LADDER]
    np.testing.assert_array_equal(rungs[0].run.raw.matrix(), witness.run("pp").raw.matrix())
    for before, after in zip(rungs, rungs[1:]):
        on = [f for f in witness.Corrections.__dataclass_fields__ if getattr(after.corrections, f)]
        was = [f for f in on if getattr(before.corrections, f)]
        assert len(on) == len(was) + 1
    # the last rung (pp_er's coupling) does not touch pp: its run is the previous one
    assert not rungs[-1].applies and rungs[-1].run is rungs[-2].run
    # every rung that applies changes pp's final error, but dropping clamps that never bind
    finals = [np.abs(r.run.qd[-1] - r.run.q[-1]).max() for r in rungs]
    for k in range(1, len(rungs) - 1):
        before = rungs[k - 1].run
        if rungs[k].name == "no clamps":
            binds = (before.clamped.any() or np.abs(before.raw.ddq).max() >= wmodel.DDQ_LIMIT
                     or np.abs(before.raw.dq).max() >= wmodel.DQ_LIMIT or np.abs(before.q).max() >= wmodel.Q_LIMIT)
            assert (finals[k] != finals[k - 1]) == binds
        else:
            assert finals[k] != finals[k - 1], rungs[k].name


def test_the_mismatch_ladder_marks_what_the_logs_cannot_decide():
    rungs = witness.ladder("fbl", mismatch=True, steps=50)
    names = [r.name for r in rungs]
    cut = names.index("corrected gravity coefficient")
    assert all(r.run is not None and r.why == "" for r in rungs[:cut])
    assert all(r.run is None and "rng(42)" in r.why for r in rungs[cut:])
    # pp's design reads a1 and a3 only, which the gravity form leaves alone: its ladder is whole
    assert all(r.run is not None for r in witness.ladder("pp", mismatch=True, steps=50))
    perturbed = witness.AuthorsArm(m=(10.3, 9.6), l=(1.1, 0.9), d=(0.45, 0.55))
    assert all(r.run is not None for r in witness.ladder("fbl", mismatch=True, real_arm=perturbed, steps=50))


# ---------------------------------------------------------------------------------------------
# Bad input: one-line errors from the jointlab hierarchy
# ---------------------------------------------------------------------------------------------
def _write_log(tmp_path, name, text, gz=False):
    path = tmp_path / (name + (".csv.gz" if gz else ".csv"))
    path.write_bytes(gzip.compress(text.encode()) if gz else text.encode())
    return path


def _good_text(name="exp_reg_nom_pd") -> str:
    t = witness.load_log(name)
    rows = [",".join(repr(float(x)) for x in row) for row in t.matrix()]
    return witness_logs.HEADER + "\n" + "\n".join(rows) + "\n"


def test_a_log_rewritten_by_hand_still_replays(tmp_path):
    path = _write_log(tmp_path, "exp_reg_nom_pd", _good_text())
    assert witness.replay(path).max_q <= REPLAY_TOL


def _line(k, text):
    """A mutation replacing line k (1 is the header) of a log's text."""
    def mutate(s):
        lines = s.splitlines()
        lines[k - 1] = text
        return "\n".join(lines) + "\n"
    return mutate


@pytest.mark.parametrize("mutate, match", [
    (_line(1, "q1;q2;dq1"), r"line 1: expected the header"),
    (lambda s: "\n".join(s.splitlines()[:500]), r"expected 2000 data rows, got 499"),
    (_line(2, "1.0,2.0"), r"line 2: expected 12 comma-separated numbers, got 2"),
    (_line(3, "abc" + ",0" * 11), r"line 3: expected a number, got 'abc'"),
    (_line(4, "nan" + ",0" * 11), r"line 4, column q1: expected a finite number"),
    (lambda s: "", r"expected the header"),
])
def test_a_damaged_log_is_a_one_line_config_error(tmp_path, mutate, match):
    path = _write_log(tmp_path, "exp_reg_nom_pd", mutate(_good_text()))
    with pytest.raises(ConfigError, match=match) as info:
        witness.replay(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_a_damaged_gzip_log_is_a_config_error(tmp_path):
    good = _write_log(tmp_path, "exp_reg_nom_pd", _good_text(), gz=True)
    bad = tmp_path / "broken" / good.name
    bad.parent.mkdir()
    bad.write_bytes(good.read_bytes()[: len(good.read_bytes()) // 2])
    with pytest.raises(ConfigError, match="damaged gzip data"):
        witness.load_log(bad)


def test_a_missing_log_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match=r"exp_reg_nom_nothing: no such shipped log; shipped: exp_free"):
        witness.load_log("exp_reg_nom_nothing")
    with pytest.raises(ConfigError, match=r"no such log file"):
        witness.replay(tmp_path / "exp_reg_nom_pd.csv")
    with pytest.raises(ConfigError, match=r"not one of the authors' log names"):
        witness.log_spec("my_run.csv")


def test_a_damaged_identification_log_is_a_config_error_for_mismatch_runs(tmp_path, monkeypatch):
    data = tmp_path / "data"
    shutil.copytree(witness.logs_folder(), data)
    (data / "exp_track_real_fbl.csv.gz").write_bytes(b"\x1f\x8bnot gzip")
    monkeypatch.setattr(witness_logs, "logs_folder", lambda: data)
    with pytest.raises(ConfigError, match="exp_track_real_fbl: damaged gzip data"):
        witness.run("fbl", mismatch=True, steps=10)
    assert witness.run("pd", mismatch=True, steps=10).q.shape == (10, 2)  # pd needs no a_r


@pytest.mark.parametrize("call, match", [
    (lambda: witness.run("pid"), r"controller: expected one of free, pd, fbl, pp, pp_er, pp_sm, lqr, gravity, got 'pid'"),
    (lambda: witness.run("pd", experiment="circle"), r"experiment: expected one of regulation, tracking, hold"),
    (lambda: witness.run("pd", steps=1), r"steps: expected an integer ≥ 2, got 1"),
    (lambda: witness.run("pd", mismatch="yes"), r"mismatch: expected true or false"),
    (lambda: witness.run("pd", gains={"kp_pd": 1.0}), r"gains: expected an AuthorsGains, got dict"),
    (lambda: witness.run("pd", real_arm=(10, 10)), r"real_arm: expected an AuthorsArm or None, got tuple"),
    (lambda: witness.Corrections(si_gravity="yes"), r"Corrections.si_gravity: expected true or false"),
    (lambda: witness.AuthorsArm(m=(10.0, -1.0)), r"AuthorsArm.m: expected two positive finite numbers"),
    (lambda: witness.AuthorsGains(poles_pp=(-1.0, -2.0)), r"AuthorsGains.poles_pp: expected 4 finite numbers"),
    (lambda: witness.AuthorsGains(phi_sm=(0.0, 1.0)), r"AuthorsGains.phi_sm: expected positive"),
    (lambda: witness.replay("exp_reg_nom_pd", mode="fast"), r"mode: expected 'free' or 'row'"),
])
def test_bad_arguments_are_config_errors(call, match):
    with pytest.raises(ConfigError, match=match) as info:
        call()
    assert isinstance(info.value, JointlabError)
    assert "\n" not in str(info.value)


def test_a_run_the_logs_cannot_determine_is_a_config_error():
    with pytest.raises(witness.UndeterminedByLogs, match=r"mismatch with corrected_gravity: .* pass real_arm") as info:
        witness.run("fbl", mismatch=True, corrections=witness.Corrections(corrected_gravity=True))
    assert isinstance(info.value, ConfigError)
