"""The one schema of every file kind (jointlab.schema): shipped files load through it, its errors
are today's one-line messages, the drift between the old parsers is gone, issue 24's schema-shaped
families are refused before any output, and docs/files.md is the generated text."""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import io
import tomllib
from pathlib import Path

import numpy as np
import pytest

from jointlab.cli import main as cli
from jointlab.errors import ConfigError
from jointlab.experiments.files import Experiment, load_experiment, parse_experiment
from jointlab.plant.options import PlantOptions
from jointlab.schema import KINDS, kind_of
from jointlab.schema.core import SEED_MAX, message, validate
from jointlab.schema.sections import MAX_POSITION, MAX_ROWS, MAX_VELOCITY, Plant

from conftest import EXPERIMENTS, REPO
from hostile_files import MINI_PD

BASE = tomllib.loads((EXPERIMENTS / "tracking_mismatch.toml").read_text())

MINI = MINI_PD


def _files() -> list[Path]:
    return sorted([*EXPERIMENTS.glob("*.toml"), *(EXPERIMENTS / "bench").glob("*.toml"), *(REPO / "examples").glob("*.toml")])


def _load(path: Path):
    from jointlab.analysis.files import load_rows
    from jointlab.cli.tune import load_tune
    from jointlab.studies.calibration.spec import load_calibration
    from jointlab.studies.sweep import load_sweep

    kind = kind_of(tomllib.loads(path.read_text()))
    return kind, {"experiment": load_experiment, "sweep": load_sweep, "calibration": load_calibration, "tune": load_tune,
                  "boundaries": load_rows}[kind](path)


def _cli(args) -> tuple[int, list[str]]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = cli.main([str(a) for a in args])
    return code, err.getvalue().strip().splitlines()


def _refused(tmp_path, text: str, match: str, *, command: str = "run", name: str = "exp.toml") -> str:
    """``jointlab COMMAND`` on ``text``: exit 2, one line containing ``match``, no output folder."""
    path = tmp_path / name
    path.write_text(text)
    out = tmp_path / "out"
    code, lines = _cli([command, path, "--out", out] + (["--no-video"] if command == "run" else []))
    assert code == 2, lines
    assert len(lines) == 1 and lines[0].startswith("jointlab: error: ") and match in lines[0], lines
    assert not out.exists()
    return lines[0]


# --- every shipped file, through the schema -----------------------------------------------------------
@pytest.mark.parametrize("path", _files(), ids=lambda p: str(p.relative_to(REPO)))
def test_every_shipped_file_loads_through_its_kind(path):
    kind, obj = _load(path)
    assert kind in KINDS
    if path.parent.name == "bench":
        from jointlab.schema.kinds import BENCH

        assert kind == BENCH[next(p for p in BENCH if path.match(p))]


@pytest.mark.parametrize("path", [p for p in _files() if kind_of(tomllib.loads(p.read_text())) == "experiment"],
                         ids=lambda p: str(p.relative_to(REPO)))
def test_every_shipped_experiment_runs_its_first_rows(path):
    """Each shipped experiment, cut to five control periods, builds every controller and runs: five
    finite rows per controller after the initial one."""
    from jointlab.experiments.runner import run_experiment

    exp = load_experiment(path)
    short = dataclasses.replace(exp, duration=5 * exp.plant.control_period)
    result = run_experiment(short)
    assert [r.label for r in result.runs] == [c.label for c in exp.controllers]
    for run in result.runs:
        q = np.asarray(run.trajectory.q)
        assert q.shape == (6, exp.n) and np.isfinite(q).all(), run.label


# --- errors: today's one-line form, made in one place ------------------------------------------------
@pytest.mark.parametrize("error, expected", [
    ({"type": "missing", "loc": ("mismatch", "seed"), "msg": "Field required", "input": {}}, "mismatch.seed: missing; this key is required"),
    ({"type": "jointlab", "loc": ("controllers", 1), "ctx": {"message": "unknown key; expected one of: type, name", "key": "x"}},
     "controllers[1].x: unknown key; expected one of: type, name"),
    ({"type": "jointlab", "loc": ("reference", "kind=constant", "q"), "ctx": {"message": "expected a number, got 'a'", "key": "[1]"}},
     "reference.q[1]: expected a number, got 'a'"),
    ({"type": "union_tag_invalid", "loc": ("reference",), "input": {"kind": "spline"},
      "ctx": {"discriminator": "f()", "tag": "kind=spline", "expected_tags": "'kind=constant', 'kind=circle'"}},
     "reference.kind: expected one of: constant, circle, got 'spline'"),
])
def test_pydantic_errors_become_the_one_line_key_path_message(error, expected):
    assert message(error) == expected
    assert message(error, "plants[2]").startswith("plants[2].")


