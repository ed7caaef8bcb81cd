"""realism.md's verdicts, computed from a results table (jointlab.studies.realism_report)."""

from __future__ import annotations

import math

import pytest

from jointlab.studies.realism_report import realism_markdown, verdicts

from conftest import REPO

NAN = math.nan


def _table(rows):
    keys = ["experiment", "plant", "controller", "rms_e1", "rms_e2", "rms_e3", "rms_e", "final_error",
            "saturated", "complete", "fail_time", "failure"]
    return {k: [r[k] for r in rows] for k in keys}


def _row(exp, plant, ctrl, final, *, complete=True, rms=0.1, joints=2, sat=0.0, fail_time=NAN, failure=""):
    per = [rms] * joints + [NAN] * (3 - joints)
    return {"experiment": exp, "plant": plant, "controller": ctrl, "rms_e1": per[0], "rms_e2": per[1],
            "rms_e3": per[2], "rms_e": rms, "final_error": final, "saturated": sat, "complete": complete,
            "fail_time": fail_time, "failure": failure}


ROWS = [
    # a: met on ideal in both tasks, loses one on "rough", diverges on "spring"
    _row("reg", "ideal", "a", 1e-3), _row("trk", "ideal", "a", 2e-3),
    _row("reg", "rough", "a", 1e-3, rms=0.3), _row("trk", "rough", "a", 0.5, rms=0.5),
    _row("reg", "spring", "a", NAN, complete=False, fail_time=0.004, failure="diverged"), _row("trk", "spring", "a", 1e-3),
    # b: never met, always completes: it has nothing to lose
    _row("reg", "ideal", "b", 0.2), _row("trk", "ideal", "b", 0.3),
    _row("reg", "rough", "b", 0.2), _row("trk", "rough", "b", 0.3),
    _row("reg", "spring", "b", 0.2), _row("trk", "spring", "b", 0.3),
    # a 3-joint arm: its own verdicts
    _row("big", "ideal", "a", 1e-3, joints=3), _row("big", "rough", "a", 1e-3, joints=3, sat=0.25),
    _row("big", "spring", "a", 1e-3, joints=3),
]


def test_verdicts_per_arm_plant_and_controller():
    vs = {(v.arm, v.plant, v.controller): v for v in verdicts(_table(ROWS), tolerance=0.01,
                                                                 plants=["ideal", "rough", "spring"])}
    assert vs[("2R", "ideal", "a")].verdict == "survives"
    rough = vs[("2R", "rough", "a")]
    assert rough.verdict == "misses" and rough.lost == ("trk",) and rough.met == 1 and rough.met_ideal == 2
    assert rough.rms_ratio == (0.3 / 0.1 + 0.5 / 0.1) / 2  # the median of two ratios
    spring = vs[("2R", "spring", "a")]
    assert spring.verdict == "diverges" and spring.diverged == (("reg", 0.004, "diverged"),)
    assert vs[("2R", "spring", "b")].verdict == "survives" and vs[("2R", "spring", "b")].met_ideal == 0
    assert vs[("3R", "rough", "a")].verdict == "survives" and vs[("3R", "rough", "a")].saturated == 0.25
    assert ("3R", "rough", "b") not in vs


def test_page_names_command_and_commit_first_and_counts_every_verdict():
    text = realism_markdown(_table(ROWS), tolerance=0.01, plants=["ideal", "rough", "spring"],
                            command="jointlab sweep x.toml --out d", commit="abc123")
    first = text.splitlines()[0]
    assert "jointlab sweep x.toml --out d" in first and "abc123" in first
    assert "| `rough` | 1 of 2 | 1 | 0 | 1 of 1 | 0 | 0 |" in text
    assert "| `spring` | 1 of 2 | 0 | 1 | 1 of 1 | 0 | 0 |" in text
    assert "reg: stopped at t = 0.004 s (diverged)" in text


def test_empty_table():
    assert verdicts({"controller": []}, tolerance=0.01, plants=["ideal"]) == []


# --- the shipped ladder, fresh -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ladder(tmp_path_factory):
    """`jointlab sweep experiments/realism_ladder.toml --out DIR`, run now."""
    from jointlab.cli.main import main

    out = tmp_path_factory.mktemp("ladder") / "realism_ladder"
    code = main(["sweep", str(REPO / "experiments" / "realism_ladder.toml"), "--out", str(out)])
    assert code == 0
    return out


