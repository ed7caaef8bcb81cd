"""Tests of jointlab.io.runs and jointlab.viz.plots on synthetic experiment folders (no simulator)."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from jointlab.errors import ConfigError
from jointlab.arm.params import ArmParams
from jointlab.viz.plots import (
    CONTROLLER_COLOURS,
    FORMATS,
    build_figures,
    colour_for,
    plot_directory,
    plot_experiment,
)
from jointlab.io.outputs import _umask
from jointlab.io.runs import REQUIRED_GROUPS, RunData, load_experiment, load_run

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def write_run(folder: Path, name: str, *, n: int = 2, duration: float = 0.5, phase: float = 0.0,
              extras: tuple[str, ...] = (), experiment: str = "synthetic", complete: bool = True) -> Path:
    """A made-up smooth run at 1 ms: q approaches a sinusoidal target; returns the CSV path."""
    t = np.arange(0.0, duration + 5e-4, 1e-3)
    j = np.arange(1, n + 1)
    qd = 0.5 * np.sin(2 * np.pi * 0.5 * t[:, None] + j) 
    dqd = 0.5 * np.pi * np.cos(2 * np.pi * 0.5 * t[:, None] + j)
    lag = np.exp(-5 * t)[:, None] * (0.3 + phase)
    q = qd - lag
    dq = dqd + 5 * lag
    e = qd - q
    u = 10 * e + np.sin(t)[:, None]
    tau = 4 * u
    blocks = {"q": q, "dq": dq, "qd": qd, "dqd": dqd, "e": e, "u": u, "tau": tau}
    for key in extras:
        blocks[key] = 0.1 * e + 0.01 * j
    header = ["t"] + [f"{k}{i}" for k in blocks for i in j]
    table = np.column_stack([t] + list(blocks.values()))
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.csv"
    np.savetxt(path, table, delimiter=",", header=",".join(header), comments="", fmt="%.9g")
    meta = {"controller": name, "experiment": experiment, "arm": ArmParams.planar(n).to_dict(), "complete": complete}
    (folder / f"{name}.json").write_text(json.dumps(meta))
    return path


@pytest.fixture
def experiment(tmp_path: Path) -> Path:
    folder = tmp_path / "regulation"
    for k, name in enumerate(["fbl", "pd", "pp", "pp_dr"]):
        write_run(folder, name, phase=0.1 * k)
    write_run(folder, "pp_sm", extras=("s",), phase=0.5)
    return folder


def data_lines(ax) -> dict[str, int]:
    """Count the lines in ``ax`` by gid (controller name or 'target')."""
    counts: dict[str, int] = {}
    for line in ax.get_lines():
        counts[line.get_gid()] = counts.get(line.get_gid(), 0) + 1
    return counts


# --- runio ----------------------------------------------------------------------------------------
def test_load_run_parses_groups_and_metadata(tmp_path: Path) -> None:
    path = write_run(tmp_path / "exp", "pp_sm", n=3, extras=("s", "d"))
    run = load_run(path)
    assert run.name == "pp_sm" and run.n == 3
    for key in REQUIRED_GROUPS:
        assert getattr(run, key).shape == (run.t.size, 3)
    assert set(run.extras) == {"s", "d"}
    assert run.metadata["experiment"] == "synthetic" and run.experiment == "synthetic"
    np.testing.assert_allclose(run.e, run.qd - run.q, atol=1e-8)
    assert not run.q.flags.writeable


def test_load_experiment_order_from_summary(experiment: Path) -> None:
    assert list(load_experiment(experiment)) == ["fbl", "pd", "pp", "pp_dr", "pp_sm"]
    (experiment / "summary.csv").write_text("controller,rmse\npp_sm,1\npd,2\n")
    assert list(load_experiment(experiment)) == ["pp_sm", "pd", "fbl", "pp", "pp_dr"]


def test_load_experiment_errors(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(ConfigError, match="no run CSVs"):
        load_experiment(tmp_path / "empty")
    with pytest.raises(ConfigError, match="not a directory"):
        load_experiment(tmp_path / "missing")
    bad = tmp_path / "bad"
    path = write_run(bad, "pd")
    text = path.read_text().splitlines()
    path.write_text("\n".join([text[0].replace(",u1,u2", "")] + text[1:]))
    with pytest.raises(ConfigError, match=r"pd\.csv: header: missing column groups u1"):
        load_experiment(bad)
    path.write_text("\n".join(text[:3] + ["0.002,abc" + ",0" * 14] + text[4:]))
    with pytest.raises(ConfigError, match=r"pd\.csv: malformed data"):
        load_run(path)
    path.write_text(text[0] + "\n")
    with pytest.raises(ConfigError, match=r"pd\.csv: no data rows"):
        load_run(path)
    path.write_text("\n".join(text[:2] + text[1:3]))
    with pytest.raises(ConfigError, match="strictly increasing"):
        load_run(path)


# --- colours --------------------------------------------------------------------------------------
def test_colours_fixed_and_stable() -> None:
    assert colour_for("pp") == CONTROLLER_COLOURS["pp"]
    assert len(set(CONTROLLER_COLOURS.values())) == len(CONTROLLER_COLOURS)
    # CRC-32 fallback: a fixed value, independent of PYTHONHASHSEED
    assert colour_for("lqr_q1_r2") == colour_for("lqr_q1_r2")
    assert colour_for("lqr_q1_r2").startswith("#") and len(colour_for("lqr_q1_r2")) == 7
    import subprocess, sys

    out = {subprocess.run([sys.executable, "-c", "from jointlab.viz.plots import colour_for; print(colour_for('lqr_q1.5_r1'))"],
                          capture_output=True, text=True, env={"PYTHONHASHSEED": seed, "PATH": ""}).stdout for seed in ("1", "2")}
    assert out == {colour_for("lqr_q1.5_r1") + "\n"}


# --- figures --------------------------------------------------------------------------------------
def test_figures_hold_one_line_per_controller(experiment: Path) -> None:
    runs = load_experiment(experiment)
    figs = build_figures(runs, title="Regulation", comparisons=[("pp_vs_pp_dr", ["pp", "pp_dr", "absent"])])
    assert set(figs) == {"positions", "errors", "torques", "pp_vs_pp_dr", "sliding"}
    every = {name: 1 for name in runs}
    for stem in ("positions", "errors", "torques"):
        axes = figs[stem].axes
        assert len([ax for ax in axes if ax.get_lines()]) == 2  # one subplot per joint
        for j, ax in enumerate(axes):
            want = dict(every, target=1) if stem == "positions" else every
            assert data_lines(ax) == want
            assert ax.get_ylabel().startswith({"positions": "q", "errors": "e", "torques": "u"}[stem] + f"{j + 1}")
            assert "[rad]" in ax.get_ylabel() or "[N·m]" in ax.get_ylabel()
        assert axes[-1].get_xlabel() == "t [s]"
        assert axes[0].get_legend() is not None
        for ax in axes:  # colours are the fixed ones
            for line in ax.get_lines():
                if line.get_gid() != "target":
                    assert line.get_color() == colour_for(line.get_gid())
    comp = figs["pp_vs_pp_dr"].axes
    assert len(comp) == 6  # 2 joints x (positions, errors, torques)
    for ax in comp:
        assert {k for k in data_lines(ax) if k != "target"} == {"pp", "pp_dr"}
    assert {k for ax in figs["sliding"].axes for k in data_lines(ax)} == {"pp_sm"}


def test_torque_spike_gets_symlog_axis(tmp_path: Path) -> None:
    write_run(tmp_path / "e", "pd")
    path = write_run(tmp_path / "e", "fbl")
    lines = path.read_text().splitlines()
    cells = lines[1].split(",")
    cells[1 + 5 * 2] = "1e5"  # u1 at t = 0: a one-step spike
    path.write_text("\n".join([lines[0], ",".join(cells)] + lines[2:]))
    axes = build_figures(load_experiment(tmp_path / "e"), title="x")["torques"].axes
    assert axes[0].get_yscale() == "symlog" and axes[1].get_yscale() == "linear"


def test_fallback_colours_avoid_known_ones() -> None:
    names = [f"lqr_q{q}_r{r}" for q in (0.5, 1, 1.5, 2) for r in (0.5, 1, 2)] + ["zero", "pd_stiff", "pp_slow"]
    assert not {colour_for(n) for n in names} & set(CONTROLLER_COLOURS.values())


def test_target_line_is_dashed_black_qd(experiment: Path) -> None:
    runs = load_experiment(experiment)
    ax = build_figures(runs, title="x")["positions"].axes[1]
    (target,) = [ln for ln in ax.get_lines() if ln.get_gid() == "target"]
    assert target.get_linestyle() == "--" and target.get_color() == "black"
    np.testing.assert_allclose(target.get_ydata(), runs["fbl"].qd[:, 1])


def test_incomplete_run_is_labelled(tmp_path: Path) -> None:
    write_run(tmp_path / "e", "pd", complete=False)
    figs = build_figures(load_experiment(tmp_path / "e"), title="x")
    assert "pd (incomplete)" in [t.get_text() for t in figs["positions"].axes[0].get_legend().get_texts()]


@pytest.mark.parametrize("fmt", FORMATS)
def test_plot_experiment_writes_valid_files(experiment: Path, tmp_path: Path, fmt: str) -> None:
    runs = load_experiment(experiment)
    out = tmp_path / "plots"
    files = plot_experiment(runs, out, title="Regulation", fmt=fmt, comparisons=[("pp_vs_pp_dr", ["pp", "pp_dr"])])
    assert [f.name for f in files] == [f"{s}.{fmt}" for s in ("positions", "errors", "torques", "pp_vs_pp_dr", "sliding")]
    assert sorted(p.name for p in out.iterdir()) == sorted(f.name for f in files)  # no temp files left
    assert all(f.stat().st_mode & 0o777 == 0o666 & ~_umask() for f in files)  # not mkstemp's 0600
    for f in files:
        head = f.read_bytes()[:16]
        if fmt == "png":
            assert head.startswith(PNG_MAGIC)
            img = matplotlib.image.imread(f)
            assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 300
        elif fmt == "svg":
            assert b"<svg" in f.read_bytes()[:2000]
        else:
            assert head.startswith(b"%PDF")


def test_bad_format_and_groups_raise(experiment: Path, tmp_path: Path) -> None:
    runs = load_experiment(experiment)
    with pytest.raises(ConfigError, match="fmt: expected one of png, svg, pdf, got 'jpg'"):
        plot_experiment(runs, tmp_path, title="x", fmt="jpg")
    with pytest.raises(ConfigError, match="taken by a standard figure"):
        plot_experiment(runs, tmp_path, title="x", comparisons=[("errors", ["pp"])])
    with pytest.raises(ConfigError, match="names a file"):
        plot_experiment(runs, tmp_path, title="x", comparisons=[("../evil", ["pp"])])
    with pytest.raises(ConfigError, match="expected \\(name, \\[controller"):
        plot_experiment(runs, tmp_path, title="x", comparisons=[("pp", "pp")])
    assert not list(tmp_path.glob("*.png"))


def test_failed_save_leaves_no_file(experiment: Path, tmp_path: Path, monkeypatch) -> None:
    from matplotlib.figure import Figure

    def broken(self, target, **kw):
        Path(target).write_bytes(b"half")
        raise RuntimeError("disk full")

    monkeypatch.setattr(Figure, "savefig", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        plot_experiment(load_experiment(experiment), tmp_path / "p", title="x")
    assert list((tmp_path / "p").iterdir()) == []


def test_plot_directory_reads_plots_json(experiment: Path) -> None:
    for k in ("q1_r2", "q1_r1", "q1.5_r1"):
        write_run(experiment, f"lqr_{k}")
    (experiment / "plots.json").write_text(json.dumps({
        "title": "Regulation, nominal",
        "comparisons": [["pp_vs_pp_dr", ["pp", "pp_dr"]], ["lqr", ["lqr_q1_r2", "lqr_q1_r1", "lqr_q1.5_r1"]]],
    }))
    files = plot_directory(experiment, fmt="png")
    assert {f.name for f in files} >= {"positions.png", "pp_vs_pp_dr.png", "lqr.png", "sliding.png"}
    assert all(f.parent == experiment / "plots" for f in files)
    (experiment / "plots.json").write_text('{"titel": "x"}')
    with pytest.raises(ConfigError, match="plots.json: unknown key 'titel'"):
        plot_directory(experiment)


def test_rundata_validates_shapes() -> None:
    t = np.arange(3) * 1e-3
    z = np.zeros((3, 2))
    with pytest.raises(ConfigError, match="u: expected shape"):
        RunData("x", t, z, z, z, z, z, np.zeros((3, 1)), z)


# --- drawing fast: thinned long lines, reused figures, worker processes ---------------------------
def _pixel_columns(ax, t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The pixel column of each point as the figure is saved (drawn at the saving dpi)."""
    return np.floor(ax.transData.transform(np.column_stack([t, y]))[:, 0]).astype(int)


