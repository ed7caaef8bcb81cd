"""The realism ladder: a sweep's [[plants]] axis (each entry a name and [plant] keys or a preset,
resolved for each experiment's arm), [robot] experiments in sweeps, the plant column and the heat map."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from jointlab.cli.main import main
from jointlab.errors import ConfigError
from jointlab.plant import presets
from jointlab.studies.sweep import columns, load_sweep, read_results, run_sweep

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = ROOT / "experiments"

#: 2 experiments x 2 plants x 2 controllers = 8 runs of 0.15 s
SMALL = f"""
name = "small_ladder"
experiments = ["{EXPERIMENTS / 'regulation.toml'}", "{EXPERIMENTS / 'iiwa14_regulation_mismatch.toml'}"]
controllers = ["pd", "pp_dr"]
duration = 0.15
tolerance = 0.05

[[plants]]
name = "ideal"

[[plants]]
name = "limited"
preset = "realistic"
preset_keys = ["torque_limit"]
"""


def write(tmp_path: Path, text: str, name: str = "ladder.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def quiet(*_args, **_kw):
    pass


def test_plants_are_an_axis_resolved_for_each_arm(tmp_path):
    sweep = load_sweep(write(tmp_path, SMALL))
    assert sweep.plants == ("ideal", "limited") and sweep.total == 8 and sweep.n == 7
    two, seven = sweep.plant_options
    assert two[0].torque_limit is None and seven[0].torque_limit is None
    assert two[1].torque_limit == (presets.PRESETS[("realistic", "2R")].table()["torque_limit"],)
    assert seven[1].torque_limit == tuple(presets.PRESETS[("realistic", "iiwa14")].table()["torque_limit"])
    # coordinates: experiment, then plant, then controller, in file order
    keys = [(r.experiment, r.plant, ["pd", "pp_dr"].index(r.controller)) for r in map(sweep.run, range(sweep.total))]
    assert keys == sorted(keys) and len(set(keys)) == 8


def test_a_small_ladder_runs_with_a_plant_column_and_its_limits_hold(tmp_path):
    out = tmp_path / "out"
    path = write(tmp_path, SMALL)
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--chunk-size", "3"]) == 0
    cols = read_results(out / "results.csv")
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert header == columns(7) and "plant" in header and "saturated" in header
    assert cols["plant"] == ["ideal"] * 2 + ["limited"] * 2 + ["ideal"] * 2 + ["limited"] * 2
    assert all(cols["complete"])
    sweep = load_sweep(path)
    for i, (exp, plant) in enumerate(zip(cols["experiment"], cols["plant"])):
        e = [x.name for x in sweep.experiments].index(exp)
        options = sweep.plant_options[e][sweep.plants.index(plant)]
        if options.torque_limit is None:
            assert cols["saturated"][i] == 0.0
        else:  # the plant never receives more than its motor's peak torque
            assert cols["peak_torque"][i] <= max(options.torque_limit) * (1 + 1e-12)
    # the limited iiwa (2 N·m at the motor) saturates while it swings to its target
    iiwa_limited = [s for s, e, p in zip(cols["saturated"], cols["experiment"], cols["plant"])
                    if e.startswith("iiwa") and p == "limited"]
    assert min(iiwa_limited) > 0.0
    # the 2R rows have NaN beyond their two joints, the 7R rows a number for each of seven
    for i, exp in enumerate(cols["experiment"]):
        values = [cols[f"rms_e{j}"][i] for j in range(1, 8)]
        finite = [np.isfinite(v) for v in values]
        assert finite == ([True] * 2 + [False] * 5 if exp == "regulation" else [True] * 7)
    plots = sorted(p.name for p in (out / "plots").iterdir())
    assert plots == ["plants-final-error-heatmap.png", "plants-heatmap.png"]


def test_a_7r_sweep_draws_mismatches_and_equals_its_single_runs(tmp_path):
    text = f"""
