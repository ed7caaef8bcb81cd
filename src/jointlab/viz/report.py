"""A browsable report of a run folder: ``DIR/index.html`` and the scripts it loads in
``DIR/_page/`` (plotly.js's basic bundle, vendored in this package, the page's own script, one data
file per experiment: :mod:`jointlab.viz.page`). It opens from disk: every link is relative to ``DIR``
and nothing is fetched from the network.

The page shows, in order: the findings table (``DIR/claims.json``, the claim records of
``jointlab reproduce``; else ``DIR/reproduction.md`` rendered as HTML), then for each experiment
folder (``DIR`` itself when it holds a ``summary.csv``, else each sub-folder that does, or that
holds run JSON files): its description; a comparison table of its controllers ranked by ‖rms e‖
(or peak error, effort, peak torque) relative to a baseline picked on the page, with units in
every header and flags where a run's peak motor torque or speed exceeds its drives; interactive
time series of q, e, τ_m and the motor speed read from the runs' CSVs (zoom, hover with units,
legend toggles per controller in every plot, linked time axes), with a time cursor shared with
the videos (``videos/*.mp4``, ``*.gif``; the synchronised ``grid`` video beside the plots):
playing a video moves the cursor, clicking a plot seeks every video; the static figures
(``plots/*.png``, ``*.svg``) that open full size on click; and the metadata of its runs, the
values common to every run said once.

Every text from the folder is escaped with :func:`html.escape`; files reached through symbolic
links, or lying outside ``DIR``, are not linked or read. A missing or unreadable file is a marked
gap on the page. The page's script marks each ``<img>`` and ``<video>`` with
``data-loaded="1"`` once it has loaded (``"0"`` on an error), which is what the browser tests
read back.
"""

from __future__ import annotations

import csv
import html
import io
import json
import math
import os
import re
from pathlib import Path
from typing import Any, Iterable, Mapping
from urllib.parse import quote

from jointlab.errors import ConfigError
from jointlab.io.outputs import atomic_write_text
from jointlab.io.validate import MAX_JSON_BYTES, read_input_text
from jointlab.viz.page.assets import ASSETS, PAGE_SCRIPT, PLOTLY, write_assets
from jointlab.viz.page.experiment import REPLACED, interactive, summary_rows
from jointlab.viz.page.claims import LIGHT
from jointlab.viz.page.findings import findings_html
from jointlab.viz.plots import colour_for

#: The page's file name inside the run folder.
INDEX = "index.html"
#: The claim records ``jointlab reproduce`` writes beside reproduction.md.
CLAIMS = "claims.json"
PLOT_SUFFIXES = (".png", ".svg")
VIDEO_SUFFIXES = (".mp4", ".gif")
#: Run-metadata keys shown as their own columns (the rest of the JSON is not shown).
_PLANT_DEFAULTS = {"position_noise": 0.0, "delay_periods": 0, "velocity": "exact", "seed": None}

