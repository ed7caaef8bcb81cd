"""A browsable report of a run folder: ``DIR/index.html``, one page, self-contained apart from the
run's own files (no network, no script or style library: its CSS and its one small script are
inline; every link is relative to ``DIR``).

The page shows, in order: the reproduction table (``DIR/reproduction.md``, if present, rendered as
HTML), then for each experiment folder (``DIR`` itself when it holds a ``summary.csv``, else each
sub-folder that does, or that holds run JSON files): its description, its summary table
(``summary.csv``), its videos side by side (``videos/*.mp4``, ``*.gif``; the synchronised ``grid``
video first), its plots (``plots/*.png``, ``*.svg``) and the metadata of its runs (controller type,
gains, seed, the plant options that are set, reference, mismatch, versions) from the per-run JSON.

Every text from the folder is escaped with :func:`html.escape`; files reached through symbolic
links, or lying outside ``DIR``, are not linked. The inline script marks each ``<img>`` and
``<video>`` with ``data-loaded="1"`` once it has loaded (``"0"`` on an error), which is what the
browser test reads back.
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

#: The page's file name inside the run folder.
INDEX = "index.html"
PLOT_SUFFIXES = (".png", ".svg")
VIDEO_SUFFIXES = (".mp4", ".gif")
#: Run-metadata keys shown as their own columns (the rest of the JSON is not shown).
_PLANT_DEFAULTS = {"position_noise": 0.0, "delay_periods": 0, "velocity": "exact", "seed": None}

_STYLE = """
body{font-family:system-ui,-apple-system,"Segoe UI",sans-serif;margin:0 auto;max-width:1400px;padding:0 1.5rem 3rem;color:#1d1d22;background:#fafafa}
h1{margin:1.2rem 0 .3rem}h2{margin-top:2.2rem;border-bottom:2px solid #ddd;padding-bottom:.2rem}h3{margin:1.4rem 0 .5rem}
nav{display:flex;flex-wrap:wrap;gap:.3rem 1rem}p.note{color:#555}
table{border-collapse:collapse;margin:.5rem 0 1rem;font-size:.85rem;background:#fff}
th,td{border:1px solid #d4d4d8;padding:.25rem .5rem;text-align:left;vertical-align:top}
th{background:#eef0f3}td.num{text-align:right;font-variant-numeric:tabular-nums}
code{background:#eef0f3;padding:0 .2rem;border-radius:3px}
.no{color:#b00020;font-weight:600}
.plots,.videos{display:flex;flex-wrap:wrap;gap:1rem;align-items:flex-start}
figure{margin:0;background:#fff;border:1px solid #ddd;padding:.4rem}
figcaption{font-size:.8rem;color:#444;margin-top:.2rem}
.plots img{max-width:640px;width:100%;height:auto}
.videos video,.videos img{width:290px;max-width:100%;height:auto;background:#222}
.videos figure.grid video,.videos figure.grid img{width:560px}
button{margin:.3rem 0 .6rem}
"""

#: The page's one script: mark what loaded (``data-loaded``), and a button that restarts every
#: video of an experiment together.
_SCRIPT = """
(function(){
  function mark(el, ok){ if(el.dataset.loaded !== "1") el.dataset.loaded = ok ? "1" : "0"; }
  document.querySelectorAll("img").forEach(function(img){
    if(img.complete){ mark(img, img.naturalWidth > 0); }
    img.addEventListener("load", function(){ mark(img, img.naturalWidth > 0); });
    img.addEventListener("error", function(){ mark(img, false); });
  });
  document.querySelectorAll("video").forEach(function(v){
    if(v.readyState >= 2){ mark(v, true); }
    v.addEventListener("loadeddata", function(){ mark(v, v.readyState >= 2 && v.videoWidth > 0); });
    v.addEventListener("error", function(){ mark(v, false); });
  });
  document.querySelectorAll("button[data-restart]").forEach(function(b){
    b.addEventListener("click", function(){
      document.getElementById(b.dataset.restart).querySelectorAll("video").forEach(function(v){
        v.currentTime = 0; v.play();
      });
    });
  });
})();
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
    parts = [_table(header, rows, cls="metadata")]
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


def _plots_section(exp_dir: Path, root: Path) -> str:
    plots = _files(exp_dir / "plots", PLOT_SUFFIXES, root)
    if not plots:
        return '<p class="note">No plots (<code>jointlab plot</code> draws them).</p>'
    figures = [f'<figure><img src="{_e(_href(p, root))}" alt="{_e(p.stem)}"><figcaption>{_e(p.name)}</figcaption></figure>'
               for p in plots]
    return '<div class="plots">' + "".join(figures) + "</div>"


def _videos_section(exp_dir: Path, root: Path, anchor: str) -> str:
    videos = _files(exp_dir / "videos", VIDEO_SUFFIXES, root)
    if not videos:
        return '<p class="note">No videos (<code>jointlab video</code> renders them).</p>'
    videos.sort(key=lambda p: (p.stem != "grid", p.name))
    figures = []
    for p in videos:
        src = _e(_href(p, root))
        klass = ' class="grid"' if p.stem == "grid" else ""
        label = "all runs in sync" if p.stem == "grid" else p.stem
        if p.suffix.lower() == ".gif":
            media = f'<img src="{src}" alt="{_e(p.stem)}">'
        else:
            media = f'<video src="{src}" autoplay muted loop playsinline controls preload="auto"></video>'
        figures.append(f"<figure{klass}>{media}<figcaption>{_e(label)} ({_e(p.name)})</figcaption></figure>")
    vid = f"videos-{anchor}"
    button = f'<button type="button" data-restart="{_e(vid)}">restart all together</button>' if len(videos) > 1 else ""
    return f'{button}<div class="videos" id="{_e(vid)}">' + "".join(figures) + "</div>"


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


def report_html(root: str | Path) -> str:
    """The report page of the run folder ``root`` (see the module's docstring)."""
    root = Path(root)
    if not root.is_dir():
        raise ConfigError(f"{root}: not a directory; expected a run folder (jointlab run or reproduce --out)")
    exps = experiment_dirs(root)
    repro = root / "reproduction.md"
    repro_text = _read_text(repro, "reproduction") if repro.is_file() and _inside(repro, root) else None
    if not exps and repro_text is None:
        raise ConfigError(f"{root}: no experiment folders (summary.csv or run JSON) and no reproduction.md; "
                          "expected the output folder of jointlab run or reproduce")
    used: set[str] = {"reproduction"}
    anchors = [(_anchor(d.name if d != root else (root.resolve().name or "experiment"), used), d) for d in exps]
    nav = ([('<a href="#reproduction">reproduction</a>')] if repro_text is not None else [])
    nav += [f'<a href="#{_e(a)}">{_e(d.name if d != root else a)}</a>' for a, d in anchors]
    body = [f"<h1>jointlab report: {_e(root.resolve().name)}</h1>",
            f'<p class="note">{len(exps)} experiment{"s" if len(exps) != 1 else ""}; files relative to this page.</p>',
            "<nav>" + "".join(nav) + "</nav>"]
    if repro_text is not None:
        body.append('<section id="reproduction"><h2>Reproduction</h2>')
        body.append(markdown_html(re.sub(r"\A#[^\n]*\n", "", repro_text), heading_shift=2))
        body.append(f'<p class="note">Source: <a href="{_e(_href(repro, root))}">{_e(repro.name)}</a></p></section>')
    for anchor, exp_dir in anchors:
        runs = _run_metadata(exp_dir)
        name = exp_dir.name if exp_dir != root else anchor
        descriptions = list(dict.fromkeys(_compact(r["description"]) for r in runs if r.get("description")))
        body.append(f'<section id="{_e(anchor)}" class="experiment"><h2>{_e(name)}</h2>')
        body.extend(f"<p>{_e(text)}</p>" for text in descriptions)
        body.append("<h3>Summary</h3>")
        summary = exp_dir / "summary.csv"
        body.append(_summary_table(summary) if summary.is_file() and _inside(summary, root)
                    else _gap(exp_dir, root, runs))
        body.append("<h3>Videos</h3>" + _videos_section(exp_dir, root, anchor))
        body.append("<h3>Plots</h3>" + _plots_section(exp_dir, root))
        body.append("<h3>Metadata</h3>" + _metadata_section(runs) + "</section>")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>jointlab report: {_e(root.resolve().name)}</title><style>{_STYLE}</style></head>\n<body>\n"
            + "\n".join(body) + f"\n<script>{_SCRIPT}</script>\n</body></html>\n")


def write_report(root: str | Path) -> Path:
    """Write :func:`report_html` of ``root`` to ``root/index.html`` (atomically); return the path.
    ConfigError, before anything is written, if ``index.html`` is there and is not a plain file
    (a folder, a link)."""
    root = Path(root)
    target = root / INDEX
    if target.is_symlink() or (target.exists() and not target.is_file()):
        kind = "a symbolic link" if target.is_symlink() else "a folder" if target.is_dir() else "not a regular file"
        raise ConfigError(f"{shown(target)}: is {kind}, where jointlab report writes its page; remove or rename it")
    page = report_html(root)
    return atomic_write_text(target, page)