def _column_extremes(columns: np.ndarray, y: np.ndarray) -> dict[int, tuple[float, float]]:
    out: dict[int, tuple[float, float]] = {}
    for c in np.unique(columns):
        v = y[columns == c]
        out[int(c)] = (float(v.min()), float(v.max()))
    return out


@pytest.mark.parametrize("rows", [20_501, 200_001])
def test_long_lines_keep_the_min_and_max_of_every_pixel_column(tmp_path: Path, rows: int) -> None:
    """A long run is drawn through its envelope per pixel column of the saved figure: in every
    column the drawn points' min and max are the full data's (a one-sample spike survives), the
    points are the data's own in time order, and there are at most two per column."""
    from jointlab.viz.plots import _DPI

    t = np.arange(rows) * 1e-3
    rng = np.random.default_rng(rows)
    q = np.column_stack([np.sin(t) + 0.01 * rng.standard_normal(rows), np.sign(np.sin(0.7 * t))])  # noise, steps
    q[12_345, 0] = 7.0  # one-sample spikes
    q[rows - 9, 1] = -9.0
    z = np.zeros_like(q)
    run = RunData("pp", t, q, z, z, z, z, z, z)
    fig = build_figures({"pp": run}, title="x")["positions"]
    fig.set_dpi(_DPI)
    fig.canvas.draw()
    for j, ax in enumerate(fig.axes[:2]):
        (line,) = [ln for ln in ax.get_lines() if ln.get_gid() == "pp"]
        tt, yy = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
        width = int(round(ax.bbox.width))
        assert yy.size <= 2 * (width + 1) + 2
        assert np.all(np.diff(tt) > 0) and set(tt.tolist()) <= set(t.tolist())
        assert tt[0] == t[0] and tt[-1] == t[-1]
        np.testing.assert_array_equal(yy, q[np.searchsorted(t, tt), j])
        full = _column_extremes(_pixel_columns(ax, t, q[:, j]), q[:, j])
        drawn = _column_extremes(_pixel_columns(ax, tt, yy), yy)
        assert drawn == full
    assert fig.axes[0].get_lines()[0].get_ydata().max() == 7.0
    assert fig.axes[1].get_lines()[0].get_ydata().min() == -9.0


