"""A generated pool of hostile files of every kind (experiment, sweep, calibration, tune) through
the real command line, in this one process: only exit 0 or 2 (1 only where the command documents
it: a tune whose spec is not met), never a traceback, a one-line error naming what is wrong, no raw
NumPy warning on the terminal, no file outside the output folder.

Each case starts from a small valid file of its kind and changes one to three keys to a hostile
value (wrong shapes and types, nested arrays, tables, 1e308, NaN, infinities, tiny and negative
numbers, huge integers, long lists, paths, code-like strings, user modules that fail) or removes
them, or cuts the text short, or flips bytes (tests/hostile_files.py's generator). The generator is seeded:
the same cases every run.
"""

from __future__ import annotations

import contextlib
import io
import math
import random
import shutil
import tempfile
import time
import warnings
from pathlib import Path

import pytest

from jointlab.cli import main as cli

from hostile_files import hostile_file, key_paths, toml_text

#: Cases per file kind (at least 300 in all).
CASES = {"experiment": 130, "sweep": 70, "calibration": 55, "tune": 65}

EXPERIMENT = {
    "name": "pool",
    "description": "a small valid experiment",
    "duration": 0.02,
    "initial": {"q": [0.1, -0.1]},
    "reference": {"kind": "constant", "q": [0.2, 0.1]},
    "plant": {"integrator": "RK4", "substeps": 2, "position_noise": 1e-6, "seed": 3, "delay_periods": 1,
              "torque_limit": [300.0, 300.0], "speed_limit": [20.0, 20.0], "encoder_counts": [65536.0, 65536.0],
              "velocity": "exact", "coulomb": [0.1, 0.1]},
    "mismatch": {"n_r": 0.1, "seed": 2},
    "controllers": [{"type": "pd", "kp": 400.0, "kd": 40.0}, {"type": "pp_sm"}],
}

SWEEP = {
    "name": "poolsweep",
    "experiments": ["exp.toml"],
    "controllers": ["pd"],
    "duration": 0.02,
    "tolerance": 0.01,
    "grid": {"n_r": [0.0, 0.1], "seeds": 1},
    "plants": [{"name": "ideal"}, {"name": "limited", "preset": "realistic", "preset_keys": ["torque_limit", "speed_limit"]},
               {"name": "delay", "delay_periods": 1}],
}

CALIBRATION = {
    "name": "poolcal",
    "mismatch": {"n_r": 0.2, "seed": 1},
    "excitation": {"base_frequency": 2.0, "harmonics": 2, "periods": 1, "seed": 7, "center": [0.0, 0.0],
                   "amplitude": [0.3, 0.3], "max_speed": [2.0, 2.0], "max_acceleration": [10.0, 10.0],
                   "max_motor_torque": [600.0, 600.0]},
    "controller": {"type": "pp_dr", "poles": [-20.0, -25.0, -20.0, -25.0]},
    "identification": {"lengths": [1.0, 1.0], "samples": 30, "seed": 0},
    "noise": {"std": 0.0, "counts_per_rev": 0, "window": 0.05, "polyorder": 3, "seed": 0},
}

TUNE = {
    "name": "pooltune",
    "step": {"q_start": [0.0, 0.0], "size": [0.2, 0.2]},
    "spec": {"settling_time": 0.6, "band": 0.05, "overshoot": 0.2, "peak_motor_torque": 200.0},
    "search": {"scale_min": 1e-2, "scale_max": 1e2, "grid": 3, "horizon": 0.5, "refine": False},
    "verify": {"duration": 0.7, "disturbance_rejection": True},
}


def _user_law(name: str, *, kp: str = "float", method: str = "", torque: str = "0.0") -> str:
    """A user module whose ``Law`` (Controller ``name``, one gain ``kp: <kp> = 1.0``) fills its
    torque with ``torque``; ``method`` is more of the class body (indented), before the law."""
    return f"""
from dataclasses import dataclass
from jointlab.control import Controller, Gains
@dataclass(frozen=True)
class G(Gains):
    kp: {kp} = 1.0
class Law(Controller):
    name = "{name}"
    gains_type = G
{method}    @staticmethod
    def law(p, k, x, out):
        out[:] = {torque}
"""


#: User modules a hostile experiment may name as ``user_mod:Law`` (each fails before any output).
USER_MODULES = {
    "import_error": "raise RuntimeError('broken at import')\n",
    "exit_at_import": "import sys\nsys.exit(0)\n",
    "no_class": "x = 1\n",
    "law_type_error": _user_law("pool_law", kp="object", torque='x[:, :2] * "not a number"'),
    "setup_key_error": _user_law("pool_setup", method='    def setup(self, ref):\n        return {}["missing"]\n'),
    "constructor_raises": _user_law("pool_ctor", method='    def __init__(self, gains, model, *, dt):\n'
                                                       '        raise LookupError("no table")\n'),
}

