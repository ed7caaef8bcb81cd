"""The per-claim difference ladder: a claim's figure from the authors' map to the continuous plant.

For every claim whose figure the authors' loop computes (:data:`jointlab.experiments.claims.authors.FIGURES`),
the same figure on each rung of :data:`jointlab.witness.LADDER` (their map, then SI gravity, SI
friction, the corrected gravity coefficient, no clamps, the K_r-consistent pp scaling and the full
coupling compensation in pp_er, each change added to the ones before), and on a last rung, the
continuous plant: the converged MuJoCo run the claim is judged on (its figure read from the claim's
own ``measured``). Each rung carries the verdict its figure gives against the claim's own threshold
(:class:`LadderSpec`), and the ladder names the rungs whose change moves the verdict (``moved_by``).

A rung that cannot be computed (a mismatch rung the authors' logs do not determine, a damaged or
missing log, a figure the run cannot give) is a marked entry, verdict "not decidable" with ``why``,
never an exception or a missing rung. The runs are shared by every claim of one evaluation (one
cache per :func:`~jointlab.experiments.claims.evaluate`): the ladder of fbl's mismatched tracking,
say, is computed once for C7a, C10, C12, C14 and C15.

Units: SI (rad, s), as :mod:`.authors`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from jointlab.experiments.claims import authors
from jointlab.experiments.claims.common import BAND, INTEGRATION_BOUND, SPEC_TIME, plain

__all__ = ["CONTINUOUS", "LADDERS", "LadderSpec", "claim_ladder", "rung_names"]

#: The last rung's name: the converged MuJoCo run the claim is judged on.
CONTINUOUS = "continuous plant"
#: "Almost the same behaviour" (claims.mismatch.SAME_BEHAVIOUR).
SAME_BEHAVIOUR = 0.2
#: The balance tolerance of the static claims (C2a, C3a): K e = g(q) to 2 %.
BALANCE = 0.02
#: Fig. 15's printed peaks [rad], how far a figure may be from them, and the "large factor".
PRINTED_PP, PRINTED_SM, PRINTED_TOLERANCE, LARGE_FACTOR = 0.5, 0.09, 0.3, 3.0
#: The decentralized controllers, by the names of either loop (pp_er is the authors' pp_dr).
DECENTRALIZED = ("pp", "pp_dr", "pp_er", "pp_sm", "lqr")


def rung_names() -> tuple[str, ...]:
    """Every rung's name, in order (the witness ladder's, then :data:`CONTINUOUS`)."""
    from jointlab.witness import LADDER

    return tuple(name for name, _, _ in LADDER) + (CONTINUOUS,)


@dataclass(frozen=True)
class LadderSpec:
    """How a claim's ladder is judged.

    Attributes:
        threshold: the claim's threshold as applied to the figure (one line).
        holds: the figure -> whether the threshold is met (the claim's own test).
        plant: the claim's ``measured`` (its MuJoCo runs) -> the same figure, by the same keys.
    """

    threshold: str
    holds: Callable[[Mapping[str, Any]], bool]
    plant: Callable[[Mapping[str, Any]], dict[str, Any]]


def _arr(v) -> np.ndarray:
    """A figure as a float array (None -> NaN)."""
    return np.array([np.nan if x is None else x for x in np.ravel(np.asarray(v, dtype=object))], dtype=float)


def _time_ok(t) -> bool:
    return t is not None and math.isfinite(float(t)) and float(t) <= SPEC_TIME


def _pp_er_finals(f) -> np.ndarray:
    return np.concatenate([_arr(f[k]) for k in ("final_pp_er", "final_pp_dr", "final_pp_dr_measured") if k in f])


def _same(f) -> bool:
    return float(f["relative_change"]) <= SAME_BEHAVIOUR


def _keys(*names):
    return lambda m: {k: m[k] for k in names}


def _f6(f) -> bool:
    return abs(float(f["q1_centre"]) + math.pi / 2) < 0.25 and float(f["q1_low"]) < -math.pi / 2 < float(f["q1_high"])


def _c8a(f) -> bool:
    pp, sm = float(f["peak_e2_pp"]), float(f["peak_e2_pp_sm"])
    return (abs(pp - PRINTED_PP) <= PRINTED_TOLERANCE * PRINTED_PP and abs(sm - PRINTED_SM) <= PRINTED_TOLERANCE * PRINTED_SM
            and pp / sm >= LARGE_FACTOR)


def _c14(f) -> bool:
    mis = f["rms_max_joint_mismatch"]
    return min(float(v) for k, v in mis.items() if k in DECENTRALIZED) < float(mis["fbl"])


#: Claim id -> its ladder's judgement (every claim of authors.FIGURES has one).
LADDERS: dict[str, LadderSpec] = {
    "F6": LadderSpec("q1 swings across -pi/2 over the last 5 s, centred on it within 0.25 rad", _f6,
                     _keys("q1_low", "q1_high", "q1_centre")),
    "C1": LadderSpec(f"fbl's reach time (2 % of the step) <= {SPEC_TIME:g} s", lambda f: _time_ok(f["reach_time"]),
                     lambda m: {"reach_time": m["reach_time_code_gains"]}),
    "C2a": LadderSpec(f"pd's final |e| > {BAND:g} rad on both joints and K_p e = g(q) to {BALANCE:.0%}",
                      lambda f: bool(_arr(f["offset"]).min() > BAND and f["static_balance_residual"] < BALANCE),
                      _keys("offset", "static_balance_residual")),
    "C3a": LadderSpec(f"pp's final |e| > {BAND:g} rad on a joint and its static torque = g(q) to {BALANCE:.0%}",
                      lambda f: bool(_arr(f["offset_pp"]).max() > BAND and f["static_balance_residual"] < BALANCE),
                      _keys("offset_pp", "static_balance_residual")),
    "C4a": LadderSpec(f"pp_dr's final |e| < {BAND:g} rad < pp's (same poles)",
                      lambda f: bool(_pp_er_finals(f).max() < BAND < _arr(f["final_pp"]).max()),
                      _keys("final_pp", "final_pp_dr", "final_pp_dr_measured")),
    "C4b": LadderSpec(f"pp_dr's reach time (2 % of the step) <= {SPEC_TIME:g} s at the report's PP_ER poles",
                      lambda f: _time_ok(f["reach_time_pp_er"]),
                      lambda m: {"reach_time_pp_er": m["reach_time_report_poles"]}),
    "C6a": LadderSpec("pp's RMS tracking error on q2 > on q1", lambda f: bool(_arr(f["rms_pp"])[1] > _arr(f["rms_pp"])[0]),
                      _keys("rms_pp")),
    "C6b": LadderSpec("fbl has the smallest max-joint RMS tracking error",
                      lambda f: min(f["rms_max_joint"], key=lambda k: float(f["rms_max_joint"][k])) == "fbl",
                      _keys("rms_max_joint")),
    "C7a": LadderSpec(f"mismatched fbl's final |e| > {BAND:g} rad", lambda f: bool(np.abs(_arr(f["final_error"])).max() > BAND),
                      _keys("final_error")),
    "C7b": LadderSpec(f"mismatched fbl's peak-to-peak error over the last 1 s > {INTEGRATION_BOUND:g} rad",
                      lambda f: bool(_arr(f["ripple_last_1s"]).max() > INTEGRATION_BOUND), _keys("ripple_last_1s")),
    "C7c": LadderSpec("pd's trajectory with the mismatch = without it (max |Δq| = 0)",
                      lambda f: float(f["trajectory_change"]) == 0.0, _keys("trajectory_change")),
    "C7d": LadderSpec(f"pp's max final |e| changes by <= {SAME_BEHAVIOUR:.0%} with the mismatch", _same,
                      _keys("offset_nominal", "offset_mismatch", "relative_change")),
    "C7e": LadderSpec("mismatched pp_dr ends with a larger max final |e| than pp",
                      lambda f: bool(_pp_er_finals(f).max() > _arr(f["final_pp"]).max()),
                      _keys("final_pp", "final_pp_dr", "final_pp_dr_measured")),
    "C8a": LadderSpec(f"peak |e2| within {PRINTED_TOLERANCE:.0%} of {PRINTED_PP:g} rad (pp) and {PRINTED_SM:g} rad (pp_sm), "
                      f"ratio >= {LARGE_FACTOR:g}", _c8a, _keys("peak_e2_pp", "peak_e2_pp_sm", "ratio")),
    "C10": LadderSpec("mismatched fbl's peak |e| in the first 0.2 s > nominal fbl's, and > its own in the last 0.5 s",
                      lambda f: bool(f["peak_error_first_0.2s_mismatch"] > f["peak_error_first_0.2s_nominal"]
                                     and f["peak_error_last_0.5s_mismatch"] < f["peak_error_first_0.2s_mismatch"]),
                      _keys("peak_error_first_0.2s_nominal", "peak_error_first_0.2s_mismatch",
                            "peak_error_last_0.5s_mismatch")),
    "C11a": LadderSpec(f"pd's max-joint RMS tracking error changes by <= {SAME_BEHAVIOUR:.0%} with the mismatch", _same,
                       _keys("rms_nominal", "rms_mismatch", "relative_change")),
    "C11b": LadderSpec(f"pp's max-joint RMS tracking error changes by <= {SAME_BEHAVIOUR:.0%} with the mismatch", _same,
                       _keys("rms_nominal", "rms_mismatch", "relative_change")),
    "C12": LadderSpec("mismatched tracking: RMS error on q2 > on q1 for fbl, pd and pp",
                      lambda f: all(_arr(v)[1] > _arr(v)[0] for v in f["rms_per_joint"].values()), _keys("rms_per_joint")),
    "C13": LadderSpec("pp_sm's torque increment reverses in > 20 % of the periods on a joint, and > 2x pp's",
                      lambda f: bool(_arr(f["chatter_pp_sm"]).max() > 0.2
                                     and _arr(f["chatter_pp_sm"]).max() > 2 * _arr(f["chatter_pp"]).max()),
                      _keys("chatter_pp_sm", "chatter_pp")),
    "C14": LadderSpec("mismatched tracking: the best decentralized controller's max-joint RMS error < fbl's", _c14,
                      _keys("rms_max_joint_mismatch")),
    "C15": LadderSpec("fbl's max-joint RMS tracking error at least doubles with the mismatch",
                      lambda f: float(f["ratio"]) >= 2.0, _keys("rms_nominal", "rms_mismatch", "ratio")),
}


def _label(holds: bool) -> str:
    return "reproduced" if holds else "not reproduced"


def _judged(spec: LadderSpec, figure: Mapping[str, Any]) -> tuple[str, str]:
    """(verdict, why) of a figure against the claim's threshold; a figure the test cannot read
    (a diverged run's NaN where a number is needed, a missing key) is "not decidable"."""
    try:
        with np.errstate(invalid="ignore"):
            return _label(bool(spec.holds(figure))), ""
    except (KeyError, TypeError, ValueError, ZeroDivisionError) as exc:
        return "not decidable", f"the threshold cannot be applied to this figure ({type(exc).__name__}: {exc})"


def _diverged(figure: Mapping[str, Any]) -> str:
    row = figure.get("diverged_row") if isinstance(figure, Mapping) else None
    return f"the run leaves the finite numbers at row {row}" if row is not None else ""


def claim_ladder(claim_id: str, loop: "authors.Loop", *, measured: Mapping[str, Any] | None,
                 record_verdict: str = "", record_why: str = "", record_gains: str = "") -> dict[str, Any] | None:
    """The ladder of one claim, as JSON data, or None when the authors' loop has no figure for it.

    ``loop``: the shared cache of runs (:class:`~jointlab.experiments.claims.authors.Loop`);
    ``measured``: the claim's own figures on the MuJoCo runs (None when they could not be computed);
    ``record_verdict``/``record_why``: the claim's verdict, told beside the last rung when it is
    decided by more than the figure (a "not decidable" from the report's own numbers, say);
    ``record_gains``: the gains of the claim's runs, named in the last rung's ``change``.

    Returns ``{"threshold", "rungs": [{"rung", "change", "applies", "figure", "verdict", "why"}, ...],
    "moved_by": [rung names], "moved_by_why"}``."""
    from jointlab.witness import LADDER, UndeterminedByLogs

    figure_of = authors.FIGURES.get(claim_id)
    spec = LADDERS.get(claim_id)
    if figure_of is None or spec is None:
        return None
    rungs: list[dict[str, Any]] = []
    from jointlab.witness import Corrections

    corrections = Corrections()
    from dataclasses import replace

    for name, flag, touches in LADDER:
        if flag is not None:
            corrections = replace(corrections, **{flag: True})
        at = loop.at(corrections)
        entry: dict[str, Any] = {"rung": name, "change": flag or "", "applies": True, "figure": None}
        try:
            figure = figure_of(at)
        except UndeterminedByLogs as exc:
            entry.update(verdict="not decidable", why=str(exc))
        except Exception as exc:  # noqa: BLE001  - a damaged log, a run that cannot go on: a marked rung
            entry.update(verdict="not decidable", why=f"the authors' loop could not compute it: {type(exc).__name__}: {exc}")
        else:
            verdict, why = _judged(spec, figure)
            entry.update(figure=plain(figure), verdict=verdict, why=why or _diverged(figure))
        entry["applies"] = flag is None or touches is None or bool(at.used & set(touches))
        if not entry["applies"] and not entry["why"]:
            entry["why"] = f"the change touches {', '.join(touches)}, none of which this figure runs: the previous rung's runs"
        rungs.append(entry)
    last: dict[str, Any] = {"rung": CONTINUOUS, "applies": True, "figure": None,
                            "change": "the MuJoCo plant integrated to convergence, the claim's own runs"
                                      + (f" ({record_gains})" if record_gains else "")}
    if not measured:
        last.update(verdict="not decidable", why=f"no figure on the MuJoCo runs: {record_why}")
    else:
        try:
            figure = spec.plant(measured)
        except (KeyError, TypeError) as exc:
            last.update(verdict="not decidable", why=f"the claim's measured figures lack this one ({type(exc).__name__}: {exc})")
        else:
            verdict, why = _judged(spec, figure)
            if record_verdict and verdict != record_verdict and not why:
                why = f"the claim's own verdict is {record_verdict!r}: it is decided by more than this figure (see its why)"
            last.update(figure=plain(figure), verdict=verdict, why=why)
    rungs.append(last)
    moved, gaps = [], []
    previous, skipped = None, []
    for entry in rungs:
        if entry["verdict"] == "not decidable":
            skipped.append(entry["rung"])
            continue
        if previous is not None and entry["verdict"] != previous["verdict"]:
            moved.append(entry["rung"])
            if skipped:
                gaps.append(f"between {previous['rung']!r} and {entry['rung']!r} the verdict moves "
                            f"({previous['verdict']} -> {entry['verdict']}) across rungs that cannot be computed "
                            f"({', '.join(skipped)}): the move is one of those changes or {entry['rung']!r}")
        previous, skipped = entry, []
    decided = [e for e in rungs if e["verdict"] != "not decidable"]
    why = "; ".join(gaps)
    if not decided:
        why = "no rung can be computed"
    elif not moved and len(decided) < len(rungs):
        why = (f"no computed rung moves the verdict ({decided[0]['verdict']}); not computed: "
               + ", ".join(e["rung"] for e in rungs if e["verdict"] == "not decidable"))
    return {"threshold": spec.threshold, "rungs": rungs, "moved_by": moved, "moved_by_why": why}
