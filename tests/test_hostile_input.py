"""Malformed, hostile and huge experiment files: always a ConfigError one-liner, never a traceback,
a hang or partial output. Nothing in a file is evaluated."""

from __future__ import annotations

import copy
import math

import tomllib
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jointlab.cli import main as cli
from jointlab.errors import ConfigError
from jointlab.experiments.files import Experiment, parse_experiment

from conftest import EXPERIMENTS
from hostile_files import MINI_PD_PP, hostile_file, key_paths

BASE = tomllib.loads((EXPERIMENTS / "tracking_mismatch.toml").read_text())

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-10**12, max_value=10**12),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.just(float("nan")), st.just(math.inf), st.just(-1e308), st.just("../../etc/passwd"), st.just("/abs/path"),
    st.just("__import__('os').system('true')"),
)
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=6), st.dictionaries(st.text(max_size=8), inner, max_size=4)), max_leaves=12)


PATHS = list(key_paths(BASE))


def _set(doc, path, value):
    target = doc
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value


def _outcome(doc):
    try:
        return parse_experiment(doc)
    except ConfigError as exc:
        message = str(exc)
        assert message and "\n" not in message
        return exc


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(PATHS), values)
def test_any_value_at_any_key_is_accepted_or_refused_with_a_config_error(path, value):
    doc = copy.deepcopy(BASE)
    _set(doc, path, value)
    result = _outcome(doc)
    assert isinstance(result, (Experiment, ConfigError))


@settings(max_examples=150, deadline=None)
@given(st.dictionaries(st.text(min_size=1, max_size=10), values, max_size=4), st.sampled_from([(), ("arm",), ("reference",), ("mismatch",), ("initial",)]))
def test_unknown_keys_anywhere_are_refused(extra, where):
    doc = copy.deepcopy(BASE)
    doc.setdefault("arm", {})
    target = doc
    for key in where:
        target = target[key]
    known = set(target)
    extra = {k: v for k, v in extra.items() if k not in known}
    if not extra:
        return
    target.update(extra)
    result = _outcome(doc)
    assert isinstance(result, ConfigError)


@settings(max_examples=25, deadline=None)
@given(st.integers(min_value=3, max_value=200_000))
def test_huge_arrays_are_refused_quickly(size):
    doc = copy.deepcopy(BASE)
    doc["initial"]["q"] = [0.0] * size
    assert isinstance(_outcome(doc), ConfigError)
    doc = copy.deepcopy(BASE)
    doc["controllers"][0]["kp"] = [1.0] * size
    from jointlab.experiments.runner import build_controllers, controller_model_of

    exp = parse_experiment(doc)
    model, _ = controller_model_of(exp)
    try:
        build_controllers(exp, model, 1e-3)
    except ConfigError as exc:
        assert "kp" in str(exc)
    else:  # pragma: no cover - the test fails
        raise AssertionError("a huge gain array was accepted")


@settings(max_examples=60, deadline=None)
@given(st.text(max_size=300))
def test_arbitrary_text_through_the_cli_is_one_line_exit_2_and_writes_nothing(tmp_path_factory, text):
    folder = tmp_path_factory.mktemp("hostile")
    path = folder / "exp.toml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass") if False else path.write_bytes(text.encode("utf-8", "replace"))
    out = folder / "out"
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = cli.main(["run", str(path), "--out", str(out), "--no-video"])
    assert code == 2
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jointlab: error: ")
    assert not out.exists()


def test_names_cannot_escape_the_output_folder():
    for bad in ("../up", "/abs", "a/b", "..", ".hidden", "x\\y", "nul\x00", "", "a" * 65):
        doc = copy.deepcopy(BASE)
        doc["name"] = bad
        assert isinstance(_outcome(doc), ConfigError), bad
        doc = copy.deepcopy(BASE)
        doc["controllers"][0]["name"] = bad
        assert isinstance(_outcome(doc), ConfigError), bad


# --- issue 16: what trying to break jointlab found ------------------------------------------------
import contextlib  # noqa: E402
import json  # noqa: E402
import io  # noqa: E402
import os  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

from conftest import REPO  # noqa: E402

MINI = MINI_PD_PP


def _cli(args):
    """(exit code, stderr lines, stdout) of ``jointlab ARGS`` in this process."""
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = cli.main([str(a) for a in args])
    return code, err.getvalue().strip().splitlines(), out.getvalue()


