"""What ``jointlab boundaries`` writes: predictions, brackets, the bracketing experiment files,
boundaries.json, boundaries.md and boundaries.png (:func:`write_study`)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Callable

from jointlab.analysis.files import Study, toml_text
from jointlab.analysis.report import figure, json_row, markdown
from jointlab.analysis.study import Progress, check_row, measure_rows, predict_rows, trial

#: Where the bracketing experiment files go, inside the output folder.
FILES = "files"


def check_study(study: Study) -> None:
    """Every row built and its feature checked (ConfigError naming ``rows[i]``), before any output."""
    for i, row in enumerate(study.rows):
        try:
            check_row(row, f"rows[{i}]")
        except Exception as exc:
            from jointlab.errors import ConfigError

            if isinstance(exc, ConfigError):
                raise ConfigError(f"{study.source.name}: {exc}") from None
            raise


def _bracket_file(out: Path, row, value: float | None, side: str, commit: str) -> str | None:
    if value is None:
        return None
    *_, doc = trial(row, value)
    doc["name"] = f"{row.name}_{side}"
    rel = f"{FILES}/{row.name}_{side}.toml"
    header = (f"The {side} end of row {row.name}'s measured bracket ({row.feature} = {value:g}), written by jointlab\n"
              f"boundaries at commit {commit}: `jointlab run` on this file says stable = "
              f"{'true' if side == 'stable' else 'false (or complete = false)'} in its summary.")
    from jointlab.io.outputs import atomic_write_text

    atomic_write_text(out / rel, toml_text(doc, header=header))
    return rel


def _timed_predictions(rows) -> tuple[list, float]:
    start = time.perf_counter()
    return predict_rows(rows), time.perf_counter() - start


def _predictor():
    """One worker process for the predictions (spawned: it inherits no MuJoCo threads)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))


def write_study(study: Study, out: Path, *, executor: str = "local", command: str = "jointlab boundaries",
                echo: Callable[[str], None] = print) -> list[dict[str, Any]]:
    """Predict and measure every row of ``study``, write the outputs under ``out``; the rows of
    boundaries.json."""
    from jointlab.io.outputs import atomic_write_text, write_json
    from jointlab.provenance import source_commit

    commit = source_commit()
    start = time.perf_counter()
    # the predictions (python-control: its import alone takes seconds) run in a process of their
    # own while this one measures: the linear model and MuJoCo's batches use both cores
    with _predictor() as pool:
        future = pool.submit(_timed_predictions, study.rows)
        progress = Progress()
        measured = measure_rows(study.rows, executor=executor, progress=progress)
        echo(f"{study.name}: bracketed in {progress.steps} steps, {progress.trials} runs as {progress.batches} batches "
             f"({progress.batch_seconds:.1f} s)")
        predicted, predict_s = future.result()
    echo(f"{study.name}: {len(study.rows)} rows predicted in {predict_s:.1f} s (beside the runs)")
    rows = []
    for row, p, m in zip(study.rows, predicted, measured):
        stable = _bracket_file(out, row, m.stable_value if m.found else None, "stable", commit)
        unstable = _bracket_file(out, row, m.unstable_value if m.found else None, "unstable", commit)
        rows.append(json_row(row, p, m, stable, unstable))
    wall = time.perf_counter() - start
    cost = {"trials": progress.trials, "steps": progress.steps, "batches": progress.batches,
            "largest_batch": max(progress.sizes, default=0), "wall_s": wall, "batch_s": progress.batch_seconds,
            "predict_s": predict_s}
    write_json(out / "boundaries.json", rows)
    write_json(out / "cost.json", {**cost, "commit": commit, "command": command, "executor": executor})
    figure(rows, out / "boundaries.png")
    atomic_write_text(out / "boundaries.md", markdown(rows, command=command, commit=commit, measured=cost))
    return rows
