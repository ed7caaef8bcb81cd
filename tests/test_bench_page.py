"""The report page's benchmark rows (jointlab.bench.page) on a small run folder made by ``jointlab
run`` (the bench's 0.5 s tracking file, fbl and pp): both rows are there with finite figures and
the keys the report renders, the two sides of page.plots_cpu draw the same runs, and clearing the
page touches nothing but the page. No time value is asserted: a row may be met or missed.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from jointlab.bench import page as bench_page
from jointlab.bench.browser import chromium_path
from jointlab.bench.suite import _targets_markdown, Report
from jointlab.bench.targets import TARGET_IDS
from jointlab.paths import EXPERIMENTS_DIR

PAGE_IDS = ("page.write", "page.plots_cpu", "page.browser_cpu")
needs_chromium = pytest.mark.skipif(chromium_path() is None, reason="headless Chromium not found on PATH as 'chromium' "
                                    "(Debian: apt-get install chromium)")


def _finite_positive(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("bench-page")
    out = root / "out"
    env = dict(os.environ, MPLBACKEND="Agg", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    proc = subprocess.run([sys.executable, "-m", "jointlab.cli.main", "run", str(EXPERIMENTS_DIR / "bench" / "run_0_5s.toml"),
                           "--no-video", "--out", str(out)], capture_output=True, text=True, cwd=root, env=env)
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.fixture(scope="module")
def rows(folder):
    jobs: list[dict] = []
    got = bench_page.page_targets({"out": str(folder), "quick": True}, jobs=jobs)
    return got, jobs


def test_both_rows_are_registered_and_carry_finite_figures(rows, folder):
    got, jobs = rows
    assert [r.id for r in got] == list(PAGE_IDS)
    assert set(PAGE_IDS) <= set(TARGET_IDS)
    for row in got:
        if row.id == "page.browser_cpu" and chromium_path() is None:
            assert math.isnan(row.value) and not row.met and "Chromium not found" in row.note
            continue
        assert _finite_positive(row.value), (row.id, row.value, row.note)
        assert row.limit == 1.0 and row.sense == "<="
        assert row.met == (row.value <= row.limit)
        assert (row.profile is None) == row.met
        assert "quick" in row.note  # it says the folder is not a reproduce folder
        floats = [v for v in row.measured.values() if isinstance(v, float)]
        assert floats and all(_finite_positive(v) for v in floats), row.measured
        bases = [v for v in row.baseline.values() if isinstance(v, float)]
        assert bases and all(_finite_positive(v) for v in bases), row.baseline
        assert row.to_dict()["id"] == row.id
    write = got[0]
    assert list(write.measured)[:2] == ["ratio_to_import_mujoco", "ratio_spread"]  # ratios first
    assert write.note.startswith("ratio to python -c 'import mujoco'")
    assert write.measured["exit"] == [0]
    assert write.measured["wall_range_s"][0] <= write.value <= write.measured["wall_range_s"][1]
    lo, hi = write.measured["ratio_spread"]
    assert lo <= write.measured["ratio_to_import_mujoco"] <= hi
    assert (folder / "index.html").is_file() and (folder / "_page" / "page.js").is_file()  # the page is left written
    assert len(jobs) == 1 and jobs[0]["exit"] == 0 and jobs[0]["command"].startswith("jointlab report ")
    cpu = got[1]
    assert cpu.measured["experiments"] == 1 and cpu.measured["runs"] == 2
    assert cpu.baseline["figures"] == 3  # positions, errors, torques
    assert 0 < cpu.measured["points_kept"] <= cpu.measured["csv_rows"]
    lo, hi = cpu.measured["ratio_spread"]
    assert lo <= cpu.value <= hi


def test_the_rows_render_in_the_benchmark_markdown(rows):
    got, _ = rows
    report = Report(machine={})
    report.targets = [r.to_dict() for r in got]
    text = "\n".join(_targets_markdown(report))
    for row in got:
        if math.isfinite(row.value):
            assert f"| {row.id} | {row.goal} | {row.value:.2f} | <= 1 |" in text
        else:
            assert f"| {row.id} | {row.goal} |" in text


def test_plots_cpu_measures_the_same_runs_on_both_sides(folder):
    figures = {p: p.stat().st_mtime_ns for p in (folder / "run_0_5s" / "plots").glob("*.png")}
    got = bench_page.plots_cpu(folder, repeats=2)
    assert len(got["page"]) == len(got["png"]) == len(got["ratios"]) == 2
    stems = sorted(p.stem for p in (folder / "run_0_5s").glob("*.csv") if p.name != "summary.csv")
    for page, png in zip(got["page"], got["png"]):
        assert page["runs"] == png["runs"] == {"run_0_5s": page["runs"]["run_0_5s"]}
        assert sorted(page["runs"]["run_0_5s"]) == stems == ["fbl", "pp"]
        assert _finite_positive(page["cpu_s"]) and _finite_positive(png["cpu_s"])
        assert page["rows"] == 2 * 501  # 0.5 s at 1 ms, both ends included, for each run
    assert all(_finite_positive(r) for r in got["ratios"])
    assert figures and {p: p.stat().st_mtime_ns for p in figures} == figures  # drawn into a scratch folder only


def test_sides_that_draw_different_runs_mark_the_row_missed(folder, tmp_path, monkeypatch):
    real = bench_page.png_side

    def one_run_short(f, scratch):
        out = real(f, scratch)
        out["runs"] = {k: v[:-1] for k, v in out["runs"].items()}
        return out

    monkeypatch.setattr(bench_page, "png_side", one_run_short)
    row = bench_page.plots_cpu_target(folder, repeats=1, scope="test")
    assert math.isnan(row.value) and not row.met and "different runs" in row.note


def test_clear_page_removes_the_page_only(folder, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(folder, copy)
    (copy / "index.html").write_text("page")
    (copy / "_page").mkdir(exist_ok=True)
    (copy / "_page" / "data-x.js").write_text("x")
    before = sorted(p.relative_to(copy) for p in copy.rglob("*") if "_page" not in p.parts and p.name != "index.html")
    bench_page.clear_page(copy)
    assert not (copy / "index.html").exists() and not (copy / "_page").exists()
    assert sorted(p.relative_to(copy) for p in copy.rglob("*")) == before


@needs_chromium
def test_browser_cpu_measures_both_sides_in_chromium_on_the_same_runs(folder):
    got = bench_page.browser_cpu(folder, repeats=1)
    assert len(got["page"]) == len(got["png"]) == len(got["ratios"]) == len(got["thread_ratios"]) == 1
    page, png = got["page"][0], got["png"][0]
    assert page["runs"] == png["runs"] and sorted(page["runs"]["run_0_5s"]) == ["fbl", "pp"]
    drawn = page["browser"]
    assert drawn["count"] == drawn["expected"] >= 1 and drawn["errors"] == 0  # every plot of the page drawn
    shown = png["browser"]
    assert shown["count"] == shown["expected"] == png["figures"] == 3 and shown["errors"] == 0  # every PNG decoded
    for side in (drawn, shown):
        assert 0 < side["load_task_s"] <= side["task_s"] and 0 < side["load_thread_s"] <= side["thread_s"], side
        for key in ("script_s", "layout_s", "style_s", "renderer_s", "cpu_s"):
            assert math.isfinite(side[key]) and side[key] >= 0, (key, side)
    assert all(_finite_positive(r) for r in got["ratios"] + got["thread_ratios"] + got["task_ratios"])
    # each ratio is the two sides' totals, Python CPU plus the browser's figure; the value's is every process's CPU
    assert bench_page.MEASURES["ratios"] == "cpu_s"
    for key, measure in bench_page.MEASURES.items():
        assert got[key][0] == pytest.approx((page["cpu_s"] + drawn[measure]) / (png["cpu_s"] + shown[measure]), rel=1e-12)


@needs_chromium
def test_browser_cpu_row_has_its_keys(folder):
    row = bench_page.browser_cpu_target(folder, repeats=1, scope="test")
    assert row.id == "page.browser_cpu" and row.limit == 1.0 and row.sense == "<="
    assert _finite_positive(row.value) and row.met == (row.value <= 1.0), row.note
    for key in ("total_s", "python_cpu_s", "browser_thread_cpu_s", "browser_load_thread_cpu_s", "browser_task_s",
                "browser_renderer_cpu_s", "browser_all_processes_cpu_s"):
        assert _finite_positive(row.measured[key]) and _finite_positive(row.baseline[key]), key
    for side in (row.measured, row.baseline):
        assert side["total_s"] == pytest.approx(side["python_cpu_s"] + side["browser_all_processes_cpu_s"])
        # every Chromium process's CPU holds the renderer main thread's (/proc counts in 10 ms ticks, per process)
        assert side["browser_all_processes_cpu_s"] >= side["browser_thread_cpu_s"] - 0.05, side
    assert _finite_positive(row.measured["task_time_ratio"]) and _finite_positive(row.measured["main_thread_ratio"])
    assert row.baseline["figures"] == 3 and row.measured["plots"] >= 1
    lo, hi = row.measured["ratio_spread"]
    assert lo <= row.value <= hi and "ThreadTime" in row.note and "TaskDuration" in row.note
    assert "every Chromium process" in row.goal and "every Chromium process" in row.note


def test_browser_cpu_without_chromium_is_a_nan_row_with_a_note(folder, tmp_path):
    missing = tmp_path / "no-such-chromium"
    row = bench_page.browser_cpu_target(folder, repeats=1, scope="test", executable=str(missing))
    assert math.isnan(row.value) and not row.met
    assert "Chromium not found" in row.note and str(missing) in row.note and row.profile.startswith("not measured")


def test_the_png_page_shows_the_pngs_in_place_of_the_plots(folder, tmp_path):
    from jointlab.viz.report import write_report

    write_report(folder)
    page = (folder / "index.html").read_text()
    pngs = [tmp_path / f"e0-{stem}.png" for stem in ("positions", "errors", "torques")]
    shown = bench_page.png_page(page, folder, {folder / "run_0_5s": pngs})
    assert 'class="tsplot"' in page and 'class="tsplot"' not in shown
    assert "plotly-basic.min.js" in page and "plotly-basic.min.js" not in shown and "plotly.min.js" not in shown
    assert "data-run_0_5s.js" not in shown and "_page/page.js" in shown
    assert [p.resolve().as_uri() in shown for p in pngs] == [True] * 3
    assert f'<base href="{folder.resolve().as_uri()}/">' in shown
    with pytest.raises(ValueError, match="no interactive figures"):
        bench_page.png_page(page.replace('class="tsplot"', 'class="other"'), folder, {folder / "run_0_5s": pngs})
