"""The report page's target rows (issue 22, item 5): "the report page written in <= 1 s for a
reproduce folder" and "interactive plots must not cost more CPU than the PNGs they replace" (in
Python: page.plots_cpu; with the browser's part: page.browser_cpu).

``page.write``
    Wall seconds of ``jointlab report DIR`` as a process, from scratch (the page's own output,
    ``DIR/index.html`` and ``DIR/_page/``, removed before each repeat, so no data file is reused),
    the median of a few repeats. The bound is absolute (1.0 s) because the issue states it so,
    and therefore machine-dependent: each repeat is paired with ``python -c "import mujoco"``
    started just before it, and the row gives that ratio first.

``page.plots_cpu``
    CPU seconds (``time.process_time``, this process) the page spends making its interactive
    plots' data from the folder (:func:`page_side`: each experiment's run CSVs read, thinned and
    packed, the drive flags drawn on the plots, the data files written as ``jointlab report``
    writes them), against the CPU seconds of drawing the static PNG figures those plots replace
    (:func:`png_side`: ``positions``, ``errors`` and ``torques`` of every experiment, read from the
    same CSVs and saved as ``plot_directory`` saves them). Both sides work on the same runs, into a
    scratch folder, alternately, after one untimed warm-up of each (imports, fonts); the value is
    the median of the per-repeat ratios page / PNG. The page's extra motor-speed panel is counted
    on its side; the viewer's browser drawing the plots is on neither side (nor is decoding the
    PNGs).

``page.browser_cpu``
    The same two sides with the browser's part added, where the interactive plots cost most
    (:func:`browser_cpu`): the page's plot data (:func:`page_side`'s CPU) plus the CPU of every
    process of headless Chromium (``/proc``: the browser process, the renderer's main thread and
    its raster and image-decoding threads, the GPU process; the most complete CPU a reader's
    machine spends) loading ``index.html`` and drawing every interactive plot
    (``jointlab.renderAll()``, the worst case: a reader pays for the plots scrolled to), against
    the PNGs (:func:`png_side`'s CPU) plus the CPU of every Chromium process loading the same page
    with those PNGs in place of the plots and no plotly.js (:func:`png_page`) and decoding every
    one. A new Chromium and an empty profile per side; the sides alternated, median of the
    per-repeat ratios. The renderer main thread's CPU alone (DevTools ``Performance.getMetrics``
    ThreadTime) and its task time (TaskDuration, wall time of its tasks, which grows with waiting
    for a core on a loaded machine) give the row's two secondary ratios. Without Chromium the row
    is NaN, missed, and says so (:mod:`jointlab.bench.browser` needs nothing else: DevTools over
    pipes, no WebSocket).

Nothing here asserts a time.
"""

from __future__ import annotations

import base64
import math
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from jointlab.bench.jobs import _jointlab_command, _machine, _median_job, _process, _spread, _top_imports
from jointlab.bench.targets import Target, target

#: The bound of page.write [s] (absolute, as issue 22 states it) and of page.plots_cpu (a ratio).
WRITE_BOUND_S = 1.0
PLOTS_BOUND = 1.0
#: The in-process baseline page.write is paired with.
BASELINE_ARGV = (sys.executable, "-c", "import mujoco")


def clear_page(folder: str | Path) -> None:
    """Remove what ``jointlab report`` writes into ``folder`` (``index.html`` and ``_page/``), so
    that the next report is written from scratch. Only those two names are touched."""
    from jointlab.viz.page.assets import ASSETS
    from jointlab.viz.report import INDEX

    folder = Path(folder)
    assets = folder / ASSETS
    if assets.is_dir() and not assets.is_symlink():
        shutil.rmtree(assets)
    (folder / INDEX).unlink(missing_ok=True)