def test_envelope_rows_keeps_gaps_and_short_lines_whole() -> None:
    from jointlab.viz.plots import envelope_rows

    y = np.array([0.0, 3.0, -1.0, np.nan, 2.0, 2.0, 5.0, -4.0, 1.0])
    col = np.array([0, 0, 0, 1, 1, 1, 2, 2, 2])
    rows = envelope_rows(col, y)
    # column 0: min row 2, max row 1; the NaN row (a gap); column 1: the first 2.0; column 2: 6, 7
    assert rows.tolist() == [0, 1, 2, 3, 4, 6, 7, 8]
    fig = build_figures({"pp": RunData("pp", np.arange(50) * 1e-3, *([np.ones((50, 1))] * 7))}, title="x")["positions"]
    assert len(fig.axes[0].get_lines()[0].get_xdata()) == 50  # fewer points than columns: drawn whole


def test_figure_points_stop_growing_with_the_run(tmp_path: Path) -> None:
    """Past about two points per pixel column, a longer run draws no more points."""
    sizes = []
    for duration in (20.0, 60.0):
        write_run(tmp_path / f"e{duration:g}", "pp", duration=duration)
        figs = build_figures(load_experiment(tmp_path / f"e{duration:g}"), title="x")
        sizes.append(sum(len(line.get_xdata()) for f in figs.values() for ax in f.axes for line in ax.get_lines()))
    assert sizes[1] <= 1.05 * sizes[0]