HOSTILE = [
    None, None, None,  # None: the key is removed
    True, 0, -1, 1, 2**70, -(2**63), 1e308, -1e308, 1e-310, -1e-300, 0.0, math.nan, math.inf, -math.inf,
    "", "RK4", "x" * 300, "../../etc/passwd", "/etc/passwd", "__import__('os').system('true')", "\u202e\x1b[31m",
    [], [1.0], [1e308, 1e308], [math.nan, 1.0], ["RK4"], [["torque_limit"]], [[1.0, 2.0], [3.0, 4.0]], [True, False],
    [1.0] * 5000, {"a": 1}, {}, {"kind": "constant", "q": [1e308, 0.0]}, {"mass": 1e308}, [{"name": "x"}],
    "user_mod:Law", "control:Law", "os:path", "jointlab.control.pd:PD",
]

#: Keys always among the candidates, whether or not the base has them (new and optional keys).
EXTRA_PATHS = {
    "experiment": [("plant", k) for k in ("control_period", "joint_stiffness", "joint_damping", "payload",
                                          "velocity_cutoff_hz", "preset", "preset_keys")]
                  + [("controllers", 0, "type"), ("controllers", 1, "type"), ("controllers", 0, "name"),
                     ("robot",), ("controller_model",), ("initial",), ("comparisons",)],
    "sweep": [("plants", 1, "preset_keys"), ("plants", 0, "integrator"), ("plants", 2, "joint_stiffness"),
              ("plants", 0, "control_period"), ("grid", "gear_ratios"), ("experiments",), ("controllers",)],
    "calibration": [("robot",), ("output",), ("controller", "type"), ("identification", "lengths")],
    "tune": [("arm",), ("spec", "peak_motor_torque"), ("search", "grid")],
}


BASES = {"experiment": EXPERIMENT, "sweep": SWEEP, "calibration": CALIBRATION, "tune": TUNE}


def hostile_case(kind: str, seed: int) -> tuple[bytes, dict[str, str]]:
    """(file bytes, user modules to write beside it) of case ``seed`` of ``kind``: one file in six
    or seven plausible (every float halved, kept or doubled: exact in binary, so durations stay whole
    periods, and most still run), the others with 1-3 keys of the base or of EXTRA_PATHS changed."""
    rng = random.Random(f"{kind}-{seed}")
    modules: dict[str, str] = {}

    def chosen(value):
        if value == "user_mod:Law":
            modules["user_mod.py"] = rng.choice(list(USER_MODULES.values()))
        if value == "control:Law":
            modules["control.py"] = USER_MODULES["law_type_error"]

    text = hostile_file(rng, BASES[kind], plausible=0.15, factor=lambda: rng.choice((0.5, 1.0, 2.0)),
                        paths=list(key_paths(BASES[kind])) + EXTRA_PATHS[kind], values=HOSTILE, chosen=chosen,
                        cut=0.06, flip=0.12, flips=6)
    return text, modules


COMMANDS = {
    "experiment": lambda f, out: ["run", str(f), "--out", str(out), "--no-video"],
    "sweep": lambda f, out: ["sweep", str(f), "--out", str(out), "--workers", "1"],
    "calibration": lambda f, out: ["calibrate", str(f), "--out", str(out)],
    "tune": lambda f, out: ["tune", str(f), "--out", str(out)],
}


def run_case(kind: str, seed: int, root: Path) -> dict:
    """Run case ``seed`` of ``kind`` through ``jointlab.cli.main.main`` in a fresh folder."""
    folder = root / f"{kind}-{seed}"
    folder.mkdir()
    text, modules = hostile_case(kind, seed)
    for name, code in modules.items():
        (folder / name).write_text(code)
    if kind == "sweep":
        (folder / "exp.toml").write_text(toml_text(EXPERIMENT))
    spec = folder / f"{kind}.toml"
    spec.write_bytes(text)
    before = {p for p in folder.rglob("*")}
    out = folder / "out"
    err, stdout = io.StringIO(), io.StringIO()
    start = time.perf_counter()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(stdout), warnings.catch_warnings():
        # a warning reaches stderr as it would in a terminal (pytest would otherwise keep it)
        warnings.simplefilter("default")
        warnings.showwarning = lambda message, category, filename, lineno, file=None, line=None: err.write(
            warnings.formatwarning(message, category, filename, lineno, line))
        try:
            code = cli.main(COMMANDS[kind](spec, out))
        except SystemExit as exc:  # the flags are valid, so nothing may exit past main's own handling
            code = f"SystemExit({exc.code!r}) escaped main"
        except BaseException as exc:  # noqa: BLE001 - reported by the test
            import traceback

            code = f"raised {type(exc).__name__}"
            err.write(traceback.format_exc())
    outside = sorted(str(p.relative_to(folder)) for p in folder.rglob("*")
                     if p not in before and p != out and out not in p.parents and "__pycache__" not in p.parts)
    written = any(p.is_file() for p in out.rglob("*")) if out.is_dir() else False
    return {"kind": kind, "seed": seed, "code": code, "err": err.getvalue(), "out": stdout.getvalue(),
            "outside": outside, "written": written, "wall": time.perf_counter() - start}


