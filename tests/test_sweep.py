"""Sweeps: file validation, grid, determinism across executors and chunkings, resume, the --yes bound."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import numpy as np
import pytest

from jointlab.cli.main import main
from jointlab.errors import ConfigError
from jointlab.studies.sweep import (
    MAX_RUNS_WITHOUT_YES,
    chunk_path,
    columns,
    load_sweep,
    parse_executor,
    read_results,
    run_sweep,
)

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"

#: 12 runs of 0.2 s: 2 experiments x 3 controllers x 2 draws
SMALL = f"""
name = "small"
experiments = ["{EXPERIMENTS / 'regulation.toml'}", "{EXPERIMENTS / 'tracking.toml'}"]
controllers = ["fbl", "pd", "pp_dr"]
duration = 0.2
tolerance = 0.05
[grid]
n_r = [0.0, 0.4]
seeds = [3]
"""


def write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def quiet(*_args, **_kw):
    pass


@pytest.fixture
def small(tmp_path):
    return load_sweep(write(tmp_path, SMALL))


def test_grid_is_ordered_by_coordinates_and_counted(small):
    assert small.total == 12
    runs = [small.run(i) for i in range(small.total)]
    keys = [(r.experiment, ["fbl", "pd", "pp_dr"].index(r.controller), r.n_r, r.seed) for r in runs]
    assert keys == sorted(keys) and len(set(keys)) == 12


def test_gear_grid_is_logarithmic_with_fixed_rotor_inertia(tmp_path):
    text = SMALL.replace("n_r = [0.0, 0.4]\nseeds = [3]", 'gear_ratios = { min = 1.0, max = 100.0, count = 5, spacing = "log" }')
    sweep = load_sweep(write(tmp_path, text))
    np.testing.assert_allclose(sweep.gear_ratios, [1.0, 10**0.5, 10.0, 10**1.5, 100.0], rtol=1e-11)
    out = tmp_path / "out"
    run_sweep(sweep, out, echo=quiet)
    cols = read_results(out / "results.csv")
    assert sorted(set(cols["gear"])) == pytest.approx(list(sweep.gear_ratios), rel=1e-11)
    # motor speed is K_r |dq|: for FBL, which tracks the same joint motion whatever K_r, it scales with K_r
    fbl = [(g, s) for g, s, c, e in zip(cols["gear"], cols["peak_motor_speed"], cols["controller"], cols["experiment"])
           if c == "fbl" and e == "tracking"]
    ratios = [s / g for g, s in fbl]
    np.testing.assert_allclose(ratios, ratios[0], rtol=0.05)


def table(path: Path) -> list[str]:
    return path.read_text().splitlines()


def test_same_table_whatever_the_workers_and_chunk_size(small, tmp_path):
    run_sweep(small, tmp_path / "a", workers=1, chunk_size=12, echo=quiet)
    run_sweep(small, tmp_path / "b", workers=2, chunk_size=5, echo=quiet)
    a, b = table(tmp_path / "a" / "results.csv"), table(tmp_path / "b" / "results.csv")
    assert a == b and len(a) == 13 and a[0] == ",".join(columns(2))
    cols = read_results(tmp_path / "a" / "results.csv")
    assert cols["run"] == [float(i) for i in range(12)]
    # n_r = 0 is the nominal model: fbl regulates to the 1e-3 band within 0.2 s; the draw changes numbers
    assert all(cols["complete"])
    by = {(e, c, r): f for e, c, r, f in zip(cols["experiment"], cols["controller"], cols["n_r"], cols["final_error"])}
    assert by[("regulation", "fbl", 0.0)] < 1e-3
    assert by[("regulation", "fbl", 0.4)] != by[("regulation", "fbl", 0.0)]
    assert by[("regulation", "pd", 0.4)] == by[("regulation", "pd", 0.0)]  # pd uses no model


def test_resume_runs_only_missing_chunks_and_equals_a_fresh_run(small, tmp_path):
    out = tmp_path / "run"
    run_sweep(small, out, chunk_size=4, echo=quiet)
    fresh = table(out / "results.csv")
    chunk_path(out, 1).unlink()  # as if interrupted before chunk 1 was written ...
    chunk_path(out, 2).write_text(chunk_path(out, 2).read_text().splitlines()[0] + "\n")  # ... or mid-write
    (out / "results.csv").unlink()
    with pytest.raises(ConfigError, match="pass --resume"):
        run_sweep(small, out, echo=quiet)
    outcome = run_sweep(small, out, resume=True, echo=quiet)
    assert outcome.ran == 8 and outcome.chunks_run == 2
    assert table(out / "results.csv") == fresh
    assert run_sweep(small, out, resume=True, echo=quiet).ran == 0


def test_resume_refuses_another_sweep_or_chunk_size(small, tmp_path):
    out = tmp_path / "run"
    run_sweep(small, out, chunk_size=6, echo=quiet)
    with pytest.raises(ConfigError, match="--chunk-size: .* chunks of 6, got 5"):
        run_sweep(small, out, chunk_size=5, resume=True, echo=quiet)
    other = load_sweep(write(tmp_path, SMALL.replace("seeds = [3]", "seeds = [4]"), "other.toml"))
    with pytest.raises(ConfigError, match="another sweep"):
        run_sweep(other, out, resume=True, echo=quiet)
    with pytest.raises(ConfigError, match="nothing to resume"):
        run_sweep(small, tmp_path / "empty", resume=True, echo=quiet)


def test_a_dead_worker_loses_only_its_chunk(small, tmp_path, monkeypatch):
    """A worker killed mid-chunk: the pool breaks, its chunks are resubmitted, the table is whole."""
    import jointlab.studies.sweep as sw

    run_sweep(small, tmp_path / "ref", workers=1, chunk_size=12, echo=quiet)
    flag = tmp_path / "killed-once"
    monkeypatch.setattr(sw, "run_chunk", _killer(flag))
    out = tmp_path / "run"
    outcome = run_sweep(small, out, workers=2, chunk_size=3, echo=quiet)
    assert flag.exists() and outcome.retried >= 1
    assert table(out / "results.csv") == table(tmp_path / "ref" / "results.csv")


class _killer:
    """Picklable stand-in for run_chunk that kills its worker process on chunk 1, once."""

    def __init__(self, flag: Path):
        self.flag = flag

    def __call__(self, task):
        from jointlab.studies.sweep import run_chunk  # the real one: the worker's module is not patched

        if task.chunk == 1 and not self.flag.exists():
            self.flag.write_text("x")
            os.kill(os.getpid(), signal.SIGKILL)
        return run_chunk(task)


def test_yes_is_needed_above_the_bound(tmp_path):
    seeds = MAX_RUNS_WITHOUT_YES // 2 + 1  # x 2 experiments x 1 controller
    text = SMALL.replace('controllers = ["fbl", "pd", "pp_dr"]', 'controllers = ["pd"]').replace(
        "n_r = [0.0, 0.4]\nseeds = [3]", f"n_r = [0.1]\nseeds = {seeds}")
    path = write(tmp_path, text)
    sweep = load_sweep(path)
    assert sweep.total > MAX_RUNS_WITHOUT_YES
    assert sweep.run(sweep.total - 1).seed == seeds - 1  # no list of runs is built
    with pytest.raises(ConfigError, match=r"more than 100000; pass --yes"):
        run_sweep(sweep, tmp_path / "out", echo=quiet)
    assert not (tmp_path / "out").exists()


BAD = [
    ("colour = 1", "colour: unknown key; expected one of"),
    ("[grid]\nn_r = [0.1]\nspeed = 3", "grid.speed: unknown key"),
    ("[grid]\nn_r = [0.1, -0.2]", r"grid.n_r\[1\]: expected a value >= 0"),
    ("[grid]\nn_r = [0.1, 0.1]", "grid.n_r: 0.1 is given twice"),
    ("[grid]\nn_r = 0.1", "grid.n_r: expected a non-empty list"),
    ("[grid]\nseeds = 3", "grid.seeds: seeds choose mismatch draws; give grid.n_r too"),
    ("[grid]\nn_r = [0.1]\nseeds = 0", "grid.seeds: expected a count from 1"),
    ("[grid]\nn_r = [0.1]\nseeds = [1, true]", r"grid.seeds\[1\]: expected a whole number >= 0"),
    ("[grid]\ngear_ratios = { min = 0.0, max = 10.0, count = 3 }", "grid.gear_ratios.min: expected a value > 0"),
    ("[grid]\ngear_ratios = { min = 1.0, max = 10.0, count = 3, spacing = 'cubic' }", "grid.gear_ratios.spacing: expected one of"),
    ("[grid]\ngear_ratios = { min = 1.0, max = 10.0 }", "grid.gear_ratios.count: missing"),
    ("[grid]\ngear_ratios = { min = 5.0, max = 1.0, count = 3 }", "grid.gear_ratios.max: expected a value >= 5"),
    ("tolerance = -1.0", "tolerance: expected a value > 0"),
    ("duration = 'long'", "duration: expected a number"),
]


@pytest.mark.parametrize("extra, message", BAD, ids=[m.split(":")[0] for _, m in BAD])
def test_bad_sweep_files_are_config_errors_with_key_paths(tmp_path, extra, message):
    text = SMALL.split("[grid]")[0].replace("tolerance = 0.05\n", "").replace("duration = 0.2\n", "")
    if not extra.startswith("[grid]"):
        text = extra + "\n" + text
    else:
        text += extra + "\n"
    with pytest.raises(ConfigError, match=message):
        load_sweep(write(tmp_path, text))


def test_bad_names_files_and_executors(tmp_path):
    with pytest.raises(ConfigError, match="controllers\\[0\\]: unknown controller 'ppp'; the base files have: "):
        load_sweep(write(tmp_path, SMALL.replace('"fbl", "pd", "pp_dr"', '"ppp"')))
    with pytest.raises(ConfigError, match="experiments\\[0\\]: no such experiment file"):
        load_sweep(write(tmp_path, SMALL.replace("regulation.toml", "nothing.toml")))
    with pytest.raises(ConfigError, match="name: expected a name"):
        load_sweep(write(tmp_path, SMALL.replace('name = "small"', 'name = "../x"')))
    with pytest.raises(ConfigError, match="no such sweep file"):
        load_sweep(tmp_path / "missing.toml")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_sweep(write(tmp_path, "name = "))
    assert parse_executor("dask://10.0.0.1:8786") == ("dask", "tcp://10.0.0.1:8786")
    for bad in ("dask://host", "spark://x:1", "dask://:80"):
        with pytest.raises(ConfigError, match="--executor"):
            parse_executor(bad)


def test_cli_prints_one_line_errors(tmp_path, capsys):
    path = write(tmp_path, SMALL.replace("[grid]", "[grid]\nbogus = 1"))
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("jointlab: error: sweep.toml: grid.bogus: unknown key")
    good = write(tmp_path, SMALL, "good.toml")
    assert main(["sweep", str(good), "--resume"]) == 2
    assert "--resume: name the folder" in capsys.readouterr().err


def test_cli_writes_table_and_plots(tmp_path, capsys):
    path = write(tmp_path, SMALL)
    out = tmp_path / "o"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--chunk-size", "5"]) == 0
    printed = capsys.readouterr().out
    assert "ran 12 of 12 runs" in printed
    assert sorted(p.name for p in (out / "chunks").iterdir()) == ["chunk-00000.csv", "chunk-00001.csv", "chunk-00002.csv"]
    plots = sorted(p.name for p in (out / "plots").iterdir())
    assert plots == ["regulation-error-vs-nr.png", "regulation-failures-vs-nr.png",
                     "tracking-error-vs-nr.png", "tracking-failures-vs-nr.png"]
    assert not [p for p in out.rglob(".*")]  # no temporaries left


def test_parquet_matches_csv_when_pyarrow_exists(small, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    outcome = run_sweep(small, tmp_path / "o", echo=quiet)
    assert pq.read_table(outcome.parquet).num_rows == 12


def test_dask_local_cluster_gives_the_local_table(small, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    run_sweep(small, tmp_path / "local", workers=1, chunk_size=12, echo=quiet)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        host_port = cluster.scheduler_address.removeprefix("tcp://")
        outcome = run_sweep(small, tmp_path / "dask", executor=f"dask://{host_port}", chunk_size=3, echo=quiet)
    assert outcome.chunks_run == 4
    assert table(tmp_path / "dask" / "results.csv") == table(tmp_path / "local" / "results.csv")


def test_dask_missing_or_unreachable_is_a_config_error(small, tmp_path, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_dask(name, *args, **kw):
        if name.startswith("dask"):
            raise ImportError(name)
        return real_import(name, *args, **kw)

    monkeypatch.setattr(builtins, "__import__", no_dask)
    with pytest.raises(ConfigError, match=r"pip install jointlab\[cluster\]"):
        run_sweep(small, tmp_path / "o", executor="dask://127.0.0.1:1", echo=quiet)


# --- gain axes ----------------------------------------------------------------------------------
#: pd's kp x 3 values x 2 mismatch draws, and fbl (not swept) beside it: 8 runs of 0.3 s.
GAINS = f"""
name = "gains"
experiments = ["{EXPERIMENTS / 'regulation.toml'}"]
controllers = ["fbl", "pd"]
duration = 0.3
tolerance = 0.01
[grid]
"pd.kp" = [1000.0, 200.0, 500.0]
n_r = [0.2]
seeds = 2
"""


def test_a_gain_axis_is_a_column_crossed_with_the_draws_and_plotted(tmp_path, capsys):
    import json

    path = write(tmp_path, GAINS)
    out = tmp_path / "o"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "2"]) == 0
    printed = capsys.readouterr().out
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert header[header.index("seed") + 1] == "pd.kp"  # one column per swept key, named as its key
    cols = read_results(out / "results.csv")
    pd_rows = [i for i, c in enumerate(cols["controller"]) if c == "pd"]
    fbl_rows = [i for i, c in enumerate(cols["controller"]) if c == "fbl"]
    assert len(pd_rows) == 6 and len(fbl_rows) == 2  # the axis multiplies pd's runs only
    assert [cols["pd.kp"][i] for i in pd_rows] == [200.0, 200.0, 500.0, 500.0, 1000.0, 1000.0]  # ascending
    assert all(np.isnan(cols["pd.kp"][i]) for i in fbl_rows)
    assert sorted(cols["seed"][i] for i in pd_rows) == [0.0, 0.0, 0.0, 1.0, 1.0, 1.0]
    # pd uses no model: both draws give the same run; a stiffer pd is nearer its goal at 0.3 s
    final = {kp: [cols["final_error"][i] for i in pd_rows if cols["pd.kp"][i] == kp] for kp in (200.0, 500.0, 1000.0)}
    assert all(v[0] == v[1] for v in final.values())
    assert final[200.0][0] > final[500.0][0] > final[1000.0][0]
    # the gain reached the controller: each pd row equals a plain sweep with that kp in the base file
    # plots: a curve against the gain, and the single n_r value drawn too
    plots = sorted(p.name for p in (out / "plots").iterdir())
    assert plots == ["regulation-error-vs-nr.png", "regulation-failures-vs-nr.png", "regulation-gain-pd.kp.png"]
    # chunking: both workers get chunks (the default is chosen from the runs and the workers)
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["chunks"] >= 2 and manifest["chunk_size"] * 2 <= 8
    assert manifest["columns"] == header
    assert "with 2 workers" in printed
    # the summary line, per controller, counted from the table
    parts = []
    for label, rows in (("fbl", fbl_rows), ("pd", pd_rows)):
        div = sum(bool(cols["diverged"][i]) for i in rows)
        mis = sum(bool(cols["missed"][i]) for i in rows)
        parts.append(f"{label} {div}/{len(rows)} diverged, {mis}/{len(rows)} missed")
    assert f"gains: {'; '.join(parts)} (missed: diverged or final |e| > 0.01 rad)" in printed.splitlines()
    # a resumed sweep keeps its own chunk size whatever the workers now
    chunk_path(out, 1).unlink()
    before = table(out / "results.csv")
    assert main(["sweep", str(path), "--out", str(out), "--resume", "--workers", "1"]) == 0
    assert json.loads((out / "sweep.json").read_text())["chunk_size"] == manifest["chunk_size"]
    assert table(out / "results.csv") == before


def _pd_experiment(path: Path, name: str, kd: str) -> Path:
    path.write_text(f'name = "{name}"\nduration = 0.2\n[initial]\nq = [0.0, 0.0]\n[reference]\nkind = "constant"\n'
                    f'q = [1.0, -1.0]\n[[controllers]]\ntype = "pd"\nkp = 500.0\nkd = {kd}\n')
    return path


def test_gain_axis_rows_equal_base_files_with_that_gain(tmp_path):
    """A gain axis value is the same run as a base file whose [[controllers]] says that gain."""
    exp = _pd_experiment(tmp_path / "base.toml", "base", "100.0")
    swept = load_sweep(write(tmp_path, f'name = "a"\nexperiments = ["{exp}"]\n[grid]\n"pd.kd" = [60.0, [80.0, 120.0]]\n'))
    run_sweep(swept, tmp_path / "a", echo=quiet)
    got = read_results(tmp_path / "a" / "results.csv")
    assert got["pd.kd"] == [60.0, "[80.0, 120.0]"]  # numbers, then a per-joint list, as given
    for row, kd in enumerate(("60.0", "[80.0, 120.0]")):
        plain = _pd_experiment(tmp_path / f"plain{row}.toml", "base", kd)
        sweep = load_sweep(write(tmp_path, f'name = "p{row}"\nexperiments = ["{plain}"]\n', f"p{row}.toml"))
        run_sweep(sweep, tmp_path / f"p{row}", echo=quiet)
        ref = read_results(tmp_path / f"p{row}" / "results.csv")
        for key in ("rms_e", "final_error", "effort", "peak_torque"):
            assert got[key][row] == ref[key][0]  # the same run, bit for bit
    assert got["rms_e"][0] != got["rms_e"][1]


def test_gains_of_one_controller_cross_and_a_table_form_is_the_same(tmp_path):
    text = GAINS.replace('"pd.kp" = [1000.0, 200.0, 500.0]', '"pd.kp" = [200.0, 500.0]\n"pd.kd" = [50.0, 100.0]')
    quoted = load_sweep(write(tmp_path, text))
    nested = load_sweep(write(tmp_path, text.replace('"pd.kp" = [200.0, 500.0]\n"pd.kd" = [50.0, 100.0]', "")
                              + "[grid.pd]\nkp = [500.0, 200.0]\nkd = [100.0, 50.0]\n", "nested.toml"))
    assert quoted.total == nested.total == 2 + 2 * 2 * 2  # fbl x 2 draws + pd x kp x kd x 2 draws
    assert quoted.gain_axes == nested.gain_axes == (("pd.kp", (200.0, 500.0)), ("pd.kd", (50.0, 100.0)))
    combos = {r.gains for r in (quoted.run(i) for i in range(quoted.total)) if r.controller == "pd"}
    assert combos == {(("pd.kp", kp), ("pd.kd", kd)) for kp in (200.0, 500.0) for kd in (50.0, 100.0)}
    assert quoted.columns[8:10] == ["pd.kp", "pd.kd"]
    # crossed with gear ratios and plants too, where they exist: every coordinate once
    crossed = load_sweep(write(tmp_path, text.replace("n_r = [0.2]", "gear_ratios = [2.0, 4.0]\nn_r = [0.2]")
                               + '[[plants]]\nname = "ideal"\n[[plants]]\nname = "slow"\ndelay_periods = 1\n', "crossed.toml"))
    assert crossed.total == 2 * 2 * quoted.total
    keys = [(r.plant, r.controller, r.gains, r.gear, r.seed) for r in (crossed.run(i) for i in range(crossed.total))]
    assert len(set(keys)) == crossed.total
    assert {k[3] for k in keys} == {2.0, 4.0} and {k[0] for k in keys} == {0, 1}


def test_a_gain_set_that_diverges_in_every_draw_is_warned(tmp_path, capsys):
    # kd dt / M ~ 30 N m s/rad x 1 ms / 3.5 kg m^2 >> 2: the sampled derivative loop is unstable
    path = write(tmp_path, GAINS.replace('"pd.kp" = [1000.0, 200.0, 500.0]', '"pd.kd" = [100.0, 30000.0]'))
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--workers", "1"]) == 0
    captured = capsys.readouterr()
    cols = read_results(tmp_path / "o" / "results.csv")
    stiff = [d for c, kd, d in zip(cols["controller"], cols["pd.kd"], cols["diverged"]) if c == "pd" and kd == 30000.0]
    assert stiff == [True, True]
    warned = [line for line in captured.err.splitlines() if "warning" in line]
    assert warned == ["jointlab: sweep: warning: pd with pd.kd = 30000 diverged in every draw (2 of 2 runs) on regulation"]
    assert "pd 2/4 diverged, 4/4 missed" in captured.out


def test_auto_chunk_size_gives_every_worker_a_share():
    from jointlab.studies.sweep import DEFAULT_CHUNK_SIZE, auto_chunk_size

    for total in range(1, 400, 7):
        for workers in (1, 2, 3, 8):
            size = auto_chunk_size(total, workers)
            chunks = -(-total // size)
            assert 1 <= size <= DEFAULT_CHUNK_SIZE
            assert chunks >= min(total, workers)  # no worker idles for want of a chunk
            assert -(-chunks // workers) * size <= total / workers + size  # shares differ by a chunk at most
    assert -(-54 // auto_chunk_size(54, 2)) == 2  # the 54-run sweep that ran on one of two workers
    assert auto_chunk_size(1440, 2) == DEFAULT_CHUNK_SIZE  # a large sweep keeps its grain


BAD_GAINS = [
    ('"ppx.kp" = [1.0]', r'grid\."ppx\.kp": unknown controller \'ppx\'; expected a label or type of the sweep\'s controllers: '),
    ('"pd.kq" = [1.0]', r'grid\."pd\.kq": unknown gain \'kq\' of pd \(PdGains\); expected one of: kp, kd'),
    ('"pd.kp" = ["stiff"]', r'grid\."pd\.kp"\[0\]: expected numbers, got \'stiff\' \(pd on regulation\)'),
    ('"pd.kp" = [[1.0, 2.0, 3.0]]', r'grid\."pd\.kp"\[0\]: expected a number or 2 numbers \(one per joint\), got \[1.0, 2.0, 3.0\]'),
    ('"pd.kp" = [500.0, -1.0]', r'grid\."pd\.kp"\[1\]: expected values > 0, got -1.0'),
    ('"pd.kp" = 500.0', r'grid\."pd\.kp": expected a non-empty list of gain values, got 500.0'),
    ('"pd.kp" = []', r'grid\."pd\.kp": expected a non-empty list'),
    ('"pd.kp" = [{ a = 1 }]', r'grid\."pd\.kp"\[0\]: expected a number, a string or a list of numbers'),
    ('"pd.kp" = [[1.0, true]]', r'grid\."pd\.kp"\[0\]: expected a number, a string or a list of numbers'),
    ('"pd.kp" = [500.0, 500]', r'grid\."pd\.kp"\[1\]: 500 is given twice'),
    ('"pd.k-p" = [1.0]', r'grid\."pd\.k-p": unknown key; expected one of: n_r, seeds, gear_ratios, or a gain axis'),
    ('"fbl.kp" = [1.0]\n[grid.fbl]\nkd = [1.0]\nkp = [2.0]', r'grid\."fbl\.kp": is given twice \(as "fbl\.kp" and in \[grid\.fbl\]\)'),
]


@pytest.mark.parametrize("extra, message", BAD_GAINS, ids=[e.split("=")[0].strip() for e, _ in BAD_GAINS])
def test_bad_gain_axes_are_one_line_config_errors(tmp_path, extra, message):
    text = SMALL.split("[grid]")[0] + "[grid]\n" + extra + "\n"
    with pytest.raises(ConfigError, match=message) as info:
        load_sweep(write(tmp_path, text))
    assert "\n" not in str(info.value)


def test_a_gain_swept_by_its_label_and_its_type_is_refused(tmp_path):
    text = GAINS.replace('["fbl", "pd"]', '["pd_stiff"]').replace('"pd.kp" = [1000.0, 200.0, 500.0]',
                                                                  '"pd_stiff.kp" = [1000.0]\n"pd.kp" = [2000.0]')
    with pytest.raises(ConfigError, match=r'grid\."pd\.kp": the gain kp of pd_stiff is already swept by grid\."pd_stiff\.kp"'):
        load_sweep(write(tmp_path, text))
    by_type = load_sweep(write(tmp_path, text.replace('"pd_stiff.kp" = [1000.0]\n', ""), "type.toml"))
    assert {r.gains for r in (by_type.run(i) for i in range(by_type.total))} == {(("pd.kp", 2000.0),)}


def test_cli_refuses_a_bad_gain_before_any_output(tmp_path, capsys):
    path = write(tmp_path, GAINS.replace("[1000.0, 200.0, 500.0]", "[1000.0, [1.0, 2.0, 3.0]]"))
    out = tmp_path / "o"
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ['jointlab: error: sweep.toml: grid."pd.kp"[1]: expected a number or 2 numbers (one per joint), '
                   "got [1.0, 2.0, 3.0] (pd on regulation)"]
    assert not out.exists()


def test_the_users_controller_in_a_gains_sweep(tmp_path):
    """examples/user_ct.py's ComputedTorque swept over kp beside fbl swept the same way: the same law,
    so each pair of rows agrees; the axis may name the controller by its type as well as its label."""
    examples = EXPERIMENTS.parent / "examples"
    text = (f'name = "user_gains"\nexperiments = ["{examples / "user_ct.toml"}"]\ncontrollers = ["user_ct", "fbl"]\n'
            'duration = 0.3\n[grid]\n"user_ct:ComputedTorque.kp" = [900.0, 2500.0]\n"fbl.kp" = [2500.0, 900.0]\n')
    sweep = load_sweep(write(tmp_path, text))
    assert sweep.gain_keys == ("user_ct:ComputedTorque.kp", "fbl.kp")
    run_sweep(sweep, tmp_path / "o", workers=1, echo=quiet)
    cols = read_results(tmp_path / "o" / "results.csv")
    user = {kp: i for i, (c, kp) in enumerate(zip(cols["controller"], cols["user_ct:ComputedTorque.kp"])) if c == "user_ct"}
    fbl = {kp: i for i, (c, kp) in enumerate(zip(cols["controller"], cols["fbl.kp"])) if c == "fbl"}
    assert sorted(user) == sorted(fbl) == [900.0, 2500.0]
    for kp in (900.0, 2500.0):
        assert cols["complete"][user[kp]] and cols["complete"][fbl[kp]]
        for key in ("rms_e", "final_error", "peak_torque"):
            np.testing.assert_allclose(cols[key][user[kp]], cols[key][fbl[kp]], rtol=1e-9)
    assert cols["rms_e"][user[2500.0]] < cols["rms_e"][user[900.0]]  # the stiffer outer loop tracks closer
    with pytest.raises(ConfigError, match=r'grid\."user_ct\.kp"\[0\]: expected values > 0, got -1.0 \(user_ct on user_ct\)'):
        load_sweep(write(tmp_path, text.replace('"user_ct:ComputedTorque.kp" = [900.0, 2500.0]', '"user_ct.kp" = [-1.0]')))