_STYLE = """
body{font-family:system-ui,-apple-system,"Segoe UI",sans-serif;margin:0 auto;max-width:1500px;padding:0 1.2rem 3rem;color:#1d1d22;background:#fafafa}
h1{margin:1rem 0 .3rem;font-size:1.6rem}h2{margin-top:2rem;border-bottom:2px solid #ddd;padding-bottom:.2rem}h3{margin:1.2rem 0 .4rem}
nav{display:flex;flex-wrap:wrap;gap:.3rem 1rem}p.note{color:#555;margin:.3rem 0}
table{border-collapse:collapse;margin:.5rem 0 1rem;font-size:.85rem;background:#fff}
th,td{border:1px solid #d4d4d8;padding:.25rem .5rem;text-align:left;vertical-align:top}
th{background:#eef0f3}td.num{text-align:right;font-variant-numeric:tabular-nums}
code{background:#eef0f3;padding:0 .2rem;border-radius:3px}
.no{color:#b00020;font-weight:600}
.over{color:#b00020;font-weight:600;background:#fdecee}.flag{font-size:.75rem;white-space:nowrap}
.swatch{display:inline-block;width:.8em;height:.8em;border-radius:2px;margin-right:.35em;vertical-align:-.05em}
tr.baseline td{background:#f3f6ff}
.controls{display:flex;gap:1.2rem;font-size:.9rem;margin:.4rem 0}
.verdict.ok{color:#006b3c;font-weight:600}.verdict.partly{color:#8a5a00;font-weight:600}.verdict.no{color:#b00020;font-weight:600}.verdict.undecided{color:#555;font-weight:600}
table.findings td{max-width:24rem}table.findings td:nth-child(2){min-width:18rem}
table.findings td:nth-child(4){max-width:17rem;overflow-wrap:anywhere;font-size:.8rem}table.findings td:nth-child(7){max-width:11rem;overflow-wrap:anywhere;font-size:.8rem}.quote{color:#666;font-style:italic;font-size:.8rem;margin-top:.2rem}
.body{display:grid;grid-template-columns:minmax(0,1fr) 360px;gap:1rem;align-items:start}
.side{position:sticky;top:.5rem}
.side video,.side img{width:100%;height:auto;background:#222}
figure{margin:0;background:#fff;border:1px solid #ddd;padding:.4rem}
figure.ts{margin-bottom:.8rem}.tsplot{min-height:200px;position:relative}
div.cursor{position:absolute;width:0;border-left:1.5px dashed #333;pointer-events:none;z-index:5;display:none}
figcaption{font-size:.85rem;color:#333;margin:.1rem 0 .2rem}
.plots,.videos{display:flex;flex-wrap:wrap;gap:.8rem;align-items:flex-start}
.plots img{width:300px;height:auto;cursor:zoom-in}
.videos video,.videos img{width:240px;max-width:100%;height:auto;background:#222}
button{margin:.3rem .3rem .3rem 0}.cursor-readout{font-variant-numeric:tabular-nums;font-size:.85rem;color:#333}
#lightbox{position:fixed;inset:0;background:rgba(0,0,0,.82);z-index:10;overflow:auto;text-align:center;cursor:zoom-out;padding:1rem}
#lightbox img{max-width:none;background:#fff}#lightbox p{color:#eee}
@media (max-width:1000px){.body{grid-template-columns:1fr}.side{position:static}}
"""

def shown(text: Any) -> str:
    """``text`` that UTF-8 can encode: the bytes of a file name that is not UTF-8 (Python holds
    them as lone surrogates) shown as ``\\xNN``."""
    text = str(text)
    try:
        text.encode("utf-8")
        return text
    except UnicodeEncodeError:
        return text.encode("utf-8", "surrogateescape" if _escaped_only(text) else "backslashreplace").decode("utf-8", "backslashreplace")


def _escaped_only(text: str) -> bool:
    return all(not 0xD800 <= ord(c) <= 0xDFFF or 0xDC80 <= ord(c) <= 0xDCFF for c in text)


def _e(value: Any) -> str:
    return html.escape(shown(value), quote=True)


def _href(path: Path, root: Path) -> str:
    """``path`` relative to ``root``, percent-encoded per component from its bytes (a name that is
    not UTF-8 keeps its own bytes), then HTML-escaped by callers."""
    return "/".join(quote(os.fsencode(part)) for part in path.relative_to(root).parts)


def _inside(path: Path, root: Path) -> bool:
    """A regular file, no symbolic link on the way from ``root``, resolving inside ``root``."""
    try:
        rel = path.relative_to(root)
    except ValueError:
        return False
    here = root
    for part in rel.parts:
        here = here / part
        if here.is_symlink():
            return False
    return path.is_file() and path.resolve().is_relative_to(root.resolve())


# --- markdown (the subset reproduction.md and summary.md use) -----------------------------------------
_INLINE = re.compile(r"`([^`]*)`|\*\*(.+?)\*\*")


def _inline(text: str) -> str:
    """Escaped ``text`` with ``code`` and **bold** spans."""
    out, pos = [], 0
    for m in _INLINE.finditer(text):
        out.append(_e(text[pos:m.start()]))
        if m.group(1) is not None:
            out.append(f"<code>{_e(m.group(1))}</code>")
        else:
            out.append(f'<strong class="no">{_e(m.group(2))}</strong>' if m.group(2).strip().lower() == "no"
                       else f"<strong>{_e(m.group(2))}</strong>")
        pos = m.end()
    out.append(_e(text[pos:]))
    return "".join(out)