def test_saved_figures_have_the_pixels_of_new_ones(experiment: Path, tmp_path: Path) -> None:
    """plot_experiment draws into one reused figure per layout: the same pixels as fresh figures,
    also after a figure of another experiment (and another joint count) used the same layout."""
    import io

    write_run(tmp_path / "spiky", "pd", n=3)
    path = write_run(tmp_path / "spiky", "fbl", n=3)
    lines = path.read_text().splitlines()
    cells = lines[1].split(",")
    cells[1 + 5 * 3] = "1e5"  # u1 at t = 0: a one-step spike, so this torque axis is symlog
    path.write_text("\n".join([lines[0], ",".join(cells)] + lines[2:]))
    spiky = load_experiment(tmp_path / "spiky")
    assert build_figures(spiky, title="x")["torques"].axes[0].get_yscale() == "symlog"
    runs = load_experiment(experiment)
    comparisons = [("pp_vs_pp_dr", ["pp", "pp_dr"])]
    for name, data, groups in (("spiky", spiky, None), ("regulation", runs, comparisons), ("spiky2", spiky, None)):
        files = plot_experiment(data, tmp_path / name, title="x", comparisons=groups)
        fresh = build_figures(data, title="x", comparisons=groups)
        for f in files:
            buf = io.BytesIO()
            fresh[f.stem].savefig(buf, format="png", dpi=150)
            buf.seek(0)
            np.testing.assert_array_equal(matplotlib.image.imread(f), matplotlib.image.imread(buf), err_msg=f"{name}/{f.name}")


def test_plot_pool_draws_in_workers_and_reports_left_out_runs_here(experiment: Path, capsys) -> None:
    from jointlab.viz.plots import PlotPool

    (experiment / "empty.csv").write_text("t,q1,q2\n")
    with PlotPool(2, cleanup=[experiment / "plots"]) as pool:
        pool.warm()
        pool.submit(experiment, parts=2)
        files = pool.close()
    assert sorted(f.name for f in files) == sorted(f"{s}.png" for s in ("positions", "errors", "torques", "sliding"))
    assert sorted(p.name for p in (experiment / "plots").iterdir()) == sorted(f.name for f in files)
    err = capsys.readouterr().err
    assert err.count("jointlab: plots: left out empty: ") == 1  # from part 0 only, printed by this process
    with pytest.raises(RuntimeError, match="after close"):
        pool.submit(experiment)