def _refused(args, *, match: str = "", out: Path | None = None):
    """``jointlab ARGS`` ends in one line 'jointlab: error: ...' (containing ``match``), exit 2,
    and, when ``out`` is given, no output folder."""
    code, lines, _ = _cli(args)
    assert code == 2, lines
    assert len(lines) == 1 and lines[0].startswith("jointlab: error: "), lines
    assert match in lines[0], lines[0]
    if out is not None:
        assert not out.exists(), sorted(p.name for p in out.rglob("*"))
    return lines[0]


def test_an_experiment_file_that_is_a_fifo_is_refused_at_once(tmp_path):
    fifo = tmp_path / "exp.toml"
    os.mkfifo(fifo)
    start = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "jointlab.cli.main", "run", str(fifo), "--out", str(tmp_path / "out")],
                          cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines == [f"jointlab: error: {fifo}: is a FIFO, not a regular experiment file"]
    assert time.monotonic() - start < 30 and not (tmp_path / "out").exists()


@pytest.mark.parametrize("kind", ["device", "folder", "huge", "missing"])
def test_inputs_that_are_not_regular_files_or_too_large_are_refused_up_front(tmp_path, kind):
    path = {"device": Path("/dev/zero"), "folder": tmp_path, "missing": tmp_path / "none.toml"}.get(kind, tmp_path / "huge.toml")
    if kind == "huge":
        path.write_text(MINI + "#" * (2 << 20) + "\n")
    expected = {"device": "is a device, not a regular experiment file", "folder": "is a folder; expected a regular experiment file",
                "huge": "at most 1048576 are read", "missing": "no such experiment file"}[kind]
    start = time.monotonic()
    _refused(["run", path, "--out", tmp_path / "out"], match=expected, out=tmp_path / "out")
    assert time.monotonic() - start < 10


@pytest.mark.parametrize("name", ["summary", "plots", "grid", "controller_model", "plant", "videos", "Summary", "PLOTS"])
def test_controller_names_that_collide_with_the_run_folders_files_are_refused(tmp_path, name):
    doc = copy.deepcopy(BASE)
    doc["controllers"][1]["name"] = name
    result = _outcome(doc)
    assert isinstance(result, ConfigError) and "controllers[1].name" in str(result) and "run folder uses" in str(result)
    spec = tmp_path / "exp.toml"
    spec.write_text(MINI.replace('type = "pp"', f'type = "pp"\nname = "{name}"'))
    _refused(["run", spec, "--out", tmp_path / "out", "--no-video"], match="controllers[1].name", out=tmp_path / "out")


def test_names_that_differ_only_in_case_are_one_file_and_refused():
    doc = copy.deepcopy(BASE)
    doc["controllers"][0]["name"] = "Twin"
    doc["controllers"][1]["name"] = "twin"
    assert "is used twice" in str(_outcome(doc))


# --- model builders: extreme numbers, MuJoCo's refusals, [robot] files that do not fit -------------
_EXTREMES = st.sampled_from([5e-324, 1e-300, 1e-100, 1e-20, 1e-15, 1e-9, 1e-6, 1e-3, 1.0, 1e3, 1e9, 1e12, 1e20, 1e100,
                             1e154, 1e155, 1e200, 1e300, 1.7976931348623157e308])
_ARM_KEYS = ("masses", "lengths", "inertias", "gear_ratios", "viscous_friction", "rotor_inertias")


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(_ARM_KEYS + ("gravity",)), st.tuples(_EXTREMES, _EXTREMES), min_size=1, max_size=4))
def test_extreme_masses_and_lengths_build_or_give_one_line_errors(values):
    """Every stage a run builds (plant, controller model, controllers) either succeeds or raises a
    ConfigError/ModelError on one line: no OverflowError, no MuJoCo or Pinocchio exception."""
    from jointlab.errors import ModelError
    from jointlab.experiments.runner import prepare

    doc = copy.deepcopy(BASE)
    arm = {k: (list(v) if k != "gravity" else v[0]) for k, v in values.items()}
    if "lengths" in arm:
        arm["com_offsets"] = [x / 2 for x in arm["lengths"]]
    doc["arm"] = arm
    doc.pop("mismatch", None)
    try:
        exp = parse_experiment(doc)
        prepare(exp)
    except (ConfigError, ModelError) as exc:
        assert str(exc) and "\n" not in str(exc)


