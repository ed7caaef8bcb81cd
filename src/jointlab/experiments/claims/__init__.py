"""The report's claims, one per record, each judged on the runs of ``jointlab reproduce``.

A claim is data (:class:`ClaimSpec`: id, the report's words verbatim, what is tested, what kind of
verdict) plus the function that measures it; :func:`evaluate` turns each into a :class:`Record`
(measured figures, threshold and why, one of the four :data:`LABELS`, why). A claim whose figure
cannot be computed (an error in its runs or its arithmetic) becomes a "not decidable" record that
says why, never a traceback or a missing row. The report's numbers enter through the one unit rule
of :mod:`jointlab.experiments.units`.

Modules: :mod:`.nominal` (Figs. 1, 6-11), :mod:`.mismatch` (Figs. 12-14, the conclusion),
:mod:`.sliding` (Figs. 15-16), :mod:`.common` (the record, figures, extra runs).
"""

from __future__ import annotations

from typing import Any

from jointlab.experiments.claims import authors, mismatch, nominal, sliding
from jointlab.experiments.claims.common import (LABELS, MARGIN_FACTOR, ClaimSpec, Context, Record, Results,
                                                plants_of_one_evaluation)

__all__ = ["CLAIMS", "LABELS", "ClaimSpec", "Context", "Record", "authors_figure", "evaluate"]

#: Every claim, in the order of the report.
CLAIMS: tuple[ClaimSpec, ...] = nominal.CLAIMS + mismatch.CLAIMS + sliding.CLAIMS


def authors_figure(spec: ClaimSpec, cache) -> tuple[Any, str]:
    """The same figure from the authors' own loop (:mod:`.authors`; ``cache``: an
    :class:`~jointlab.experiments.claims.authors.Loop` or a plain dict of runs), or (None, why)."""
    try:
        import jointlab.witness  # noqa: F401
    except Exception as exc:  # noqa: BLE001  - absent, or not importable: the field says which
        return None, f"jointlab.witness (the authors' loop) is not usable in this tree ({type(exc).__name__}: {exc})"
    figure = authors.FIGURES.get(spec.id)
    if figure is None:
        return None, ("not computed on the authors' loop: it has no run for this claim (its exp_main.m has one "
                      "gain set per controller, no K_r series, seeds, LQR weights or sliding surface log)")
    try:
        return figure(cache), authors.WHERE
    except Exception as exc:  # noqa: BLE001  - a witness that cannot compute is a marked field
        return None, f"the authors' loop could not compute it: {type(exc).__name__}: {exc}"


def _ladder(spec: ClaimSpec, loop: authors.Loop, fields: dict[str, Any]) -> tuple[dict[str, Any] | None, str]:
    """The claim's difference ladder (:mod:`.ladder`), or (None, why) when it cannot be built at all."""
    try:
        from jointlab.experiments.claims import ladder
    except Exception as exc:  # noqa: BLE001  - the witness absent from this tree: the field says so
        return None, f"no ladder: {type(exc).__name__}: {exc}"
    try:
        return ladder.claim_ladder(spec.id, loop, measured=fields.get("measured") or None,
                                   record_verdict=fields.get("verdict", ""), record_why=fields.get("why", ""),
                                   record_gains=fields.get("gains", "")), ""
    except Exception as exc:  # noqa: BLE001  - a ladder that cannot be built is a marked field, not a traceback
        return None, f"the ladder could not be built: {type(exc).__name__}: {exc}"


def evaluate(results: Results, *, claims: tuple[ClaimSpec, ...] = CLAIMS) -> list[Record]:
    """One :class:`Record` per claim, in order; a claim that raises is a "not decidable" record.

    Every claim's own figures (its MuJoCo runs) are computed first, then the ``authors`` figures and
    the ladders on the authors' loop, whose runs are shared by all claims and computed in one batch
    (:meth:`authors.Loop.prefetch`; a run the batch leaves out is run when a figure asks for it)."""
    ctx = Context(results)
    with plants_of_one_evaluation():  # the extra runs on one plant share it
        judged = [_judge(spec, ctx) for spec in claims]
    loop = authors.Loop()
    try:
        loop.prefetch([spec.id for spec in claims])
    except Exception:  # noqa: BLE001  - no batch: each figure runs (or marks) its own runs, as it asks
        pass
    return [_record(spec, fields, extra, loop) for spec, (fields, extra) in zip(claims, judged)]


def _judge(spec: ClaimSpec, ctx: Context) -> tuple[dict[str, Any], dict[str, Any]]:
    """The claim's own fields (measured, threshold, verdict ...) and its integration-error fields."""
    try:
        fields = spec.judge(ctx)
        margin = fields.get("margin")
        error = ctx.integration_error(str(fields.get("figure", "")).split("/")[0] or None)
        near = margin is not None and error is not None and abs(margin) < MARGIN_FACTOR * error
        return fields, dict(integration_error=error, near_integration_error=bool(near))
    except Exception as exc:  # noqa: BLE001  - every claim gets its row, with the reason it has no figure
        return dict(measured={}, threshold="", threshold_why="", verdict="not decidable",
                    why=f"its figure could not be computed: {type(exc).__name__}: {exc}", gains="", figure=""), {}


def _record(spec: ClaimSpec, fields: dict[str, Any], extra: dict[str, Any], loop: authors.Loop) -> Record:
    """The record of one claim: its judged fields, the authors' figure and the ladder."""
    figure, figure_why = authors_figure(spec, loop)
    base = dict(id=spec.id, quote=spec.quote, claim=spec.claim, kind=spec.kind, authors=figure,
                authors_why=figure_why)
    steps, steps_why = _ladder(spec, loop, fields)
    if steps is None and steps_why and figure is not None:
        base["authors_why"] = f"{figure_why}; {steps_why}"
    return Record(**base, **fields, **extra, ladder=steps)
