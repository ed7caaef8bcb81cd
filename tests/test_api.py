"""The Python API (jointlab.load, with_controller, run, Results, Run) and what importing it does.

``import jointlab`` is light and leaves the environment alone; rendering still works headless
with ``MUJOCO_GL`` unset (the backend is picked when the first renderer is made) or set.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import jointlab
from jointlab.control.base import affine, affine_setup

REPO = Path(__file__).resolve().parents[1]


def short(exp, duration=0.3):
    return dataclasses.replace(exp, duration=duration)


# --- import and environment ---------------------------------------------------------------------
ENV_PROBE = """
import json, os, sys
before = dict(os.environ)
import jointlab
after_import = dict(os.environ)
heavy = sorted(m for m in ("mujoco", "pinocchio", "matplotlib", "control") if m in sys.modules)
print(json.dumps({"same": before == after_import, "heavy": heavy}))
"""

RENDER_PROBE = """
import os
{first}
import jointlab
from jointlab.viz.frames import ArmFrames
with ArmFrames(jointlab.ArmParams(), (64, 48)) as frames:
    img = frames.render([0.3, -0.4])
from jointlab.viz.gl import active_backend
print(img.shape, int(img.std() > 5), active_backend(), os.environ.get("MUJOCO_GL"))
"""


def _clean_env(**extra):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY")}
    env.update(extra)
    return env


@pytest.mark.parametrize("gl", [None, "egl"])
def test_import_jointlab_leaves_the_environment_alone_and_is_light(gl):
    env = _clean_env(**({"MUJOCO_GL": gl} if gl else {}))
    proc = subprocess.run([sys.executable, "-c", ENV_PROBE], env=env, capture_output=True, text=True, timeout=120, check=True)
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert got == {"same": True, "heavy": []}


@pytest.mark.parametrize("first, gl", [("", None), ("import mujoco", None), ("", "egl")])
def test_rendering_works_headless_whatever_imported_mujoco_first(first, gl):
    """MUJOCO_GL unset: jointlab picks egl when the renderer is made, even after mujoco was
    imported (it would have chosen GLFW); set: the user's choice is used as it is."""
    env = _clean_env(**({"MUJOCO_GL": gl} if gl else {}))
    proc = subprocess.run([sys.executable, "-c", RENDER_PROBE.format(first=first)], env=env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["(48,", "64,", "3)", "1", "egl", str(gl)]


def test_lazy_names_are_there():
    for name in jointlab.__all__:
        assert getattr(jointlab, name) is not None
    assert "load" in dir(jointlab)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        jointlab.nope  # noqa: B018


# --- load ----------------------------------------------------------------------------------------
def test_load_by_name_or_file():
    by_name = jointlab.load("regulation")
    by_file = jointlab.load(REPO / "experiments" / "regulation.toml")
    assert by_name == by_file
    assert "regulation" in jointlab.shipped_experiments()
    some = jointlab.load("regulation", controllers=["pd", "fbl"])
    assert [c.label for c in some.controllers] == ["fbl", "pd"]  # the file's order


def test_load_errors_are_one_line():
    with pytest.raises(jointlab.ConfigError, match=r"^nosuch: no such experiment file, nor a shipped experiment; expected a path or one of: .*regulation"):
        jointlab.load("nosuch")
    with pytest.raises(jointlab.ConfigError, match=r"unknown controller 'nope' in regulation"):
        jointlab.load("regulation", controllers=["nope"])
    with pytest.raises(jointlab.ConfigError, match="expected a list of names"):
        jointlab.load("regulation", controllers="fbl")


# --- with_controller -----------------------------------------------------------------------------
def test_with_controller_adds_and_swaps():
    exp = jointlab.load("regulation", controllers=["fbl", "pd"])
    added = jointlab.with_controller(exp, "pd", {"kp": 800.0}, name="pd_stiff")
    assert [c.label for c in added.controllers] == ["fbl", "pd", "pd_stiff"]
    swapped = jointlab.with_controller(added, "pd_g", {"kp": 500.0, "kd": 100.0}, name="pd")
    assert [(c.label, str(c.type)) for c in swapped.controllers] == [("fbl", "fbl"), ("pd", "pd_g"), ("pd_stiff", "pd")]
    assert [c.label for c in exp.controllers] == ["fbl", "pd"]  # unchanged


def test_with_controller_refuses_bad_gains_in_one_line():
    exp = jointlab.load("regulation", controllers=["fbl"])
    with pytest.raises(jointlab.ConfigError, match=r"controller pd\.kq: unknown gain; expected one of: kp, kd"):
        jointlab.with_controller(exp, "pd", {"kq": 1.0})
    from jointlab.control.fbl import FblGains

    with pytest.raises(jointlab.ConfigError, match="expected gains of type PdGains, got FblGains"):
        jointlab.with_controller(exp, "pd", FblGains())
    with pytest.raises(jointlab.ConfigError, match=r"unknown controller 'nope'"):
        jointlab.with_controller(exp, "nope")
    with pytest.raises(jointlab.ConfigError, match="is not a controller"):
        jointlab.with_controller(exp, dict)
    bad = jointlab.with_controller(exp, "pd", {"kp": -5.0})
    with pytest.raises(jointlab.ConfigError, match=r"^controllers\[1\] \(pd\): pd\.kp: expected values > 0, got -5\.0$"):
        jointlab.run(short(bad))


# --- a controller written in Python and used directly ---------------------------------------------
@dataclass(frozen=True)
class SpringGains(jointlab.Gains):
    """k [N·m/rad], c [N·m·s/rad] on the joint side."""

    k: float = 300.0
    c: float = 60.0


class Spring(jointlab.Controller):
    """A PD written in a test: tau = k e + c ė, as an affine law on x = (q, q̇)."""

    name = "spring"
    gains_type = SpringGains
    per_row = ("ff",)

    def __init__(self, gains, model, *, dt):
        super().__init__(gains, model, dt=dt)
        self.k = jointlab.per_joint("spring.k", gains.k, self.n)
        self.c = jointlab.per_joint("spring.c", gains.c, self.n)

    def setup(self, ref):
        kp, kd = self.k / self.gear, self.c / self.gear
        G = np.hstack([np.diag(kp), np.diag(kd)])
        return affine_setup(G, ref.q * kp + ref.dq * kd)

    @staticmethod
    def law(p, k, x, out):
        affine(p, k, x, out)


def test_a_python_class_runs_and_matches_the_builtin_law(tmp_path):
    exp = short(jointlab.load("regulation", controllers=["pd"]))
    exp = jointlab.with_controller(exp, Spring, SpringGains(k=500.0, c=100.0))
    res = jointlab.run(exp, out=tmp_path)
    assert list(res) == ["pd", "spring"] and len(res) == 2
    assert res.folder == tmp_path / "regulation"
    mine, builtin = res["spring"], res["pd"]
    assert mine.type == "spring" and mine.complete
    for key in ("t", "q", "dq", "qd", "e", "u", "tau"):
        np.testing.assert_allclose(getattr(mine, key), getattr(builtin, key), rtol=1e-12, atol=1e-12, err_msg=key)
    assert (tmp_path / "regulation" / "spring.csv").is_file()
    with pytest.raises(KeyError, match="'nope': no such run; expected one of: pd, spring"):
        res["nope"]


# --- results: arrays, tables, figures, videos -----------------------------------------------------
@pytest.fixture(scope="module")
def results(tmp_path_factory):
    exp = short(jointlab.load("regulation_mismatch", controllers=["fbl", "pd", "pp_sm"]), 0.4)
    return jointlab.run(exp, out=tmp_path_factory.mktemp("api"))


def test_arrays_and_frames(results):
    run = results["fbl"]
    rows = int(round(0.4 / 1e-3)) + 1
    assert run.t.shape == (rows,) and run.q.shape == (rows, 2) and run.u.shape == (rows, 2)
    np.testing.assert_allclose(run.e, run.qd - run.q)
    cols = run.columns()
    assert list(cols)[:5] == ["t", "q1", "q2", "dq1", "dq2"]
    df = run.frame()
    assert df.index.name == "t" and len(df) == rows
    np.testing.assert_array_equal(df["q2"].to_numpy(), run.q[:, 1])
    assert "s1" in results["pp_sm"].frame().columns  # the sliding surface, an internal


def test_summary_table(results):
    table = results.summary()
    assert list(table.index) == ["fbl", "pd", "pp_sm"]
    assert table.loc["pd", "type"] == "pd"
    assert bool(table["complete"].all())
    assert table.loc["fbl", "final_error"] < table.loc["pd", "final_error"]
    assert "fbl" in repr(results) and "rms e [rad]" in repr(results)


def test_plot(results):
    from matplotlib.figure import Figure

    fig = results.plot("errors", save=True, fmt="svg")
    assert isinstance(fig, Figure)
    assert (results.folder / "plots" / "errors.svg").is_file()
    assert "sliding" in results.figures()
    with pytest.raises(jointlab.ConfigError, match=r"no figure 'nope'; expected one of: positions, errors, torques"):
        results.plot("nope")


def test_video(results):
    one = results.video(["pd"], fps=5, size=(160, 120), show=False)
    assert one == results.folder / "videos" / "pd.mp4" and one.stat().st_size > 0
    grid = results.video(["fbl", "pd"], fps=5, size=(160, 120), show=False)
    assert grid.name == "grid.mp4"
    from jointlab.api import read_frames

    frames = read_frames(grid)
    assert frames.shape[0] == 3 and frames.shape[-1] == 3  # t = 0, 0.2, 0.4 s
    with pytest.raises(jointlab.ConfigError, match="controllers: unknown 'nope'"):
        results.video(["nope"], show=False)


# --- failures ------------------------------------------------------------------------------------
def test_a_diverging_run_is_kept_or_raised(tmp_path):
    exp = jointlab.with_controller(short(jointlab.load("regulation", controllers=["fbl"]), 0.5), "pd",
                                   {"kp": 1e6, "kd": 0.0}, name="wild")
    res = jointlab.run(exp, out=tmp_path / "kept")
    assert res["fbl"].complete and not res["wild"].complete
    assert len(res["wild"].t) < len(res["fbl"].t)
    with pytest.raises(jointlab.SimulationDiverged, match=r"^regulation/wild: .* at step \d+, t = ") as info:
        jointlab.run(exp, out=tmp_path / "raised", raise_on_failure=True)
    err = info.value
    assert err.label == "wild" and err.step == len(res["wild"].t)
    assert err.time == pytest.approx(err.step * 1e-3) and err.kind in ("diverged", "nonfinite_torque", "mujoco_badctrl")
    assert isinstance(err, RuntimeError) and isinstance(err, jointlab.JointlabError)


def test_run_refuses_what_is_not_an_experiment():
    with pytest.raises(jointlab.ConfigError, match="expected an Experiment"):
        jointlab.run("regulation")


# --- notebooks: tables, inline figures, temporary folders ---------------------------------------
def test_results_show_as_an_html_table_with_units(results):
    page = results._repr_html_()
    assert page.count("<tr>") == 1 + 3  # the header and one row per controller
    for header in ("controller", "rms_e1 [rad]", "max_error [rad]", "settling_time [s]", "effort [N²·m²·s]",
                   "peak_torque [N·m]"):
        assert f"<th>{header}</th>" in page
    table = results.summary()
    assert f"<td>{table.loc['pd', 'final_error']:.4g}</td>" in page
    assert "<td>pp_sm</td>" in page and str(results.folder) in page


def test_figures_display_as_png_in_an_ipython_shell(results):
    """The formatter Jupyter's inline display would need %matplotlib for: registered on first plot."""
    shell_mod = pytest.importorskip("IPython.core.interactiveshell")
    shell = shell_mod.InteractiveShell.instance()
    try:
        fig = results.plot("positions")
        data, _ = shell.display_formatter.format(fig)
        assert data["image/png"][:8] == b"\x89PNG\r\n\x1a\n"
    finally:
        shell_mod.InteractiveShell.clear_instance()


def test_a_temporary_folder_goes_with_its_results():
    exp = short(jointlab.load("regulation", controllers=["pd"]), 0.05)
    res = jointlab.run(exp)
    folder = res.folder.parent
    assert res.temporary and folder.name.startswith("jointlab-regulation-") and (res.folder / "pd.csv").is_file()
    q = res["pd"].q
    res.close()
    assert not folder.exists() and q.shape == (51, 2)  # the arrays stay
    with pytest.raises(jointlab.ConfigError, match=r"^folder: .* was removed .*expected run\(exp, out=\.\.\.\)"):
        res.plot("errors")
    res.close()  # twice is fine
    again = jointlab.run(exp)
    folder = again.folder.parent
    del again
    import gc

    gc.collect()
    assert not folder.exists(), "garbage collection removes it too"
    with jointlab.run(exp) as inside:
        folder = inside.folder.parent
        assert folder.is_dir()
    assert not folder.exists()


def test_a_folder_given_as_out_is_kept(tmp_path):
    exp = short(jointlab.load("regulation", controllers=["pd"]), 0.05)
    with jointlab.run(exp, out=tmp_path) as res:
        assert not res.temporary
    assert (tmp_path / "regulation" / "pd.csv").is_file()


def test_api_errors_name_the_argument_not_the_flag():
    with pytest.raises(jointlab.ConfigError, match=r"^controllers: unknown controller 'nope' in regulation; expected some of: ") as info:
        jointlab.load("regulation", controllers=["nope"])
    assert "--controllers" not in str(info.value)
