"""The whole-job rows of the benchmark (jointlab.bench.jobs): every row present, with figures.

This runs the quick measurement (about a minute) and checks the rows' shape only: no time is
asserted, a row may be met or missed on any machine.
"""

from __future__ import annotations

import math

import pytest

from jointlab.bench.browser import chromium_path
from jointlab.bench.jobs import job_targets
from jointlab.bench.targets import TARGET_IDS

JOB_IDS = ("cli.help", "cli.missing_file", "cli.malformed_file", "job.reproduce_no_video", "job.video_fps",
           "page.write", "page.plots_cpu", "page.browser_cpu", "run.period.pp", "run.period.fbl")


def _positive(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0


@pytest.fixture(scope="module")
def quick_rows():
    return job_targets(quick=True)


def test_every_job_row_is_present_once(quick_rows) -> None:
    rows, _ = quick_rows
    ids = [r.id for r in rows]
    assert sorted(ids) == sorted(JOB_IDS)
    assert set(JOB_IDS) <= set(TARGET_IDS)


def test_rows_carry_finite_positive_figures(quick_rows) -> None:
    rows, _ = quick_rows
    for row in rows:
        if row.id.startswith("run.period.") and not _positive(row.value):
            # a difference of two whole-process walls can drown in start-up noise in the quick
            # bench's two repeats: then the row says so and is missed, never met
            assert math.isnan(row.value) and "unresolved" in row.note and not row.met, (row.id, row.value, row.note)
            continue
        if row.id == "page.browser_cpu" and chromium_path() is None:  # no headless Chromium: NaN, missed, said
            assert math.isnan(row.value) and "Chromium not found" in row.note and not row.met, (row.id, row.note)
            continue
        assert _positive(row.value), (row.id, row.value, row.note, row.measured)
        assert _positive(row.limit)
        numbers = [v for key, v in row.measured.items() if isinstance(v, float)
                   # a run.period row's per-period figures are differences of two processes' times,
                   # which noise may push below zero; its walls must be positive
                   and (not row.id.startswith("run.period.") or key.startswith("wall_"))]
        bases = [v for v in row.baseline.values() if isinstance(v, float)]
        assert numbers and all(_positive(v) for v in numbers), (row.id, row.measured)
        assert bases and all(_positive(v) for v in bases), (row.id, row.baseline)
        assert row.note
        assert (row.profile is None) == row.met
        assert row.to_dict()["id"] == row.id


def test_bad_input_exits_with_code_2(quick_rows) -> None:
    rows, _ = quick_rows
    by_id = {r.id: r for r in rows}
    assert by_id["cli.help"].measured["exit"] == [0]
    assert by_id["cli.missing_file"].measured["exit"] == [2]
    assert by_id["cli.malformed_file"].measured["exit"] == [2]


def test_jobs_table_rows(quick_rows) -> None:
    _, jobs = quick_rows
    assert jobs
    for job in jobs:
        assert {"job", "command", "wall_s", "exit"} <= set(job)
        assert _positive(job["wall_s"])
    assert any(job.get("video_frames", 0) > 0 for job in jobs)
