"""A user's own controller, by the ways in that name it in files: ``type = "module:Class"`` (beside
the experiment file or on the Python path) and the entry-point group ``jointlab.controllers``.

The worked example ``examples/user_ct.py`` (computed torque with a PD outer loop, written in the
one-law style) runs through ``jointlab run``, ``plot``, ``video`` and ``sweep`` (local workers and a
Dask cluster) like a built-in: with fbl's gains it is fbl's law, so both give the same numbers.
Every failure to find the class is one line naming the file and the key.
"""

from __future__ import annotations

import csv
import os
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from jointlab.control import ControllerType, check_controller_class, controller_class, entry_point_names
from jointlab.errors import ConfigError
from jointlab.experiments.files import load_experiment

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"
JOINTLAB = str(Path(sys.executable).with_name("jointlab"))


def jointlab(*args: str, cwd: Path, env: dict | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    full = dict(os.environ, MPLBACKEND="Agg", **(env or {}))
    return subprocess.run([JOINTLAB, *args], cwd=cwd, env=full, capture_output=True, text=True, timeout=timeout)


def read_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def results(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


# --- the worked example, end to end -------------------------------------------------------------
def test_example_runs_plots_and_renders_like_a_builtin(tmp_path):
    """From another folder: the module is found beside the experiment file, not in the cwd."""
    out = tmp_path / "out"
    proc = jointlab("run", str(EXAMPLES / "user_ct.toml"), "--out", str(out), "--no-video", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "user_ct" in proc.stdout
    folder = out / "user_ct"
    mine, builtin = read_csv(folder / "user_ct.csv"), read_csv(folder / "fbl.csv")
    assert set(mine) == set(builtin)
    for key in mine:  # the same law on the same model: the same numbers to rounding
        np.testing.assert_allclose(mine[key], builtin[key], rtol=1e-9, atol=1e-9, err_msg=key)
    meta = (folder / "user_ct.json").read_text()
    assert '"type": "user_ct"' in meta and '"kp": 2500.0' in meta
    assert (folder / "plots" / "user_vs_builtin.png").is_file()
    with open(folder / "summary.csv", newline="") as fh:
        assert [r["controller"] for r in csv.DictReader(fh)] == ["user_ct", "fbl", "pd"]

    proc = jointlab("plot", str(folder), "--format", "svg", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (folder / "plots" / "positions.svg").is_file()
    proc = jointlab("video", str(folder), "--controllers", "user_ct,fbl", "--size", "160x120", "--fps", "5", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (folder / "videos" / "user_ct.mp4").stat().st_size > 0
    assert (folder / "videos" / "grid.mp4").stat().st_size > 0


def test_example_sweeps_on_local_workers(tmp_path):
    out = tmp_path / "sweep"
    proc = jointlab("sweep", str(EXAMPLES / "user_ct_sweep.toml"), "--out", str(out), "--workers", "2", "--chunk-size", "5",
                    cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = results(out / "results.csv")
    assert len(rows) == 3 * 4 * 2
    mine = [r for r in rows if r["controller"] == "user_ct"]
    theirs = [r for r in rows if r["controller"] == "fbl"]
    assert {r["type"] for r in mine} == {"user_ct:ComputedTorque"}
    assert all(r["complete"] == "true" for r in rows)
    for a, b in zip(mine, theirs):  # same coordinates, same numbers
        assert (a["n_r"], a["seed"]) == (b["n_r"], b["seed"])
        np.testing.assert_allclose(float(a["final_error"]), float(b["final_error"]), rtol=1e-9, atol=1e-12)


def test_example_sweeps_on_a_dask_cluster(tmp_path):
    """Dask's worker processes import the user's module from the folder its name carries."""
    distributed = pytest.importorskip("dask.distributed")
    from jointlab.studies.sweep import load_sweep, run_sweep

    sweep = load_sweep(EXAMPLES / "user_ct_sweep.toml")
    quiet = lambda *a, **k: None  # noqa: E731
    run_sweep(sweep, tmp_path / "local", chunk_size=6, echo=quiet)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        address = cluster.scheduler_address.removeprefix("tcp://")
        run_sweep(sweep, tmp_path / "dask", executor=f"dask://{address}", chunk_size=6, echo=quiet)
    local, dask = results(tmp_path / "local" / "results.csv"), results(tmp_path / "dask" / "results.csv")
    assert dask == local
    assert {r["type"] for r in dask} == {"user_ct:ComputedTorque", "fbl"}


def test_the_type_carries_its_folder_through_pickle():
    exp = load_experiment(EXAMPLES / "user_ct.toml")
    ctype = exp.controllers[0].type
    assert isinstance(ctype, ControllerType) and ctype == "user_ct:ComputedTorque"
    again = pickle.loads(pickle.dumps(ctype))
    assert again == ctype and again.search == (str(EXAMPLES),)
    assert controller_class(again).name == "user_ct"
    assert exp.controllers[0].label == "user_ct"


# --- errors: one line naming the file and the key ------------------------------------------------
EXPERIMENT = """
name = "mine"
duration = 0.1
[reference]
kind = "constant"
q = [0.0, 0.0]
[[controllers]]
type = "{type}"
{gains}
"""

MODULES = {
    "broken_at_import.py": "raise RuntimeError('boom at import')\n",
    "not_a_controller.py": "class Plain:\n    pass\n",
    "abstract_one.py": textwrap.dedent("""
        from jointlab.control import Controller, Gains
        class NoLaw(Controller):
            name = "no_law"
            gains_type = Gains
    """),
}


def write_experiment(folder: Path, ctype: str, gains: str = "") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in MODULES.items():
        (folder / name).write_text(text)
    path = folder / "mine.toml"
    path.write_text(EXPERIMENT.format(type=ctype, gains=gains))
    return path


@pytest.mark.parametrize(
    "ctype, message",
    [
        ("nowhere_module:Thing", r"mine\.toml: controllers\[0\]\.type: cannot import module 'nowhere_module' of 'nowhere_module:Thing' .*; looked in .* \(beside the file\), then on the Python path"),
        ("broken_at_import:Thing", r"mine\.toml: controllers\[0\]\.type: importing module 'broken_at_import' of 'broken_at_import:Thing' failed: RuntimeError: boom at import"),
        ("not_a_controller:Missing", r"mine\.toml: controllers\[0\]\.type: module 'not_a_controller' has no 'Missing'"),
        ("not_a_controller:Plain", r"mine\.toml: controllers\[0\]\.type: not_a_controller:Plain is not a controller \(a subclass of jointlab\.control\.Controller\), got type"),
        ("abstract_one:NoLaw", r"mine\.toml: controllers\[0\]\.type: abstract_one:NoLaw does not implement law"),
        ("1bad:Name", r"mine\.toml: controllers\[0\]\.type: expected module:Class \(Python names"),
        ("no_such_controller", r"mine\.toml: controllers\[0\]\.type: unknown controller 'no_such_controller'; expected one of: fbl, .* \(or module:Class\)"),
    ],
)
def test_a_class_that_cannot_be_had_is_one_line(tmp_path, ctype, message):
    path = write_experiment(tmp_path / "exp", ctype)
    with pytest.raises(ConfigError, match=message) as info:
        load_experiment(path)
    assert "\n" not in str(info.value)


def test_the_command_line_says_it_in_one_line(tmp_path):
    path = write_experiment(tmp_path / "exp", "broken_at_import:Thing")
    proc = jointlab("run", str(path), "--out", str(tmp_path / "out"), "--no-video", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.startswith("jointlab: error: mine.toml: controllers[0].type: importing module")
    # the summary line, then the user's own frames only (the module's line), no traceback of jointlab
    first, *frames = proc.stderr.rstrip("\n").split("\n")
    assert len(frames) == 2 and "broken_at_import.py\", line 1, in <module>" in frames[0] and "Traceback" not in proc.stderr


def test_user_gains_are_validated_like_the_builtins(tmp_path):
    folder = tmp_path / "exp"
    folder.mkdir()
    (folder / "user_ct.py").write_text((EXAMPLES / "user_ct.py").read_text())
    path = write_experiment(folder, "user_ct:ComputedTorque", "kq = 1.0")
    with pytest.raises(ConfigError, match=r"mine\.toml: controllers\[0\]\.kq: unknown gain; expected one of: kp, kd"):
        load_experiment(path)
    path = write_experiment(folder, "user_ct:ComputedTorque", "kp = -1.0")
    proc = jointlab("run", str(path), "--out", str(tmp_path / "out"), "--no-video", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr == "jointlab: error: controllers[0] (user_ct): user_ct.kp: expected values > 0, got -1.0\n"


def test_a_module_on_the_python_path(tmp_path, monkeypatch):
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "path_laws.py").write_text("from jointlab.control.pd import PD\n\nclass MyPD(PD):\n    name = 'my_pd'\n")
    monkeypatch.syspath_prepend(str(lib))
    path = write_experiment(tmp_path / "exp", "path_laws:MyPD", "kp = 100.0")
    exp = load_experiment(path)
    assert exp.controllers[0].label == "my_pd"
    assert controller_class(exp.controllers[0].type).__name__ == "MyPD"


def test_check_controller_class_rules():
    from jointlab.control.pd import PD

    assert check_controller_class(PD) is PD
    with pytest.raises(ConfigError, match=r"k: 3 is not a controller"):
        check_controller_class(3, where="k", what="3")

    class Nameless(PD):
        name = ""

    with pytest.raises(ConfigError, match=r"has no name"):
        check_controller_class(Nameless)


# --- entry points of installed packages -----------------------------------------------------------
EP_PACKAGE = '''
"""A package that declares a controller in the entry-point group jointlab.controllers."""
from dataclasses import dataclass

from jointlab.control.pd_g import PDGravity


class EntryPointPDG(PDGravity):
    name = "ep_pd_g"
'''


def install_fake_distribution(site: Path) -> None:
    """What pip leaves for an installed package: the code and a .dist-info with entry_points.txt."""
    pkg = site / "jointlab_ep_demo"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text(EP_PACKAGE)
    info = site / "jointlab_ep_demo-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: jointlab-ep-demo\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[jointlab.controllers]\nep_pd_g = jointlab_ep_demo:EntryPointPDG\nep_broken = jointlab_ep_demo:Nothing\n")


def test_an_entry_point_runs_through_the_command_line(tmp_path):
    site = tmp_path / "site"
    install_fake_distribution(site)
    folder = tmp_path / "exp"
    path = write_experiment(folder, "ep_pd_g", "kp = 500.0\nkd = 100.0")
    out = tmp_path / "out"
    proc = jointlab("run", str(path), "--out", str(out), "--no-video", cwd=tmp_path, env={"PYTHONPATH": str(site)})
    assert proc.returncode == 0, proc.stderr
    assert '"type": "ep_pd_g"' in (out / "mine" / "ep_pd_g.json").read_text()

    path = write_experiment(folder, "ep_broken")
    proc = jointlab("run", str(path), "--out", str(tmp_path / "out2"), "--no-video", cwd=tmp_path, env={"PYTHONPATH": str(site)})
    assert proc.returncode == 2
    assert proc.stderr.startswith("jointlab: error: mine.toml: controllers[0].type: entry point 'ep_broken' of jointlab-ep-demo")
    assert "failed to load: AttributeError" in proc.stderr and proc.stderr.count("\n") == 1


def test_entry_points_are_listed_and_resolved_in_process(tmp_path, monkeypatch):
    site = tmp_path / "site"
    install_fake_distribution(site)
    monkeypatch.syspath_prepend(str(site))
    assert "ep_pd_g" in entry_point_names()
    assert controller_class("ep_pd_g").name == "ep_pd_g"
    with pytest.raises(ConfigError, match=r"unknown controller 'nope'; expected one of: .*ep_broken, ep_pd_g"):
        controller_class("nope")


def test_two_folders_with_a_module_of_the_same_name_each_get_their_own(tmp_path):
    """A module found beside an experiment is that file, even when another file of the same name
    was imported first for another experiment in the same process."""
    from jointlab.control import controller_class, controller_type

    body = ("import numpy as np\nfrom jointlab.control.base import Controller\nfrom jointlab.control.open_loop import NoGains\n"
            "class Law(Controller):\n    name = 'law'\n    gains_type = NoGains\n    WHICH = {which!r}\n"
            "    @staticmethod\n    def law(p, k, x, out):\n        out[:] = 0.0\n")
    for which in ("a", "b"):
        (tmp_path / which).mkdir()
        (tmp_path / which / "same_name_laws.py").write_text(body.format(which=which))
    first = controller_class(controller_type("same_name_laws:Law", beside=tmp_path / "a"))
    second = controller_class(controller_type("same_name_laws:Law", beside=tmp_path / "b"))
    assert (first.WHICH, second.WHICH) == ("a", "b")
    again = controller_class(controller_type("same_name_laws:Law", beside=tmp_path / "b"))
    assert again is second  # the same file is imported once


# --- a subclass that overrides a shipped controller's law runs that law everywhere ---------------------
HALF_PD = '''
"""A user's subclass of the shipped PD whose law halves PD's torque."""
from jointlab.control.pd import PD


class HalfPD(PD):
    name = "half_pd"

    @staticmethod
    def law(p, k, x, out):
        PD.law(p, k, x, out)  # PD's own law (its kernel), then halved
        out *= 0.5
'''

HALF_EXPERIMENT = '''
name = "half"
duration = 0.3

[mismatch]
n_r = 0.3
seed = 1

[initial]
q = [0.0, 0.0]

[reference]
kind = "quintic"
q_start = [0.0, 0.0]
q_goal = [1.0, -1.0]
duration = 0.2

[[controllers]]
type = "half_pd:HalfPD"
name = "half"
kp = 800.0
kd = 120.0

[[controllers]]
type = "pd"
name = "pd"
kp = 800.0
kd = 120.0
'''

HALF_SWEEP = '''
name = "half_sweep"
experiments = ["half.toml"]
controllers = ["half", "pd"]
duration = 0.3
tolerance = 1.0
'''


def _half_case(tmp_path):
    from jointlab.control import make_controller
    from jointlab.experiments import models

    (tmp_path / "half_pd.py").write_text(HALF_PD)
    (tmp_path / "half.toml").write_text(HALF_EXPERIMENT)
    exp = load_experiment(tmp_path / "half.toml")
    plant, model = models.plant(exp), models.controller_model(exp)
    half, pd = (make_controller(s.type, s.gains, model, dt=plant.control_period, where=s.label) for s in exp.controllers)
    assert type(half).__name__ == "HalfPD" and type(pd).__name__ == "PD"
    return exp, plant, half, pd


def _assert_half_of_pd(traj, pd):
    """Every logged torque is half of what PD's law gives on that row's measured state and reference."""
    assert traj.complete and np.abs(traj.u).max() > 1.0
    zero = np.zeros(traj.n)
    for k in range(traj.t.size):
        full = pd.compute(traj.t[k], traj.q[k], traj.dq[k], traj.qd[k], traj.dqd[k], zero)
        np.testing.assert_allclose(traj.u[k], 0.5 * full, rtol=1e-13, atol=1e-12, err_msg=f"row {k}")


def test_a_subclass_overriding_law_runs_its_law_alone_and_in_a_batch(tmp_path):
    from jointlab.sim import simulate

    exp, plant, half, pd = _half_case(tmp_path)
    args = dict(duration=exp.duration, q0=np.array(exp.q0), dq0=np.array(exp.dq0))
    single = simulate(plant, half, exp.reference, **args)[0]
    _assert_half_of_pd(single, pd)
    batch = simulate(plant, [pd, half, pd], exp.reference, **args)
    member = batch.trajectory(1)
    _assert_half_of_pd(member, pd)
    np.testing.assert_array_equal(member.u, single.u)
    np.testing.assert_array_equal(member.q, single.q)


def test_a_subclass_overriding_law_runs_its_law_in_a_sweep(tmp_path):
    from jointlab.sim import simulate
    from jointlab.sim.metrics import run_metrics
    from jointlab.studies.sweep import load_sweep, run_sweep

    exp, plant, half, pd = _half_case(tmp_path)
    single = simulate(plant, half, exp.reference, duration=exp.duration, q0=np.array(exp.q0), dq0=np.array(exp.dq0))[0]
    _assert_half_of_pd(single, pd)
    (tmp_path / "sweep.toml").write_text(HALF_SWEEP)
    run_sweep(load_sweep(tmp_path / "sweep.toml"), tmp_path / "out", chunk_size=2, echo=lambda *a, **k: None)
    rows = {r["controller"]: r for r in results(tmp_path / "out" / "results.csv")}
    expected = run_metrics(single)
    for name in ("peak_torque", "effort", "final_error", "max_error"):  # the sweep ran HalfPD's law, not PD's
        np.testing.assert_allclose(float(rows["half"][name]), getattr(expected, name), rtol=1e-9, err_msg=name)
    assert float(rows["pd"]["peak_torque"]) != pytest.approx(float(rows["half"]["peak_torque"]), rel=1e-3)


def test_a_controller_that_gives_no_law_is_one_line():
    from jointlab.arm.params import ArmParams
    from jointlab.control.base import Controller
    from jointlab.control.pd import PdGains
    from jointlab.model.pinocchio_model import ControllerModel

    class Lawless(Controller):
        name = "lawless"
        gains_type = PdGains

    with pytest.raises(ConfigError, match=r"^lawless: .*Lawless gives no law; expected a kernel .* or a static law\(p, k, x, out\)$"):
        Lawless(PdGains(), ControllerModel.from_params(ArmParams()), dt=1e-3)


# --- the model-based example of the guide: Slotine–Li on the model helpers -------------------------
SL_LAM = 50.0  # examples/slotine_li.toml's lam [1/s]


def test_slotine_li_runs_from_its_file(tmp_path):
    """From another folder, as a file names it; the logged s is ė + Λe of the logged state, and under
    the file's mismatch it tracks within a few fbl errors and far better than pd."""
    out = tmp_path / "out"
    proc = jointlab("run", str(EXAMPLES / "slotine_li.toml"), "--out", str(out), "--no-video", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    folder = out / "slotine_li"
    sl, fbl, pd = (read_csv(folder / f"{c}.csv") for c in ("slotine_li", "fbl", "pd"))
    assert len(sl["t"]) == len(fbl["t"]) == 1001
    for j in (1, 2):
        e, de = sl[f"qd{j}"] - sl[f"q{j}"], sl[f"dqd{j}"] - sl[f"dq{j}"]
        np.testing.assert_allclose(sl[f"s{j}"], de + SL_LAM * e, rtol=1e-9, atol=1e-9)
    peak = lambda run: max(np.abs(run["e1"]).max(), np.abs(run["e2"]).max())  # noqa: E731
    assert peak(sl) < 0.05 and peak(sl) < 0.1 * peak(pd) and peak(sl) < 5 * peak(fbl)
    assert (folder / "plots" / "passivity_vs_computed_torque.png").is_file()


def test_slotine_li_from_python_tracks_on_an_exact_model(tmp_path):
    """jointlab.run with the class itself: on the exact model s starts and stays at zero, so the error
    is only the 1 ms sampling's (below 1e-3 rad), and it follows the 50 rad/s slope Λ."""
    import dataclasses

    sys.path.insert(0, str(EXAMPLES))
    try:
        import jointlab
        from slotine_li import SlotineLi, SlotineLiGains
    finally:
        sys.path.remove(str(EXAMPLES))
    exp = jointlab.load(EXAMPLES / "slotine_li.toml", controllers=["pd"])
    exp = dataclasses.replace(exp, duration=0.8, mismatch=None)  # the exact model
    exp = jointlab.with_controller(exp, SlotineLi, SlotineLiGains(lam=SL_LAM, kd=400.0), name="sl")
    with pytest.raises(ConfigError, match=r"slotine_li\.lam: expected values > 0, got -1\.0"):
        jointlab.run(jointlab.with_controller(exp, SlotineLi, {"lam": -1.0}, name="bad"))
    with jointlab.run(exp) as res:
        run, pd = res["sl"], res["pd"]
        assert run.complete and run.type == "slotine_li"
        assert np.abs(run.e).max() < 1e-3 < np.abs(pd.e).max()
        assert res.temporary and res.folder.is_dir()
    assert not res.folder.exists()


def test_slotine_li_sweeps_on_local_workers(tmp_path):
    out = tmp_path / "sweep"
    proc = jointlab("sweep", str(EXAMPLES / "slotine_li_sweep.toml"), "--out", str(out), "--workers", "2", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = results(out / "results.csv")
    mine = [r for r in rows if r["controller"] == "slotine_li"]
    assert len(mine) == 3 * 3 and len(rows) == 2 * len(mine)
    assert {r["type"] for r in mine} == {"slotine_li:SlotineLi"}
    assert all(r["complete"] == "true" for r in rows)
    exact = [float(r["max_error"]) for r in mine if float(r["n_r"]) == 0.0]
    worst = [float(r["max_error"]) for r in mine if float(r["n_r"]) == 0.4]
    assert max(exact) < 1e-3 and max(exact) < min(worst)  # mismatch is what costs accuracy


def test_jointlab_examples_copies_the_examples_and_refuses_to_overwrite(tmp_path):
    dest = tmp_path / "ex"
    proc = jointlab("examples", str(dest), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    names = sorted(p.name for p in dest.iterdir())
    assert {"tutorial.ipynb", "user_ct.py", "slotine_li.py", "slotine_li.toml", "slotine_li_sweep.toml"} <= set(names)
    assert not [n for n in names if n.startswith("__")]
    (dest / "slotine_li.toml").write_text("# mine\n")
    proc = jointlab("examples", str(dest), cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.startswith("jointlab: error: DIR: ") and "slotine_li.toml" in proc.stderr and "pass --force" in proc.stderr
    assert proc.stderr.count("\n") == 1 and (dest / "slotine_li.toml").read_text() == "# mine\n"
    proc = jointlab("examples", str(dest), "--force", cwd=tmp_path)
    assert proc.returncode == 0 and (dest / "slotine_li.toml").read_bytes() == (EXAMPLES / "slotine_li.toml").read_bytes()
    (tmp_path / "afile").write_text("x")
    proc = jointlab("examples", str(tmp_path / "afile"), cwd=tmp_path)
    assert proc.returncode == 2 and "is not a folder" in proc.stderr


def test_slotine_li_runs_unchanged_on_the_iiwa14():
    """The same class on a 7R arm (a [robot] file): Λ = 20 1/s, so an initial error is down by
    e^(−20·0.8) long before the end; the final error is below 1e-3 rad on every joint."""
    import dataclasses

    sys.path.insert(0, str(EXAMPLES))
    try:
        import jointlab
        from slotine_li import SlotineLi, SlotineLiGains
    finally:
        sys.path.remove(str(EXAMPLES))
    exp = jointlab.load("iiwa14_tracking", controllers=["fbl"])
    exp = dataclasses.replace(jointlab.with_controller(exp, SlotineLi, SlotineLiGains(lam=20.0, kd=100.0)), duration=1.0)
    with jointlab.run(exp) as res:
        run = res["slotine_li"]
        assert run.complete and run.q.shape == (1001, 7)
        assert np.abs(run.e[-1]).max() < 1e-3
        assert run.frame()[[f"s{j}" for j in range(1, 8)]].shape == (1001, 7)