def check_case(r: dict) -> str | None:
    """What is wrong with case ``r`` (None when nothing)."""
    err, code = r["err"], r["code"]
    if "Traceback" in err or "_RemoteTraceback" in err:
        return "a traceback"
    if "RuntimeWarning" in err or "Warning:" in err:
        return "a raw warning on stderr"
    if r["outside"]:
        return f"files outside --out: {r['outside']}"
    if code == 2:
        first = err.strip().splitlines()[:1]
        if not first or not first[0].startswith("jointlab: error: "):
            return "exit 2 without a 'jointlab: error:' line"
        rest = [line for line in err.strip().splitlines()[1:] if not line.startswith("jointlab: still importing")]
        if any(not line.startswith("  ") for line in rest):  # only a user's frames follow the line
            return "more than the one-line error (and the user's frames)"
        return "exit 2 after outputs were written (a late error)" if r["written"] else None
    if code == 0:
        return None if r["written"] else "exit 0 but nothing written"
    if code == 1 and r["kind"] == "tune" and ("INFEASIBLE" in r["out"] + err or "NOT MET" in r["out"] + err):
        return None  # documented: the spec is not met
    return f"exit {code}"


@pytest.fixture(scope="module")
def pool_results():
    import jointlab.cli.media as media
    import jointlab.cli.run as run_command
    import jointlab.viz.plots as plots
    import jointlab.viz.sweep_plots as sweep_plots
    from jointlab.io.outputs import atomic_write_text

    def save_unrendered(fig, path, fmt):
        """Every figure is built as the command builds it (data, titles, labels from the file), but
        not rasterized: rendering is most of a valid case's time, and its pixels are test_plots'."""
        texts = [ax.get_title() for ax in fig.axes] + [t.get_text() for t in fig.texts]
        return atomic_write_text(Path(path), "\n".join(texts))

    root = Path(tempfile.mkdtemp(prefix="hostile-pool-"))
    patched = [(run_command, "plot_pool", lambda args, exp_dirs=(), *, workers=None: media.plot_pool(args, exp_dirs, workers=0)),
               (plots, "save_figure", save_unrendered), (sweep_plots, "save_figure", save_unrendered)]
    originals = [(mod, name, getattr(mod, name)) for mod, name, _ in patched]
    for mod, name, value in patched:  # figures in this process (no workers started per case)
        setattr(mod, name, value)
    try:
        results = [run_case(kind, seed, root) for kind, n in CASES.items() for seed in range(n)]
    finally:
        for mod, name, value in originals:
            setattr(mod, name, value)
        shutil.rmtree(root, ignore_errors=True)
    return results


def test_the_pool_is_large_and_exercises_both_outcomes_of_every_kind(pool_results):
    assert len(pool_results) >= 300
    for kind in CASES:
        codes = [r["code"] for r in pool_results if r["kind"] == kind]
        assert codes.count(2) >= len(codes) // 4, (kind, codes)
        assert codes.count(0) + codes.count(1) >= 3, (kind, codes)  # some hostile files are still valid


@pytest.mark.parametrize("kind", list(CASES))
def test_every_hostile_file_exits_0_or_2_with_one_line_and_no_traceback(pool_results, kind):
    bad = [(r["seed"], problem, r["code"], r["err"][-600:]) for r in pool_results if r["kind"] == kind
           for problem in [check_case(r)] if problem is not None]
    assert not bad, f"{len(bad)} {kind} cases failed; first: {bad[:3]}"


def test_the_pool_stays_quick(pool_results):
    total = sum(r["wall"] for r in pool_results)
    slowest = max(pool_results, key=lambda r: r["wall"])
    assert total < 120.0, (total, slowest["kind"], slowest["seed"], slowest["wall"])
