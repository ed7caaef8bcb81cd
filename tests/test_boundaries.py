"""``jointlab boundaries``: rows predicted and bracketed (batched), the bracketing files run as
stated, the ``stable`` column of a run's summary, bad input as one line before any output."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from jointlab.cli.main import main

from conftest import EXPERIMENTS

HEADER = 'name = "two"\nduration = 3.0\nperturbation = 0.02\nrel_tol = 0.02\n'


def row(controller: str, feature: str, lo, hi, experiment: str = "regulation.toml", extra: str = "") -> str:
    return (f'\n[[rows]]\nexperiment = "{EXPERIMENTS / experiment}"\ncontroller = "{controller}"\n'
            f'feature = "{feature}"\nlo = {lo}\nhi = {hi}\n{extra}')


def summary(folder: Path) -> dict[str, dict[str, str]]:
    (exp,) = [p for p in folder.iterdir() if p.is_dir()]
    with open(exp / "summary.csv", newline="") as fh:
        return {r["controller"]: r for r in csv.DictReader(fh)}


def run_file(path: Path, out: Path, capsys) -> dict[str, str]:
    assert main(["run", str(path), "--out", str(out), "--no-video"]) == 0
    capsys.readouterr()
    (only,) = summary(out).values()
    return only


@pytest.fixture(scope="module")
def two_rows(tmp_path_factory):
    """fbl's delay and gain-scale edges on the rigid 2R (measured here 3/4 periods and 6.64-6.73)."""
    tmp = tmp_path_factory.mktemp("boundaries")
    path = tmp / "two.toml"
    path.write_text(HEADER + row("fbl", "delay_periods", 0, 100) + row("fbl", "gain_scale", 0.1, 100.0))
    out = tmp / "out"
    assert main(["boundaries", str(path), "--out", str(out)]) == 0
    return out, json.loads((out / "boundaries.json").read_text())


def test_two_rows_are_predicted_and_bracketed_within_10_percent(two_rows):
    out, rows = two_rows
    assert [r["feature"] for r in rows] == ["delay_periods", "gain_scale"]
    for r in rows:
        for key in ("controller", "arm", "feature", "unit", "predicted", "stable_value", "unstable_value", "stable",
                    "unstable", "within_10pct", "note"):
            assert key in r, key
        assert r["controller"] == "fbl" and r["arm"] == "2R"
        lo, hi = sorted((r["stable_value"], r["unstable_value"]))
        assert lo * 0.9 <= r["predicted"] <= hi * 1.1 and r["within_10pct"]
        assert (out / r["stable"]).is_file() and (out / r["unstable"]).is_file()
    delay, gain = rows
    assert delay["unstable_value"] - delay["stable_value"] == 1  # adjacent whole numbers
    assert abs(gain["unstable_value"] / gain["stable_value"] - 1) <= 0.02  # a 2 % bracket
    assert gain["stable_value"] < gain["unstable_value"]
    page = (out / "boundaries.md").read_text()
    assert page.splitlines()[0].startswith("*Written by `jointlab boundaries ") and "at commit" in page.splitlines()[0]
    assert "## Worked example: the elastic bound" in page and "| 00_fbl_2R_delay_periods |" in page
    assert (out / "boundaries.png").stat().st_size > 10_000


def test_bracketing_files_run_as_stated(two_rows, tmp_path, capsys):
    out, rows = two_rows
    gain = rows[1]
    stable = run_file(out / gain["stable"], tmp_path / "s", capsys)
    unstable = run_file(out / gain["unstable"], tmp_path / "u", capsys)
    assert stable["stable"] == "true" and stable["complete"] == "true"
    assert unstable["stable"] == "false" or unstable["complete"] == "false"


def test_pd_just_past_its_delay_edge_is_complete_and_not_stable(tmp_path, capsys):
    # pd's delay edge on the 2R is 41 periods (predicted and measured): the trial file at 42, as
    # the command writes it, runs complete and its summary says not stable; at 30 it says stable
    from jointlab.analysis.files import load_rows, toml_text
    from jointlab.analysis.study import trial

    path = tmp_path / "pd.toml"
    path.write_text(HEADER + row("pd", "delay_periods", 0, 200))
    (spec,) = load_rows(path).rows
    verdicts = {}
    for delay in (30, 42):
        *_, doc = trial(spec, delay)
        exp = tmp_path / f"pd_{delay}.toml"
        exp.write_text(toml_text(doc))
        verdicts[delay] = run_file(exp, tmp_path / f"out{delay}", capsys)
        meta = json.loads(next((tmp_path / f"out{delay}").glob("*/pd.json")).read_text())
        assert meta["stability"]["stable"] == (verdicts[delay]["stable"] == "true")
        assert meta["stability"]["rate_per_period"] == pytest.approx(meta["stability"]["rate"] * 1e-3, rel=1e-9)
    assert verdicts[42]["complete"] == "true" and verdicts[42]["stable"] == "false"
    assert verdicts[30]["complete"] == "true" and verdicts[30]["stable"] == "true"


