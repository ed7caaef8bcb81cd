"""Faults and repetition: signals, full disks, unwritable folders, and bit-for-bit reruns."""

from __future__ import annotations

import errno
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from jointlab.cli import main as cli
from jointlab.io import outputs

from conftest import EXPERIMENTS, REPO

LONG = """name = "long"
duration = 40.0
[reference]
kind = "report_eq27"
q0 = [0.0, 0.0]
[[controllers]]
type = "pd"
[[controllers]]
type = "pp"
[[controllers]]
type = "pp_sm"
[[controllers]]
type = "lqr"
Q = [10000.0, 10000.0, 10.0, 10.0]
"""


def _start(args, cwd):
    return subprocess.Popen([sys.executable, "-m", "jointlab.cli.main", *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _wait_for(path: Path, timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.exists():
            return
        time.sleep(0.02)
    raise AssertionError(f"{path} never appeared")


@pytest.mark.slow
@pytest.mark.parametrize("sig, code, name", [(signal.SIGINT, 130, "SIGINT"), (signal.SIGTERM, 143, "SIGTERM")])
def test_a_signal_mid_run_keeps_whole_files_and_exits_with_the_signal_code(tmp_path, sig, code, name):
    spec = tmp_path / "long.toml"
    spec.write_text(LONG)
    out = tmp_path / "out"
    proc = _start(["run", str(spec), "--out", str(out), "--no-video"], REPO)
    _wait_for(out / "long" / "pd.json")
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"jointlab: interrupted by {name}; kept ")
    files = [p for p in (out / "long").iterdir()]
    assert not [p for p in files if p.name.startswith(".")], "a temporary file was left behind"
    csvs = [p for p in files if p.suffix == ".csv" and p.name != "summary.csv"]
    assert csvs and len(csvs) < 4, "the run should have been cut short"
    for path in csvs:
        data = np.loadtxt(path, delimiter=",", skiprows=1)
        assert data.shape[0] == 40001  # every kept CSV is whole
        json.loads(path.with_suffix(".json").read_text())


def test_unwritable_output_folder_fails_before_any_work(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code = cli.main(["run", str(EXPERIMENTS / "regulation.toml"), "--out", str(blocker / "sub"), "--no-video"])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("jointlab: error: --out: cannot write to") and "\n" not in err


def test_too_little_free_space_fails_before_any_work(tmp_path, capsys, monkeypatch):
    class Usage:
        free = 1000

    monkeypatch.setattr(cli.shutil, "disk_usage", lambda path: Usage)
    out = tmp_path / "out"
    code = cli.main(["run", str(EXPERIMENTS / "regulation.toml"), "--out", str(out), "--no-video"])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert "has 0 MB free; this job writes about" in err and "\n" not in err
    assert list(out.iterdir()) == []


def test_disk_full_mid_run_leaves_no_partial_file(tmp_path, capsys, monkeypatch):
    real = outputs.publish
    calls = {"n": 0}

    def failing_publish(tmp, path):
        calls["n"] += 1
        if calls["n"] == 4:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        real(tmp, path)

    monkeypatch.setattr(outputs, "publish", failing_publish)
    out = tmp_path / "out"
    code = cli.main(["run", str(EXPERIMENTS / "regulation.toml"), "--out", str(out), "--no-video"])
    assert code == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("jointlab: error: cannot write") and "No space left on device" in err
    written = list((out / "regulation").iterdir())
    assert len(written) == 3 and not [p for p in written if p.name.startswith(".")]


@pytest.mark.slow
def test_same_file_same_bytes_in_a_fresh_process(tmp_path):
    for sub in ("a", "b"):
        proc = subprocess.run([sys.executable, "-m", "jointlab.cli.main", "run", str(EXPERIMENTS / "tracking_mismatch.toml"),
                               "--out", str(tmp_path / sub), "--no-video", "--controllers", "fbl,pp_dr,pp_sm,lqr"],
                              cwd=REPO, capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
    a, b = tmp_path / "a" / "tracking_mismatch", tmp_path / "b" / "tracking_mismatch"
    names = sorted(p.name for p in a.iterdir() if p.is_file())
    assert names == sorted(p.name for p in b.iterdir() if p.is_file())
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    meta = json.loads((a / "pp_sm.json").read_text())
    assert meta["mismatch"]["seed"] == 1 and {"mujoco", "pinocchio", "control", "numpy"} <= set(meta["versions"])


@pytest.mark.slow
def test_sigint_during_a_video_render_keeps_whole_videos_only(tmp_path):
    assert cli.main(["run", str(EXPERIMENTS / "regulation.toml"), "--out", str(tmp_path), "--no-video"]) == 0
    exp = tmp_path / "regulation"
    proc = _start(["video", str(exp), "--jobs", "2", "--size", "320x240", "--fps", "30"], REPO)
    videos = exp / "videos"
    end = time.monotonic() + 120
    while time.monotonic() < end and not (videos.is_dir() and any(p.suffix == ".mp4" for p in videos.iterdir())):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    # one line: no worker traceback, no "leaked semaphore" from the resource tracker, no "Exception ignored"
    assert len(lines) == 1 and lines[0].startswith("jointlab: interrupted by SIGINT; kept "), lines
    kept = sorted(videos.iterdir())
    assert not [p for p in kept if p.name.startswith(".")], [p.name for p in kept]
    import imageio_ffmpeg

    for path in kept:
        frames = imageio_ffmpeg.read_frames(str(path))
        meta = next(frames)
        if path.stem != "grid":
            assert meta["size"] == (320, 240)
        assert sum(1 for _ in frames) == 61  # 2 s at 30 fps, both ends: whole videos only


SWEEP = """name = "interruptible"
experiments = ["{exp}/regulation.toml", "{exp}/tracking_mismatch.toml"]
controllers = ["fbl", "pd", "pp", "pp_sm"]
duration = 1.0
[grid]
n_r = [0.1, 0.3, 0.5]
seeds = 25
"""


@pytest.mark.slow
def test_sigint_during_a_sweep_keeps_finished_chunks_and_resume_completes_it(tmp_path):
    spec = tmp_path / "sweep.toml"
    spec.write_text(SWEEP.format(exp=EXPERIMENTS))
    out = tmp_path / "out"
    proc = _start(["sweep", str(spec), "--out", str(out), "--chunk-size", "20", "--workers", "2"], REPO)
    end = time.monotonic() + 120
    while time.monotonic() < end and not ((out / "chunks").is_dir() and len(list((out / "chunks").glob("chunk-*.csv"))) >= 2):
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    # one line: no worker traceback, no "leaked semaphore" from the resource tracker, no "Exception ignored"
    assert len(lines) == 1 and lines[0].startswith("jointlab: interrupted by SIGINT; kept "), lines
    kept = sorted((out / "chunks").glob("chunk-*.csv"))
    assert 2 <= len(kept) < 30, "the sweep should have been cut short"
    assert not [p for p in out.rglob(".*") if p.is_file()], "a temporary file was left behind"
    assert not (out / "results.csv").exists()
    resumed = subprocess.run([sys.executable, "-m", "jointlab.cli.main", "sweep", str(spec), "--out", str(out), "--resume"],
                             cwd=REPO, capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    fresh = subprocess.run([sys.executable, "-m", "jointlab.cli.main", "sweep", str(spec), "--out", str(tmp_path / "fresh"),
                            "--chunk-size", "20"], cwd=REPO, capture_output=True, text=True)
    assert fresh.returncode == 0, fresh.stderr
    assert (out / "results.csv").read_bytes() == (tmp_path / "fresh" / "results.csv").read_bytes()


@pytest.mark.slow
def test_sigterm_during_video_stops_the_queued_videos_at_once(tmp_path):
    assert cli.main(["run", str(EXPERIMENTS / "regulation.toml"), "--out", str(tmp_path), "--no-video"]) == 0
    exp = tmp_path / "regulation"
    proc = _start(["video", str(exp), "--jobs", "2", "--size", "320x240", "--fps", "60"], REPO)
    videos = exp / "videos"
    end = time.monotonic() + 120
    while time.monotonic() < end and not (videos.is_dir() and any(p.suffix == ".mp4" for p in videos.iterdir())):
        time.sleep(0.05)
    sent = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    waited = time.monotonic() - sent
    assert proc.returncode == 143, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jointlab: interrupted by SIGTERM; kept "), lines  # no worker tracebacks
    assert waited < 5.0, f"took {waited:.1f} s to stop"
    kept = sorted(videos.iterdir())
    assert not [p for p in kept if p.name.startswith(".")], [p.name for p in kept]
    assert len(kept) < 12, "every queued video was rendered: the signal was not honoured promptly"
    import imageio_ffmpeg

    for path in kept:
        frames = imageio_ffmpeg.read_frames(str(path))
        next(frames)
        assert sum(1 for _ in frames) == 121  # 2 s at 60 fps, both ends: whole videos only


@pytest.mark.parametrize("where", ["missing folder", "a file as folder", "a folder as file"])
def test_bench_to_an_unwritable_path_fails_before_the_work(tmp_path, capsys, monkeypatch, where):
    from jointlab.bench import suite

    monkeypatch.setattr(suite, "run", lambda **kw: (_ for _ in ()).throw(AssertionError("the benchmark ran")))
    (tmp_path / "file").write_text("x")
    target = {"missing folder": tmp_path / "no" / "b.json", "a file as folder": tmp_path / "file" / "b.json",
              "a folder as file": tmp_path}[where]
    for flag in ("--json", "--markdown"):
        assert cli.main(["bench", "--quick", flag, str(target)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith(f"jointlab: error: {flag}: ") and "\n" not in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


HUGE = '''
from jointlab.control.base import Controller
from jointlab.control.open_loop import NoGains


class Huge(Controller):
    """Commands a motor torque beyond MuJoCo's 1e10 N m bound from t = 20 ms (MuJoCo would zero it)."""

    name = "huge"
    gains_type = NoGains

    @staticmethod
    def law(p, k, x, out):
        out[:] = 1e11 if p.t[k] >= 0.02 else 0.0
'''


def test_a_sweep_classifies_a_control_mujoco_would_zero_as_the_single_run_does(tmp_path):
    """A control MuJoCo zeroes (mjWARN_BADCTRL) ends the run as "mujoco_badctrl", incomplete, at the
    same step, in a single run and in every sweep row; the healthy controller's rows stay complete."""
    import csv

    (tmp_path / "huge_at_20ms.py").write_text(HUGE)
    (tmp_path / "exp.toml").write_text('name = "mini"\nduration = 0.1\n[reference]\nkind = "constant"\nq = [0.1, 0.1]\n'
                                       '[[controllers]]\ntype = "pd"\nkp = 500.0\nkd = 100.0\n'
                                       '[[controllers]]\ntype = "huge_at_20ms:Huge"\nname = "huge"\n')
    (tmp_path / "sweep.toml").write_text('name = "s"\nexperiments = ["exp.toml"]\ncontrollers = ["pd", "huge"]\n'
                                         'duration = 0.1\n[grid]\nn_r = [0.0, 0.2]\nseeds = 2\n')
    assert cli.main(["run", str(tmp_path / "exp.toml"), "--out", str(tmp_path / "run"), "--no-video"]) == 0
    single = json.loads((tmp_path / "run" / "mini" / "huge.json").read_text())
    assert single["complete"] is False and single["failure_kind"] == "mujoco_badctrl"
    assert "at step 20, t = 0.020 s" in single["failure"]
    assert cli.main(["sweep", str(tmp_path / "sweep.toml"), "--out", str(tmp_path / "sweep"), "--workers", "1"]) == 0
    rows = list(csv.DictReader((tmp_path / "sweep" / "results.csv").open()))
    huge = [r for r in rows if r["controller"] == "huge"]
    assert len(huge) == 4 and len(rows) == 8
    for row in huge:
        assert (row["complete"], row["failure"], float(row["fail_time"])) == ("false", "mujoco_badctrl", 0.02)
    assert all(r["complete"] == "true" and r["failure"] == "" for r in rows if r["controller"] == "pd")


# --- a user's controller code that fails ---------------------------------------------------------
USER_MODULE = '''
from dataclasses import dataclass
from typing import Any
import numpy as np
from jointlab.control import Controller, Gains
from jointlab.errors import ConfigError

@dataclass(frozen=True)
class G(Gains):
    kp: Any = 100.0          # not checked: a string reaches the law
    fail_at: int = -1        # control step at which the law raises
    what: str = ""           # which exception

def fail(what):
    if what == "SystemExit":
        raise SystemExit(0)
    if what == "KeyboardInterrupt":
        raise KeyboardInterrupt
    if what == "KeyError":
        return {}["missing_key"]
    if what == "IndexError":
        return [][3]
    if what == "AttributeError":
        return None.no_such_attribute
    raise TypeError("unsupported operand in the user's law")

class Law(Controller):
    name = "userlaw"
    gains_type = G
    def __init__(self, gains, model, *, dt):
        super().__init__(gains, model, dt=dt)
        if gains.what == "constructor":
            raise OSError("the constructor could not open its table")
    def setup(self, ref):
        if self.gains.what == "setup_config":
            raise ConfigError("userlaw.kp: expected a table file, got none")
        if self.gains.what == "setup":
            {}["setup_key"]
        return {"kp": np.full(self.n, 1.0) * 0 + 1.0, "gain": np.array([0.0]), "fail_at": np.array([float(self.gains.fail_at)])}
    @staticmethod
    def law(p, k, x, out):
        if p.fail_at[0, 0] >= 0 and k >= p.fail_at[0, 0]:
            fail(WHAT)
        out[:] = -p.kp * x[:, :2] * 50.0 * KP
'''

USER_EXPERIMENT = '''name = "userexp"
duration = 0.2
[reference]
kind = "constant"
q = [0.1, 0.0]
[[controllers]]
type = "pd"
[[controllers]]
name = "mine"
type = "{module}:Law"
fail_at = {fail_at}
what = "{what}"
'''


def _user_case(tmp_path: Path, what: str, fail_at: int, *, kp: str = "1.0", module: str | None = None) -> Path:
    module = module or f"userlaw_{what.lower()}_{fail_at}".replace("-", "m")
    folder = tmp_path / "exp"
    folder.mkdir(exist_ok=True)
    (folder / f"{module}.py").write_text(USER_MODULE + f"\nWHAT = {what!r}\nKP = {kp}\n")
    path = folder / "userexp.toml"
    path.write_text(USER_EXPERIMENT.format(module=module, fail_at=fail_at, what=what))
    return path


def _run_main(capsys, *args) -> tuple[int, str]:
    capsys.readouterr()
    code = cli.main(list(args))
    return code, capsys.readouterr().err


def _assert_user_report(err: str, module: str, exc: str) -> None:
    first, *frames = err.rstrip("\n").split("\n")
    assert first.startswith("jointlab: error: controllers[1] (mine): "), first
    assert f"controller 'mine' ({module}:Law, module {module})" in first and exc in first, first
    assert frames, "no frame of the user's code"
    assert any(f"{module}.py" in line for line in frames)
    assert not any("jointlab/" in line or "site-packages" in line for line in frames if line.lstrip().startswith("File")), frames
    assert "Traceback" not in err


@pytest.mark.parametrize("what", ["TypeError", "AttributeError", "IndexError", "KeyError", "SystemExit"])
def test_a_user_law_that_raises_mid_run_keeps_the_runs_before_and_marks_the_folder_incomplete(tmp_path, capsys, what):
    path = _user_case(tmp_path, what, fail_at=60)
    out = tmp_path / "out"
    code, err = _run_main(capsys, "run", str(path), "--out", str(out), "--no-video")
    module = f"userlaw_{what.lower()}_60"
    assert code == 1, err
    _assert_user_report(err, module, what)
    assert "marked incomplete (incomplete.json)" in err.splitlines()[0]
    folder = out / "userexp"
    assert (folder / "pd.csv").is_file() and json.loads((folder / "pd.json").read_text())["complete"] is True
    marker = json.loads((folder / "incomplete.json").read_text())
    assert marker["complete"] is False and marker["runs_written"] == ["pd"] and marker["runs_missing"] == ["mine"]
    assert not (folder / "summary.csv").exists() and not (folder / "mine.csv").exists()
    assert not [p for p in folder.rglob("*") if outputs.is_temporary(p.name)]


@pytest.mark.parametrize("what", ["TypeError", "KeyError", "SystemExit", "setup", "constructor"])
def test_a_user_controller_that_fails_at_once_is_exit_2_before_any_output(tmp_path, capsys, what):
    path = _user_case(tmp_path, what, fail_at=0)
    out = tmp_path / "out"
    code, err = _run_main(capsys, "run", str(path), "--out", str(out), "--no-video")
    assert code == 2, err
    shown = {"setup": "KeyError", "constructor": "OSError"}.get(what, what)
    _assert_user_report(err, f"userlaw_{what.lower()}_0", shown)
    assert not out.exists()


def test_a_string_gain_that_breaks_the_user_law_is_exit_2_before_any_output(tmp_path, capsys):
    path = _user_case(tmp_path, "none", fail_at=-1, kp='"fast"', module="userlaw_string_gain")
    out = tmp_path / "out"
    code, err = _run_main(capsys, "run", str(path), "--out", str(out), "--no-video")
    assert code == 2, err
    _assert_user_report(err, "userlaw_string_gain", "TypeError")
    assert not out.exists()


def test_a_config_error_from_a_user_setup_is_one_line_before_any_output(tmp_path, capsys):
    path = _user_case(tmp_path, "setup_config", fail_at=-1)
    out = tmp_path / "out"
    code, err = _run_main(capsys, "run", str(path), "--out", str(out), "--no-video")
    assert code == 2
    assert err.count("\n") == 1 and "controllers[1] (mine): " in err and "userlaw.kp: expected a table file" in err
    assert not out.exists()


def test_keyboard_interrupt_from_a_user_law_is_an_interruption_never_exit_0(tmp_path, capsys):
    path = _user_case(tmp_path, "KeyboardInterrupt", fail_at=60)
    code, err = _run_main(capsys, "run", str(path), "--out", str(tmp_path / "out"), "--no-video")
    assert code == 130 and "interrupted by SIGINT" in err


def test_system_exit_at_import_of_a_user_module_is_exit_2_with_its_frame(tmp_path, capsys):
    path = _user_case(tmp_path, "none", fail_at=-1, module="userlaw_exits_at_import")
    module = path.parent / "userlaw_exits_at_import.py"
    module.write_text("import sys\nsys.exit(0)\n" + module.read_text())
    code, err = _run_main(capsys, "run", str(path), "--out", str(tmp_path / "out"), "--no-video")
    assert code == 2, err
    first, *frames = err.rstrip("\n").split("\n")
    assert "importing module 'userlaw_exits_at_import'" in first and "SystemExit(0)" in first
    assert len(frames) == 2 and "userlaw_exits_at_import.py\", line 2, in <module>" in frames[0]
    assert not (tmp_path / "out").exists()


def test_a_user_module_named_like_an_installed_one_is_refused_and_the_library_kept(tmp_path, capsys):
    import control as python_control

    path = _user_case(tmp_path, "none", fail_at=-1, module="control")
    code, err = _run_main(capsys, "run", str(path), "--out", str(tmp_path / "out"), "--no-video")
    assert code == 2
    assert err.count("\n") == 1 and "module 'control' beside the file" in err and "installed module 'control'" in err
    assert sys.modules["control"] is python_control and hasattr(sys.modules["control"], "lqr")


def test_a_user_module_slow_to_import_says_it_is_still_importing(tmp_path, capsys, monkeypatch):
    import jointlab.control as registry
    from jointlab.experiments.files import load_experiment

    monkeypatch.setattr(registry, "IMPORT_NOTICE_AFTER", 0.2)
    path = _user_case(tmp_path, "none", fail_at=-1, module="userlaw_slow_import")
    module = path.parent / "userlaw_slow_import.py"
    module.write_text("import time\ntime.sleep(0.8)\n" + module.read_text())
    capsys.readouterr()
    load_experiment(path)
    err = capsys.readouterr().err
    assert "jointlab: still importing module 'userlaw_slow_import'" in err and "Ctrl-C stops it" in err


SWEEP_WITH_USER_LAW = '''name = "usersweep"
experiments = ["userexp.toml"]
controllers = ["pd", "mine"]
duration = 0.1
[grid]
n_r = [0.0, 0.2]
seeds = 2
'''


@pytest.mark.parametrize("what", ["TypeError", "SystemExit", "constructor"])
def test_a_user_law_that_raises_in_a_sweep_fails_its_runs_only_and_the_sweep_goes_on(tmp_path, capfd, what):
    import csv

    path = _user_case(tmp_path, what, fail_at=30, module=f"userlaw_sweep_{what.lower()}")
    sweep = path.parent / "usersweep.toml"
    sweep.write_text(SWEEP_WITH_USER_LAW)
    out = tmp_path / "sweep"
    code, err = _run_main(capfd, "sweep", str(sweep), "--out", str(out), "--workers", "2", "--chunk-size", "3")
    assert code == 1, err  # the sweep finished, but user code crashed in some of its runs
    with open(out / "results.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 8  # 2 n_r x 2 seeds x 2 controllers
    for row in rows:
        if row["controller"] == "mine":
            assert row["failure"] == "user_code_error" and row["complete"] == "false"
        else:
            assert row["failure"] == "" and row["complete"] == "true", row
    assert "Traceback" not in err and "_RemoteTraceback" not in err
    lines = [line for line in err.splitlines() if line.startswith("jointlab: sweep: sweep runs")]
    shown = {"constructor": "OSError"}.get(what, what)
    assert lines and all(f"userlaw_sweep_{what.lower()}:Law" in line and shown in line for line in lines)
    assert "4 runs failed in the user's controller code" in err


def test_a_dask_executor_with_no_scheduler_fails_before_writing_anything(tmp_path, capsys):
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'name = "s"\nexperiments = ["{EXPERIMENTS / "regulation.toml"}"]\ncontrollers = ["pd"]\nduration = 0.05\n')
    out = tmp_path / "out"
    code, err = _run_main(capsys, "sweep", str(sweep), "--out", str(out), "--executor", "dask://127.0.0.1:1")
    assert code == 2 and err.count("\n") == 1, err
    assert "--executor: no Dask scheduler at dask://127.0.0.1:1" in err
    assert not out.exists()


@pytest.mark.slow
def test_sigterm_during_reproduce_while_its_figures_draw_is_one_line(tmp_path):
    """The figures of the first experiment are being drawn by the workers while the next simulates:
    SIGTERM then gives the one line alone (no "Exception ignored in threading._shutdown")."""
    out = tmp_path / "out"
    proc = _start(["reproduce", "--out", str(out), "--no-video", "--no-report"], REPO)
    end = time.monotonic() + 300
    while time.monotonic() < end and not any(out.glob("*/plots")):
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jointlab: interrupted by SIGTERM; kept "), lines


@pytest.mark.parametrize("what", ["TypeError", "setup"])
def test_a_user_controller_that_fails_during_a_calibration_is_exit_2_with_its_frames_and_no_folder(tmp_path, capsys, what):
    import copy

    from test_hostile_pool import CALIBRATION, toml_text

    path = _user_case(tmp_path, what, fail_at=0, module=f"userlaw_cal_{what.lower()}")
    doc = copy.deepcopy(CALIBRATION)
    doc["controller"] = {"type": f"userlaw_cal_{what.lower()}:Law", "fail_at": 0, "what": what}
    spec = path.parent / "cal.toml"
    spec.write_text(toml_text(doc))
    out = tmp_path / "cal_out"
    code, err = _run_main(capsys, "calibrate", str(spec), "--out", str(out))
    assert code == 2, err
    first, *frames = err.rstrip("\n").split("\n")
    shown = {"setup": "KeyError"}.get(what, what)
    assert first.startswith("jointlab: error: controller: controller 'userlaw_cal_") and shown in first, first
    assert frames and all(line.startswith("  ") for line in frames) and "Traceback" not in err
    assert any(f"userlaw_cal_{what.lower()}.py" in line for line in frames)
    assert not out.exists()