def _arm_file(tmp_path, arm: str, *, name="exp.toml") -> Path:
    path = tmp_path / name
    path.write_text(MINI.replace("[reference]", arm + "\n[reference]"))
    return path


@pytest.mark.parametrize("arm, match", [
    ("[arm]\nmasses = [1e-20, 1e-20]", "arm.masses[0]: expected a value from 1e-06 to 1e+09 kg"),
    ("[arm]\nmasses = [1e300, 1e300]", "arm.masses[0]: expected a value from 1e-06 to 1e+09 kg"),
    ("[arm]\nlengths = [1e-300, 1e-300]\ncom_offsets = [0.0, 0.0]", "arm.lengths[0]: expected a value from 0.0001 to 10000 m"),
    ("[arm]\nlengths = [1e200, 1e200]\ncom_offsets = [0.5, 0.5]", "arm.lengths[0]"),
    ("[arm]\nmasses = [1e-6, 1e-6]\nlengths = [1e-3, 1e-3]\ncom_offsets = [0.0, 0.0]", "the link's inertia m·l²/12"),
    ("[arm]\ngear_ratios = [1e200, 1e200]", "arm.gear_ratios[0]"),
    ("[arm]\nmasses = [" + ", ".join(["1.0"] * 150) + "]", "at most 100 links"),
])
def test_numbers_the_models_cannot_hold_are_refused_before_any_output(tmp_path, arm, match):
    _refused(["run", _arm_file(tmp_path, arm), "--out", tmp_path / "out", "--no-video"], match=match, out=tmp_path / "out")


def test_a_chain_deeper_than_mujocos_xml_reader_is_a_model_error():
    from jointlab.arm.mjcf import arm_spec, mjcf_text
    from jointlab.arm.params import ArmParams
    from jointlab.errors import ModelError

    deep = ArmParams.planar(3)
    spec = arm_spec(deep)
    body = spec.body("link3")
    for i in range(600):  # nest bodies below the tip until MuJoCo's XML reader gives up
        body = body.add_body(name=f"extra{i}", pos=[0.01, 0, 0])
        body.add_geom(size=[0.01, 0, 0])
    with pytest.raises(ModelError, match=r"^MJCF 'arm3r': MuJoCo cannot read back the model it wrote: .*nesting is too deep"):
        mjcf_text(spec)


def _robot(tmp_path, mjcf_text: str) -> Path:
    mjcf = tmp_path / "plant.xml"
    mjcf.write_text(mjcf_text)
    spec = tmp_path / "exp.toml"
    spec.write_text(MINI.replace("[reference]", f'[robot]\nmjcf = "plant.xml"\nurdf = "{REPO}/models/arm2r.urdf"\n[reference]'))
    return spec


@pytest.mark.parametrize("change, match", [
    ("no actuators", "has no actuators; expected one motor per joint"),
    ("one actuator", "has 1 actuators, expected one per joint (2)"),
    ("three actuators", "has 3 actuators, expected one per joint (2)"),
    ("too deep", "MuJoCo could not load"),
    ("tiny mass", "mass and inertia of moving bodies must be larger than mjMINVAL"),
])
def test_robot_mjcf_files_that_do_not_fit_are_one_line_errors_before_any_output(tmp_path, change, match):
    text = (REPO / "models" / "arm2r.xml").read_text()
    head, tail = text.split("<actuator>")
    actuators, rest = tail.split("</actuator>")
    motors = [line for line in actuators.splitlines() if line.strip()]
    if change == "no actuators":
        text = head + rest
    elif change == "one actuator":
        text = head + "<actuator>\n" + motors[0] + "\n</actuator>" + rest
    elif change == "three actuators":
        text = head + "<actuator>\n" + "\n".join(motors + [motors[0].replace('name="m1"', 'name="m3"')]) + "\n</actuator>" + rest
    elif change == "too deep":
        nest = "".join(f'<body name="x{i}" pos="0.01 0 0"><geom size="0.01"/>' for i in range(600)) + "</body>" * 600
        text = text.replace("</worldbody>", nest + "</worldbody>", 1)
    else:
        text = text.replace('mass="10"', 'mass="1e-300"')
        assert "1e-300" in text
    _refused(["run", _robot(tmp_path, text), "--out", tmp_path / "out", "--no-video"], match=match, out=tmp_path / "out")