def _split_row(line: str) -> list[str]:
    """Cells of a pipe-table row; ``\\|`` is a literal bar."""
    body = line.strip()
    body = body[1:] if body.startswith("|") else body
    body = body[:-1] if body.endswith("|") and not body.endswith("\\|") else body
    cells, cur, k = [], [], 0
    while k < len(body):
        if body[k] == "\\" and k + 1 < len(body) and body[k + 1] == "|":
            cur.append("|")
            k += 2
            continue
        if body[k] == "|":
            cells.append("".join(cur).strip())
            cur = []
        else:
            cur.append(body[k])
        k += 1
    cells.append("".join(cur).strip())
    return cells


_RULE = re.compile(r"^\s*\|?\s*:?-{3,}:?\s*(\|\s*:?-{3,}:?\s*)*\|?\s*$")


def markdown_html(text: str, *, heading_shift: int = 1) -> str:
    """HTML of a small Markdown subset: ``#`` headings (shifted down ``heading_shift`` levels),
    paragraphs, pipe tables, inline ``code`` and **bold**. Everything else is escaped text."""
    lines = text.splitlines()
    out: list[str] = []
    para: list[str] = []

    def flush() -> None:
        if para:
            out.append(f"<p>{_inline(' '.join(para))}</p>")
            para.clear()

    k = 0
    while k < len(lines):
        line = lines[k]
        heading = re.match(r"^(#{1,6})\s+(.*)$", line)
        if heading:
            flush()
            level = min(6, len(heading.group(1)) + heading_shift)
            out.append(f"<h{level}>{_inline(heading.group(2).strip())}</h{level}>")
            k += 1
        elif line.lstrip().startswith("|") and k + 1 < len(lines) and _RULE.match(lines[k + 1]):
            flush()
            header = _split_row(line)
            rows = []
            k += 2
            while k < len(lines) and lines[k].lstrip().startswith("|"):
                rows.append(_split_row(lines[k]))
                k += 1
            out.append(_table(header, rows, inline=True))
        elif not line.strip():
            flush()
            k += 1
        else:
            para.append(line.strip())
            k += 1
    flush()
    return "\n".join(out)


# --- tables --------------------------------------------------------------------------------------
def _number(text: str) -> str | None:
    """``text`` as a number of 4 significant digits, or None if it is not a number."""
    try:
        value = float(text)
    except ValueError:
        return None
    if text.strip().lower() in {"true", "false"}:
        return None
    if math.isnan(value):
        return "—"
    if not math.isfinite(value):
        return f"{value:g}"
    if value == int(value) and abs(value) < 1e6 and "." not in text and "e" not in text.lower():
        return str(int(value))
    return f"{value:.4g}"


def _table(header: list[str], rows: Iterable[list[str]], *, inline: bool = False, numbers: bool = False,
           cls: str = "") -> str:
    cell = _inline if inline else _e
    head = "".join(f"<th>{cell(h)}</th>" for h in header)
    body = []
    for row in rows:
        tds = []
        for value in list(row) + [""] * (len(header) - len(row)):
            num = _number(value) if numbers else None
            tds.append(f'<td class="num">{_e(num)}</td>' if num is not None else f"<td>{cell(value)}</td>")
        body.append("<tr>" + "".join(tds) + "</tr>")
    klass = f' class="{_e(cls)}"' if cls else ""
    return f"<table{klass}><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _read_text(path: Path, what: str) -> str | None:
    try:
        return read_input_text(path, what, max_bytes=MAX_JSON_BYTES)
    except (ConfigError, OSError):
        return None


def _summary_table(path: Path) -> str:
    text = _read_text(path, "summary")
    if text is None:
        return f'<p class="note">{_e(path.name)} could not be read.</p>'
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error:
        return f'<p class="note">{_e(path.name)} is not readable CSV.</p>'
    if not rows:
        return f'<p class="note">{_e(path.name)} is empty.</p>'
    return _table(rows[0], rows[1:], numbers=True, cls="summary")


