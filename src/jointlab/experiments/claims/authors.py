"""The same figures on the authors' own loop (:mod:`jointlab.witness`), for the ``authors`` field.

Each function takes a :class:`Loop` (the corrections of one rung of the difference ladder and a cache
of runs shared by one :func:`~jointlab.experiments.claims.evaluate`) and returns the figure a claim
measures, computed on the authors' MATLAB loop as ported (at no corrections their map: ms units,
g0 = 0.00981, their clamps and gains, their ``place``), in SI, with the same thresholds' quantity.
Claims with no entry here get ``authors = None`` and say why; :mod:`.ladder` computes the same
figure on every rung.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from jointlab.experiments.claims.common import REACH_FRACTION

#: What every figure here is computed on.
WHERE = ("the authors' loop as ported in jointlab.witness (their units, g0, clamps, gains and place), "
         "figures in SI")


class Loop:
    """The authors' loop at one rung of the difference ladder: the :class:`~jointlab.witness.Corrections`
    its runs take, and a cache of runs shared by every rung and every claim of one evaluation (a run
    is keyed by what it is and by the corrections that touch its controller, so a rung whose change
    does not touch a controller reuses that controller's previous run). ``used`` collects the
    controllers the figures computed with this loop ran.

    :meth:`prefetch` computes, in one batch (:func:`jointlab.witness.batch.run_many`, the same bits
    as run by run), every run a set of claims' figures will ask for; a run it leaves out (one that
    cannot be set up) is run, or raises, when a figure asks for it, as without the prefetch."""

    def __init__(self, runs: dict | None = None, corrections=None, *, _plan: dict | None = None):
        from jointlab.witness import Corrections

        self.runs = {} if runs is None else runs
        self.corrections = Corrections() if corrections is None else corrections
        self.used: set[str] = set()
        self._plan = _plan  # planning: the runs asked for (key -> run()'s arguments), answered by stand-ins

    def at(self, corrections) -> "Loop":
        """The same cache at other corrections."""
        return Loop(self.runs, corrections, _plan=self._plan)

    def plan(self, claim_ids) -> dict:
        """The runs the figures of ``claim_ids`` ask for on every rung of the ladder and not yet in the
        cache: key -> :func:`jointlab.witness.run`'s arguments. Found by computing each figure on
        stand-in runs (rows of ones): a figure reads its runs before it computes with them, so every run
        it asks for is asked for; a figure that raises on the stand-ins is left where it raised (its
        later runs, if any, are computed when it asks for them)."""
        planned: dict = {}
        planner = Loop(self.runs, _plan=planned)
        for corrections in rung_corrections():
            at = planner.at(corrections)
            for claim_id in claim_ids:
                figure = FIGURES.get(claim_id)
                if figure is None:
                    continue
                try:
                    with np.errstate(all="ignore"):
                        figure(at)
                except Exception:  # noqa: BLE001  - a stand-in's arithmetic; the real figure says what fails
                    pass
        return planned

    def adopt(self, planned: dict, runs) -> int:
        """Keep in the cache the runs computed for a :meth:`plan` (``runs``: what
        :func:`jointlab.witness.batch.run_many` returned for its requests, in order); an entry that is
        an exception is left out (the figure that asks for that run meets the error itself). Returns
        how many runs were kept."""
        from jointlab.witness import WitnessRun

        runs = list(runs)
        if len(runs) != len(planned):
            raise ValueError(f"adopt: {len(planned)} runs planned, {len(runs)} given")
        done = 0
        for key, run in zip(planned, runs):
            if isinstance(run, WitnessRun):
                self.runs[key] = run
                done += 1
        return done

    def prefetch(self, claim_ids) -> int:
        """Compute in one batch, in this process, the runs :meth:`plan` finds for ``claim_ids`` and keep
        them in the cache; returns how many were computed."""
        from jointlab.witness.batch import run_many

        planned = self.plan(claim_ids)
        return self.adopt(planned, run_many(list(planned.values())))


def rung_corrections():
    """The corrections of each rung of :data:`jointlab.witness.LADDER`, in order (each change added to the ones before)."""
    from dataclasses import replace

    from jointlab.witness import LADDER, Corrections

    corrections = Corrections()
    out = []
    for _, flag, _ in LADDER:
        if flag is not None:
            corrections = replace(corrections, **{flag: True})
        out.append(corrections)
    return tuple(out)


def _stand_in(request: dict):
    """A run of rows of ones, what a figure reads while :meth:`Loop.plan` finds the runs it asks for."""
    from jointlab import witness

    steps = request["steps"]
    return witness.WitnessRun(request["controller"], request["experiment"], request["mismatch"],
                              request["corrections"], request.get("gains", witness.AuthorsGains()),
                              witness.AuthorsTable.from_matrix(np.ones((steps, 12))), np.zeros((steps, 2), dtype=bool))


def effective(controller: str, corrections):
    """``corrections`` without the changes that do not touch ``controller`` (the pp scaling touches the
    pole-placement family only, the coupling compensation pp_er only)."""
    from dataclasses import replace

    from jointlab.witness.loop import PP_FAMILY

    if controller not in PP_FAMILY:
        return replace(corrections, kr_consistent_pp=False, full_coupling=False)
    if controller != "pp_er":
        return replace(corrections, full_coupling=False)
    return corrections


def _run(c: Loop, controller: str, experiment: str, mismatch: bool = False, steps: int = 2000, log: str = ""):
    """One run of the authors' loop at ``c``'s corrections (cached in ``c.runs``); ``log``: take the
    gains of that shipped log (e.g. the report's Fig. 15 run), else exp_main.m's."""
    from jointlab import witness

    if not isinstance(c, Loop):  # a plain dict: the authors' map, cached in it
        c = Loop(c)
    corrections = effective(controller, c.corrections)
    c.used.add(controller)
    key = ("witness", controller, experiment, mismatch, steps, log, corrections)
    if key not in c.runs:
        request = dict(controller=controller, experiment=experiment, mismatch=mismatch, steps=steps,
                       corrections=corrections)
        if log:
            request["gains"] = witness.log_spec(log).gains
        if c._plan is not None:  # planning: note the run, answer with a stand-in
            c._plan.setdefault(key, request)
            return _stand_in(request)
        c.runs[key] = witness.run(**request)
    return c.runs[key]


def _coefficients(r) -> np.ndarray:
    """The plant's coefficients a of run ``r`` (its corrections' g0 and gravity form) [their units]."""
    from jointlab.witness import model

    g0 = model.G0_SI if r.corrections.si_gravity else model.G0_AUTHORS
    return model.coefficients(model.AuthorsArm(), g0, corrected_gravity=r.corrections.corrected_gravity)


def _static_balance(r, torque: np.ndarray) -> float:
    """Largest |u − g(q)| / |g(q)| at the last row: how well ``torque`` (the law's static torque
    there, their units) balances the plant's gravity."""
    from jointlab.witness import model

    g = model.gravity(_coefficients(r), r.raw.q[-1])
    return float(np.max(np.abs(torque - g) / np.abs(g)))