# --- everything checked before the first output -----------------------------------------------------
_BOMB = ('<?xml version="1.0"?>\n<!DOCTYPE robot [\n<!ENTITY a "aaaaaaaaaa">\n'
         + "".join(f'<!ENTITY {chr(98 + i)} "{("&" + chr(97 + i) + ";") * 10}">\n' for i in range(9)) + "]>\n")


@pytest.mark.parametrize("case, match", [
    ("unstable poles", "poles"),
    ("comparison named like a standard figure", "taken by a standard figure"),
    ("quintic whose duration overflows", "reference: q_d(t) over 0..0.02 s overflows"),
    ("sinusoid that overflows", "reference: its velocity is not finite at t = 0 s"),
    ("circle whose period underflows", "reference: q_d is not finite"),
    ("billion laughs as controller_model", "declares <!DOCTYPE>; model files with a DOCTYPE or entities are refused"),
    ("billion laughs as robot.urdf", "declares <!DOCTYPE>; model files with a DOCTYPE or entities are refused"),
])
def test_bad_gains_references_groups_and_model_bombs_are_refused_before_the_output_folder_exists(tmp_path, case, match):
    text = MINI
    urdf = (REPO / "models" / "arm2r.urdf").read_text()
    bomb = tmp_path / "bomb.urdf"
    bomb.write_text(_BOMB + urdf[urdf.index("<robot"):].replace('name="arm2r"', 'name="&j;"', 1))
    reference = 'kind = "constant"\nq = [0.1, 0.1]'
    if case == "unstable poles":
        text = text.replace("poles = [-13.0, -15.0, -11.0, -18.0]", "poles = [13.0, -15.0, -11.0, -18.0]")
    elif case == "comparison named like a standard figure":
        text += '[comparisons]\npositions = ["pd", "pp"]\n'
    elif case.startswith("quintic"):
        text = text.replace(reference, 'kind = "quintic"\nq_start = [0.0, 0.0]\nq_goal = [1.0, 1.0]\nduration = 1e308\nt_start = 1e308')
    elif case.startswith("sinusoid"):
        text = text.replace(reference, 'kind = "sinusoid"\noffset = [0.0, 0.0]\namplitude = [1e308, 1.0]\nomega = [1e308, 1.0]')
    elif case.startswith("circle"):
        text = text.replace(reference, 'kind = "circle"\ncenter = [1.0, 0.0]\nradius = 0.5\nperiod = 1e-310')
    elif case.endswith("controller_model"):
        text = 'controller_model = "bomb.urdf"\n' + text
    else:
        text = text.replace("[reference]", f'[robot]\nmjcf = "{REPO}/models/arm2r.xml"\nurdf = "bomb.urdf"\n[reference]')
    assert text != MINI
    spec = tmp_path / "exp.toml"
    spec.write_text(text)
    _refused(["run", spec, "--out", tmp_path / "out", "--no-video"], match=match, out=tmp_path / "out")


# --- one writer per folder, no writes through links, own temporary files only -------------------------
def _ran(tmp_path, *extra):
    spec = tmp_path / "exp.toml"
    spec.write_text(MINI)
    code, lines, _ = _cli(["run", spec, "--out", tmp_path / "out", "--no-video", *extra])
    assert code == 0, lines
    return spec


def test_a_folder_another_command_writes_into_is_refused(tmp_path):
    from jointlab.io.lock import lock_folder

    spec = _ran(tmp_path)
    exp = tmp_path / "out" / "mini"
    before = {p: p.read_bytes() for p in exp.rglob("*") if p.is_file()}
    with lock_folder(tmp_path / "out", "run"):
        line = _refused(["run", spec, "--out", tmp_path / "out", "--force", "--no-video"],
                        match="is being written by another jointlab command (pid ")
        assert f"{os.getpid()}: jointlab run" in line
    with lock_folder(exp, "run"):
        for args in (["plot", exp], ["video", exp, "--jobs", "1"]):
            _refused(args, match="is being written by another jointlab command")
        sweep = tmp_path / "sweep.toml"
        sweep.write_text(f'name = "s"\nexperiments = ["{spec}"]\nduration = 0.02\n[grid]\nseeds = 1\n')
        _refused(["sweep", sweep, "--out", exp], match="is being written by another jointlab command")
    assert {p: p.read_bytes() for p in exp.rglob("*") if p.is_file()} == before
    assert _cli(["plot", exp])[0] == 0  # free again: the lock went with the command
    assert not [p for p in tmp_path.rglob("*jointlab-lock*")], "a lock file was left behind"