name = "iiwa"
experiments = ["{EXPERIMENTS / 'iiwa14_tracking.toml'}"]
controllers = ["fbl", "pp"]
duration = 0.1
[grid]
n_r = [0.0, 0.3]
seeds = [2]
"""
    sweep = load_sweep(write(tmp_path, text))
    outcome = run_sweep(sweep, tmp_path / "o", echo=quiet)
    cols = read_results(outcome.results)
    assert len(cols["run"]) == 4 and all(cols["complete"]) and cols["plant"] == ["base"] * 4
    assert cols["gear"] == [160.0] * 4 and cols["n_r"] == [0.0, 0.3, 0.0, 0.3]
    fbl = [e for e, c in zip(cols["rms_e"], cols["controller"]) if c == "fbl"]
    assert fbl[1] > fbl[0]  # FBL's model is its only knowledge: a drawn mismatch costs it accuracy
    # each row is the single run of its coordinates
    import dataclasses

    from jointlab.control import make_controller
    from jointlab.experiments.files import Mismatch
    from jointlab.experiments.models import controller_model, plant as plant_of
    from jointlab.sim import simulate
    from jointlab.sim.metrics import run_metrics

    exp = dataclasses.replace(sweep.experiments[0], mismatch=Mismatch(0.3, 2))
    spec = next(c for c in exp.controllers if c.label == "pp")
    plant = plant_of(exp)
    ctrl = make_controller(spec.type, spec.gains, controller_model(exp), dt=plant.control_period)
    traj = simulate(plant, ctrl, exp.reference, duration=0.1, q0=np.array(exp.q0))[0]
    single = np.linalg.norm(run_metrics(traj).rms_error)
    assert cols["rms_e"][3] == pytest.approx(single, rel=1e-9)


def test_the_shipped_ladder_file_loads_with_each_arm_its_own_values():
    sweep = load_sweep(EXPERIMENTS / "realism_ladder.toml")
    assert sweep.plants[0] == "ideal" and sweep.plants[-1] == "everything" and len(sweep.plants) == 9
    fast = sweep.plant_options[0][sweep.plants.index("elastic_joints_0.5ms")]
    assert fast.control_period == 0.0005 and fast.joint_stiffness == sweep.plant_options[0][sweep.plants.index("elastic_joints")].joint_stiffness
    assert {e.n for e in sweep.experiments} == {2, 7}
    assert sweep.total == len(sweep.experiments) * len(sweep.plants) * 8
    everything = sweep.plants.index("everything")
    for e, per_plant in zip(sweep.experiments, sweep.plant_options):
        kind = "2R" if e.n == 2 else "iiwa14"
        want = presets.plant_options(presets.PRESETS[("realistic_loaded", kind)].table())
        assert per_plant[everything] == want
        assert per_plant[0] == type(want)()  # ideal: the default plant


BAD = [
    ("[[plants]]\ntorque_limit = 1.0", r"plants\[0\].name: missing; each plant needs a name"),
    ('[[plants]]\nname = "a"\n[[plants]]\nname = "a"', r"plants\[1\].name: 'a' is used twice"),
    ('[[plants]]\nname = "../x"', r"plants\[0\].name: expected a name"),
    ("plants = [1]", r"plants\[0\]: expected a table"),
    ("plants = []", r"plants: expected a non-empty array"),
    ('[plant]\ndelay_periods = 1\n[[plants]]\nname = "a"', r"plants: give either \[plant\] .* or \[\[plants\]\]"),
    ('[[plants]]\nname = "a"\ncolour = 1', r"plants\[0\].colour: unknown key; expected one of: "),
    ('[[plants]]\nname = "a"\ndelay_periods = -1', r"plants\[0\].delay_periods: expected a whole number"),
    ('[[plants]]\nname = "a"\ntorque_limit = [1.0, 2.0, 3.0]',
     r"plants\[0\].torque_limit: expected one number or 2 \(one per joint\), got 3: \[1.0, 2.0, 3.0\] \(on regulation\)"),
    ('[[plants]]\nname = "a"\npreset = "realistc"', r"plants\[0\].preset: unknown preset 'realistc'"),
    ('[[plants]]\nname = "a"\npreset = "realistic"\npreset_keys = ["colour"]',
     r"plants\[0\].preset_keys\[0\]: 'colour' is not a key of preset 'realistic' \(2R\)"),
    ('plant = "nope"', r"^ladder.toml: plant: unknown preset 'nope'"),
]


@pytest.mark.parametrize("extra, message", BAD, ids=[m.split(":")[0].replace("\\", "") + str(i) for i, (_, m) in enumerate(BAD)])
def test_bad_plants_are_one_line_errors_with_key_paths(tmp_path, extra, message):
    head = SMALL.split("[[plants]]")[0].replace(f', "{EXPERIMENTS / "iiwa14_regulation_mismatch.toml"}"', "")
    with pytest.raises(ConfigError, match=message) as info:
        load_sweep(write(tmp_path, head + extra + "\n"))
    assert "\n" not in str(info.value) and str(info.value).startswith("ladder.toml: ")


def test_gear_grids_refuse_robots_and_plants_that_read_their_own_gear(tmp_path):
    head = SMALL.split("[[plants]]")[0]
    grid = "[grid]\ngear_ratios = [2.0, 8.0]\n"
    with pytest.raises(ConfigError, match=r"grid.gear_ratios: iiwa14_regulation_mismatch is a \[robot\]"):
        load_sweep(write(tmp_path, head + grid))
    planar = head.replace(f', "{EXPERIMENTS / "iiwa14_regulation_mismatch.toml"}"', "")
    elastic = '[[plants]]\nname = "spring"\npreset = "realistic"\npreset_keys = ["joint_stiffness"]\n'
    with pytest.raises(ConfigError, match=r"grid.gear_ratios: plant 'spring' of regulation has joint_stiffness"):
        load_sweep(write(tmp_path, planar + elastic + grid))
    limited = '[[plants]]\nname = "lim"\ntorque_limit = 100.0\ncoulomb = 1.0\n'
    sweep = load_sweep(write(tmp_path, planar + limited + grid))  # motor-side limits follow any gear
    assert sweep.total == 1 * 1 * 2 * 2


def test_the_heat_map_marks_diverged_and_missed_cells():
    from jointlab.viz.sweep_plots import heatmap_cells, plant_heatmap

    cols = {
        "run": [0, 1, 2, 3], "experiment": ["e"] * 4, "plant": ["a", "a", "b", "b"], "controller": ["x", "y", "x", "y"],
        "rms_e": [0.01, 0.2, float("nan"), 0.05], "final_error": [0.001, 0.2, float("nan"), 0.05],
        "diverged": [False, False, True, False], "missed": [False, True, True, True],
    }
    cells = heatmap_cells(cols, "e", ["x", "y"], ["a", "b"])
    np.testing.assert_array_equal(cells["runs"], [[1, 1], [1, 1]])
    np.testing.assert_array_equal(cells["diverged"], [[0, 1], [0, 0]])
    np.testing.assert_array_equal(cells["missed"], [[0, 1], [1, 1]])
    assert cells["value"][0, 0] == 0.01 and np.isnan(cells["value"][0, 1])
    fig = plant_heatmap(cols, ["e"], ["a", "b"], 0.01)
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert "✕" in texts and "0.01" in texts
    frames = [p for p in fig.axes[0].patches if p.get_edgecolor()[:3] == (1.0, 0.0, 0.0)]
    assert len(frames) == 3  # one red frame per missed cell


def test_a_sweep_reports_a_drive_too_weak_for_the_arm_before_it_runs(tmp_path):
    import dataclasses

    from jointlab.plant.options import PlantOptions
    from jointlab.studies.sweep import load_sweep, plant_findings, run_sweep

    base = load_sweep(ROOT / "experiments" / "realism_ladder.toml")
    weak = dataclasses.replace(base, plants=("ideal", "weak"),
                               plant_options=tuple((PlantOptions(), PlantOptions(torque_limit=1e-3)) for _ in base.experiments))
    lines = plant_findings(weak)
    # every experiment on the weak plant, none on the ideal one
    assert sorted({line.split(":")[0] for line in lines}) == sorted(f"{e.name}/weak" for e in base.experiments)
    assert all("cannot hold the arm" in line for line in lines)
    stiff = dataclasses.replace(weak, plant_options=tuple((PlantOptions(), PlantOptions(joint_stiffness=1e9))
                                                          for _ in base.experiments))
    with pytest.raises(ConfigError, match=r"plant\.substeps: .*use substeps >="):
        run_sweep(stiff, tmp_path / "out", echo=lambda s: None)
    assert not (tmp_path / "out").exists()  # refused before any output