@pytest.mark.slow
def test_docs_realism_is_the_ladders_own_page(ladder):
    fresh = (ladder / "realism.md").read_text().splitlines()[1:]
    shipped = (REPO / "docs" / "realism.md").read_text().splitlines()[1:]
    assert shipped == fresh


@pytest.mark.slow
def test_the_ladders_verdicts_from_a_fresh_sweep(ladder):
    from jointlab.studies.realism_report import elastic_predictions
    from jointlab.studies.sweep import load_sweep, read_results

    sweep = load_sweep(REPO / "experiments" / "realism_ladder.toml")
    cols = read_results(ladder / "results.csv")
    vs = verdicts(cols, tolerance=sweep.tolerance, plants=list(sweep.plants))
    # the gains were tuned on the ideal twin: nothing diverges there
    assert all(v.verdict != "diverges" for v in vs if v.plant == "ideal")
    # the elastic 2R's divergences are a sampled-data bound: halving the control period removes some
    slow = {v.controller for v in vs if v.arm == "2R" and v.plant == "elastic_joints" and v.verdict == "diverges"}
    fast = {v.controller for v in vs if v.arm == "2R" and v.plant == "elastic_joints_0.5ms" and v.verdict == "diverges"}
    assert slow and fast < slow
    # and theory predicts them: the linear sampled-data loop agrees with MuJoCo in >= 90 % of cases
    preds = elastic_predictions(sweep)
    agree = sum((p.spectral_radius < 1.0) == p.measured_stable for p in preds)
    assert {p.plant for p in preds} == {"elastic_joints", "elastic_joints_0.5ms"}  # the linear model's plants
    assert len(preds) == 80 and agree >= 0.9 * len(preds)


@pytest.mark.slow
def test_the_k_r_100_drive_loosens_the_elastic_rung_s_sampled_data_bound(ladder):
    """On an elastic plant the controller reads the rotor, and a sampled velocity loop on the rotor's
    inertia J = K_r²J_m is stable only while k_d·dt/J < 2 (k_d joint side). The report's drive (K_r = 4,
    J_m = 1e-2 kg m²) has J = 0.16 kg m², 320 N m s/rad at 1 ms; the K_r = 100 drive (J_m = 6e-5 kg m²)
    0.6 kg m², 1200 N m s/rad. pp's velocity gain on joint 1, designed on each drive with the same poles,
    is ≈ (M̄_11 + J)·24 1/s ≈ 400 N m s/rad: above the first bound, below the second. So pp (and pp_dr,
    the same gains) must diverge on the K_r = 4 drive's elastic regulation and not on the K_r = 100
    drive's, and no controller may diverge on the heavier rotor that does not on the lighter one."""
    from jointlab.control import make_controller
    from jointlab.model.pinocchio_model import ControllerModel
    from jointlab.studies.sweep import load_sweep, read_results

    sweep = load_sweep(REPO / "experiments" / "realism_ladder.toml")
    exps = {e.name: e for e in sweep.experiments}
    dt = 1e-3
    bound, kd = {}, {}
    for name in ("regulation", "regulation_kr100"):
        arm = exps[name].arm
        gear = arm.gear_ratios[0]
        bound[name] = 2 * gear**2 * arm.rotor_inertias[0] / dt
        pp = next(c for c in exps[name].controllers if c.label == "pp")
        ctrl = make_controller(pp.type, pp.gains, ControllerModel.from_params(arm), dt=dt)
        kd[name] = float(ctrl.K[0, arm.n]) * gear**2  # motor-side gain on q̇_m, seen at the joint
    assert bound["regulation"] == pytest.approx(320.0) and bound["regulation_kr100"] == pytest.approx(1200.0)
    assert bound["regulation"] < kd["regulation"] and kd["regulation_kr100"] < bound["regulation_kr100"]
    cols = read_results(ladder / "results.csv")
    rows = [dict(zip(cols, values)) for values in zip(*cols.values())]

    def stopped(exp, plant):
        return {r["controller"] for r in rows if r["experiment"] == exp and r["plant"] == plant and not r["complete"]}

    assert not stopped("regulation_kr100", "ideal")
    light, heavy = stopped("regulation", "elastic_joints"), stopped("regulation_kr100", "elastic_joints")
    assert {"pp", "pp_dr"} <= light and not {"pp", "pp_dr"} & heavy
    assert heavy < light


