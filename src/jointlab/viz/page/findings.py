"""The findings table of a ``jointlab reproduce`` folder, rendered from its ``claims.json`` (the
claim records of :mod:`jointlab.experiments.claims`): one row per claim with its verdict, what
was measured, the threshold and why; the claim's figure linked (it opens full size on the page).
A file that is not a claims record is a marked gap, not an error.
"""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any, Callable, Mapping

#: Verdict -> CSS class of its cell.
VERDICT_CLASS = {"reproduced": "ok", "reproduced, mechanism refuted": "partly", "not reproduced": "no",
                 "not decidable": "undecided"}


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _figure(root: Path, figure: str, inside: Callable[[Path, Path], bool]) -> Path | None:
    """The claim's figure ``<experiment>/<name>.png`` as a file under ``root`` (in its plots/)."""
    parts = Path(figure).parts
    if not figure or len(parts) != 2 or any(p in ("..", ".") for p in parts) or Path(figure).is_absolute():
        return None
    for candidate in (root / parts[0] / "plots" / parts[1], root / figure):
        if inside(candidate, root):
            return candidate
    return None


def _measured(value: Any, compact: Callable[[Any], str]) -> str:
    """A claim's measured figures, one ``name = value`` a line (a mapping), else its compact text."""
    if isinstance(value, Mapping) and value:
        return "<br>".join(f"{_e(compact(k))} = {_e(compact(v))}" for k, v in list(value.items())[:24])
    return _e(compact(value))


def findings_html(text: str, root: Path, *, compact: Callable[[Any], str], href: Callable[[Path, Path], str],
                  inside: Callable[[Path, Path], bool]) -> str:
    """HTML of the findings section from the text of ``claims.json`` (a marked gap if it is not one)."""
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, RecursionError):
        data = None
    claims = data.get("claims") if isinstance(data, Mapping) else None
    if not isinstance(claims, list):
        return '<p class="note gap"><strong class="no">claims.json is not a claims record</strong> (no list of claims); the findings are not shown.</p>'
    counts = data.get("counts") if isinstance(data.get("counts"), Mapping) else {}
    parts = []
    if counts:
        parts.append('<p class="counts">' + "; ".join(
            f'<span class="verdict {VERDICT_CLASS.get(str(k), "")}">{_e(k)}</span>: {_e(compact(v))}' for k, v in counts.items())
            + "</p>")
    if data.get("plant"):
        parts.append(f'<p class="note">Plant: {_e(compact(data["plant"]))}.</p>')
    rows = []
    for claim in claims:
        if not isinstance(claim, Mapping):
            rows.append('<tr><td colspan="7" class="no">a record that is not an object</td></tr>')
            continue
        verdict = str(claim.get("verdict", ""))
        fig = _figure(root, str(claim.get("figure") or ""), inside)
        fig_cell = (f'<a class="zoom" href="{_e(href(fig, root))}">{_e(claim.get("figure"))}</a>' if fig is not None
                    else _e(claim.get("figure") or ""))
        quote = claim.get("quote")
        rows.append(
            f'<tr><td>{_e(compact(claim.get("id", "")))}</td>'
            f'<td>{_e(compact(claim.get("claim", "")))}' + (f'<div class="quote">“{_e(compact(quote))}”</div>' if quote else "") + "</td>"
            f'<td class="verdict {VERDICT_CLASS.get(verdict, "")}">{_e(verdict)}</td>'
            f'<td>{_measured(claim.get("measured", ""), compact)}</td><td>{_e(compact(claim.get("threshold", "")))}</td>'
            f'<td>{_e(compact(claim.get("why", "")))}</td><td>{fig_cell}</td></tr>')
    parts.append('<table class="findings"><thead><tr><th>id</th><th>claim (the report\'s words)</th><th>verdict</th>'
                 "<th>measured [SI]</th><th>threshold</th><th>why</th><th>figure</th></tr></thead><tbody>"
                 + "".join(rows) + "</tbody></table>")
    missing = data.get("not_computable")
    if isinstance(missing, list) and missing:
        items = "".join(f"<li><strong>{_e(compact(m.get('id', '')))}</strong> {_e(compact(m.get('claim', '')))}: "
                        f"{_e(compact(m.get('why', '')))}</li>" for m in missing if isinstance(m, Mapping))
        parts.append(f'<h3>Not computable here ({len(missing)})</h3><p class="note">These claims need runs or '
                     f"simulations this folder does not hold (<code>jointlab reproduce</code> computes them all).</p>"
                     f'<ul class="not-computable">{items}</ul>')
    return "\n".join(parts)