#: The authors' log of the report's Fig. 15 (pp_sm, mismatched tracking): its gains differ from exp_main.m's.
FIG15_LOG = "exp_track_real_pp_sm"


def _e(r) -> np.ndarray:
    return r.qd - r.q


def _final(r) -> list[float]:
    return np.abs(_e(r)[-1]).tolist()


def _rms(r) -> list[float]:
    return np.sqrt(np.mean(_e(r) ** 2, axis=0)).tolist()


def _reach(r) -> float | None:
    """Time from which every joint stays within REACH_FRACTION of the initial error [s]; None if never."""
    if r.diverged_row is not None:
        return None
    e = np.abs(_e(r)).max(axis=1)
    outside = np.flatnonzero(e > REACH_FRACTION * e[0])
    if not len(outside):
        return 0.0
    return None if outside[-1] + 1 >= len(e) else float(r.t[outside[-1] + 1])


def _status(r) -> dict[str, Any]:
    return {"diverged_row": r.diverged_row, "first_clamped_row": r.first_clamped_row()}


def f6(c):
    r = _run(c, "free", "regulation", steps=10000)
    tail = r.q[r.t >= r.t[-1] - 5.0, 0]
    return {"q1_low": float(tail.min()), "q1_high": float(tail.max()), "q1_centre": float(0.5 * (tail.min() + tail.max()))}


def c1(c):
    r = _run(c, "fbl", "regulation")
    return {"reach_time": _reach(r), **_status(r)}


def c2a(c):
    r = _run(c, "pd", "regulation")
    e = r.raw.qd[-1] - r.raw.q[-1]
    return {"offset": _final(r), "static_balance_residual": _static_balance(r, r.gains.kp_pd * e), **_status(r)}


def c3a(c):
    from jointlab import witness

    r = _run(c, "pp", "regulation")
    q, qd, zero = r.raw.q[-1], r.raw.qd[-1], np.zeros(2)
    static = witness.controller_torque("pp", q, zero, zero, qd, zero, qd - q, qd - q, corrections=r.corrections)
    return {"offset_pp": _final(r), "offset_pd": _final(_run(c, "pd", "regulation")),
            "static_balance_residual": _static_balance(r, static), **_status(r)}


def c4a(c):
    return {"final_pp": _final(_run(c, "pp", "regulation")), "final_pp_er": _final(_run(c, "pp_er", "regulation"))}