# --- run metadata --------------------------------------------------------------------------------
#: The most characters of one metadata cell, and the deepest nesting shown (beyond: "…").
CELL_CHARS = 400
CELL_DEPTH = 6
#: The most items of one list or mapping shown in a cell (beyond: "… N more").
CELL_ITEMS = 24


def _compact(value: Any, depth: int = 0) -> str:
    """A short text of a JSON value: numbers to 6 significant digits, mappings as ``k=v``; at most
    :data:`CELL_ITEMS` items per list or mapping, :data:`CELL_DEPTH` levels deep and
    :data:`CELL_CHARS` characters (a run JSON holding a huge or deeply nested list stays a cell)."""
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, (Mapping, list, tuple)):
        if depth >= CELL_DEPTH:
            return "…"
        items = list(value.items())[:CELL_ITEMS] if isinstance(value, Mapping) else list(value[:CELL_ITEMS])
        more = len(value) - len(items)
        if isinstance(value, Mapping):
            parts = [f"{shown(k)}={_compact(v, depth + 1)}" for k, v in items]
        else:
            parts = [_compact(v, depth + 1) for v in items]
        if more > 0:
            parts.append(f"… {more} more")
        text = ", ".join(parts)
        text = text if isinstance(value, Mapping) else "[" + text + "]"
    else:
        text = shown(value)
    return text if len(text) <= CELL_CHARS else text[:CELL_CHARS - 1] + "…"


def _run_metadata(exp_dir: Path) -> list[dict[str, Any]]:
    """The per-run JSON objects of an experiment folder (in summary order when there is one)."""
    found = {}
    for path in sorted(exp_dir.glob("*.json")):
        if path.name == "plots.json" or path.name.startswith(".") or not _inside(path, exp_dir):
            continue
        text = _read_text(path, "JSON")
        try:
            data = json.loads(text) if text is not None else None
        except (json.JSONDecodeError, RecursionError):
            data = None
        if isinstance(data, dict) and ("controller" in data or "design" in data):
            found[path.stem] = data
    order = []
    summary = exp_dir / "summary.csv"
    text = _read_text(summary, "summary") if summary.is_file() else None
    if text:
        try:
            order = [r[0] for r in list(csv.reader(io.StringIO(text)))[1:] if r]
        except csv.Error:
            order = []
    names = [n for n in order if n in found] + [n for n in found if n not in order]
    return [dict(found[n], _name=n) for n in names]


def _flat(value: Any) -> bool:
    """A mapping of plain values (what a run's ``versions`` is), at most :data:`CELL_ITEMS` long."""
    return (isinstance(value, Mapping) and len(value) <= CELL_ITEMS
            and all(isinstance(v, (str, int, float, bool)) or v is None for v in value.values()))


def _metadata_section(runs: list[dict[str, Any]]) -> str:
    if not runs:
        return '<p class="note">No run metadata (per-run JSON) in this folder.</p>'
    header = ["controller", "type", "gains", "seed", "plant options", "reference", "mismatch", "q0", "dt [s]", "duration [s]", "complete"]
    rows = []
    for run in runs:
        design = run.get("design") if isinstance(run.get("design"), Mapping) else {}
        plant = run.get("plant") if isinstance(run.get("plant"), Mapping) else {}
        options = {k: v for k, v in plant.items() if v is not None and _PLANT_DEFAULTS.get(k, object()) != v and k != "seed"}
        rows.append([
            _compact(run.get("controller", run["_name"])), _compact(run.get("type", "")), _compact(design.get("gains", "")),
            _compact(plant.get("seed", "")), _compact(options), _compact(run.get("reference", "")),
            _compact(run.get("mismatch")), _compact(run.get("q0", "")), _compact(run.get("dt", "")),
            _compact(run.get("duration", "")),
            _compact(run.get("complete", "")) + (f" ({_compact(run['failure'])})" if run.get("failure") else ""),
        ])
    # a column with one value for every run is said once, above the table
    same = [k for k in range(1, len(header)) if len(rows) > 1 and len({r[k] for r in rows}) == 1]
    common = [[header[k], rows[0][k]] for k in same if rows[0][k] not in ("", "null", "{}")]
    keep = [k for k in range(len(header)) if k not in same]
    parts = []
    if common:
        parts.append(_table(["common to every run", "value"], common, cls="common"))
    parts.append(_table([header[k] for k in keep], [[r[k] for k in keep] for r in rows], cls="metadata"))
    versions = [run.get("versions") for run in runs if _flat(run.get("versions"))]
    if versions:
        distinct = {json.dumps(v, sort_keys=True) for v in versions}
        if len(distinct) == 1:
            parts.append(_table(["package", "version"], [[k, _compact(v)] for k, v in sorted(versions[0].items())], cls="versions"))
        else:
            keys = sorted({k for v in versions for k in v})
            parts.append(_table(["controller", *keys], [[r["_name"], *(_compact(r["versions"].get(k, "")) for k in keys)]
                                                      for r in runs if _flat(r.get("versions"))], cls="versions"))
    return "\n".join(parts)


