"""``jointlab report``: the page of a real run folder, opened in headless Chromium.

The folder is made by the project's commands (``jointlab run`` of two controllers, ``jointlab
video`` at a small size and frame rate), plus a reproduction table with hostile text, a GIF and
an SVG plot. Chromium (Debian's package, on PATH as ``chromium``; ``.ci/run`` installs it) loads
the page from ``file://`` with a virtual-time budget and dumps the DOM after load: the page's own
script has marked each ``<img>`` and ``<video>`` ``data-loaded="1"`` (decoded) or ``"0"``. A copy
with a missing plot and a corrupt video must show ``"0"`` for exactly those, so the mark means what
it says.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pytest
from PIL import Image

from jointlab.viz.report import markdown_html, report_html, write_report

CHROMIUM = shutil.which("chromium")
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None,
    reason="headless Chromium not found on PATH as 'chromium' (Debian: apt-get install chromium; .ci/run installs it); "
           "the page is not checked in a browser",
)

CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync")

HOSTILE = "<script>alert(1)</script> & <b>bold</b>"


def jointlab(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    proc = subprocess.run([sys.executable, "-m", "jointlab.cli.main", *args], capture_output=True, text=True, cwd=cwd, env=env)
    assert proc.returncode == 0, proc.stderr
    return proc


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("report")
    out = root / "out"
    jointlab("run", "regulation", "--out", str(out), "--no-video", "--controllers", "pd,pp", cwd=root)
    jointlab("video", str(out / "regulation"), "--size", "160x120", "--fps", "8", cwd=root)
    exp = out / "regulation"
    # a GIF clip and an SVG plot beside the command's MP4s and PNGs, and a name that needs quoting
    frames = [Image.fromarray(np.full((40, 60, 3), v, np.uint8)) for v in (30, 200)]
    frames[0].save(exp / "videos" / "clip two.gif", save_all=True, append_images=frames[1:], duration=100, loop=0)
    (exp / "plots" / "sketch.svg").write_text('<svg xmlns="http://www.w3.org/2000/svg" width="80" height="40">'
                                              '<rect width="80" height="40" fill="teal"/></svg>\n')
    (out / "reproduction.md").write_text(
        "# Reproduction of the report's findings\n\nEach row is checked.\n\n"
        "| | claim | holds | figure |\n|---|---|---|---|\n"
        f"| 4.2 | fbl settles \\| fast | yes | `regulation/plots/errors.png` |\n"
        f"| 4.3 | {HOSTILE} | **no** | `x` |\n")
    jointlab("report", str(out), cwd=root)
    return out


class _Media(HTMLParser):
    """Every img/video (src, data-loaded), every table's class and header cells, every script."""

    def __init__(self):
        super().__init__()
        self.media: list[tuple[str, str, str | None]] = []
        self.tables: list[dict] = []
        self.scripts = 0
        self.script_src: list[str] = []
        self.links: list[str] = []
        self.bold = 0
        self._in_th = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag in ("img", "video"):
            self.media.append((tag, a.get("src", ""), a.get("data-loaded")))
        elif tag == "table":
            self.tables.append({"class": a.get("class", ""), "th": [], "rows": 0})
        elif tag == "th":
            self._in_th = True
            self.tables[-1]["th"].append("")
        elif tag == "tr" and self.tables:
            self.tables[-1]["rows"] += 1
        elif tag == "script":
            self.scripts += 1
            self.script_src.append(a.get("src", ""))
        elif tag == "a" and a.get("href") and not a["href"].startswith("#"):
            self.links.append(a["href"])
        elif tag == "b":
            self.bold += 1

    def handle_endtag(self, tag):
        if tag == "th":
            self._in_th = False

    def handle_data(self, data):
        if self._in_th:
            self.tables[-1]["th"][-1] += data


def parse(text: str) -> _Media:
    parser = _Media()
    parser.feed(text)
    return parser


def chromium(*args: str, profile: Path) -> subprocess.CompletedProcess:
    profile.mkdir(parents=True, exist_ok=True)
    return subprocess.run([CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args],
                          capture_output=True, text=True, timeout=180)


