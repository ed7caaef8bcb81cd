"""The wheel works anywhere: built from a copy of the sources, installed into a fresh virtual
environment outside the checkout, it runs ``jointlab check`` and ``jointlab run regulation`` (a
shipped experiment by name) from an empty folder, its models and experiments inside the package.

No network: the wheel is built without build isolation (this venv's setuptools), installed with
``--no-deps``, and the fresh environment sees this venv's third-party packages through a ``.pth``
file listing their folders (not the checkout: the editable install's own ``.pth`` is not read).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src"

pytestmark = pytest.mark.slow


def _copy_sources(dest: Path) -> Path:
    """What a build reads: pyproject.toml, README.md, src/ (links kept), models/, experiments/, examples/."""
    dest.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, dest / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc")
    shutil.copytree(SRC, dest / "src", symlinks=True, ignore=ignore)
    for name in ("models", "experiments", "examples"):
        shutil.copytree(REPO / name, dest / name, ignore=ignore)
    return dest


def _third_party_paths() -> list[str]:
    """This interpreter's site folders (its venv and what its .pth files add), never the checkout."""
    keep = []
    for entry in sys.path:
        path = Path(entry or ".").resolve()
        if "site-packages" not in path.parts or not path.is_dir():
            continue
        inside_checkout = path == SRC or SRC in path.parents or (REPO in path.parents and ".venv" not in path.parts)
        if inside_checkout:
            continue
        keep.append(str(path))
    return list(dict.fromkeys(keep))


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    work = tmp_path_factory.mktemp("wheel")
    tree = _copy_sources(work / "tree")
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(tree), "--no-deps", "--no-build-isolation", "--no-index",
         "--quiet", "-w", str(work / "dist")],
        capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    (found,) = (work / "dist").glob("jointlab-*.whl")
    return found


@pytest.fixture(scope="module")
def venv(wheel, tmp_path_factory) -> Path:
    """A new venv, outside the checkout, with the wheel installed and this venv's deps visible."""
    root = tmp_path_factory.mktemp("venv") / "env"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(root)], check=True, timeout=300)
    python = root / "bin" / "python"
    site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                               capture_output=True, text=True, check=True).stdout.strip())
    (site / "zz_jointlab_test_deps.pth").write_text("\n".join(_third_party_paths()) + "\n")
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--no-index", "--quiet", str(wheel)],
        capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    return root


def _env(tmp: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env.update(MPLBACKEND="Agg", HOME=str(tmp))
    return env


def test_the_wheel_carries_models_experiments_and_an_spdx_license(wheel):
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        meta = next(zf.read(n).decode() for n in names if n.endswith(".dist-info/METADATA"))
    for name in ("arm2r.xml", "arm2r.urdf", "iiwa14.xml", "iiwa14.urdf", "arm2r_calibrated.urdf"):
        assert f"jointlab/_data/models/{name}" in names
    for name in ("regulation", "tracking_mismatch", "iiwa14_regulation", "robustness_sweep"):
        assert f"jointlab/_data/experiments/{name}.toml" in names
    assert "jointlab/_data/experiments/bench/sweep_100.toml" in names
    for name in ("tutorial.ipynb", "user_ct.py", "user_ct.toml", "slotine_li.py", "slotine_li.toml", "slotine_li_sweep.toml"):
        assert f"jointlab/_data/examples/{name}" in names
    assert {f"jointlab/viz/page/vendor/{n}" for n in ("plotly-basic.min.js", "LICENSE.plotly.txt", "README.md")} <= names
    assert "License-Expression: MIT" in meta


def test_the_installed_package_is_not_the_checkout(venv, tmp_path):
    code = "import jointlab, jointlab.paths as p; print(jointlab.__file__); print(p.MODELS_DIR); print(p.EXPERIMENTS_DIR)"
    proc = subprocess.run([str(venv / "bin" / "python"), "-c", code], cwd=tmp_path, env=_env(tmp_path),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    for line in proc.stdout.split():
        path = Path(line)
        assert venv.resolve() in path.resolve().parents, f"{path} is not inside the new venv"
        assert REPO not in path.resolve().parents


def test_check_and_a_shipped_experiment_by_name_from_an_empty_folder(venv, tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    jointlab = str(venv / "bin" / "jointlab")
    proc = subprocess.run([jointlab, "check"], cwd=empty, env=_env(tmp_path), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    proc = subprocess.run([jointlab, "run", "regulation", "--no-video", "--out", "out"], cwd=empty, env=_env(tmp_path),
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    folder = empty / "out" / "regulation"
    assert (folder / "summary.csv").is_file() and (folder / "fbl.csv").is_file()
    assert (folder / "plots" / "positions.png").is_file()
    assert sorted(p.name for p in empty.iterdir()) == ["out"]

    proc = subprocess.run([jointlab, "run", "iiwa14_regulation", "--no-video", "--out", "out7", "--controllers", "pd"],
                          cwd=empty, env=_env(tmp_path), capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr  # a [robot] file: its MJCF/URDF found beside it, in the package


def test_the_examples_are_copied_out_and_run_from_the_installed_package(venv, tmp_path):
    """``jointlab examples DIR`` copies the shipped examples; the copy runs like the checkout's
    (the user's module found beside its file); a second copy without --force is one line, exit 2."""
    empty = tmp_path / "empty"
    empty.mkdir()
    jointlab = str(venv / "bin" / "jointlab")
    proc = subprocess.run([jointlab, "examples", "ex"], cwd=empty, env=_env(tmp_path), capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    copied = sorted(p.name for p in (empty / "ex").iterdir())
    assert copied == sorted(p.name for p in (REPO / "examples").iterdir() if p.suffix in (".py", ".toml", ".ipynb"))
    assert (empty / "ex" / "slotine_li.py").read_bytes() == (REPO / "examples" / "slotine_li.py").read_bytes()
    again = subprocess.run([jointlab, "examples", "ex"], cwd=empty, env=_env(tmp_path), capture_output=True, text=True,
                           timeout=300)
    assert again.returncode == 2 and again.stderr.count("\n") == 1 and "pass --force" in again.stderr
    proc = subprocess.run([jointlab, "run", "ex/slotine_li.toml", "--no-video", "--out", "out", "--controllers", "slotine_li"],
                          cwd=empty, env=_env(tmp_path), capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (empty / "out" / "slotine_li" / "slotine_li.csv").is_file()