@pytest.mark.parametrize("table, match", [
    ({"integrator": ["RK4"]}, r"^plant\.integrator: expected one of Euler, implicit, implicitfast, RK4, got \['RK4'\]$"),
    ({"integrator": {"x": 1}}, r"^plant\.integrator: expected one of .*, got \{'x': 1\}$"),
    ({"substeps": np.int64(0)}, r"^plant\.substeps: expected a whole number from 1 to 10000, got 0$"),
    ({"payload": {"mass": 1.0, "colour": 2}}, r"^plant\.payload\.colour: unknown key; expected one of: mass, offset$"),
    ({"payload": {"offset": [0, 0, 0]}}, r"^plant\.payload\.mass: missing"),
])
def test_plant_values_of_the_wrong_shape_are_one_line_errors(table, match):
    with pytest.raises(ConfigError, match=match):
        PlantOptions.from_mapping(table)


# --- the drift the issue names ------------------------------------------------------------------------
def _with(doc, path, value):
    doc = copy.deepcopy(doc)
    target = doc
    for key in path[:-1]:
        target = target.setdefault(key, {})
    target[path[-1]] = value
    return doc


def test_seeds_have_the_same_bounds_in_every_file_kind():
    """mismatch.seed, plant.seed (experiments), excitation/identification/noise seeds and a
    calibration's mismatch.seed (calibration), grid.seeds (sweeps): 0 to 2**63 - 1, one message."""
    from jointlab.schema.kinds import CalibrationFile, SweepFile

    cal = tomllib.loads((EXPERIMENTS / "calibrate_2r.toml").read_text())
    cal.pop("payoff", None)
    cal.pop("noise_study", None)
    sweep = {"name": "s", "experiments": [str(EXPERIMENTS / "regulation.toml")], "grid": {"n_r": [0.1]}}
    cases = [(ExperimentFile_doc := BASE, ("mismatch", "seed"), "experiment"), (BASE, ("plant", "seed"), "experiment")]
    cases += [(cal, (t, "seed"), "calibration") for t in ("mismatch", "excitation", "identification", "noise")]
    for doc, path, kind in cases:
        model = KINDS[kind][0]
        for good in (0, SEED_MAX, np.int64(7)):
            validate(model, _with(doc, path, good), base=EXPERIMENTS)
        for bad in (-1, SEED_MAX + 1, 1.5, True):
            with pytest.raises(ConfigError, match=rf"^{'.'.join(path)}: expected a whole number >= 0 \(at most 2\*\*63 - 1\)"):
                validate(model, _with(doc, path, bad), base=EXPERIMENTS)
    validate(SweepFile, _with(sweep, ("grid", "seeds"), [0, SEED_MAX]))
    with pytest.raises(ConfigError, match=r"^grid\.seeds\[1\]: expected a whole number >= 0 \(at most 2\*\*63 - 1\)"):
        validate(SweepFile, _with(sweep, ("grid", "seeds"), [0, SEED_MAX + 1]))
    assert ExperimentFile_doc is BASE and CalibrationFile is KINDS["calibration"][0]


def _calibration(folder: Path, *replacements: tuple[str, str]) -> Path:
    """calibrate_2r.toml in ``folder`` without its noise study and payoff (they name files beside
    the shipped one), its URDF written to out/cal.urdf relative to the copy."""
    text = (EXPERIMENTS / "calibrate_2r.toml").read_text().split("[noise_study]")[0]
    for old, new in (('urdf = "../models/arm2r_calibrated.urdf"', 'urdf = "out/cal.urdf"'), *replacements):
        assert old in text
        text = text.replace(old, new)
    path = folder / "cal.toml"
    path.write_text(text)
    return path


def test_per_link_applies_to_a_calibrations_mismatch(tmp_path):
    from jointlab.studies.calibration.prior import prior_of
    from jointlab.studies.calibration.spec import load_calibration

    plain = load_calibration(_calibration(tmp_path))
    per_link = load_calibration(_calibration(tmp_path, ("[mismatch]", "[mismatch]\nper_link = true")))
    assert plain.mismatch.per_link is False and per_link.mismatch.per_link is True
    # eq. 29 draws one k per kind: both links' masses move by the same factor; per link they do not
    same = np.asarray(prior_of(plain).masses) / np.asarray(plain.arm.masses)
    apart = np.asarray(prior_of(per_link).masses) / np.asarray(plain.arm.masses)
    assert same[0] == pytest.approx(same[1], rel=1e-12) and abs(apart[0] - apart[1]) > 1e-6