def dump_dom(page: Path, profile: Path) -> str:
    proc = chromium("--virtual-time-budget=8000", "--dump-dom", page.resolve().as_uri(), profile=profile)
    assert proc.returncode == 0 and "<html" in proc.stdout, proc.stderr[-2000:]
    return proc.stdout


# --- without a browser -----------------------------------------------------------------------------
def test_page_links_only_the_folders_files_relatively(run_folder):
    page = (run_folder / "index.html").read_text()
    got = parse(page)
    assert "http://" not in page.replace('xmlns="http://www.w3.org/2000/svg"', "") and "https://" not in page
    # the page's scripts are files of the folder (plotly.js, the data, the page's own): none inline
    assert got.scripts == 3 and all(src.startswith("_page/") and (run_folder / src).is_file() for src in got.script_src)
    assert got.bold == 0 and "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    sources = [src for _, src, _ in got.media]
    assert sources, "the page shows no media"
    for src in sources + got.links:
        assert not src.startswith(("/", "file:")) and ".." not in src
        assert (run_folder / unquote(src)).is_file(), src
    exp = run_folder / "regulation"
    replaced = {"positions.png", "errors.png", "torques.png"}  # drawn interactively: linked, not shown again
    expected = ({f"regulation/plots/{p.name}" for p in (exp / "plots").iterdir() if p.name not in replaced}
                | {f"regulation/videos/{p.name}" for p in (exp / "videos").iterdir()})
    assert {unquote(s) for s in sources} == expected
    assert {f"regulation/plots/{name}" for name in replaced} <= {unquote(s) for s in got.links}
    assert sources.index("regulation/videos/grid.mp4") < sources.index("regulation/videos/pd.mp4")  # the synced grid first


def test_markdown_table_cells_keep_escaped_bars():
    got = markdown_html("| a | b |\n|---|---|\n| x \\| y | `<i>` |\n")
    assert "<td>x | y</td>" in got and "<code>&lt;i&gt;</code>" in got