@pytest.mark.slow
def test_two_runs_into_one_folder_one_writes_the_other_says_so(tmp_path):
    spec = tmp_path / "long.toml"
    spec.write_text(MINI.replace("duration = 0.02", "duration = 600.0"))
    out = tmp_path / "out"
    first = subprocess.Popen([sys.executable, "-m", "jointlab.cli.main", "run", str(spec), "--out", str(out), "--no-video"],
                             cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 60
    while time.monotonic() < end and not (out / "mini").is_dir():
        time.sleep(0.02)
    second = subprocess.run([sys.executable, "-m", "jointlab.cli.main", "run", str(spec), "--out", str(out), "--force",
                             "--no-video"], cwd=REPO, capture_output=True, text=True, timeout=120)
    running = first.poll() is None
    first.send_signal(signal.SIGINT)
    _, err = first.communicate(timeout=120)
    assert running and first.returncode == 130, err
    assert second.returncode == 2
    lines = second.stderr.strip().splitlines()
    assert len(lines) == 1 and "is being written by another jointlab command (pid " in lines[0], lines
    assert f"(pid {first.pid}: jointlab run)" in lines[0]


def test_force_does_not_write_through_a_symlink_inside_the_output_folder(tmp_path):
    spec = _ran(tmp_path)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "keep.txt").write_text("mine")
    exp = tmp_path / "out" / "mini"
    for link in (exp / "plots", tmp_path / "out" / "mini"):
        if link.is_dir() and not link.is_symlink():
            import shutil

            shutil.rmtree(link)
        link.symlink_to(elsewhere, target_is_directory=True)
        _refused(["run", spec, "--out", tmp_path / "out", "--force", "--no-video"], match="is a symbolic link")
        if link.name == "plots":
            _refused(["plot", exp], match="is a symbolic link")
        assert sorted(p.name for p in elsewhere.iterdir()) == ["keep.txt"]
        link.unlink()
        if link.name == "plots":
            assert _cli(["plot", exp])[0] == 0


def test_an_interrupted_command_removes_its_own_temporary_files_only(tmp_path, monkeypatch):
    from jointlab.cli import run as run_command
    from jointlab.io import outputs

    spec = tmp_path / "exp.toml"
    spec.write_text(MINI)
    out = tmp_path / "out"
    (out / "mini" / "videos").mkdir(parents=True)
    foreign = out / "mini" / "videos" / ".pd.~1~abcdefgh.part.mp4"  # another process's (pid 1), mid-write
    foreign.write_bytes(b"theirs")

    def interrupted(dirs, args):
        outputs.temporary_sibling(dirs[0] / "videos" / "pp.mp4").write_bytes(b"mine")
        raise KeyboardInterrupt

    monkeypatch.setattr(run_command, "write_media", interrupted)
    code, lines, _ = _cli(["run", spec, "--out", out, "--force"])
    assert code == 130 and lines[-1].startswith("jointlab: interrupted by SIGINT; kept ") and "removed 1 temporary" in lines[-1]
    assert [p.name for p in (out / "mini" / "videos").iterdir()] == [foreign.name] and foreign.read_bytes() == b"theirs"


# --- run folders with what plot and video cannot draw -------------------------------------------------
HUGE_CONTROLLER = '''
from jointlab.control.base import Controller
from jointlab.control.open_loop import NoGains


class Huge(Controller):
    """Commands a motor torque beyond MuJoCo's 1e10 N m bound from t = START [s]."""

    name = "huge"
    gains_type = NoGains

    @staticmethod
    def law(p, k, x, out):
        out[:] = 1e11 if p.t[k] >= START else 0.0
'''


def _huge_module(folder: Path, start: float = 0.0) -> None:
    (folder / "huge_from_start.py").write_text(f"START = {start!r}\n" + HUGE_CONTROLLER)


def _with_a_step_0_stop(tmp_path) -> Path:
    _huge_module(tmp_path)
    spec = tmp_path / "exp.toml"
    spec.write_text(MINI.replace('[[controllers]]\ntype = "pp"', '[[controllers]]\ntype = "huge_from_start:Huge"\nname = "huge"\n'
                                 '[[controllers]]\ntype = "pp"'))
    return spec