def test_shipped_regulation_summary_has_the_stable_column(tmp_path, capsys):
    assert main(["run", "regulation", "--controllers", "pd,pp", "--out", str(tmp_path), "--no-video"]) == 0
    capsys.readouterr()
    rows = summary(tmp_path)
    assert rows["pd"]["stable"] == "true" and rows["pp"]["stable"] == "true"  # both come to rest


def test_rows_on_one_plant_run_each_step_in_one_batch(tmp_path):
    from jointlab.analysis.files import load_rows
    from jointlab.analysis.study import Progress, measure_rows

    path = tmp_path / "gains.toml"
    path.write_text(HEADER + row("fbl", "gain_scale", 0.1, 100.0) + row("pd", "gain_scale", 1.0, 1000.0))
    progress = Progress()
    fbl, pd = measure_rows(load_rows(path).rows, progress=progress)
    assert progress.sizes[0] == 4  # both ends of both rows: one batch
    assert progress.batches == progress.steps  # every step one batch
    assert fbl.found and pd.found and fbl.unstable_value < pd.unstable_value


@pytest.mark.parametrize("rows_text, match", [
    (row("pd", "stiffness", 1, 2), r"rows\[0\]\.feature: unknown feature 'stiffness'; expected one of: delay_periods"),
    (row("pd", "acceleration_cutoff_hz", 1.0, 100.0), r"rows\[0\]: feature acceleration_cutoff_hz: does not apply to pd"),
    (row("pd", "joint_stiffness", 1.0, 100.0), r"rows\[0\]: feature joint_stiffness: does not apply to a rigid plant"),
    (row("pd", "delay_periods", 5, 2), r"rows\[0\]\.hi: expected hi > lo = 5"),
    (row("pd", "delay_periods", 0.5, 2), r"rows\[0\]\.lo: expected a whole number of periods"),
    (row("nope", "delay_periods", 0, 2), r"rows\[0\]\.controller: no controller 'nope' in regulation.toml"),
    (row("pd", "delay_periods", 0, 2, experiment="tracking.toml"), r"rows\[0\]\.q_d: tracking.toml's reference is"),
])
def test_bad_rows_are_one_line_errors_before_any_output(tmp_path, capsys, rows_text, match):
    import re

    path = tmp_path / "bad.toml"
    path.write_text(HEADER + rows_text)
    out = tmp_path / "out"
    assert main(["boundaries", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("jointlab: error: bad.toml: ")
    assert re.search(match, err), err
    assert not out.exists()


def test_a_range_without_a_boundary_is_a_marked_row(tmp_path, capsys):
    path = tmp_path / "none.toml"
    path.write_text(HEADER + row("pd", "delay_periods", 0, 5))
    out = tmp_path / "out"
    assert main(["boundaries", str(path), "--out", str(out)]) == 0
    capsys.readouterr()
    (r,) = json.loads((out / "boundaries.json").read_text())
    assert r["stable_value"] is None and r["stable"] is None and r["unstable"] is None and not r["within_10pct"]
    assert "no boundary in range: stable at both 0 and 5 periods" in r["note"]


@pytest.mark.slow
def test_shipped_table_agrees_for_90_percent_of_rows(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["boundaries", str(EXPERIMENTS / "boundaries.toml"), "--out", str(out)]) == 0
    capsys.readouterr()
    rows = json.loads((out / "boundaries.json").read_text())
    assert len(rows) >= 12
    assert len({r["feature"] for r in rows}) >= 4 and len({r["controller"] for r in rows}) >= 4
    assert {"2R", "iiwa14"} <= {r["arm"] for r in rows}
    assert sum(r["within_10pct"] for r in rows) >= 0.9 * len(rows)
    for r in rows:
        if not r["within_10pct"]:
            assert r["note"], r


def test_dask_executor_brackets_as_the_local_one(tmp_path):
    # one Dask worker process: the rows travel as specs and are rebuilt there; same brackets as local
    distributed = pytest.importorskip("distributed")
    from jointlab.analysis.files import load_rows
    from jointlab.analysis.study import measure_rows

    path = tmp_path / "one.toml"
    path.write_text(HEADER + row("fbl", "delay_periods", 0, 100))
    rows = load_rows(path).rows
    local = measure_rows(rows)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        host_port = cluster.scheduler_address.removeprefix("tcp://")
        remote = measure_rows(rows, executor=f"dask://{host_port}")
    assert [(b.stable_value, b.unstable_value) for b in remote] == [(b.stable_value, b.unstable_value) for b in local]