def test_a_second_drive_on_the_same_arm_is_its_own_arm_with_its_own_reference():
    rows = [dict(r, gear=4.0) for r in ROWS[:12]] + [dict(r, gear=160.0) for r in ROWS[12:]]
    rows += [dict(_row("reg100", "ideal", "a", 0.2), gear=100.0),  # misses on its own reference already
             dict(_row("reg100", "spring", "a", 0.2), gear=100.0)]
    from jointlab.studies.realism_report import arm_labels

    table = {k: [r[k] for r in rows] for k in [*rows[0]]}
    assert arm_labels(rows) == ["2R"] * 12 + ["3R"] * 3 + ["2R, K_r = 100"] * 2
    vs = {(v.arm, v.plant, v.controller): v for v in verdicts(table, tolerance=0.01, plants=["ideal", "rough", "spring"])}
    # the K_r = 100 drive is judged against its own ideal run (missed there too: nothing lost), not the K_r = 4 one
    assert vs[("2R, K_r = 100", "spring", "a")].verdict == "survives" and vs[("2R, K_r = 100", "spring", "a")].tasks == 1
    assert vs[("2R", "spring", "a")].verdict == "diverges" and vs[("2R", "spring", "a")].tasks == 2
    text = realism_markdown(table, tolerance=0.01, plants=["ideal", "rough", "spring"], command="c", commit="x")
    assert "2R, K_r = 100: survives" in text


def test_the_drives_section_sets_each_drive_s_bound_beside_its_runs():
    from jointlab.studies.realism_report import Drive, Prediction, drives_markdown

    rows = [dict(_row("reg", "spring", "a", NAN, complete=False, fail_time=0.01, failure="diverged"), gear=4.0),
            dict(_row("reg", "spring", "b", 1e-3), gear=4.0),
            dict(_row("reg100", "spring", "a", 1e-3), gear=100.0), dict(_row("reg100", "spring", "b", 1e-3), gear=100.0)]
    table = {k: [r[k] for r in rows] for k in [*rows[0]]}
    light = Drive("2R", 2, 4.0, 1e-2, ("reg",), (("spring", 1e-3),), ())
    heavy = Drive("2R, K_r = 100", 2, 100.0, 6e-5, ("reg100",), (("spring", 1e-3),), ("rough",))
    preds = [Prediction("spring", "reg", "a", 1e-3, 1.3, False), Prediction("spring", "reg", "b", 1e-3, 0.99, True),
             Prediction("spring", "reg100", "a", 1e-3, 0.98, True), Prediction("spring", "reg100", "b", 1e-3, 0.99, True)]
    text = "\n".join(drives_markdown([light, heavy], table, preds, tolerance=0.01))
    # K_r^2 J_m: 0.16 and 0.6 kg m^2; the bound 2 K_r^2 J_m / dt: 320 and 1200 N m s/rad at 1 ms
    assert "| `spring` | 1 | 2R | 0.16 | 320 | a | a | b |" in text
    assert "| `spring` | 1 | 2R, K_r = 100 | 0.6 | 1.2e+03 | none | none | a, b |" in text
    assert "K_r = 4 is the report's drive, unlike real arms of this size" in text
    assert "`rough`" in text  # the rungs whose motor keys are the report's motor's are named
    assert drives_markdown([], table, preds, tolerance=0.01) == []


def test_a_run_stopped_at_its_first_step_stays_with_its_arm():
    """A run MuJoCo stops at t = 0 has no finite per-joint figure: its arm is its experiment's."""
    rows = ROWS[:12] + [_row("reg", "spring", "c", NAN, complete=False, rms=NAN, fail_time=0.0, failure="mujoco_badqacc"),
                        _row("reg", "ideal", "c", 1e-3)]
    vs = {(v.arm, v.plant, v.controller): v for v in verdicts(_table(rows), tolerance=0.01, plants=["ideal", "rough", "spring"])}
    assert {v[0] for v in vs} == {"2R"}
    assert vs[("2R", "spring", "c")].verdict == "diverges"