def test_a_run_that_stopped_at_step_0_leaves_the_others_plotted_and_rendered(tmp_path):
    spec = _with_a_step_0_stop(tmp_path)
    out = tmp_path / "out"
    code, lines, _ = _cli(["run", spec, "--out", out])
    exp = out / "mini"
    assert code == 0, lines
    assert (exp / "huge.csv").read_text().count("\n") == 1  # the header only: stopped at step 0
    meta = json.loads((exp / "huge.json").read_text())
    assert meta["complete"] is False and meta["failure_kind"] == "mujoco_badctrl"
    for what in ("plots", "videos"):
        assert any(line.startswith(f"jointlab: {what}: left out huge: ") and "no data rows after the header (the run "
                   "stopped at step 0: controller huge commanded a torque beyond MuJoCo's bound" in line for line in lines), lines
    assert {p.name for p in (exp / "plots").iterdir()} == {"positions.png", "errors.png", "torques.png"}
    assert {p.name for p in (exp / "videos").iterdir()} == {"pd.mp4", "pp.mp4", "grid.mp4"}
    code, lines, stdout = _cli(["plot", exp])
    assert code == 0 and lines == [l for l in lines if l.startswith("jointlab: plots: left out huge: ")] and len(lines) == 1
    code, lines, _ = _cli(["video", exp, "--controllers", "huge,pd", "--jobs", "1", "--size", "64x48", "--fps", "5"])
    assert code == 0 and len(lines) == 1 and lines[0].startswith("jointlab: videos: left out huge: "), lines
    _refused(["video", exp, "--controllers", "huge", "--jobs", "1"], match="no run to render")