# --- the two sides of page.plots_cpu --------------------------------------------------------------
def page_side(folder: str | Path, scratch: str | Path) -> dict[str, Any]:
    """The page's interactive-plot data of every experiment of ``folder``, made as ``jointlab
    report`` makes it (the CSVs read, thinned, packed; the drive flags; the data and meta files
    written, here under ``scratch/_page``). Returns ``{"cpu_s": CPU seconds, "runs": {experiment:
    [run names drawn]}, "rows": CSV rows read, "points": rows kept for the screen, "bytes": data
    files' size}``."""
    from jointlab.viz.page.assets import ASSETS, write_assets
    from jointlab.viz.page.experiment import _compute
    from jointlab.viz.plots import colour_for
    from jointlab.viz.report import _inside, _run_metadata, experiment_dirs

    root, scratch = Path(folder), Path(scratch)
    t0 = time.process_time()
    data: dict[str, tuple[dict, dict]] = {}
    names: dict[str, list[str]] = {}
    drawn: list[Path] = []
    for k, exp_dir in enumerate(experiment_dirs(root)):
        runs = _run_metadata(exp_dir)
        payload, meta = _compute(exp_dir, root, [r["_name"] for r in runs], {r["_name"]: r for r in runs},
                                 colour=colour_for, inside=_inside)
        if payload is not None:
            data[f"e{k}"] = (payload, meta)
            names[exp_dir.name] = [r["name"] for r in payload["runs"]]
            drawn.append(exp_dir)
    write_assets(scratch, data)
    cpu = time.process_time() - t0
    points = sum(len(base64.b64decode(run["data"]["t"])) // 4 for payload, _ in data.values() for run in payload["runs"])
    rows = sum(_rows(exp_dir / f"{name}.csv") for exp_dir, run_names in zip(drawn, names.values()) for name in run_names)
    size = sum(p.stat().st_size for p in (scratch / ASSETS).glob("data-*.js"))
    return {"cpu_s": cpu, "runs": names, "rows": rows, "points": points, "bytes": size}


def _rows(path: Path) -> int:
    """Data rows of the CSV at ``path`` (its lines less the header)."""
    with open(path, "rb") as fh:
        return max(0, sum(1 for _ in fh) - 1)


def png_side(folder: str | Path, scratch: str | Path) -> dict[str, Any]:
    """The static figures the page's plots replace (``viz.page.experiment.REPLACED``: positions,
    errors, torques) of every experiment of ``folder``, drawn from the same CSVs as
    ``plot_directory`` draws them (its title and comparison groups from ``plots.json``, each figure
    saved as PNG before the next is drawn), into ``scratch``. Returns ``{"cpu_s": CPU seconds,
    "runs": {experiment: [run names drawn]}, "figures": count, "files": {experiment folder: [PNG
    paths]}}``."""
    from jointlab.io.runs import load_runs
    from jointlab.viz.page.experiment import REPLACED
    from jointlab.viz.plots import figure_plan, read_plot_config, save_figure
    from jointlab.viz.report import experiment_dirs

    root, scratch = Path(folder), Path(scratch)
    t0 = time.process_time()
    names: dict[str, list[str]] = {}
    files: dict[Path, list[Path]] = {}
    figures = 0
    for k, exp_dir in enumerate(experiment_dirs(root)):
        runs, _ = load_runs(exp_dir)
        title, comparisons = read_plot_config(exp_dir)
        plan = figure_plan(runs, title=title, comparisons=comparisons, reuse=True)
        for stem in REPLACED:
            if stem in plan:
                save_figure(plan[stem](), scratch / f"e{k}-{stem}.png", "png")
                figures += 1
                files.setdefault(exp_dir, []).append(scratch / f"e{k}-{stem}.png")
        names[exp_dir.name] = list(runs)
    return {"cpu_s": time.process_time() - t0, "runs": names, "figures": figures, "files": files}


def plots_cpu(folder: str | Path, *, repeats: int) -> dict[str, Any]:
    """:func:`page_side` and :func:`png_side` of ``folder``, ``repeats`` times alternately (the
    order swapped each repeat) after one untimed warm-up of each, in this process. Returns
    ``{"page": [side dicts], "png": [side dicts], "ratios": [page / png per repeat]}``."""
    out: dict[str, list] = {"page": [], "png": [], "ratios": []}
    with tempfile.TemporaryDirectory(prefix="jointlab-bench-page-") as scratch:
        page_dir, png_dir = Path(scratch) / "page", Path(scratch) / "png"
        page_dir.mkdir()
        png_dir.mkdir()
        page_side(folder, page_dir)  # warm-up: imports, plotly.js copied once into the scratch page
        png_side(folder, png_dir)  # warm-up: matplotlib, fonts, the mathtext parser
        for k in range(repeats):
            sides = (("page", page_side, page_dir), ("png", png_side, png_dir))
            for key, side, where in (sides if k % 2 == 0 else sides[::-1]):
                out[key].append(side(folder, where))
            page, png = out["page"][-1]["cpu_s"], out["png"][-1]["cpu_s"]
            out["ratios"].append(page / png if png > 0 else math.nan)
    return out


# --- page.browser_cpu: the same two sides, with the browser's part ---------------------------------------
#: What the browser is asked on each side, evaluated after the load event: [done, expected] (plots
#: drawn of the page's plots; PNGs decoded of those shown). Both wait for two frames after the work
#: so that its layout and paint are in the measurement.
_FRAMES = "new Promise(done => requestAnimationFrame(() => requestAnimationFrame(() => done(n))))"
RENDER_ALL = ("jointlab.renderAll().then(() => { const n = [document.querySelectorAll('.tsplot.js-plotly-plot').length, "
              f"document.querySelectorAll('.tsplot').length]; return {_FRAMES}; }})")
DECODE_ALL = ("Promise.all(Array.from(document.querySelectorAll('img[data-bench]')).map(i => i.decode().then(() => 1, () => 0)))"
              f".then(ok => {{ const n = [ok.reduce((a, b) => a + b, 0), ok.length]; return {_FRAMES}; }})")
_TS_GROUP = r'(?:<figure class="ts">(?:(?!</figure>).)*?<div class="tsplot" data-exp="{anchor}"[^>]*></div></figure>)+'
#: The page's plotting scripts (plotly.js, the basic bundle or the full one of earlier pages, and the data files).
_PLOT_SCRIPTS = r'<script src="_page/(?:plotly-basic\.min|plotly\.min|data-[^"]*)\.js"></script>'


def experiment_anchors(folder: str | Path) -> dict[Path, str]:
    """Each experiment folder of ``folder`` -> the anchor its section has on the report page (the
    order and rule of :func:`jointlab.viz.report.report_html`)."""
    from jointlab.viz.report import _anchor, experiment_dirs

    root = Path(folder)
    used: set[str] = {"reproduction", "findings", "lightbox"}
    return {d: _anchor(d.name if d != root else (root.resolve().name or "experiment"), used) for d in experiment_dirs(root)}


def png_page(page_html: str, folder: str | Path, files: dict[Path, list[Path]]) -> str:
    """The report page ``page_html`` of ``folder`` as it would be without interactive plots: each
    experiment's interactive figures replaced by the PNG figures ``files`` holds for it (shown at the
    column's width, loaded eagerly), plotly.js and the data files not loaded (the page's own script
    stays: the tables, the lightbox), the other links resolved against ``folder`` (a ``<base>``),
    so the page can be written anywhere. ValueError if an experiment of ``files`` has no
    interactive figures on the page."""
    import html
    import re

    anchors = experiment_anchors(folder)
    base = Path(folder).resolve().as_uri() + "/"
    out = page_html.replace("<head>", f'<head><base href="{html.escape(base, quote=True)}">', 1)
    for exp_dir, pngs in files.items():
        anchor = anchors.get(exp_dir)
        imgs = "".join(f'<figure class="ts"><img data-bench="1" src="{html.escape(p.resolve().as_uri(), quote=True)}" '
                       f'alt="{html.escape(p.stem, quote=True)}" style="width:100%;height:auto"></figure>' for p in pngs)
        out, count = re.subn(_TS_GROUP.format(anchor=re.escape(html.escape(anchor or "", quote=True))),
                             lambda _m: imgs, out, count=1)
        if anchor is None or count != 1:
            raise ValueError(f"{exp_dir}: no interactive figures on the page to put its PNGs in place of")
    return re.sub(_PLOT_SCRIPTS, "", out)


def browser_side(page: str | Path, expression: str, *, executable: str | None = None) -> dict[str, Any]:
    """Load ``page`` in a new headless Chromium (a new, empty profile) and evaluate ``expression``
    (a promise of [done, expected] counts) after its load event. Returns, from navigation to the
    end (DevTools ``Performance.getMetrics`` of the page, in seconds): ``"thread_s"``, the CPU time
    of the renderer's main thread (ThreadTime), and ``"load_thread_s"`` of it up to the load event;
    ``"task_s"`` / ``"load_task_s"``, the same thread's task time (TaskDuration: wall time of its
    tasks, which includes waiting for a core on a busy machine); ``"renderer_s"``, the renderer
    process's CPU (ProcessTime: raster and image decoding threads too); ``"script_s"``,
    ``"layout_s"``, ``"style_s"``, the main thread's script, layout and style shares; ``"cpu_s"``,
    the CPU of every Chromium process over the same span (/proc: GPU process, browser process too);
    ``"count"``, ``"expected"``, the expression's two counts; ``"errors"``, uncaught JavaScript
    exceptions."""
    from jointlab.bench.browser import Browser

    with tempfile.TemporaryDirectory(prefix="jointlab-bench-chromium-") as profile:
        with Browser(Path(profile), executable=executable) as b:
            m0, c0 = b.metrics(), b.cpu_s()
            b.open(Path(page))
            m1 = b.metrics()
            count, expected = b.js(expression)
            m2, c2 = b.metrics(), b.cpu_s()
            errors = len(b.errors())
    d = lambda key, a=m2: a.get(key, 0.0) - m0.get(key, 0.0)  # noqa: E731
    return {"thread_s": d("ThreadTime"), "load_thread_s": d("ThreadTime", m1), "task_s": d("TaskDuration"),
            "load_task_s": d("TaskDuration", m1), "renderer_s": d("ProcessTime"), "script_s": d("ScriptDuration"),
            "layout_s": d("LayoutDuration"), "style_s": d("RecalcStyleDuration"), "cpu_s": c2 - c0, "count": count,
            "expected": expected, "errors": errors}


#: The browser measures of page.browser_cpu: ratio key -> the side's browser figure added to its Python CPU
#: ("ratios", the row's value: every Chromium process's CPU; then the main thread's CPU and its task time).
MEASURES = {"ratios": "cpu_s", "thread_ratios": "thread_s", "task_ratios": "task_s"}


def browser_cpu(folder: str | Path, *, repeats: int, executable: str | None = None) -> dict[str, Any]:
    """page.browser_cpu's measurement on ``folder``: the page written (``write_report``, untimed),
    then ``repeats`` times, the order of the two sides swapped each repeat, after one untimed
    warm-up of each: the page side (:func:`page_side`'s CPU, then ``index.html`` loaded and every
    plot drawn, :data:`RENDER_ALL`) and the PNG side (:func:`png_side`'s CPU, then
    :func:`png_page` of the PNGs just drawn loaded and every one decoded, :data:`DECODE_ALL`).
    Returns ``{"page": [...], "png": [...], "ratios": [...], "thread_ratios": [...], "task_ratios":
    [...]}``: each side's dict is its Python side's with ``"browser"`` (:func:`browser_side`'s);
    each ratio, per repeat, is (Python CPU + the browser figure :data:`MEASURES` names) of the page
    over the same of the PNGs (every Chromium process's CPU, main-thread CPU, main-thread task time)."""
    from jointlab.viz.report import INDEX, write_report

    folder = Path(folder)
    write_report(folder)
    out: dict[str, list] = {"page": [], "png": [], **{key: [] for key in MEASURES}}
    with tempfile.TemporaryDirectory(prefix="jointlab-bench-page-") as scratch:
        page_dir, png_dir = Path(scratch) / "page", Path(scratch) / "png"
        page_dir.mkdir()
        png_dir.mkdir()
        index = (folder / INDEX).read_text(encoding="utf-8")

        def page() -> dict[str, Any]:
            side = page_side(folder, page_dir)
            side["browser"] = browser_side(folder / INDEX, RENDER_ALL, executable=executable)
            return side

        def png() -> dict[str, Any]:
            side = png_side(folder, png_dir)
            shown = Path(scratch) / "png.html"
            shown.write_text(png_page(index, folder, side.pop("files")), encoding="utf-8")
            side["browser"] = browser_side(shown, DECODE_ALL, executable=executable)
            return side

        page()  # warm-up: imports, the file cache of plotly.js and the CSVs
        png()  # warm-up: matplotlib, fonts, the mathtext parser
        for k in range(repeats):
            sides = (("page", page), ("png", png))
            for key, side in (sides if k % 2 == 0 else sides[::-1]):
                out[key].append(side())
            a, b = out["page"][-1], out["png"][-1]
            for key, measure in MEASURES.items():
                below = b["cpu_s"] + b["browser"][measure]
                out[key].append((a["cpu_s"] + a["browser"][measure]) / below if below > 0 else math.nan)
    return out

# --- the rows -------------------------------------------------------------------------------------
def page_write_target(folder: str | Path, *, repeats: int, jobs: list[dict], scope: str) -> Target:
    """page.write on ``folder`` (see the module's docstring); the repeat of median wall goes to ``jobs``."""
    folder = Path(folder)
    argv = [*_jointlab_command(), "report", str(folder)]
    tmp = str(folder.parent)
    note = _machine()
    runs, bases = [], []
    for _ in range(repeats):
        bases.append(_process("python -c 'import mujoco'", list(BASELINE_ARGV), tmp=tmp))
        clear_page(folder)
        run = _process("report (from scratch)", argv, tmp=tmp)
        if run["exit"] == 0 and not (folder / "index.html").is_file():
            run.update(exit=1, error="no index.html written")
        runs.append(run)
    exits = sorted({r["exit"] for r in runs})
    walls = [r["wall_s"] for r in runs]
    ratios = [r["wall_s"] / b["wall_s"] for r, b in zip(runs, bases)]
    value = statistics.median(walls) if exits == [0] else math.nan
    job = _median_job(runs)
    jobs.append(job)
    ratio = statistics.median(ratios)
    profile = None
    if not (math.isfinite(value) and value <= WRITE_BOUND_S):
        clear_page(folder)
        profile = _write_profile(folder, argv)
    wrong = "" if exits == [0] else f"; exit codes {exits}, expected [0] (row marked missed)"
    return target(
        "page.write",
        f"jointlab report DIR writes the page from scratch in <= {WRITE_BOUND_S:g} s (wall) for a reproduce folder",
        value, WRITE_BOUND_S,
        measured={"ratio_to_import_mujoco": ratio, "ratio_spread": _spread(ratios), "command": job["command"],
                  "wall_s": value if math.isfinite(value) else statistics.median(walls),
                  "wall_range_s": [min(walls), max(walls)], "cpu_s": statistics.median(r["cpu_s"] for r in runs),
                  "exit": exits},
        baseline={"command": "python -c 'import mujoco'", "wall_s": statistics.median(b["wall_s"] for b in bases)},
        profile=profile,
        note=(f"ratio to python -c 'import mujoco' {ratio:.2f} (per-pair spread {_spread(ratios)[0]:.2f}-"
              f"{_spread(ratios)[1]:.2f}); the bound is absolute seconds because issue 22 states it so, hence "
              f"machine-dependent: read the ratio; {note}; {scope}; index.html and _page/ removed before each run; "
              f"median of {repeats} alternated pairs of processes (wall, start to exit){wrong}"))


def _write_profile(folder: Path, argv: list[str]) -> str:
    """Where page.write's time goes: the heaviest imports of the command, and ``write_report`` from
    scratch in this process (imports already paid) with the share of its plots' data."""
    from jointlab.viz.report import write_report

    imports = _top_imports(argv, str(folder.parent))
    try:
        t0 = time.perf_counter()
        write_report(folder)
        whole = time.perf_counter() - t0
        with tempfile.TemporaryDirectory(prefix="jointlab-bench-page-") as scratch:
            series = page_side(folder, scratch)
    except Exception as exc:  # the folder the row could not write a page for: say why
        return f"{imports}; write_report in the bench's process failed: {str(exc).splitlines()[0] if str(exc) else exc!r}"
    return (f"{imports}; write_report in the bench's process (imports paid) {whole:.2f} s wall, of which the "
            f"plots' data (CSV read, thinning, packing, data files) about {series['cpu_s']:.2f} s CPU")


def plots_cpu_target(folder: str | Path, *, repeats: int, scope: str) -> Target:
    """page.plots_cpu on ``folder`` (see the module's docstring)."""
    note = _machine()
    try:
        got = plots_cpu(folder, repeats=repeats)
    except Exception as exc:  # a folder the bench could not make: the row is missed, with why
        return target("page.plots_cpu", _PLOTS_GOAL, math.nan, PLOTS_BOUND, profile=f"not measured: {exc}",
                      note=f"{note}; {scope}")
    page, png = got["page"], got["png"]
    same = all(a["runs"] == b["runs"] for a, b in zip(page, png))
    ratios = got["ratios"]
    value = statistics.median(ratios) if same else math.nan
    first = page[0]
    runs = sum(len(v) for v in first["runs"].values())
    page_cpu = statistics.median(p["cpu_s"] for p in page)
    png_cpu = statistics.median(p["cpu_s"] for p in png)
    return target(
        "page.plots_cpu", _PLOTS_GOAL, value, PLOTS_BOUND,
        measured={"what": "the page's plot data: CSVs read, thinned and packed, drive flags, data files written "
                          "(panels q with q_d, e, tau_m, motor speed)",
                  "cpu_s": page_cpu, "experiments": len(first["runs"]), "runs": runs,
                  "csv_rows": first["rows"], "points_kept": first["points"], "data_mb": first["bytes"] / 1e6,
                  "ratio_spread": _spread(ratios)},
        baseline={"what": "the PNGs those plots replace: positions, errors, torques of each experiment, from the "
                          "same CSVs, drawn and saved as plot_directory does", "cpu_s": png_cpu,
                  "figures": png[0]["figures"]},
        profile=(f"page {page_cpu:.2f} s CPU against PNGs {png_cpu:.2f} s; it keeps {first['points']} of "
                 f"{first['rows']} rows" if same else "the two sides did not draw the same runs"),
        note=(f"{note}; {scope}; CPU seconds (process_time) in the bench's process, the two sides alternated over "
              f"{repeats} repeats after one warm-up each, median of the per-repeat ratios; the viewer's browser "
              "drawing the plots is on neither side"
              + ("" if same else "; the sides measured different runs (row marked missed)")))


_PLOTS_GOAL = "the page's interactive plots cost no more CPU than the static PNGs they replace (same runs)"


_BROWSER_GOAL = ("the page's interactive plots, made in Python and drawn in headless Chromium, cost no more CPU than "
                 "the static PNGs they replace, drawn and shown in Chromium (same runs; CPU of every Chromium process)")


def browser_cpu_target(folder: str | Path, *, repeats: int, scope: str, executable: str | None = None) -> Target:
    """page.browser_cpu on ``folder`` (see :func:`browser_cpu`): the median over ``repeats`` of
    (Python CPU of the plots' data + every Chromium process's CPU loading the page and drawing every
    plot) / (Python CPU of the PNGs + every Chromium process's CPU loading a page showing them); the
    same ratios with the renderer main thread's CPU and task time in ``measured``. NaN, missed, with
    a note, when Chromium (``executable``, default ``chromium`` on PATH) is not there."""
    from jointlab.bench.browser import EXECUTABLE, chromium_path

    note = _machine()
    if chromium_path(executable) is None:
        name = executable if executable is not None else EXECUTABLE
        return target("page.browser_cpu", _BROWSER_GOAL, math.nan, PLOTS_BOUND,
                      profile=f"not measured: headless Chromium not found ({name!r})",
                      note=(f"not measured: headless Chromium not found ({name!r} is not an executable; Debian: apt-get "
                            f"install chromium); {note}; {scope}"))
    try:
        got = browser_cpu(folder, repeats=repeats, executable=executable)
    except Exception as exc:  # a folder or a browser the bench could not measure: the row is missed, with why
        why = str(exc).splitlines()[0] if str(exc) else repr(exc)
        return target("page.browser_cpu", _BROWSER_GOAL, math.nan, PLOTS_BOUND, profile=f"not measured: {why}",
                      note=f"not measured: {why}; {note}; {scope}")
    page, png = got["page"], got["png"]
    same = all(a["runs"] == b["runs"] for a, b in zip(page, png))
    drawn = all(0 < a["browser"]["count"] == a["browser"]["expected"] for a in page)
    shown = all(b["browser"]["count"] == b["browser"]["expected"] == b["figures"] for b in png)
    errors = sum(a["browser"]["errors"] + b["browser"]["errors"] for a, b in zip(page, png))
    ok = same and drawn and shown and errors == 0
    ratios = got["ratios"]
    value = statistics.median(ratios) if ok else math.nan
    med = lambda side, key: statistics.median(s["browser"][key] for s in side)  # noqa: E731
    page_py, png_py = statistics.median(p["cpu_s"] for p in page), statistics.median(p["cpu_s"] for p in png)
    page_cpu, png_cpu = med(page, "cpu_s"), med(png, "cpu_s")
    page_thread, png_thread = med(page, "thread_s"), med(png, "thread_s")
    page_load, png_load = med(page, "load_thread_s"), med(png, "load_thread_s")
    thread, task = statistics.median(got["thread_ratios"]), statistics.median(got["task_ratios"])
    wrong = []
    if not same:
        wrong.append("the sides measured different runs")
    if not (drawn and shown):
        wrong.append(f"plots drawn {[a['browser']['count'] for a in page]} of {page[0]['browser']['expected']}, PNGs "
                     f"decoded {[b['browser']['count'] for b in png]} of {png[0]['figures']}")
    if errors:
        wrong.append(f"{errors} JavaScript exceptions")

    def browser(side: list[dict]) -> dict[str, float]:
        return {"browser_thread_cpu_s": med(side, "thread_s"), "browser_load_thread_cpu_s": med(side, "load_thread_s"),
                "browser_task_s": med(side, "task_s"), "browser_renderer_cpu_s": med(side, "renderer_s"),
                "browser_all_processes_cpu_s": med(side, "cpu_s")}

    return target(
        "page.browser_cpu", _BROWSER_GOAL, value, PLOTS_BOUND,
        measured={"what": "the page's plot data made in Python (CPU), then index.html loaded in headless Chromium and "
                          "every interactive plot drawn (jointlab.renderAll()), CPU of every Chromium process",
                  "total_s": page_py + page_cpu, "python_cpu_s": page_py, **browser(page),
                  "browser_script_s": med(page, "script_s"), "browser_layout_s": med(page, "layout_s"),
                  "plots": page[0]["browser"]["count"], "ratio_spread": _spread(ratios),
                  "main_thread_ratio": thread, "task_time_ratio": task},
        baseline={"what": "the PNGs those plots replace drawn in Python (CPU), then the same page with those PNGs in "
                          "place of the plots (no plotly.js, no data files) loaded in headless Chromium and every PNG "
                          "decoded, CPU of every Chromium process",
                  "total_s": png_py + png_cpu, "python_cpu_s": png_py, **browser(png), "figures": png[0]["figures"]},
        profile=(f"page {page_py:.2f} s Python + {page_cpu:.2f} s Chromium, all processes ({page_thread:.2f} s on the "
                 f"main thread, of which {page_load:.2f} s to the load event: plotly.js, the data files) against PNGs "
                 f"{png_py:.2f} s Python + {png_cpu:.2f} s Chromium ({png_thread:.2f} s main thread, load "
                 f"{png_load:.2f} s)" if ok else "; ".join(wrong)),
        note=(f"{note}; {scope}; Python CPU (process_time) plus the CPU of every Chromium process (/proc: browser, "
              f"renderer with its raster and image-decoding threads, GPU process; a new headless Chromium and profile "
              f"per side), from navigation until every plot is drawn / every PNG decoded and two frames after; the two "
              f"sides alternated over {repeats} repeats after one warm-up each, median of the per-repeat ratios; with "
              f"the renderer main thread's CPU instead (DevTools Performance.getMetrics ThreadTime): {thread:.2f}; with "
              f"its task time (TaskDuration, wall): {task:.2f}"
              + ("" if ok else "; " + "; ".join(wrong) + " (row marked missed)")))


def page_targets(no_video: dict, *, jobs: list[dict]) -> list[Target]:
    """page.write, page.plots_cpu and page.browser_cpu on the folder of ``jointlab reproduce --no-video`` the bench
    wrote (``no_video["out"]``, from ``jobs._reproduce_target``); under ``quick`` that folder is the
    quick bench's ``jointlab run tracking`` of four controllers instead, and the notes say so."""
    quick = bool(no_video.get("quick"))
    folder = Path(no_video["out"])
    if quick:
        from jointlab.bench.jobs import QUICK_CONTROLLERS

        scope = (f"quick: on the quick bench's `jointlab run tracking --controllers {','.join(QUICK_CONTROLLERS)}` "
                 "folder, not a reproduce folder; the full bench measures reproduce's")
    else:
        scope = "on the bench's `jointlab reproduce --no-video` folder"
    return [page_write_target(folder, repeats=3 if quick else 7, jobs=jobs, scope=scope),
            plots_cpu_target(folder, repeats=2 if quick else 5, scope=scope),
            browser_cpu_target(folder, repeats=2 if quick else 5, scope=scope)]


if __name__ == "__main__":  # pragma: no cover
    # python -m jointlab.bench.page DIR [--json]: the three rows on the run folder DIR (its page is
    # written again from scratch, several times), as the full bench measures them on reproduce's.
    import json

    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    if len(args) != 1 or not Path(args[0]).is_dir():
        print("usage: python -m jointlab.bench.page DIR [--json]  (DIR: a run folder, e.g. jointlab reproduce --out DIR)",
              file=sys.stderr)
        raise SystemExit(2)
    table: list[dict] = []
    scope = f"on {args[0]}"
    found = [page_write_target(args[0], repeats=7, jobs=table, scope=scope), plots_cpu_target(args[0], repeats=5, scope=scope),
             browser_cpu_target(args[0], repeats=5, scope=scope)]
    for row in found:
        print(f"| {row.id} | {row.value:.3g} | {row.sense} {row.limit:g} | {row.verdict} | {row.note} |")
    if "--json" in sys.argv[1:]:
        print(json.dumps([row.to_dict() for row in found], indent=1, default=float))