def test_paths_are_relative_to_the_file_and_module_class_is_found_beside_it_in_every_kind(tmp_path, monkeypatch):
    from jointlab.control import controller_class
    from jointlab.studies.calibration.spec import load_calibration

    (tmp_path / "beside_ctl.py").write_text("from jointlab.control.pp_dr import PolePlacementDR\n\n\nclass Beside(PolePlacementDR):\n    name = 'beside'\n")
    monkeypatch.chdir(REPO)  # relative to the file, not to the current folder
    cfg = load_calibration(_calibration(tmp_path, ('type = "pp_dr"', 'type = "beside_ctl:Beside"')))
    assert cfg.urdf == tmp_path / "out" / "cal.urdf"
    assert controller_class(cfg.controller_type).__name__ == "Beside"


def test_numpy_numbers_from_the_python_api_are_numbers_everywhere():
    plain = parse_experiment(BASE, source=EXPERIMENTS / "tracking_mismatch.toml")
    doc = copy.deepcopy(BASE)
    doc["duration"] = np.float64(doc["duration"])
    doc["mismatch"] = {"n_r": np.float32(0.5), "seed": np.int64(doc["mismatch"]["seed"])}
    doc["initial"] = {k: np.asarray(v) for k, v in doc.get("initial", {"q": [0.0, 0.0]}).items()}
    doc["plant"] = {"substeps": np.int32(2), "position_noise": np.float64(0.0)}
    numpy = parse_experiment(doc, source=EXPERIMENTS / "tracking_mismatch.toml")
    assert numpy.duration == plain.duration and numpy.mismatch == plain.mismatch and numpy.q0 == plain.q0
    assert numpy.plant == plain.plant
    with pytest.raises(ConfigError, match=r"^mismatch\.seed: expected a whole number"):
        parse_experiment({**doc, "mismatch": {"n_r": 0.5, "seed": np.float64(1.0)}})
    with pytest.raises(ConfigError, match=r"^duration: expected a number"):
        parse_experiment({**doc, "duration": np.bool_(True)})


# --- issue 24's schema-shaped families: refused before any output -------------------------------------
@pytest.mark.parametrize("plant, match", [
    ('integrator = ["RK4"]', "plant.integrator: expected one of Euler"),
    ("integrator = { a = 1 }", "plant.integrator: expected one of Euler"),
    ('preset = "realistic"\npreset_keys = [["torque_limit"]]', "plant.preset_keys: expected a list of the preset's keys"),
    ("joint_stiffness = 1e308", "plant.joint_stiffness: expected positive finite numbers"),
    ("position_noise = 1e308", "plant.position_noise: expected a standard deviation >= 0 rad (at most 1 rad)"),
    ("control_period = 0.05", "duration: 0.02 s is shorter than one control period (0.05 s)"),
    ("control_period = 0.003", "duration: 0.02 s is not a whole number of control periods (0.003 s"),
])
def test_plant_families_of_issue_24_are_one_line_errors_before_any_output(tmp_path, plant, match):
    _refused(tmp_path, MINI.replace("[reference]", f"[plant]\n{plant}\n[reference]"), match)


def test_a_fine_control_period_over_a_long_run_is_bounded_by_rows_not_memory(tmp_path):
    line = _refused(tmp_path, MINI.replace("duration = 0.02", "duration = 1000.0").replace(
        "[reference]", "[plant]\ncontrol_period = 1e-6\n[reference]"), "duration: 1000 s at a control period of 1e-06 s")
    assert f"expected at most {MAX_ROWS}" in line
    # the bound is on rows: 1 s at 1e-6 s is a million rows and is accepted
    exp = parse_experiment(_with(tomllib.loads(MINI), ("plant", "control_period"), 1e-6) | {"duration": 1.0})
    assert exp.plant.control_period == 1e-6


@pytest.mark.parametrize("extra, match", [
    (f"[initial]\nq = [{10 * MAX_POSITION}, 0.0]", f"initial.q[0]: expected a position from -{MAX_POSITION:g} to {MAX_POSITION:g} rad"),
    (f"[initial]\ndq = [0.0, -1e12]", f"initial.dq[1]: expected a velocity from -{MAX_VELOCITY:g} to {MAX_VELOCITY:g} rad/s"),
])
def test_huge_initial_states_are_refused_at_the_file(tmp_path, extra, match):
    _refused(tmp_path, MINI.replace("[reference]", extra + "\n[reference]"), match)