# --- media ---------------------------------------------------------------------------------------
def _files(folder: Path, suffixes: tuple[str, ...], root: Path) -> list[Path]:
    if not folder.is_dir() or folder.is_symlink():
        return []
    return sorted(p for p in folder.iterdir()
                  if p.suffix.lower() in suffixes and not p.name.startswith(".") and _inside(p, root))


def _plots_section(exp_dir: Path, root: Path, *, replaced: tuple[str, ...] = ()) -> str:
    """The static figures: thumbnails that open full size on click; those the interactive plots
    replace (``replaced``, by stem) as links only."""
    plots = _files(exp_dir / "plots", PLOT_SUFFIXES, root)
    if not plots:
        return '<p class="note">No static figures (<code>jointlab plot</code> draws them).</p>'
    shown_plots = [p for p in plots if p.stem not in replaced]
    copies = [p for p in plots if p.stem in replaced]
    figures = [f'<figure><a class="zoom" href="{_e(_href(p, root))}"><img src="{_e(_href(p, root))}" alt="{_e(p.stem)}" '
               f'loading="lazy"></a><figcaption>{_e(p.name)}</figcaption></figure>' for p in shown_plots]
    out = '<div class="plots">' + "".join(figures) + "</div>" if figures else ""
    if copies:
        links = ", ".join(f'<a class="zoom" href="{_e(_href(p, root))}">{_e(p.name)}</a>' for p in copies)
        out += f'<p class="note">Static copies of the plots above: {links}.</p>'
    return out


def _videos_section(exp_dir: Path, root: Path, anchor: str) -> tuple[str, str]:
    """(the side panel: the synchronised grid video, or the first video; the other videos). Every
    video carries ``data-exp`` so the page's script ties it to the experiment's time cursor."""
    videos = _files(exp_dir / "videos", VIDEO_SUFFIXES, root)
    if not videos:
        return "", '<p class="note">No videos (<code>jointlab video</code> renders them).</p>'
    videos.sort(key=lambda p: (p.stem != "grid", p.suffix.lower() == ".gif", p.name))
    figures = []
    for p in videos:
        src = _e(_href(p, root))
        label = "all runs in sync" if p.stem == "grid" else p.stem
        if p.suffix.lower() == ".gif":
            media = f'<img src="{src}" alt="{_e(p.stem)}">'
        else:
            media = f'<video src="{src}" data-exp="{_e(anchor)}" muted playsinline controls preload="auto"></video>'
        figures.append(f"<figure>{media}<figcaption>{_e(label)} ({_e(p.name)})</figcaption></figure>")
    buttons = (f'<div><button type="button" data-play="{_e(anchor)}">play all from the cursor</button>'
               f'<button type="button" data-pause="{_e(anchor)}">pause</button>'
               f'<span class="cursor-readout" data-exp="{_e(anchor)}"></span></div>')
    side = buttons + figures[0]
    rest = ('<div class="videos">' + "".join(figures[1:]) + "</div>") if len(figures) > 1 else ""
    return side, rest


# --- page ----------------------------------------------------------------------------------------
#: The marker a run stopped by a user's code failure leaves (see :mod:`jointlab.experiments.runner`).
INCOMPLETE = "incomplete.json"


