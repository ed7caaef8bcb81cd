"""Many runs of the authors' loop at once: :func:`run_many`, the arrays-over-runs twin of :func:`~jointlab.witness.run`.

The difference ladders need about a hundred runs of the port (each law on each experiment at each
rung of corrections); one run is a Python loop of 2000 iterations over 2-vectors, about 0.1–0.2 s.
Here the runs that share a kind of reference (tracking or a fixed goal) and a length step together,
whatever their laws: every quantity of
:mod:`jointlab.witness.loop` gets a leading run axis (q (R, 2), M (R, 2, 2), K (R, 2, 4) ...), so a
Python iteration advances every run of the group.

The results are the same bits as :func:`~jointlab.witness.run` gives run by run
(tests/test_witness_batch.py holds runs of every law, experiment, mismatch and ladder rung to
it), because every operation is the
one the single run performs, in the same order, on the same operands:

- the products with a matrix (``M @ y``, ``C @ q̇``, ``K @ x``) are NumPy's ``matmul`` over the stack,
  which calls the same BLAS kernel for each run as the single run's ``@``;
- the 2×2 solve ``M \\ b`` is written out as LAPACK's potrf/potrs compute it for a 2×2 (u12 = m12 ·
  (1/u11), the triangular solves multiplying by the reciprocal diagonal), checked bit for bit
  against them by the tests; a run whose M or b is not finite or whose M is not positive definite
  stops at that row, as the single run's ``ValueError``/``LinAlgError`` stops it;
- everything else is elementwise IEEE arithmetic (``cos``, ``sin``, ``+``, ``*``, min/max clamps),
  which NumPy computes the same on a stack as on one run.

A run that leaves the finite numbers or exceeds :data:`~jointlab.witness.loop.DIVERGED` stops at that
row while the others go on (its rows from there on are NaN, as the single run's).
"""

from __future__ import annotations

import itertools
from collections import defaultdict
from typing import Any, Mapping, Sequence

import numpy as np

from jointlab.errors import ConfigError
from jointlab.witness import loop as _loop
from jointlab.witness import model
from jointlab.witness.loop import AuthorsTable, WitnessRun, _reference_rate, _Setup

__all__ = ["run_many", "simulate_many"]


def _flag(values: list[bool]):
    """A per-run switch: True or False when every run agrees, else an (R, 1) bool array."""
    return bool(values[0]) if len(set(values)) == 1 else np.array(values, dtype=bool)[:, None]


def _stack(setups: Sequence[_Setup]) -> dict[str, np.ndarray]:
    """The per-run parameters of ``setups`` as arrays with a leading run axis (the gain K when every
    setup has one: the pole-placement family)."""
    g = [s.gains for s in setups]
    c = [s.corrections for s in setups]
    col = lambda values: np.array(values, dtype=float)[:, None]  # noqa: E731  - (R, 1), broadcast over joints
    p = {
        "a": np.array([s.a for s in setups], dtype=float),
        "a_ctrl": np.array([s.a_ctrl for s in setups], dtype=float),
        "n": np.array([np.diag(s.N) for s in setups], dtype=float),
        "D": np.array([s.D for s in setups], dtype=float),
        "Dr": np.array([s.Dr for s in setups], dtype=float),
        "clamps": _flag([not k.no_clamps for k in c]),
        "kr": _flag([k.kr_consistent_pp for k in c]),
        "full": _flag([k.full_coupling for k in c]),
        "kp_pd": col([x.kp_pd for x in g]), "kd_pd": col([x.kd_pd for x in g]),
        "kp_fbl": col([x.kp_fbl for x in g]), "kd_fbl": col([x.kd_fbl for x in g]),
        "gamma_sm": np.array([x.gamma_sm for x in g], dtype=float),
        "phi_sm": np.array([x.phi_sm for x in g], dtype=float),
        "ks_sm": np.array([x.ks_sm for x in g], dtype=float),
        "goal": np.array([s.goal for s in setups], dtype=float),
    }
    if all(s.K is not None for s in setups):
        p["minus_K"] = -np.array([s.K for s in setups], dtype=float)  # the law's (−K) @ x
    return p