@pytest.mark.parametrize("reference, match", [
    ('kind = "sinusoid"\noffset = [0.0, 0.0]\namplitude = [0.1, 0.1]\nomega = [1e6, 1.0]',
     "reference.omega[0]: 1e+06 rad/s is above the loop's Nyquist frequency"),
    ('kind = "circle"\ncenter = [1.0, 0.0]\nradius = 0.5\nperiod = 1e-4', "reference.period: 0.0001 s is shorter than two control periods"),
])
def test_references_faster_than_the_loop_samples_are_refused_before_any_output(tmp_path, reference, match):
    text = MINI.replace('kind = "constant"\nq = [0.1, 0.1]', reference)
    _refused(tmp_path, text, match)
    # at the Nyquist bound itself the run is accepted (the rule is not stricter than it says)
    if "sinusoid" in reference:
        ok = tmp_path / "ok.toml"
        ok.write_text(text.replace("1e6", str(np.pi / 1e-3)))
        code, lines = _cli(["run", ok, "--out", tmp_path / "ok", "--no-video"])
        assert code == 0, lines


def test_plant_families_in_a_sweep_are_refused_at_load_not_in_a_worker(tmp_path):
    from jointlab.studies.sweep import load_sweep

    head = f'name = "s"\nexperiments = ["{EXPERIMENTS / "regulation.toml"}"]\nduration = 0.02\n'
    cases = [
        ('[[plants]]\nname = "a"\nintegrator = ["RK4"]\n', r"^s\.toml: plants\[0\]\.integrator: expected one of Euler"),
        ('[[plants]]\nname = "a"\npreset = "realistic"\npreset_keys = [["torque_limit"]]\n', r"plants\[0\]\.preset_keys: expected a list"),
        ('[[plants]]\nname = "a"\n[[plants]]\nname = "b"\ncontrol_period = 0.003\n',
         r"^s\.toml: duration: 0\.02 s is not a whole number of control periods \(0\.003 s"),
        ("[plant]\nposition_noise = 1e308\n", r"^s\.toml: plant\.position_noise: expected a standard deviation"),
        ('[[plants]]\nname = "a"\n[[plants]]\nname = "a"\n', r"plants\[1\]\.name: 'a' is used twice"),
    ]
    for body, match in cases:
        path = tmp_path / "s.toml"
        path.write_text(head + body)
        with pytest.raises(ConfigError, match=match):
            load_sweep(path)
        code, lines = _cli(["sweep", path, "--out", tmp_path / "o"])
        assert code == 2 and len(lines) == 1 and not (tmp_path / "o").exists(), lines
    # without the sweep's duration, each base file's own horizon is checked against each plant's period
    path.write_text(head.replace("duration = 0.02\n", "") + '[[plants]]\nname = "a"\ncontrol_period = 0.003\n')
    with pytest.raises(ConfigError, match=r"plants\[0\]\.control_period: 2 s is not a whole number of control periods "
                                          r"\(0\.003 s.*\(on regulation\)$"):
        load_sweep(path)


def test_a_spring_no_substep_count_resolves_is_a_config_error_not_an_overflow():
    """plant/safety.py on a spring whose frequency needs more substeps than plant.substeps allows
    (a feather-light arm on the stiffest allowed spring): a one-line ConfigError, no OverflowError."""
    from jointlab.arm.params import ArmParams
    from jointlab.plant.mujoco_plant import Plant
    from jointlab.plant.safety import check_plant

    arm = ArmParams(masses=(1e-3, 1e-3), lengths=(0.1, 0.1), com_offsets=(0.05, 0.05), rotor_inertias=(1e-9, 1e-9))
    plant = Plant.from_params(arm, options=PlantOptions(joint_stiffness=(1e10,)))
    with pytest.raises(ConfigError, match=r"^plant\.joint_stiffness: .*more than 10000 substeps"):
        check_plant(plant, np.zeros((1, 2)))


# --- docs/files.md ---------------------------------------------------------------------------------
def test_docs_files_md_is_the_text_the_schema_generates():
    from jointlab.schema.docs import text

    committed = (REPO / "docs" / "files.md").read_text(encoding="utf-8")
    assert committed == text(), "docs/files.md is stale: run python -m jointlab.schema.docs > docs/files.md"


def test_docs_list_every_key_of_every_kind():
    from jointlab.schema.docs import rows, text

    page = text()
    for name, (model, _, _) in KINDS.items():
        assert f"## {name}" in page
        listed = {row[0].strip("`").split("`")[0] for row in rows(model)}
        for key in model.model_fields:
            assert key in listed, (name, key)
    for key in Plant.model_fields:
        assert f"`plant.{key}`" in page and f"`plants[].{key}`" in page