def test_report_of_an_experiment_folder_and_of_a_missing_one(run_folder, tmp_path):
    assert "<h2>regulation</h2>" in report_html(run_folder / "regulation")
    with pytest.raises(Exception, match="not a directory"):
        write_report(tmp_path / "nowhere")
    proc = subprocess.run([sys.executable, "-m", "jointlab.cli.main", "report", str(tmp_path / "nowhere")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and proc.stderr.startswith("jointlab: error:")


# --- in Chromium -----------------------------------------------------------------------------------
@needs_chromium
def test_every_image_and_video_loads_in_chromium_and_the_tables_are_there(run_folder, tmp_path):
    got = parse(dump_dom(run_folder / "index.html", tmp_path / "profile"))
    assert len(got.media) >= 8
    not_loaded = [(tag, src, mark) for tag, src, mark in got.media if mark != "1"]
    assert not not_loaded, f"not loaded in Chromium: {not_loaded}"
    assert {tag for tag, _, _ in got.media} == {"img", "video"}
    by_class = {t["class"]: t for t in got.tables}
    assert by_class["compare"]["th"][:3] == ["#", "controller", "type"] and by_class["compare"]["rows"] == 3
    assert all("[" in h for h in by_class["compare"]["th"][3:])  # a unit in every header of a figure
    assert by_class["metadata"]["rows"] == 3 and "gains" in by_class["metadata"]["th"]
    assert {"package", "version"} <= set(by_class["versions"]["th"])
    reproduction = [t for t in got.tables if t["th"][1:3] == ["claim", "holds"]]
    assert reproduction and reproduction[0]["rows"] == 3
    assert got.bold == 0  # the hostile cell stayed text


@needs_chromium
def test_a_missing_plot_and_a_corrupt_video_are_marked_not_loaded(run_folder, tmp_path):
    broken = tmp_path / "broken"
    shutil.copytree(run_folder, broken)
    (broken / "regulation" / "plots" / "pp_vs_pp_dr.png").unlink()
    (broken / "regulation" / "videos" / "pd.mp4").write_bytes(b"not a video")
    got = parse(dump_dom(broken / "index.html", tmp_path / "profile"))
    bad = {src for _, src, mark in got.media if mark != "1"}
    assert bad == {"regulation/plots/pp_vs_pp_dr.png", "regulation/videos/pd.mp4"}


@needs_chromium
def test_screenshot_of_the_page(run_folder, tmp_path):
    shot = tmp_path / "report.png"
    proc = chromium("--virtual-time-budget=8000", "--hide-scrollbars", "--window-size=1280,900", f"--screenshot={shot}",
                    (run_folder / "index.html").resolve().as_uri(), profile=tmp_path / "profile")
    assert proc.returncode == 0 and shot.is_file(), proc.stderr[-2000:]
    image = np.asarray(Image.open(shot).convert("RGB"))
    assert image.shape[:2] == (900, 1280) and image.std() > 10  # not a blank page


# --- hostile run folders (no browser needed) ------------------------------------------------------
def _run_json(folder: Path, name: str, **extra) -> None:
    import json

    folder.mkdir(parents=True, exist_ok=True)
    data = {"experiment": "e", "controller": name, "type": "pd", "design": {"gains": {"kp": 1.0}}, "complete": True,
            "plant": {"seed": 0}, "versions": {"jointlab": "0.1.0"}}
    data.update(extra)
    (folder / f"{name}.json").write_text(json.dumps(data))


def test_a_deeply_nested_or_huge_json_value_is_capped_not_a_recursion_error(tmp_path):
    exp = tmp_path / "out" / "exp"
    deep = "[" * 900 + "]" * 900  # loads fine, deeper than a naive recursive formatter can walk
    _run_json(exp, "pd")
    (exp / "pd.json").write_text((exp / "pd.json").read_text()[:-1] + f', "reference": {deep}, "description": {deep}}}')
    _run_json(exp, "pp", reference={"kind": "table", "q": list(range(200_000))}, controller=list(range(10_000)))
    (exp / "deeper.json").write_text('{"controller": ' + "[" * 200_000 + "]" * 200_000 + "}")  # json refuses: skipped
    page = report_html(tmp_path / "out")
    assert len(page) < 60_000, len(page)
    assert "… 199976 more" in page and "…" in page


def test_names_that_are_not_utf8_are_linked_by_their_bytes_and_shown_escaped(tmp_path):
    root = tmp_path / "out"
    exp = Path(os.fsdecode(bytes(root / "exp") + b"\xfe"))
    _run_json(exp, "pd")
    (exp / "plots").mkdir()
    plot = Path(os.fsdecode(bytes(exp / "plots" / "q") + b"\xff.png"))
    plot.write_bytes(b"\x89PNG\r\n\x1a\n")
    path = write_report(root)
    page = path.read_text(encoding="utf-8")
    assert "exp%FE/plots/q%FF.png" in page and "q\\xff.png" in page and "exp\\xfe" in page


def test_report_of_an_experiment_folder_without_summary_shows_a_marked_gap(tmp_path, capsys):
    import json

    from jointlab.cli.main import main

    exp = tmp_path / "out" / "exp"
    _run_json(exp, "pd")
    (exp / "incomplete.json").write_text(json.dumps({"complete": False, "failure": "controllers[1] (mine): the law failed",
                                                      "runs_written": ["pd"], "runs_missing": ["mine"]}))
    assert main(["report", str(exp)]) == 0
    page = (exp / "index.html").read_text()
    assert "Incomplete:" in page and "runs written: pd" in page and "the law failed" in page and "Missing: [mine]" in page


def test_an_index_html_that_is_a_folder_is_named_as_such_with_exit_2(tmp_path, capsys):
    from jointlab.cli.main import main

    exp = tmp_path / "out" / "exp"
    _run_json(exp, "pd")
    (exp / "index.html").mkdir()
    capsys.readouterr()
    assert main(["report", str(exp)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{exp / 'index.html'}: is a folder" in err and ".part" not in err