def _mv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A @ x for each run: (R, i, j) with (R, j) -> (R, i), the same BLAS call per run as ``A[r] @ x[r]``."""
    return np.matmul(A, x[:, :, None])[:, :, 0]


def _trig(q: np.ndarray) -> tuple[np.ndarray, ...]:
    """(cos q2, sin q2, cos q1, cos(q1 + q2)) of each run: what the model's matrices read of q, computed
    once per state for the law and the step (the same function of the same number, the same bits)."""
    return np.cos(q[:, 1]), np.sin(q[:, 1]), np.cos(q[:, 0]), np.cos(q[:, 0] + q[:, 1])


def _mass(a: np.ndarray, t) -> np.ndarray:
    """:func:`jointlab.witness.model.mass_matrix` over runs: (R, 5) coefficients, :func:`_trig` -> (R, 2, 2)."""
    c2 = t[0]
    off = a[:, 2] + a[:, 1] * c2
    M = np.empty((len(c2), 2, 2))
    M[:, 0, 0] = a[:, 0] + 2 * a[:, 1] * c2
    M[:, 0, 1] = off
    M[:, 1, 0] = off
    M[:, 1, 1] = a[:, 2]
    return M


def _delta_mass(a: np.ndarray, t) -> np.ndarray:
    """:func:`jointlab.witness.model.delta_mass_matrix` over runs."""
    c2 = t[0]
    off = a[:, 2] + a[:, 1] * c2
    M = np.zeros((len(c2), 2, 2))
    M[:, 0, 0] = 2 * a[:, 1] * c2
    M[:, 0, 1] = off
    M[:, 1, 0] = off
    return M


def _coriolis(a: np.ndarray, t, dq: np.ndarray) -> np.ndarray:
    """:func:`jointlab.witness.model.coriolis_matrix` over runs."""
    s2 = t[1]
    C = np.zeros((len(s2), 2, 2))
    C[:, 0, 0] = -a[:, 1] * s2 * dq[:, 1]
    C[:, 0, 1] = -a[:, 1] * s2 * (dq[:, 0] + dq[:, 1])
    C[:, 1, 0] = a[:, 1] * s2 * dq[:, 0]
    return C


def _gravity(a: np.ndarray, t) -> np.ndarray:
    """:func:`jointlab.witness.model.gravity` over runs."""
    g = np.empty((len(t[2]), 2))
    g2 = a[:, 4] * t[3]
    g[:, 0] = a[:, 3] * t[2] + g2
    g[:, 1] = g2
    return g


def solve_spd_many(M: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``M[r] \\ b[r]`` for each run as :func:`jointlab.witness.model.solve_spd` computes it (LAPACK's
    2×2 potrf and potrs, written out), and a (R,) bool: False where that call raises (M or b not
    finite, M not positive definite); the solution there is meaningless."""
    ok = np.isfinite(M).all(axis=(1, 2)) & np.isfinite(b).all(axis=1)
    m11, m12, m22 = M[:, 0, 0], M[:, 0, 1], M[:, 1, 1]
    ok &= m11 > 0
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # where ok is False
        u11 = np.sqrt(m11)
        r11 = 1.0 / u11
        u12 = m12 * r11
        s22 = m22 - u12 * u12
        ok &= s22 > 0
        u22 = np.sqrt(s22)
        r22 = 1.0 / u22
        y0 = b[:, 0] * r11  # U^T y = b
        y1 = (b[:, 1] - u12 * y0) * r22
        x1 = y1 * r22  # U x = y
        x0 = (y0 - u12 * x1) * r11
    x = np.empty((len(b), 2))
    x[:, 0], x[:, 1] = x0, x1
    return x, ok