def _gap(exp_dir: Path, root: Path, runs: list[dict[str, Any]]) -> str:
    """The marked gap shown where an experiment folder has no summary.csv: its runs did not all
    finish (interrupted, or stopped by a user's code); what was written and what is missing."""
    written = ", ".join(_compact(r.get("controller", r["_name"])) for r in runs[:CELL_ITEMS]) or "none"
    lines = [f"<strong class=\"no\">Incomplete:</strong> no summary.csv, so the runs of this folder did not all "
             f"finish (interrupted or stopped); runs written: {_e(written)}."]
    marker = exp_dir / INCOMPLETE
    text = _read_text(marker, "incomplete marker") if marker.is_file() and _inside(marker, root) else None
    try:
        data = json.loads(text) if text is not None else None
    except (json.JSONDecodeError, RecursionError):
        data = None
    if isinstance(data, Mapping):
        if data.get("failure"):
            lines.append(f"Stopped by: <code>{_e(_compact(data['failure']))}</code>.")
        if data.get("runs_missing"):
            lines.append(f"Missing: {_e(_compact(data['runs_missing']))}.")
    return '<p class="note gap">' + " ".join(lines) + "</p>"


def experiment_dirs(root: Path) -> list[Path]:
    """The experiment folders a report of ``root`` shows: ``root`` itself when it holds a
    ``summary.csv`` or run JSON files (an interrupted run has no summary yet), else its
    sub-folders holding either."""
    if (root / "summary.csv").is_file() or (root / INCOMPLETE).is_file() or any(_run_metadata(root)):
        return [root]
    out = []
    for sub in sorted(p for p in root.iterdir() if p.is_dir() and not p.is_symlink() and not p.name.startswith(".")):
        if (sub / "summary.csv").is_file() or any(_run_metadata(sub)):
            out.append(sub)
    return out


def _anchor(name: str, used: set[str]) -> str:
    base = re.sub(r"[^A-Za-z0-9_-]+", "-", name).strip("-") or "experiment"
    anchor, k = base, 2
    while anchor in used:
        anchor, k = f"{base}-{k}", k + 1
    used.add(anchor)
    return anchor


