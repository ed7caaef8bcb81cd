"""The report page's interactive parts, driven in headless Chromium through the DevTools protocol
(``--remote-debugging-pipe``: JSON messages over two pipes, no WebSocket client needed;
:class:`jointlab.bench.browser.Browser`, which the bench's page.browser_cpu row uses too).

The folder is made by the project's commands (``jointlab run regulation`` of fbl, pd and pp, its
videos at a small size, ``jointlab report``). Checked: an experiment's time series are one plotly
figure in the DOM (a group of subplots per quantity, every time axis linked), drawn by the
vendored plotly.js basic bundle (a version the page was written for; every trace type the page
draws is one the bundle registers); every request the page makes is a ``file://`` inside the folder; a video's time moves every
plot's cursor and a click on a plot seeks every video; a legend click hides a controller in
every panel; the table re-ranks and re-bases; fbl's motor torque, three orders above the 2R's
100 N·m drive class, is flagged in the table and on the plot; a folder with a corrupt CSV gets a
marked gap, not a traceback; the page reads well in a 1280×900 screenshot.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import time
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pytest
from PIL import Image

from jointlab.bench.browser import Browser, chromium_path
from jointlab.errors import ConfigError
from jointlab.viz.page import assets, drives
from jointlab.viz.page.script import SCRIPT
from jointlab.viz.page.series import BUCKETS, FULL_ROWS, RunSeries, thin_rows
from jointlab.viz.report import report_html, write_report

VENDOR = Path(assets.__file__).resolve().parent / "vendor"
CHROMIUM = chromium_path()
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium not found on PATH as 'chromium' "
                                    "(Debian: apt-get install chromium; .ci/run installs it)")


def jointlab(*args: str, cwd: Path) -> None:
    env = dict(os.environ, MPLBACKEND="Agg", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    proc = subprocess.run([sys.executable, "-m", "jointlab.cli.main", *args], capture_output=True, text=True, cwd=cwd, env=env)
    assert proc.returncode == 0, proc.stderr


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("page")
    out = root / "out"
    jointlab("run", "regulation", "--out", str(out), "--no-video", "--controllers", "fbl,pd,pp", cwd=root)
    jointlab("video", str(out / "regulation"), "--size", "160x120", "--fps", "10", cwd=root)
    jointlab("report", str(out), cwd=root)
    return out


@pytest.fixture
def browser(tmp_path):
    b = Browser(tmp_path / "profile")
    yield b
    b.close()


RENDER = "jointlab.renderAll().then(() => document.querySelectorAll('.tsplot.js-plotly-plot').length)"


# --- without a browser -------------------------------------------------------------------------------------
class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.links: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.links += [v for k, v in attrs if k in ("src", "href") and v is not None]


def test_every_link_is_relative_inside_the_folder_and_the_scripts_are_bundled(folder):
    page = (folder / "index.html").read_text()
    parser = _Links()
    parser.feed(page)
    files = [link for link in parser.links if not link.startswith("#")]
    assert "_page/plotly-basic.min.js" in files and "_page/data-regulation.js" in files and "_page/page.js" in files
    for link in files:
        assert "://" not in link and not link.startswith("/") and ".." not in link, link
        assert (folder / unquote(link)).is_file(), link
    bundled = (folder / "_page" / "plotly-basic.min.js").read_bytes()
    assert bundled == (VENDOR / "plotly-basic.min.js").read_bytes()  # the vendored basic bundle, as shipped
    assert 1_000_000 < len(bundled) < 2_000_000 and b"plotly.js (basic - minified)" in bundled[:200]  # not a loader
    assert not (folder / "_page" / "plotly.min.js").exists()  # the full bundle (4.8 MB) is not written


def test_the_vendored_bundle_is_a_version_the_page_was_written_for_with_its_origin_and_licence():
    version = assets.bundle_version(VENDOR / "plotly-basic.min.js")
    assert version in assets.PLOTLY_VERSIONS
    readme = (VENDOR / "README.md").read_text()
    digest = hashlib.sha256((VENDOR / "plotly-basic.min.js").read_bytes()).hexdigest()
    assert digest in readme and "npm pack plotly.js-basic-dist-min@" in readme and f"**{version}**" in readme
    licence = (VENDOR / "LICENSE.plotly.txt").read_text()
    assert licence.startswith("MIT License") and "Plotly" in licence
    assert assets.plotly_source().resolve() == VENDOR / "plotly-basic.min.js"  # what the page copies


def test_bundle_version_refuses_a_file_that_is_not_the_basic_bundle(tmp_path):
    full = tmp_path / "plotly.min.js"
    full.write_text("/**\n* plotly.js v4.1.1\n* Copyright 2012-2026, Plotly, Inc.\n*/\n")  # the full bundle's header
    with pytest.raises(ConfigError, match=r"plotly\.min\.js: no 'plotly\.js \(basic - minified\) vX\.Y\.Z' comment"):
        assets.bundle_version(full)


def script_trace_types() -> set[str]:
    """Every ``type: "..."`` the page's script gives a trace (plotly's trace objects are the only
    objects it gives a ``type``)."""
    return set(re.findall(r'\btype:\s*"(\w+)"', SCRIPT))


def test_every_trace_type_the_page_draws_is_one_the_basic_bundle_registers():
    used = script_trace_types()
    assert "scatter" in used  # the regex finds the traces the script draws
    assert used <= set(assets.BASIC_TRACES), f"{used - set(assets.BASIC_TRACES)} need a bundle beyond plotly.js basic"


def test_a_full_bundle_left_by_an_earlier_page_is_removed(folder, tmp_path):
    again = tmp_path / "again"
    shutil.copytree(folder, again)
    (again / "_page" / "plotly.min.js").write_text("/* the full bundle an earlier page loaded */")
    write_report(again)
    assert not (again / "_page" / "plotly.min.js").exists() and (again / "_page" / "plotly-basic.min.js").is_file()
    assert "plotly.min.js" not in (again / "index.html").read_text()


def test_fbl_motor_peak_is_flagged_against_the_2r_drive_class(folder):
    page = (folder / "index.html").read_text()
    row = page[page.index('<tr data-name="fbl"'):]
    row = row[:row.index("</tr>")]
    assert 'class="num over"' in row and "× drive" in row
    # the summary's peak against the drive class: at least a thousand times its 100 N·m
    summary = (folder / "regulation" / "summary.csv").read_text().splitlines()
    header = summary[0].split(",")
    fbl = dict(zip(header, next(line for line in summary[1:] if line.startswith("fbl,")).split(",")))
    assert float(fbl["peak_torque"]) / drives.CLASSES["2R"]["torque"][0] > 1e3
    assert "settling time to 1 mrad [s]" in page  # fbl settles: the column stays, with its band


def test_drive_classes_are_the_presets_values():
    from jointlab.arm.params import ArmParams
    from jointlab.paths import MODELS_DIR
    from jointlab.plant.presets import preset

    two = preset("realistic", arm=ArmParams()).values
    assert tuple(np.broadcast_to(two["torque_limit"].value, 2)) == drives.CLASSES["2R"]["torque"]
    assert tuple(np.broadcast_to(two["speed_limit"].value, 2)) == drives.CLASSES["2R"]["speed"]
    iiwa = preset("realistic", mjcf=MODELS_DIR / "iiwa14.xml").values
    assert tuple(iiwa["torque_limit"].value) == drives.CLASSES["iiwa14"]["torque"]
    assert tuple(iiwa["speed_limit"].value) == drives.CLASSES["iiwa14"]["speed"]


def test_thinning_keeps_every_peak_of_a_long_run():
    rows = 50 * FULL_ROWS
    t = np.arange(rows) * 1e-3
    rng = np.random.default_rng(3)
    q = rng.normal(size=(rows, 2))
    spikes = rng.choice(rows, 7, replace=False)
    q[spikes, 1] = 100.0 + np.arange(7)
    kept = thin_rows(RunSeries(t=t, columns={"q": q}, n=2), ("q",))
    assert len(kept) <= BUCKETS * (2 + 2 * 2) and len(kept) < rows / 10
    assert set(spikes) <= set(kept.tolist()) and kept[0] == 0 and kept[-1] == rows - 1
    assert np.argmin(q[:, 0]) in kept and np.argmax(q[:, 0]) in kept


def test_a_corrupt_or_missing_csv_is_a_marked_gap(folder, tmp_path):
    broken = tmp_path / "broken"
    shutil.copytree(folder, broken)
    (broken / "regulation" / "pd.csv").write_text("t,q1,q2\n0,zero,1\n")
    (broken / "regulation" / "pp.csv").unlink()
    write_report(broken)
    page = (broken / "index.html").read_text()
    assert page.count("Not drawn:") == 2 and "pd.csv: not a table of numbers" in page and "pp.csv: missing" in page
    assert '<tr data-name="pd"' in page  # its row of the table stays, from summary.csv
    data = (broken / "_page" / "data-regulation.js").read_text()
    assert '"name":"fbl"' in data and '"name":"pd"' not in data


def test_a_report_written_again_reuses_its_data_files_and_notices_a_changed_run(folder, tmp_path):
    again = tmp_path / "again"
    shutil.copytree(folder, again)
    write_report(again)
    data = again / "_page" / "data-regulation.js"
    before = data.stat().st_mtime_ns
    write_report(again)
    assert data.stat().st_mtime_ns == before  # unchanged runs: the file stays
    csv = again / "regulation" / "pd.csv"
    csv.write_text(csv.read_text().replace("\n0.001,", "\n0.00100,", 1))
    write_report(again)
    assert data.stat().st_mtime_ns != before


def test_an_assets_folder_that_is_a_link_is_refused_with_one_line(folder, tmp_path, capsys):
    from jointlab.cli.main import main

    other = tmp_path / "elsewhere"
    other.mkdir()
    copy = tmp_path / "copy"
    shutil.copytree(folder / "regulation", copy)
    (copy / "_page").symlink_to(other)
    capsys.readouterr()
    assert main(["report", str(copy)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "_page: is a symbolic link" in err and not any(other.iterdir())


# --- in Chromium -----------------------------------------------------------------------------------------------
@needs_chromium
def test_plots_are_interactive_and_nothing_is_fetched_from_the_network(folder, browser):
    browser.open(folder / "index.html")
    assert browser.js(RENDER) == 1  # one figure of the experiment: positions, errors, torques, motor speeds
    figure = browser.js("""(() => { const gd = document.querySelector('.tsplot');
        const axes = Object.keys(gd.layout).filter(k => /^xaxis\\d+$/.test(k));
        return {axes: axes.length, matched: axes.every(k => gd.layout[k].matches === 'x'),
                titles: gd.layout.annotations.map(a => a.text)}; })()""")
    assert figure["axes"] == 4 * 2 - 1 and figure["matched"]  # 4 panel groups of 2 joints, every time axis linked
    assert [t.split("</b>")[0] for t in figure["titles"]] == ["<b>joint positions q and targets q_d [rad]",
                                                               "<b>tracking errors e = q_d − q [rad]",
                                                               "<b>motor torques τ_m [N·m]", "<b>motor speeds K_r·q̇ [rad/s]"]
    figures = browser.js("""['q', 'e', 'u', 'speed'].map(key => {
        const traces = document.querySelector('.tsplot').data.filter(t => t.meta === key);
        return {key, names: [...new Set(traces.map(t => t.legendgroup))], hover: traces[0].hovertemplate,
                points: traces[0].x.length, axes: [...new Set(traces.map(t => t.yaxis))].length}; })""")
    for fig in figures:
        assert {"fbl", "pd", "pp"} <= set(fig["names"]) and fig["points"] == 2001 and fig["axes"] == 2, fig
    units = {f["key"]: f["hover"] for f in figures}
    assert "rad" in units["q"] and "N·m" in units["u"] and "rad/s" in units["speed"] and " s<br>" in units["e"]
    requests = browser.requests()
    inside = folder.resolve().as_uri() + "/"
    assert requests and all(url.startswith((inside, "data:")) for url in requests), requests  # data: plotly's icons
    assert any(url == inside + "_page/plotly-basic.min.js" for url in requests)
    assert not browser.errors()


@needs_chromium
def test_the_basic_bundle_registers_the_page_s_trace_types_and_draws_them(folder, browser):
    """What the bundle registers (plotly's public ``Plotly.PlotSchema.get().traces``) is the basic
    bundle's list, holds every trace type the page's script uses, and every trace of the drawn
    figure is of one of them."""
    browser.open(folder / "index.html")
    assert browser.js(RENDER) == 1
    registered = set(browser.js("Object.keys(Plotly.PlotSchema.get().traces)"))
    assert registered == set(assets.BASIC_TRACES)
    assert script_trace_types() <= registered
    drawn = set(browser.js("[...new Set(document.querySelector('.tsplot').data.map(t => t.type || 'scatter'))]"))
    assert drawn and drawn <= registered, drawn
    assert browser.js("Plotly.version") in assets.PLOTLY_VERSIONS
    assert not browser.errors()


@needs_chromium
def test_the_torque_plot_shows_the_drive_limit_and_flags_fbl(folder, browser):
    browser.open(folder / "index.html")
    browser.js(RENDER)
    names = browser.js("document.querySelector('.tsplot').data.filter(t => t.meta === 'u').map(t => t.name)")
    assert "fbl ⚠ beyond drive" in names and any(n.startswith("drive limit ±100") for n in names)
    limit = browser.js("document.querySelector('.tsplot').data.filter(t => t.meta === 'u' && t.legendgroup === '__limit')"
                       ".map(t => t.y[0])")
    assert sorted(limit) == [-100.0, -100.0, 100.0, 100.0]
    # the flag is on the plot itself: the torque panels' title names fbl, the drive lines are in the legend
    title = browser.js("document.querySelector('.tsplot').layout.annotations.find(a => a.name === 'title-u').text")
    flagged = sorted({n.split(" ⚠")[0] for n in names if n.endswith("⚠ beyond drive")})
    assert "fbl" in flagged and sorted(title.split("beyond the drive: ")[1].split("<")[0].split(", ")) == flagged
    drawn = browser.js("Array.from(document.querySelectorAll('.tsplot .annotation-text')).map(a => a.textContent)")
    assert any("beyond the drive: fbl" in text for text in drawn)


@needs_chromium
def test_a_video_moves_every_cursor_and_a_click_seeks_every_video(folder, browser):
    browser.open(folder / "index.html")
    browser.js(RENDER)
    cursors = browser.js("""new Promise(done => {
        const v = document.querySelector('video[data-exp="regulation"]');
        v.addEventListener('seeked', () => setTimeout(() => done([jointlab.cursors('regulation'),
                                                                   jointlab.cursorPixels('regulation')]), 300), {once: true});
        v.currentTime = 0.75; })""")
    cursors, before = cursors
    assert len(cursors) == 1 and np.allclose(cursors, 0.75, atol=1e-9)
    times = browser.js("""new Promise(done => {
        const gd = document.querySelector('.tsplot');
        gd.emit('plotly_click', {points: [{x: 1.25}]});
        setTimeout(() => done({videos: Array.from(document.querySelectorAll('video[data-exp="regulation"]'))
                                  .map(v => v.currentTime), cursors: jointlab.cursors('regulation'),
                                pixels: jointlab.cursorPixels('regulation'),
                                width: document.querySelector('.tsplot .nsewdrag').getBoundingClientRect().width}), 300); })""")
    assert len(times["videos"]) == 4 and np.allclose(times["videos"], 1.25, atol=1e-6)  # the grid and each run's
    assert np.allclose(times["cursors"], 1.25, atol=1e-9)
    # the line itself moved right by 0.5 s of the 2 s axis (plotly pads the range by a few per cent)
    moved = np.array(times["pixels"]) - np.array(before)
    assert np.all(moved > 0.2 * times["width"]) and np.all(moved < 0.26 * times["width"]), (moved, times["width"])


@needs_chromium
def test_a_legend_click_hides_a_controller_in_every_panel(folder, browser):
    browser.open(folder / "index.html")
    browser.js(RENDER)
    visible = browser.js("""new Promise(done => {
        const gd = document.querySelector('.tsplot');
        const i = gd.data.findIndex(t => t.legendgroup === 'pd');
        gd.emit('plotly_legendclick', {curveNumber: i, data: gd.data});
        setTimeout(() => done(gd.data.map(t => [t.meta, t.legendgroup, t.visible === undefined ? true : t.visible])), 300); })""")
    hidden = {(key, group) for key, group, v in visible if v == "legendonly"}
    assert {key for key, group in hidden if group == "pd"} == {"q", "e", "u", "speed"}  # pd in every panel
    assert all(group == "pd" for _, group in hidden)  # and nothing else
    assert sum(1 for _, group, _ in visible if group == "pd") == 4 * 2 == len([1 for _, g, v in visible if v == "legendonly"])


@needs_chromium
def test_the_table_reranks_and_rebases_on_the_page(folder, browser):
    browser.open(folder / "index.html")
    table = browser.js("""(() => {
        const box = document.querySelector('div.compare[data-exp="regulation"]');
        const rows = () => Array.from(box.querySelectorAll('tbody tr')).map(tr => [tr.dataset.name,
            tr.querySelector('td.ratio').textContent]);
        const first = rows();
        const base = box.querySelector('select[data-role="baseline"]'); base.value = 'pd';
        base.dispatchEvent(new Event('change'));
        const rebased = rows();
        const metric = box.querySelector('select[data-role="metric"]'); metric.value = 'effort';
        metric.dispatchEvent(new Event('change'));
        return {first, rebased, effort: rows(), head: box.querySelector('th.ratio').textContent}; })()""")
    summary = (folder / "regulation" / "summary.csv").read_text().splitlines()
    header = summary[0].split(",")
    rows = {r[0]: dict(zip(header, r)) for r in (line.split(",") for line in summary[1:])}
    norm = {n: np.hypot(float(r["rms_e1"]), float(r["rms_e2"])) for n, r in rows.items()}
    assert [n for n, _ in table["first"]] == sorted(norm, key=norm.get)
    ratios = {n: float(v) for n, v in table["rebased"]}
    for n in norm:
        assert ratios[n] == pytest.approx(norm[n] / norm["pd"], rel=1e-3)
    effort = {n: float(r["effort"]) for n, r in rows.items()}
    assert [n for n, _ in table["effort"]] == sorted(effort, key=effort.get) and table["head"] == "÷ pd [–]"


@needs_chromium
def test_a_static_figure_opens_full_size_on_click(folder, browser):
    browser.open(folder / "index.html")
    shown = browser.js("""new Promise(done => {
        const a = document.querySelector('a.zoom'); a.click();
        const img = document.querySelector('#lightbox img');
        const check = () => img.complete ? done({hidden: document.getElementById('lightbox').hidden,
            src: img.getAttribute('src'), width: img.naturalWidth, href: a.getAttribute('href')}) : setTimeout(check, 50);
        check(); })""")
    assert not shown["hidden"] and shown["src"] == shown["href"]
    with Image.open(folder / unquote(shown["href"])) as im:
        assert shown["width"] == im.width  # drawn at its own size, not a thumbnail


@needs_chromium
def test_screenshot_at_1280x900_shows_the_table_and_a_drawn_plot(folder, browser, tmp_path):
    browser.open(folder / "index.html")
    browser.js(RENDER)
    time.sleep(0.5)
    shot = tmp_path / "report.png"
    import base64

    shot.write_bytes(base64.b64decode(browser.call("Page.captureScreenshot", session=True, format="png")["data"]))
    image = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    assert image.shape[:2] == (900, 1280)
    # the plots' lines are in the first screen: pixels of fbl's blue and pd's orange
    for hex_colour in ("#0072B2", "#E69F00"):
        rgb = np.array([int(hex_colour[k:k + 2], 16) for k in (1, 3, 5)])
        assert (np.abs(image - rgb).sum(axis=2) < 30).sum() > 200, hex_colour
    if os.environ.get("JOINTLAB_GALLERY"):  # `JOINTLAB_GALLERY=1 pytest tests/test_page.py -k screenshot` updates it
        shutil.copyfile(shot, Path(__file__).resolve().parents[1] / "media" / "report.png")


def test_report_html_reads_but_writes_nothing(folder, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(folder, copy)
    before = sorted((p.relative_to(copy), p.stat().st_mtime_ns) for p in copy.rglob("*"))
    assert "regulation" in report_html(copy)
    assert sorted((p.relative_to(copy), p.stat().st_mtime_ns) for p in copy.rglob("*")) == before


# --- the matplotlib figures: titles that fit, distinct colour-blind-safe colours ---------------------------
def test_a_long_title_fits_inside_every_figure(folder):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.text import Text

    from jointlab.io.runs import load_experiment
    from jointlab.viz.plots import build_figures

    title = "Regulation to q_d = (pi/2, -pi/2), nominal model, with a long description (report 4.2, Figs. 7-8)"
    figures = build_figures(load_experiment(folder / "regulation"), title=title,
                            comparisons=[("fbl_vs_pd", ["fbl", "pd"])])
    for name, fig in figures.items():
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        renderer = canvas.get_renderer()
        texts = [t for t in fig.findobj(Text) if t.get_text() == fig.get_suptitle() and t.get_text()]
        assert texts, name
        box = texts[0].get_window_extent(renderer)
        width, height = fig.bbox.width, fig.bbox.height
        assert box.x0 >= 0 and box.x1 <= width and box.y1 <= height, (name, box, width)
        top_of_axes = max(ax.get_window_extent(renderer).y1 for ax in fig.axes)
        assert box.y0 > top_of_axes, name  # above the axes, not over them
        assert " ".join(fig.get_suptitle().split()).startswith(title[:60])


def test_known_controllers_get_distinct_colours_from_the_safe_palettes():
    from jointlab.viz.plots import CONTROLLER_COLOURS, FALLBACK_COLOURS, colour_for

    okabe_ito = {"#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00", "#CC79A7"}
    tol_muted = {"#CC6677", "#332288", "#DDCC77", "#117733", "#88CCEE", "#882255", "#44AA99", "#999933", "#AA4499"}
    colours = list(CONTROLLER_COLOURS.values())
    assert len(set(colours)) == len(colours) and not set(colours) & set(FALLBACK_COLOURS)
    assert {c for c in colours if c != "#777777"} <= okabe_ito | tol_muted
    shipped_extra = ["pd_stiff", "pp_dr_ff", "pp_dr_meas"]  # labels of the shipped tracking experiment
    assert len({colour_for(n) for n in shipped_extra}) == 3


# --- findings and metadata ------------------------------------------------------------------------------------
def test_the_findings_table_comes_from_claims_json_and_a_corrupt_one_is_a_gap(folder, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(folder, copy)
    records = json.loads((Path(__file__).resolve().parents[1] / "docs" / "claims.json").read_text())
    (copy / "claims.json").write_text(json.dumps(records))
    page = report_html(copy)
    table = page[page.index('<table class="findings">'):]
    table = table[:table.index("</table>")]
    assert table.count("<tr>") == len(records["claims"]) + 1  # the header and one row per claim
    for verdict in records["counts"]:
        assert f">{verdict}</td>" in table.replace("&#x27;", "'")
    parser = _Links()
    parser.feed(table)
    assert parser.links and all((copy / unquote(link)).is_file() and link.startswith("regulation/") for link in parser.links)
    (copy / "claims.json").write_text('{"claims": 3')
    page = report_html(copy)
    assert "claims.json is not a claims record" in page and '<table class="findings">' not in page


def test_metadata_says_values_common_to_every_run_once(folder):
    page = (folder / "index.html").read_text()
    common = page[page.index('<table class="common">'):]
    common = common[:common.index("</table>")]
    meta = page[page.index('<table class="metadata">'):]
    meta = meta[:meta.index("</thead>")]
    for key in ("dt [s]", "duration [s]", "reference"):
        assert f"<td>{key}</td>" in common and f"<th>{key}</th>" not in meta
    assert "<th>gains</th>" in meta and "<th>controller</th>" in meta  # what differs stays a column


# --- jointlab report --claims -------------------------------------------------------------------------------
def _free_evolution(folder: Path, q1) -> None:
    """A free_evolution/zero run written by hand: q1(t) given, q2 = 0, no torque, 10 s at 1 ms."""
    exp = folder / "free_evolution"
    exp.mkdir()
    t = np.arange(0, 10.0005, 1e-3)
    q = np.column_stack([q1(t), 0 * t])
    dq = np.gradient(q, t, axis=0)
    zero = np.zeros_like(q)
    cols = np.column_stack([t, q, dq, zero, zero, -q, zero, zero])
    head = "t,q1,q2,dq1,dq2,qd1,qd2,dqd1,dqd2,e1,e2,u1,u2,tau1,tau2"
    np.savetxt(exp / "zero.csv", cols, delimiter=",", header=head, comments="", fmt="%.12g")
    (exp / "zero.json").write_text(json.dumps({"experiment": "free_evolution", "controller": "zero", "type": "free",
                                               "complete": True}))


def test_report_claims_judges_what_the_folder_holds_and_lists_the_rest(folder, tmp_path, capsys):
    from jointlab.cli.main import main
    from jointlab.experiments.claims import CLAIMS

    copy = tmp_path / "copy"
    shutil.copytree(folder, copy)
    swing = lambda t: -np.pi / 2 + 1.2 * np.cos(2.0 * t) * np.exp(-0.01 * t)  # noqa: E731  - about the hanging pose
    _free_evolution(copy, swing)
    capsys.readouterr()
    assert main(["report", str(copy), "--claims"]) == 0
    out = capsys.readouterr().out
    data = json.loads((copy / "claims-light.json").read_text())
    ids = [c["id"] for c in data["claims"]] + [m["id"] for m in data["not_computable"]]
    assert sorted(ids) == sorted(spec.id for spec in CLAIMS)  # every claim, judged or listed
    f6 = next(c for c in data["claims"] if c["id"] == "F6")
    tail = swing(np.arange(0, 10.0005, 1e-3)[np.arange(0, 10.0005, 1e-3) >= 5.0])
    assert f6["measured"]["q1_low"] == pytest.approx(tail.min(), abs=1e-9)
    assert f6["measured"]["q1_high"] == pytest.approx(tail.max(), abs=1e-9)
    assert f6["verdict"] == "reproduced"  # it swings across -pi/2, centred on it
    why = {m["id"]: m["why"] for m in data["not_computable"]}
    assert "no lqr_study/ experiment folder here" in why["C5a"] and "extra simulations" in why["C1"]
    assert "1 computable here" in out and f"{len(why)} not computable here" in out
    page = (copy / "index.html").read_text()
    assert '<table class="findings">' in page and "Not computable here" in page

    shutil.rmtree(copy / "free_evolution")
    _free_evolution(copy, lambda t: 0.5 + 0 * t)  # resting far from the hanging pose: the claim fails on it
    assert main(["report", str(copy), "--claims"]) == 0
    data = json.loads((copy / "claims-light.json").read_text())
    assert next(c for c in data["claims"] if c["id"] == "F6")["verdict"] == "not reproduced"