def _sat(S: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """eval_2r_sat.m over runs and joints: S/φ inside the layer |S| ≤ φ, sign(S) outside."""
    return np.where(np.abs(S) <= phi, S / phi, np.sign(S))


def _pick(on, when_on, when_off) -> np.ndarray:
    """``when_on()`` in the runs where ``on`` (a :func:`_flag`), ``when_off()`` in the others."""
    if on is True:
        return when_on()
    if on is False:
        return when_off()
    return np.where(on, when_on(), when_off())


def _law(controller: str, p: Mapping[str, np.ndarray], t, q, dq, ddq, qd, dqd, err, err_prec) -> np.ndarray:
    """:func:`jointlab.witness.loop._law` over runs (``t``: :func:`_trig` of q): the torque u (R, 2) before the clamp."""
    if controller == "free":
        return np.zeros_like(q)
    if controller == "pd":
        return p["kp_pd"] * err + p["kd_pd"] * (err - err_prec)
    a, D = p["a_ctrl"], p["D"]
    if controller == "gravity":
        return _mv(_coriolis(a, t, dq), dq) + _mv(D, dq) + _gravity(a, t)
    if controller == "fbl":
        y = p["kp_fbl"] * err + p["kd_fbl"] * (err - err_prec)
        return _mv(_mass(a, t), y) + _mv(_coriolis(a, t, dq), dq) + _mv(D, dq) + _gravity(a, t)
    um = _feedback(p, q, dq, qd, dqd)
    if controller in ("pp_er", "pp_sm"):
        um = um + _extra(controller, p, t, q, dq, ddq, err, err_prec)
    return p["n"] * um


def _feedback(p: Mapping[str, np.ndarray], q, dq, qd, dqd) -> np.ndarray:
    """The pole-placement family's −K x [motor side, before × N], x = N^{±1}(q − q_d, q̇ − q̇_d)."""
    n = p["n"]
    x = _pick(p["kr"], lambda: np.concatenate([n * (q - qd), n * (dq - dqd)], axis=1),
              lambda: np.concatenate([(q - qd) / n, (dq - dqd) / n], axis=1))
    return _mv(p["minus_K"], x)


def _extra(controller: str, p: Mapping[str, np.ndarray], t, q, dq, ddq, err, err_prec) -> np.ndarray:
    """What pp_er (the disturbance d) and pp_sm (K_s sat(S, φ)) add to −K x."""
    if controller == "pp_er":
        n, a = p["n"], p["a_ctrl"]
        ni = 1.0 / n
        dqm = _pick(p["full"], lambda: n * dq, lambda: dq)
        ddqm = _pick(p["full"], lambda: n * ddq, lambda: ddq)
        return (_mv((ni[:, :, None] * _delta_mass(a, t)) * ni[:, None, :], ddqm)
                + _mv((ni[:, :, None] * _coriolis(a, t, dq)) * ni[:, None, :], dqm) + ni * _gravity(a, t))
    S = p["gamma_sm"] * err + (err - err_prec)
    return p["ks_sm"] * _sat(S, p["phi_sm"])


def _segments(setups: Sequence[_Setup]) -> list[tuple]:
    """The laws of ``setups`` (sorted by law, the pole-placement family last) as slices of the runs: ("law", law, lo, hi, parameters) for
    each law outside the pole-placement family, and one ("family", lo, hi, parameters, extras) for the
    family's runs (lqr, pp, pp_er, pp_sm sort side by side), whose −K x is one product over all of
    them; ``extras``: (law, lo, hi, parameters) of pp_er and pp_sm, relative to the family's first run."""
    out, family, lo = [], [], 0
    for controller, members in itertools.groupby(setups, key=lambda s: s.controller):
        members = list(members)
        hi = lo + len(members)
        if controller in _loop.PP_FAMILY:
            family.append((controller, lo, hi, members))
        else:
            out.append(("law", controller, lo, hi, _stack(members)))
        lo = hi
    if family:
        start, end = family[0][1], family[-1][2]  # side by side: simulate_many sorts the family last
        extras = [(c, a - start, b - start, _stack(members)) for c, a, b, members in family if c in ("pp_er", "pp_sm")]
        out.append(("family", start, end, _stack(setups[start:end]), extras))
    return out


def _clamp(on, x: np.ndarray, limit: float) -> np.ndarray:
    """x clamped to ±limit in the runs where ``on`` ((R, 1) bool, or one bool for every run)."""
    if on is False:
        return x
    clamped = np.minimum(np.maximum(x, -limit), limit)
    return clamped if on is True else np.where(on, clamped, x)


def _step(p: Mapping[str, np.ndarray], t, q, dq, u):
    """:func:`jointlab.witness.model.step` over runs (dt = 1 ms, each run's clamps on or off; ``t``:
    :func:`_trig` of q): the new (q, q̇, q̈) and a (R,) bool, False where the solve fails."""
    a, clamps = p["a"], p["clamps"]
    ddq, ok = solve_spd_many(_mass(a, t), u - _mv(_coriolis(a, t, dq) + p["Dr"], dq) - _gravity(a, t))
    ddq = _clamp(clamps, ddq, model.DDQ_LIMIT)
    dq = _clamp(clamps, dq + ddq * model.DT_MS, model.DQ_LIMIT)
    q = _clamp(clamps, q + dq * model.DT_MS, model.Q_LIMIT)
    return q, dq, ddq, ok


def simulate_many(setups: Sequence[_Setup], steps: int) -> list[tuple[AuthorsTable, np.ndarray, int | None]]:
    """:func:`jointlab.witness.loop.simulate` for every setup, stepped together: one (table, clamp
    flags, diverged row) per setup, in order, the same bits as one by one. The setups may mix laws;
    they share the reference's kind (tracking or a fixed goal) and ``steps``."""
    if not setups:
        return []
    tracking = setups[0].tracking
    if any(s.tracking != tracking for s in setups):
        raise ConfigError("simulate_many: expected setups of one experiment kind (tracking, or a fixed goal)")
    # each law's runs side by side, the pole-placement family's last (one slice)
    order = sorted(range(len(setups)), key=lambda r: (setups[r].controller in _loop.PP_FAMILY, setups[r].controller))
    setups = [setups[r] for r in order]
    segments = _segments(setups)
    p = _stack(setups)
    R = len(setups)
    q = np.tile(np.array(_loop.Q_START, dtype=float), (R, 1))
    dq = np.zeros((R, 2))
    ddq = np.zeros((R, 2))
    u = np.zeros((R, 2))
    qd = p["goal"].copy()
    err = qd - q
    err_prec = err
    X = np.empty((steps, R, 12))
    clamped = np.zeros((steps, R, 2), dtype=bool)
    flags = np.zeros((R, 2), dtype=bool)
    alive = np.ones(R, dtype=bool)
    diverged: list[int | None] = [None] * R
    zero = np.zeros((R, 2))
    with np.errstate(all="ignore"):
        for i in range(1, steps + 1):
            row = X[i - 1]  # a stopped run's entries are garbage here, NaN-filled below
            row[:, 0:2], row[:, 2:4], row[:, 4:6] = q, dq, ddq
            row[:, 6:8], row[:, 8:10], row[:, 10:12] = qd, err, u
            clamped[i - 1] = flags
            # not finite or above DIVERGED (a NaN's max is NaN, which no comparison passes)
            bad = alive & ~(np.abs(row).max(axis=1) <= _loop.DIVERGED)
            if bad.any():  # stops at this row
                for r in np.flatnonzero(bad):
                    diverged[r] = i - 1
                alive &= ~bad
                if not alive.any():
                    break
            dqd = zero
            if tracking:
                dqd = np.broadcast_to(_reference_rate(i), (R, 2))
                qd = qd + dqd * model.DT_MS
            err = qd - q
            t = _trig(q)
            u_law = np.empty((R, 2))
            for seg in segments:
                if seg[0] == "law":
                    _, controller, lo, hi, pc = seg
                    u_law[lo:hi] = _law(controller, pc, tuple(x[lo:hi] for x in t), q[lo:hi], dq[lo:hi], ddq[lo:hi],
                                        qd[lo:hi], dqd[lo:hi], err[lo:hi], err_prec[lo:hi])
                    continue
                _, lo, hi, pf, extras = seg
                um = _feedback(pf, q[lo:hi], dq[lo:hi], qd[lo:hi], dqd[lo:hi])
                for controller, a, b, pc in extras:
                    A, B = lo + a, lo + b
                    um[a:b] = um[a:b] + _extra(controller, pc, tuple(x[A:B] for x in t), q[A:B], dq[A:B], ddq[A:B],
                                               err[A:B], err_prec[A:B])
                u_law[lo:hi] = pf["n"] * um
            u = u_law  # the loop's clamp, in its order (min, then max)
            if p["clamps"] is not False:
                cut = np.maximum(np.minimum(model.U_LIMIT, u_law), -model.U_LIMIT)
                u = cut if p["clamps"] is True else np.where(p["clamps"], cut, u_law)
            flags = u != u_law
            q, dq, ddq, ok = _step(p, t, q, dq, u)
            failed = alive & ~ok
            if failed.any():  # the solve of iteration i fails: its rows from i on are not computed
                for r in np.flatnonzero(failed):
                    diverged[r] = i
                alive &= ~failed
                if not alive.any():
                    break
            err_prec = err
    for r, row in enumerate(diverged):  # as the single run: NaN rows and no clamp flags from there on
        if row is not None:
            X[row:, r] = np.nan
            clamped[row:, r] = False
    out: list = [None] * R
    for r in range(R):
        flags_r = clamped[:, r].copy()
        flags_r.setflags(write=False)
        out[order[r]] = (AuthorsTable.from_matrix(X[:, r]), flags_r, diverged[r])
    return out


def run_many(requests: Sequence[Mapping[str, Any]]) -> list[WitnessRun | Exception]:
    """:func:`jointlab.witness.run` for each of ``requests`` (its keyword arguments, ``controller``
    included), the runs of one kind of reference and one length stepped together (:func:`simulate_many`).

    Returns one entry per request, in order: its :class:`~jointlab.witness.WitnessRun` (the same as
    ``run(**request)``, bit for bit), or the :class:`~jointlab.errors.ConfigError` that ``run``
    raises for it (an :class:`~jointlab.witness.UndeterminedByLogs` mismatch rung, a bad argument)."""
    out: list[WitnessRun | Exception | None] = [None] * len(requests)
    groups: dict[tuple, list[tuple[int, _Setup, dict]]] = defaultdict(list)
    for k, req in enumerate(requests):
        try:
            s, args = _loop._prepare(**req)
        except ConfigError as exc:
            out[k] = exc
            continue
        groups[(s.tracking, args["steps"])].append((k, s, args))
    for (_, steps), members in groups.items():
        for (k, s, args), (table, clamped, diverged) in zip(members, simulate_many([m[1] for m in members], steps)):
            out[k] = WitnessRun(s.controller, args["experiment"], args["mismatch"], s.corrections, s.gains, table,
                                clamped, diverged)
    return out