def c4b(c):
    r = _run(c, "pp_er", "regulation")
    return {"reach_time_pp_er": _reach(r), **_status(r)}


def c6a(c):
    return {"rms_pp": _rms(_run(c, "pp", "tracking"))}


def _tracking_rms(c, mismatch: bool) -> dict[str, float]:
    return {k: float(max(_rms(_run(c, k, "tracking", mismatch)))) for k in ("fbl", "pd", "pp", "pp_er", "pp_sm", "lqr")}


def c6b(c):
    return {"rms_max_joint": _tracking_rms(c, False)}


def c7a(c):
    r = _run(c, "fbl", "regulation", True)
    return {"final_error": _final(r), **_status(r)}


def c7b(c):
    r = _run(c, "fbl", "regulation", True)
    tail = r.t >= r.t[-1] - 1.0
    return {"ripple_last_1s": np.ptp(_e(r)[tail], axis=0).tolist()}


def c7c(c):
    a, b = _run(c, "pd", "regulation"), _run(c, "pd", "regulation", True)
    return {"trajectory_change": float(np.abs(a.q - b.q).max())}


def c7d(c):
    a, b = _final(_run(c, "pp", "regulation")), _final(_run(c, "pp", "regulation", True))
    return {"offset_nominal": a, "offset_mismatch": b, "relative_change": abs(max(b) - max(a)) / max(a)}


def c7e(c):
    return {"final_pp": _final(_run(c, "pp", "regulation", True)), "final_pp_er": _final(_run(c, "pp_er", "regulation", True))}


def c8a(c):
    pp, sm = _run(c, "pp", "tracking", True), _run(c, "pp_sm", "tracking", True, log=FIG15_LOG)
    peak = lambda r, k0=0: float(np.abs(_e(r)[k0:, 1]).max())  # noqa: E731
    return {"gains": f"pp_sm with the gains of {FIG15_LOG}.csv (the report's Fig. 15), pp with exp_main.m's",
            "peak_e2_pp": peak(pp), "peak_e2_pp_sm": peak(sm), "ratio": peak(pp) / peak(sm),
            "peak_e2_pp_from_100ms": peak(pp, 100), "peak_e2_pp_sm_from_100ms": peak(sm, 100),
            "ratio_from_100ms": peak(pp, 100) / peak(sm, 100)}


def c10(c):
    early = lambda r: float(np.abs(_e(r)[r.t < 0.2]).max())  # noqa: E731
    mis = _run(c, "fbl", "tracking", True)
    return {"peak_error_first_0.2s_nominal": early(_run(c, "fbl", "tracking")),
            "peak_error_first_0.2s_mismatch": early(mis),
            "peak_error_last_0.5s_mismatch": float(np.abs(_e(mis)[mis.t >= mis.t[-1] - 0.5]).max())}


def _same(c, k):
    a, b = _rms(_run(c, k, "tracking")), _rms(_run(c, k, "tracking", True))
    return {"rms_nominal": a, "rms_mismatch": b, "relative_change": abs(max(b) - max(a)) / max(a)}


def c12(c):
    return {"rms_per_joint": {k: _rms(_run(c, k, "tracking", True)) for k in ("fbl", "pd", "pp")}}


def c14(c):
    return {"rms_max_joint_nominal": _tracking_rms(c, False), "rms_max_joint_mismatch": _tracking_rms(c, True)}


def c15(c):
    a, b = max(_rms(_run(c, "fbl", "tracking"))), max(_rms(_run(c, "fbl", "tracking", True)))
    return {"rms_nominal": a, "rms_mismatch": b, "ratio": b / a}


def c13(c):
    from jointlab.experiments.claims.sliding import chatter

    return {"gains": f"pp_sm with the gains of {FIG15_LOG}.csv (the report's Fig. 15)",
            "chatter_pp_sm": chatter(_run(c, "pp_sm", "tracking", True, log=FIG15_LOG).u).tolist(),
            "chatter_pp": chatter(_run(c, "pp", "tracking", True).u).tolist()}


#: Claim id -> its figure on the authors' loop.
FIGURES: dict[str, Callable[[dict], dict[str, Any]]] = {
    "F6": f6, "C1": c1, "C2a": c2a, "C3a": c3a, "C4a": c4a, "C4b": c4b, "C6a": c6a, "C6b": c6b, "C7a": c7a,
    "C7b": c7b, "C7c": c7c, "C7d": c7d, "C7e": c7e, "C8a": c8a, "C10": c10, "C11a": lambda c: _same(c, "pd"),
    "C11b": lambda c: _same(c, "pp"), "C12": c12, "C13": c13, "C14": c14, "C15": c15,
}