_CORRUPTIONS = {
    "binary run CSV": ("pd.csv", b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe" * 40),
    "non-UTF-8 run CSV": ("pd.csv", "t,q1\n0,é\n".encode("latin-1")),
    "NUL bytes in a run CSV": ("pd.csv", b"t,q1,q2\x00\n0,0,0\n"),
    "binary JSON beside a run": ("pd.json", b"\xff\xfe\x00\x01" * 30),
    "non-UTF-8 summary": ("summary.csv", "controller\npé\n".encode("latin-1")),
    "binary plots.json": ("plots.json", b"\xff\xd8\xff\xe0" * 30),
    "a FIFO as a run CSV": ("pp.csv", None),
}


@pytest.mark.parametrize("case", list(_CORRUPTIONS))
def test_plot_and_video_on_folders_with_binary_or_non_utf8_files_draw_what_is_there(tmp_path, case):
    spec = tmp_path / "exp.toml"
    spec.write_text(MINI)
    out = tmp_path / "out"
    assert _cli(["run", spec, "--out", out, "--no-video"])[0] == 0
    exp = out / "mini"
    name, payload = _CORRUPTIONS[case]
    (exp / name).unlink()
    if payload is None:
        os.mkfifo(exp / name)
    else:
        (exp / name).write_bytes(payload)
    for args in (["plot", exp], ["video", exp, "--jobs", "1", "--size", "64x48", "--fps", "5"]):
        code, lines, _ = _cli(args)
        assert code in (0, 2), lines
        assert all(line.startswith("jointlab: ") for line in lines) and len(lines) <= 2, lines
        if code == 2:
            assert len(lines) == 1 and lines[0].startswith("jointlab: error: ") and name in lines[0], lines
        elif name.endswith((".csv", ".json")) and name.startswith(("pd", "pp")):
            assert any(f"left out {Path(name).stem}: " in line for line in lines), lines


def test_calibrate_writes_no_output_urdf_outside_out_or_over_a_file_without_force(tmp_path):
    from jointlab.cli import calibrate as calibrate_command

    cal = (REPO / "experiments" / "calibrate_2r.toml").read_text().replace("periods = 4", "periods = 1")
    cal = cal.split("# --noise-study")[0]
    victim = tmp_path / "elsewhere" / "victim.urdf"
    victim.parent.mkdir()
    victim.write_text("precious")
    out = tmp_path / "out"
    for target, match in ((victim, "is outside --out"), (tmp_path / "elsewhere" / "new.urdf", "is outside --out")):
        spec = tmp_path / "cal.toml"
        spec.write_text(cal.replace('urdf = "../models/arm2r_calibrated.urdf"', f'urdf = "{target}"'))
        _refused(["calibrate", spec, "--out", out], match=match, out=out)
        assert victim.read_text() == "precious" and not (tmp_path / "elsewhere" / "new.urdf").exists()
    spec.write_text(cal.replace('urdf = "../models/arm2r_calibrated.urdf"', f'urdf = "{out / "sub" / "inside.urdf"}"'))
    args = type("Args", (), {"force": False, "out": out})()
    calibrate_command.check_output_urdf(out / "sub" / "inside.urdf", args)  # inside --out and new: allowed
    (out / "sub").mkdir(parents=True)
    (out / "sub" / "inside.urdf").write_text("kept")
    with pytest.raises(ConfigError, match="exists; pass --force to replace it"):
        calibrate_command.check_output_urdf(out / "sub" / "inside.urdf", args)


@pytest.mark.parametrize("kind", ["fifo", "device", "folder"])
def test_model_and_run_file_readers_refuse_what_is_not_a_regular_file(tmp_path, kind):
    from jointlab.arm.urdf import params_from_urdf
    from jointlab.errors import ModelError
    from jointlab.io.runs import load_run
    from jointlab.model.pinocchio_model import ControllerModel
    from jointlab.plant.mujoco_plant import Plant

    path = {"device": Path("/dev/zero"), "folder": tmp_path}.get(kind, tmp_path / "thing")
    if kind == "fifo":
        os.mkfifo(path)
    what = {"fifo": "is a FIFO, not a regular", "device": "is a device, not a regular", "folder": "is a folder"}[kind]
    start = time.monotonic()
    for read in (Plant.from_file, ControllerModel.from_urdf, params_from_urdf, load_run):
        with pytest.raises((ModelError, ConfigError), match=what):
            read(path)
    assert time.monotonic() - start < 10


# --- a few hundred generated hostile files through the real command line, in one process pool --------
_HOSTILE_BASE = {
    "name": "h", "description": "hostile", "duration": 0.02,
    "arm": {"masses": [10.0, 10.0], "lengths": [1.0, 1.0], "com_offsets": [0.5, 0.5]},
    "mismatch": {"n_r": 0.2, "seed": 1},
    "initial": {"q": [0.0, 0.0]},
    "reference": {"kind": "sinusoid", "offset": [0.0, 0.0], "amplitude": [0.1, 0.1], "omega": [1.0, 1.0]},
    "controllers": [{"type": "pd", "kp": 500.0, "kd": 100.0}, {"type": "pp", "poles": [-13.0, -15.0, -11.0, -18.0]},
                    {"type": "lqr", "Q": [1e4, 1e4, 10.0, 10.0]}],
    "comparisons": {"pd_vs_pp": ["pd", "pp"]},
}
_HOSTILE_VALUES = [
    None, True, False, 0, -1, 1, 10**30, -(10**30), 0.0, -0.0, 5e-324, 1e-300, 1e300, -1e308, 1.7976931348623157e308,
    float("nan"), float("inf"), float("-inf"), "", "summary", "grid", "plots", "../../escape", "/etc/passwd", "/dev/zero",
    "a" * 200, "\x1b[31mred\x1b[0m", "line\nbreak", "é∂ƒ", "__import__('os').system('true')", [], [[]], {}, [0.0] * 3000,
    [1e308, -1e308], [float("nan")] * 2, [1.0, "x"], {"kind": "quintic", "q_start": [0.0, 0.0], "q_goal": [1e308, 1.0],
    "duration": 1e-300}, {"mjcf": "/dev/zero", "urdf": "/dev/zero"}, {"mjcf": str(REPO / "models" / "arm2r.xml"),
    "urdf": str(REPO / "models" / "arm2r.urdf")}, ["pd", "nope"], {"positions": ["pd"]},
]


def _level_paths(doc: dict) -> list[tuple]:
    """The key paths of ``doc`` as it stands, level by level (top keys, then table keys, then keys
    of array-of-tables items), and a few keys the base does not have."""
    paths = [(k,) for k in doc] + [(k, a) for k, v in doc.items() if isinstance(v, dict) for a in v]
    paths += [(k, i, a) for k, v in doc.items() if isinstance(v, list) for i, x in enumerate(v) if isinstance(x, dict)
              for a in x]
    return paths + [("controller_model",), ("robot",), ("plant",), ("controllers", 0, "name"), ("arm", "inertias")]


def _hostile_file(seed: int) -> bytes:
    """A hostile experiment file: the base with 1-3 keys set to hostile values or removed, or its
    text cut short, its bytes flipped, or garbage; three in ten plausible (every number of the arm,
    reference and gains rescaled by 10**U(-2, 2))."""
    import random

    rng = random.Random(seed)
    return hostile_file(rng, _HOSTILE_BASE, plausible=0.3, factor=lambda: 10 ** rng.uniform(-2, 2),
                        rescale=("arm", "reference", "controllers"), paths=_level_paths, values=_HOSTILE_VALUES,
                        cut=0.1, flip=0.2, flips=8, garbage=0.23)


def _run_hostile(seed: int) -> tuple[int, int, str, list[str]]:
    """(seed, exit code, stderr, files written outside --out) of ``jointlab run`` on one hostile file."""
    import tempfile
    import traceback

    folder = Path(tempfile.mkdtemp(prefix=f"hostile{seed}-"))
    spec = folder / "exp.toml"
    spec.write_bytes(_hostile_file(seed))
    out = folder / "out"
    err, stdout = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(stdout):
            code = cli.main(["run", str(spec), "--out", str(out), "--no-video"])
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 2
    except BaseException:  # noqa: BLE001 - the test reports it
        code, err = 1, io.StringIO(err.getvalue() + traceback.format_exc())
    outside = [str(p.relative_to(folder)) for p in folder.rglob("*")
               if p != spec and p != out and out not in p.parents and not p.is_dir()]
    import shutil

    shutil.rmtree(folder, ignore_errors=True)
    return seed, code, err.getvalue(), outside


@pytest.mark.slow
def test_hundreds_of_generated_hostile_files_through_the_cli_exit_0_or_2_with_no_traceback_and_nothing_outside_out():
    import concurrent.futures
    import multiprocessing

    cases = 300
    ctx = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(max_workers=min(4, os.cpu_count() or 1), mp_context=ctx) as pool:
        results = list(pool.map(_run_hostile, range(cases), chunksize=10))
    codes = {}
    for seed, code, err, outside in results:
        codes[code] = codes.get(code, 0) + 1
        assert "Traceback" not in err, (seed, err)
        assert code in (0, 2), (seed, code, err)
        if code == 2:
            assert err.strip().splitlines()[-1].startswith("jointlab: error: "), (seed, err)
        assert not outside, (seed, outside)
    assert codes.get(2, 0) > cases // 3 and codes.get(0, 0) > 10, codes  # both outcomes were exercised


def test_terminal_escapes_and_numpy_reprs_never_reach_the_terminal_raw(tmp_path):
    import numpy as np

    from jointlab.errors import one_line

    spec = tmp_path / "exp.toml"
    spec.write_text(MINI.replace('name = "mini"', 'name = "mini"\ndescription = "\\u001b[2J\\u001b[31mred\\u0007"'))
    code, lines, stdout = _cli(["run", spec, "--out", tmp_path / "out", "--no-video"])
    assert code == 0 and "\x1b" not in stdout and "\x07" not in stdout and "mini: \\x1b[2J\\x1b[31mred\\x07" in stdout
    spec.write_text(MINI.replace('type = "pd"', 'type = "\\u001b[31mpd"'))
    line = _refused(["run", spec, "--out", tmp_path / "out2"], match="\\x1b[31mpd", out=tmp_path / "out2")
    assert "\x1b" not in line
    assert one_line(f"got {np.float64(np.nan)!r}, {np.int64(3)!r} and {np.float32(0.5)!r}") == "got nan, 3 and 0.5"


def test_urdfdom_prints_nothing_and_its_complaint_is_in_the_one_line_error(capfd):
    from jointlab.arm.params import ArmParams
    from jointlab.arm.urdf import arm_urdf
    from jointlab.errors import ModelError
    from jointlab.model.pinocchio_model import ControllerModel

    text = arm_urdf(ArmParams()).replace('<joint name="j2"', '<joint name="j1"')
    with pytest.raises(ModelError, match=r"^Pinocchio could not build the URDF: .* \(urdfdom: joint 'j1' is not unique\.\)$"):
        ControllerModel.from_robot_urdf(text, ArmParams().drives)
    assert capfd.readouterr().err == ""
