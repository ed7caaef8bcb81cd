"""Many runs of the authors' loop at once (jointlab.witness.batch): the same bits as run by run.

The difference ladders' verdicts rest on runs so sensitive that one ulp of a friction coefficient
moves a mismatched pp_sm run by tenths of a radian (test_witness.py), so the batch is held to the
single run exactly (``assert_array_equal``), not to a tolerance."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from jointlab import witness
from jointlab.errors import ConfigError
from jointlab.experiments.claims import authors
from jointlab.witness import batch
from jointlab.witness import model as wmodel
from jointlab.witness.loop import _lqr

ALL_ON = witness.Corrections(si_gravity=True, si_friction=True, corrected_gravity=True, no_clamps=True,
                             kr_consistent_pp=True, full_coupling=True)


def _same(a: witness.WitnessRun, b: witness.WitnessRun) -> None:
    np.testing.assert_array_equal(a.raw.matrix(), b.raw.matrix())  # NaN rows compare equal
    np.testing.assert_array_equal(a.clamped, b.clamped)
    assert a.diverged_row == b.diverged_row
    assert (a.controller, a.experiment, a.mismatch, a.corrections, a.gains) == \
        (b.controller, b.experiment, b.mismatch, b.corrections, b.gains)


def test_the_2x2_solve_is_lapack_s_bit_for_bit_and_fails_where_it_raises():
    rng = np.random.default_rng(7)
    A = rng.standard_normal((4000, 2, 2)) * 10.0 ** rng.uniform(-4, 4, (4000, 1, 1))
    M = A @ np.swapaxes(A, 1, 2) + 1e-3 * np.eye(2)
    b = rng.standard_normal((4000, 2)) * 10.0 ** rng.uniform(-6, 6, (4000, 1))
    M[0, 0, 0] = -1.0               # not positive definite at the first minor
    M[1] = [[1.0, 2.0], [2.0, 1.0]]  # ... at the second
    M[2, 1, 0] = np.nan              # not finite
    b[3, 1] = np.inf
    x, ok = batch.solve_spd_many(M, b)
    for k in range(len(M)):
        try:
            ref = wmodel.solve_spd(M[k], b[k])
        except (ValueError, np.linalg.LinAlgError):
            assert not ok[k], k
            continue
        assert ok[k], k
        np.testing.assert_array_equal(x[k], ref)
    assert not ok[:4].any()


def test_the_lqr_gain_is_python_control_s():
    control = pytest.importorskip("control")
    a = witness.coefficients(witness.AuthorsArm())
    A, B = witness.state_space(a, np.diag([4.0, 4.0]), np.eye(2))
    for q, r in (((1.0, 1.0, 1.0, 1.0), (2.0, 2.0)), ((1.2, 1.2, 1.5, 1.5), (1.0, 1.0))):
        theirs, _, _ = control.lqr(A, B, np.diag(q), np.diag(r))
        np.testing.assert_allclose(_lqr(A, B, q, r), theirs, rtol=1e-12, atol=0)


#: One request per law and experiment, each correction alone and all of them, mismatch on and off, a
#: shipped log's gains, runs that diverge beside runs that do not, and runs that cannot be set up.
REQUESTS = (
    [dict(controller=c, experiment=e, mismatch=m)
     for c in ("pd", "fbl", "pp", "pp_er", "pp_sm", "lqr") for e in ("regulation", "tracking") for m in (False, True)]
    + [dict(controller=c, experiment="regulation", corrections=replace(witness.Corrections(), **{flag: True}))
       for c in ("fbl", "pp", "pp_er", "pp_sm") for _, flag, _ in witness.LADDER[1:]]
    + [dict(controller=c, experiment="tracking", corrections=ALL_ON) for c in ("pd", "pp", "pp_er", "lqr")]
    + [dict(controller=c, corrections=witness.Corrections(kr_consistent_pp=True, no_clamps=True))  # these diverge
       for c in ("pp", "pp_er", "lqr")]
    + [dict(controller="free", steps=3000), dict(controller="free", steps=3000, corrections=ALL_ON),
       dict(controller="gravity", experiment="hold", mismatch=True),
       dict(controller="pp_sm", experiment="tracking", mismatch=True, gains=witness.log_spec(authors.FIG15_LOG).gains),
       dict(controller="fbl", mismatch=True, corrections=witness.Corrections(corrected_gravity=True)),  # undetermined
       dict(controller="nope")]
)


def test_many_runs_at_once_are_the_runs_one_by_one():
    out = batch.run_many(REQUESTS)
    assert len(out) == len(REQUESTS)
    diverged = 0
    for req, got in zip(REQUESTS, out):
        try:
            ref = witness.run(**req)
        except ConfigError as exc:
            assert type(got) is type(exc) and str(got) == str(exc)
            continue
        assert isinstance(got, witness.WitnessRun), req
        _same(got, ref)
        diverged += ref.diverged_row is not None
    assert diverged >= 3  # the unclamped K_r-consistent runs stop early; their batch-mates go on
    assert any(isinstance(x, witness.UndeterminedByLogs) for x in out)


def test_a_batch_refuses_mixed_references():
    s1, _ = witness.loop._prepare("pd")
    s2, _ = witness.loop._prepare("fbl", experiment="tracking")
    with pytest.raises(ConfigError, match="one experiment kind"):
        batch.simulate_many([s1, s2], 10)


def test_the_plan_finds_every_run_the_ladders_ask_for():
    """After the prefetch every figure on every rung reads the cache only, and the cached runs are
    the runs one by one (a sample of them here; tests/test_claims.py's reproduction checks them all
    through the verdicts)."""
    loop = authors.Loop()
    ids = list(authors.FIGURES)
    done = loop.prefetch(ids)
    keys = set(loop.runs)
    assert done == len(keys) > 50
    for corrections in authors.rung_corrections():
        for claim_id in ids:
            try:
                authors.FIGURES[claim_id](loop.at(corrections))
            except witness.UndeterminedByLogs:
                pass
    assert set(loop.runs) == keys  # nothing was left to compute
    left = loop.plan(ids)  # only the runs that cannot be set up (the mismatch rungs the logs do not determine)
    assert left and all(isinstance(x, witness.UndeterminedByLogs) for x in batch.run_many(list(left.values())))
    rng = np.random.default_rng(0)
    sample = [sorted(keys, key=repr)[k] for k in rng.choice(len(keys), 8, replace=False)]
    for _, controller, experiment, mismatch, steps, log, corrections in sample:
        gains = {"gains": witness.log_spec(log).gains} if log else {}
        ref = witness.run(controller, experiment=experiment, mismatch=mismatch, steps=steps, corrections=corrections,
                          **gains)
        _same(loop.runs[("witness", controller, experiment, mismatch, steps, log, corrections)], ref)
