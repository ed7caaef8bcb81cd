"""The command line: one-line errors with exit code 2, the check table, a whole run's outputs."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from jointlab.cli.main import main

from conftest import EXPERIMENTS, REPO


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "jointlab.cli.main", *args], capture_output=True, text=True, cwd=cwd or REPO)


@pytest.mark.parametrize(
    "args, match",
    [
        (["check", "--states", "0"], "--states: expected a whole number from 1"),
        (["check", "--states", "many"], "--states: expected a whole number"),
        (["check", "--seed", "-3"], "--seed"),
        (["frobnicate"], "invalid choice"),
        (["run", "nowhere.toml"], "nowhere.toml: no such experiment file"),
        (["video", "x", "--size", "big"], "--size: expected WIDTHxHEIGHT"),
        (["run", str(EXPERIMENTS / "regulation.toml"), "--controllers", "fbl,zzz"], "unknown controller 'zzz'"),
    ],
)
def test_bad_flags_and_files_give_one_line_and_exit_2(args, match):
    proc = run_cli(*args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("jointlab: error: ") and match in lines[0]
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize("entry", [["-m", "jointlab.cli"], ["-m", "jointlab.cli.main"]])
def test_the_package_and_its_main_module_are_the_command(entry, tmp_path):
    proc = subprocess.run([sys.executable, *entry, "run", "nowhere.toml"], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr == "jointlab: error: nowhere.toml: no such experiment file\n"
    helped = subprocess.run([sys.executable, *entry, "--help"], capture_output=True, text=True, cwd=tmp_path)
    assert helped.returncode == 0 and helped.stdout.startswith("usage: jointlab [-h]")


def test_every_command_has_its_module_and_help():
    from jointlab.cli.main import COMMANDS, build_parser

    names = [m.__name__.rsplit(".", 1)[1] for m in COMMANDS]
    assert names == ["check", "run", "reproduce", "report", "plot", "video", "calibrate", "tune", "sweep", "boundaries",
                     "bench", "examples"]
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert list(sub.choices) == names


def test_bad_experiment_value_gives_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\nduration = 1.0\n[arm]\nmasses = [10.0, 0.0]\n[reference]\nkind = "constant"\nq = [0.0, 0.0]\n[[controllers]]\ntype = "pd"\n')
    proc = run_cli("run", str(bad), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2
    assert proc.stderr.strip() == "jointlab: error: bad.toml: arm.masses[1]: expected a mass > 0 kg, got 0.0"
    assert not (tmp_path / "out" / "bad").exists()


def test_existing_non_empty_output_is_refused_without_force(tmp_path, capsys):
    (tmp_path / "keep.txt").write_text("mine")
    code = main(["run", str(EXPERIMENTS / "free_evolution.toml"), "--out", str(tmp_path), "--no-video"])
    assert code == 2
    assert "is not empty; pass --force" in capsys.readouterr().err
    assert (tmp_path / "keep.txt").read_text() == "mine"


def test_check_prints_agreement_table_and_exits_0():
    proc = run_cli("check", "--states", "50", "--seed", "3")
    assert proc.returncode == 0, proc.stderr
    assert "mujoco-pinocchio" in proc.stdout and "checks agree" in proc.stdout


def test_run_writes_csv_metadata_summary_and_urdf(tmp_path, capsys):
    code = main(["run", str(EXPERIMENTS / "regulation_mismatch.toml"), "--out", str(tmp_path), "--no-video", "--controllers", "pp,pp_sm"])
    assert code == 0
    out = tmp_path / "regulation_mismatch"
    header = (out / "pp_sm.csv").read_text().splitlines()[0].split(",")
    assert header[:5] == ["t", "q1", "q2", "dq1", "dq2"]
    assert {"qd1", "dqd2", "e1", "u2", "tau1", "s1", "d2"} <= set(header)
    data = np.loadtxt(out / "pp_sm.csv", delimiter=",", skiprows=1)
    assert data.shape == (2001, len(header))
    meta = json.loads((out / "pp_sm.json").read_text())
    assert meta["complete"] and meta["mismatch"]["n_r"] == 0.5 and meta["mismatch"]["seed"] == 1
    assert meta["controller_arm"]["lengths"] != meta["arm"]["lengths"]
    assert len(meta["design"]["K"]) == 2 and "mujoco" in meta["versions"]
    assert (out / "controller_model.urdf").read_text().startswith("<?xml")
    summary = (out / "summary.csv").read_text().splitlines()
    assert summary[0].startswith("controller,type,rms_e1,rms_e2") and len(summary) == 3
    assert "settling" in (out / "summary.md").read_text()
    assert not list(out.glob("*.part")) and not list(out.glob(".*"))
    assert "pp_sm" in capsys.readouterr().out


@pytest.mark.parametrize("name", ["../experiments/regulation", "../../../../etc/passwd", "/etc/passwd", "sub/../regulation",
                                  ".hidden", "regulation\\..\\x"])
def test_check_convergence_refuses_paths_as_experiment_names(name, capsys):
    capsys.readouterr()
    assert main(["check", "--convergence", "--quick", "--experiments", name]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--experiments: no shipped experiment {name!r}" in err and "names, not paths" in err


@pytest.mark.parametrize("where", ["controller_model", "robot.urdf"])
def test_urdfdom_lines_never_reach_the_terminal_before_the_one_line_error(tmp_path, capfd, where):
    from jointlab.arm.params import ArmParams
    from jointlab.arm.urdf import arm_urdf

    (tmp_path / "bad.urdf").write_text(arm_urdf(ArmParams()).replace('<joint name="j2"', '<joint name="j1"'))
    model = ('controller_model = "bad.urdf"\n' if where == "controller_model" else
             f'[robot]\nmjcf = "{REPO / "models" / "arm2r.xml"}"\nurdf = "bad.urdf"\n')
    spec = tmp_path / "exp.toml"
    spec.write_text('name = "e"\nduration = 0.01\n' + (model if where == "controller_model" else "")
                    + '[reference]\nkind = "constant"\nq = [0.0, 0.0]\n[[controllers]]\ntype = "pd"\n'
                    + (model if where != "controller_model" else ""))
    capfd.readouterr()
    assert main(["run", str(spec), "--out", str(tmp_path / "out"), "--no-video"]) == 2
    err = capfd.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"jointlab: error: exp.toml: {where}: Pinocchio could not load bad.urdf"), err


def test_numbers_that_overflow_in_a_law_stop_its_run_without_raw_numpy_warnings(tmp_path, capfd):
    spec = tmp_path / "sm.toml"
    spec.write_text('name = "e"\nduration = 0.05\n[reference]\nkind = "constant"\nq = [0.5, 0.0]\n'
                    '[[controllers]]\ntype = "pd"\n[[controllers]]\ntype = "pp_sm"\nks = 1e308\nphi = 1e-300\n')
    proc = run_cli("run", str(spec), "--out", str(tmp_path / "out"), "--no-video")  # a process: pytest keeps warnings
    code, err = proc.returncode, proc.stderr
    assert code in (0, 2) and "Warning" not in err and "Traceback" not in err, err
    if code == 0:  # the pp_sm run stopped, classified; the pd run is whole
        meta = json.loads((tmp_path / "out" / "e" / "pp_sm.json").read_text())
        assert meta["complete"] is False and meta["failure_kind"] in ("nonfinite_torque", "mujoco_badctrl")


@pytest.mark.parametrize("code", [0, None, 3])
def test_system_exit_raised_inside_a_command_is_exit_1_never_its_own_code(tmp_path, capsys, monkeypatch, code):
    import jointlab.cli.report as report_command

    def exits(args):
        raise SystemExit(code)

    monkeypatch.setattr(report_command, "cmd_report", exits)
    capsys.readouterr()
    assert main(["report", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"ended by SystemExit({code!r}) raised by code it ran" in err
