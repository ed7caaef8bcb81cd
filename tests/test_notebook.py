"""examples/tutorial.ipynb runs from top to bottom (nbclient) on this venv's Python; a cell that
raises fails the test. Executed, it holds what a reader sees: the results as an HTML table, the
figure as a PNG (no ``%matplotlib`` in it), the video; and the temporary run folders are gone once
the notebook closes its results."""

from __future__ import annotations

import base64
import json
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
KERNEL = "jointlab-test-venv"


@pytest.fixture
def kernel_name(tmp_path, monkeypatch) -> str:
    """A kernelspec, in a folder of its own, that starts this interpreter (the venv's)."""
    spec = tmp_path / "jupyter" / "kernels" / KERNEL
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "jointlab tests", "language": "python",
    }))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    return KERNEL


def test_tutorial_runs_without_a_cell_error(kernel_name):
    nb = nbformat.read(EXAMPLES / "tutorial.ipynb", as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name=kernel_name,
                                     resources={"metadata": {"path": str(EXAMPLES)}})
    client.execute()  # raises CellExecutionError on the first cell that fails
    code = [cell for cell in nb.cells if cell.cell_type == "code"]
    outputs = [o for cell in code for o in cell.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    assert not any("%matplotlib" in cell.source for cell in code), "figures display without the magic"
    html = [o["data"]["text/html"] for o in outputs if "text/html" in o.get("data", {})]
    assert any("<video" in h for h in html), "the video is shown inline"
    assert any("pd_gff" in h for h in html), "the user's controller is in a summary table"
    assert any("slotine_li" in h for h in html), "the model-based example is in a summary table"
    tables = [h for h in html if 'class="jointlab-results"' in h]
    assert tables and "rms_e1 [rad]" in tables[0] and "peak_torque [N·m]" in tables[0], "Results shows its table"
    plot_cell = next(cell for cell in code if ".plot(" in cell.source)
    images = [o for o in plot_cell.outputs if "image/png" in o.get("data", {})]
    assert len(images) == 1, f"the figure is shown as one PNG, got {[list(o.get('data', {})) for o in plot_cell.outputs]}"
    png = base64.b64decode(images[0]["data"]["image/png"])
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert not any("<Figure size" in o.get("data", {}).get("text/plain", "") and "image/png" not in o.get("data", {})
                   for o in outputs), "no figure shown as its repr alone"
    last = "".join(o.get("text", "") for o in code[-1].outputs).split()
    assert len(last) == 3 and all("jointlab-" in f for f in last)
    assert not [f for f in last if Path(f).exists()], "closed results remove their temporary folders"
    assert not any(cell.get("outputs") for cell in nbformat.read(EXAMPLES / "tutorial.ipynb", as_version=4).cells
                   if cell.cell_type == "code"), "the notebook is kept without outputs"