def _page(root: Path) -> tuple[str, dict[str, tuple[dict[str, Any], dict[str, Any]]]]:
    """(the page's HTML, experiment anchor -> (its data for ``_page/data-<anchor>.js``, its meta
    record) for the data files to write; those still current are left as they are)."""
    if not root.is_dir():
        raise ConfigError(f"{root}: not a directory; expected a run folder (jointlab run or reproduce --out)")
    exps = experiment_dirs(root)
    repro = root / "reproduction.md"
    repro_text = _read_text(repro, "reproduction") if repro.is_file() and _inside(repro, root) else None
    claims = root / CLAIMS
    if not (claims.is_file() and _inside(claims, root)):
        claims = root / LIGHT  # the light claims of jointlab report --claims
    claims_text = _read_text(claims, "claims") if claims.is_file() and _inside(claims, root) else None
    if not exps and repro_text is None and claims_text is None:
        raise ConfigError(f"{root}: no experiment folders (summary.csv or run JSON) and no reproduction.md; "
                          "expected the output folder of jointlab run or reproduce")
    used: set[str] = {"reproduction", "findings", "lightbox"}
    anchors = [(_anchor(d.name if d != root else (root.resolve().name or "experiment"), used), d) for d in exps]
    nav = ['<a href="#findings">findings</a>'] if claims_text is not None else []
    nav += ['<a href="#reproduction">reproduction</a>'] if repro_text is not None and claims_text is None else []
    nav += [f'<a href="#{_e(a)}">{_e(d.name if d != root else a)}</a>' for a, d in anchors]
    body = [f"<h1>jointlab report: {_e(root.resolve().name)}</h1>",
            f'<p class="note">{len(exps)} experiment{"s" if len(exps) != 1 else ""}; files relative to this page; '
            "units SI (rad, rad/s, N·m, s), torques and speeds on the motor side.</p>",
            "<nav>" + "".join(nav) + "</nav>"]
    if claims_text is not None:
        body.append('<section id="findings"><h2>Findings</h2>')
        body.append(findings_html(claims_text, root, compact=_compact, href=_href, inside=_inside))
        sources = [p for p in (claims, repro) if p.is_file() and _inside(p, root)]
        body.append('<p class="note">Source: ' + ", ".join(f'<a href="{_e(_href(p, root))}">{_e(p.name)}</a>' for p in sources)
                    + "</p></section>")
    elif repro_text is not None:
        body.append('<section id="reproduction"><h2>Reproduction</h2>')
        body.append(markdown_html(re.sub(r"\A#[^\n]*\n", "", repro_text), heading_shift=2))
        body.append(f'<p class="note">Source: <a href="{_e(_href(repro, root))}">{_e(repro.name)}</a></p></section>')
    data: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {}  # anchor -> (payload, meta) to write
    drawn: list[str] = []  # anchors with a data file (written now or still current)
    cache = root / ASSETS
    cache = cache if cache.is_dir() and not cache.is_symlink() else None
    for anchor, exp_dir in anchors:
        runs = _run_metadata(exp_dir)
        name = exp_dir.name if exp_dir != root else anchor
        descriptions = list(dict.fromkeys(_compact(r["description"]) for r in runs if r.get("description")))
        body.append(f'<section id="{_e(anchor)}" class="experiment"><h2>{_e(name)}</h2>')
        body.extend(f"<p>{_e(text)}</p>" for text in descriptions)
        summary = exp_dir / "summary.csv"
        has_summary = summary.is_file() and _inside(summary, root)
        rows = summary_rows(_read_text(summary, "summary")) if has_summary else None
        part = interactive(exp_dir, root, anchor, runs, rows, colour=colour_for, inside=_inside, compact=_compact,
                           cache=cache)
        if part.data is not None:
            data[anchor] = (part.data, part.meta)
        if part.data is not None or part.cached:
            drawn.append(anchor)
        body.append("<h3>Comparison</h3>")
        if not has_summary:
            body.append(_gap(exp_dir, root, runs))
        elif rows is None:
            body.append(f'<p class="note gap"><strong class="no">summary.csv is not a summary table</strong>; as read:</p>'
                        + _summary_table(summary))
        else:
            body.append(part.compare_html + f'<p class="note">Source: <a href="{_e(_href(summary, root))}">summary.csv</a></p>')
        side, more_videos = _videos_section(exp_dir, root, anchor)
        body.append(f'<div class="body"><div class="main"><h3>Time series</h3>{part.plots_html or _NO_SERIES}</div>'
                    f'<aside class="side">{side}</aside></div>')
        if more_videos:
            body.append("<h3>Videos</h3>" + more_videos)
        replaced = REPLACED if anchor in drawn else ()
        body.append("<h3>Static figures</h3>" + _plots_section(exp_dir, root, replaced=replaced))
        body.append("<h3>Metadata</h3>" + _metadata_section(runs) + "</section>")
    scripts = ([f"{ASSETS}/{PLOTLY}"] if drawn else []) + [f"{ASSETS}/data-{a}.js" for a in drawn] + [f"{ASSETS}/{PAGE_SCRIPT}"]
    page = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>jointlab report: {_e(root.resolve().name)}</title><style>{_STYLE}</style></head>\n<body>\n"
            + "\n".join(body) + "\n" + "".join(f'<script src="{_e(src)}"></script>' for src in scripts)
            + "\n</body></html>\n")
    return page, data


_NO_SERIES = '<p class="note">No run series (CSV) to draw in this folder.</p>'


def report_html(root: str | Path) -> str:
    """The report page of the run folder ``root`` (see the module's docstring)."""
    return _page(Path(root))[0]


def write_report(root: str | Path) -> Path:
    """Write :func:`report_html` of ``root`` to ``root/index.html`` (atomically) and the scripts it
    loads to ``root/_page/``; return the page's path. ConfigError, before anything is written, if
    ``index.html`` or ``_page`` is there and is not a plain file / folder (a link, ...)."""
    root = Path(root)
    target = root / INDEX
    if target.is_symlink() or (target.exists() and not target.is_file()):
        kind = "a symbolic link" if target.is_symlink() else "a folder" if target.is_dir() else "not a regular file"
        raise ConfigError(f"{shown(target)}: is {kind}, where jointlab report writes its page; remove or rename it")
    page, data = _page(root)
    write_assets(root, data)
    return atomic_write_text(target, page)
