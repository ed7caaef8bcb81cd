"""Report-style figures of an experiment's runs (matplotlib, headless).

Figures are built as :class:`matplotlib.figure.Figure` objects without pyplot, so no display or
interactive backend is ever touched; Agg is still selected when pyplot has not been imported yet.
matplotlib is imported on the first figure (:func:`new_figure`), not with this module.
:func:`build_figures` returns the figures (for tests and notebooks), :func:`plot_experiment`
saves them atomically, :func:`plot_directory` redraws an experiment folder from its CSVs.

Every data line carries ``gid`` = the controller name (target lines: ``"target"``), so a test can
count one line per controller per axes. Each controller keeps one colour in every figure.
"""

from __future__ import annotations

import re
import sys
import zlib
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterable, Mapping, Sequence

import numpy as np

from jointlab.io.outputs import atomic_target
from jointlab.errors import ConfigError, printable
from jointlab.io.runs import RunData, load_runs, parse_rows, read_json

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: Output formats :func:`plot_experiment` writes.
FORMATS = ("png", "svg", "pdf")

#: Fixed colours of the known controllers (the same in every figure and every experiment): the
#: colour-blind-safe Okabe–Ito palette (Okabe & Ito 2008) for the six most compared, then Paul
#: Tol's "muted" scheme (Tol 2021) for the others, all distinct.
CONTROLLER_COLOURS: dict[str, str] = {
    "fbl": "#0072B2",  # blue (Okabe–Ito)
    "pd": "#E69F00",  # orange (Okabe–Ito)
    "pp": "#009E73",  # bluish green (Okabe–Ito)
    "pp_dr": "#D55E00",  # vermillion (Okabe–Ito)
    "pp_sm": "#CC79A7",  # reddish purple (Okabe–Ito)
    "lqr": "#56B4E9",  # sky blue (Okabe–Ito)
    "pid": "#882255",  # wine (Tol muted)
    "pd_g": "#999933",  # olive (Tol muted)
    "model_comp": "#44AA99",  # teal (Tol muted)
    "free": "#777777",  # grey
}

#: Colours of other names (a stable pick, see :func:`colour_for`): the rest of Tol's muted scheme
#: and dark tones of his other schemes, none of them a known controller's.
#: The order puts the shipped extra labels on distinct hues: pd_stiff rose, pp_dr_ff brown,
#: pp_dr_meas indigo (their CRC-32 modulo 9 is 0, 5 and 7).
FALLBACK_COLOURS: tuple[str, ...] = ("#CC6677", "#117733", "#AA4499", "#DDCC77", "#88CCEE", "#661100",
                                     "#6699CC", "#332288", "#000000")

#: Names of the figures every experiment gets; comparison groups may not use them.
STANDARD_FIGURES = ("positions", "errors", "torques", "sliding", "disturbance")

TARGET_STYLE = dict(color="black", linestyle="--", linewidth=1.0)

#: zlib level 3 instead of Pillow's 6 for PNG: the same pixels, files about a tenth larger, a
#: third less time encoding (a third of a figure's cost at 6).
_SAVE_OPTIONS = {"png": {"pil_kwargs": {"compress_level": 3}}}

_SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")
_DPI = 150


def new_figure(**kwargs) -> Figure:
    """A :class:`matplotlib.figure.Figure` (no pyplot) with ``kwargs``; imports matplotlib on first
    use and selects Agg when pyplot has not been imported."""
    import matplotlib

    if "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def colour_for(name: str) -> str:
    """Hex colour of controller ``name``: fixed for known names, else a stable pick from
    :data:`FALLBACK_COLOURS`.

    The fallback hashes the name with CRC-32 (not Python's per-process salted ``hash``), so the
    same name gets the same colour in every run and on every machine; the fallback colours are
    none of the known names', so an unknown name cannot look like a known one.
    """
    if name in CONTROLLER_COLOURS:
        return CONTROLLER_COLOURS[name]
    return FALLBACK_COLOURS[zlib.crc32(name.encode("utf-8")) % len(FALLBACK_COLOURS)]


def _label(run: RunData) -> str:
    return run.name if run.complete else f"{run.name} (incomplete)"


#: Figures kept for reuse by :func:`plot_experiment`, one per layout (size, rows, columns): a figure
#: drawn again keeps its axes and their tick objects, which are most of the cost of a new one.
_CANVASES: dict[tuple, tuple["Figure", np.ndarray]] = {}


def _clear_axes(ax) -> None:
    """Take the data out of ``ax`` (lines, legend, y label, title, a symlog scale) so that drawing
    into it again gives what a new axes would."""
    for line in list(ax.lines):
        line.remove()
    legend = ax.get_legend()
    if legend is not None:
        legend.remove()
    if ax.get_yscale() != "linear":
        ax.set_yscale("linear")
    ax.set_ylabel("")
    if ax.get_title():
        ax.set_title("")
    ax.relim()  # no artists left: the data limits start again from nothing


def _canvas(figsize: tuple[float, float], n: int, columns: int, *, reuse: bool) -> tuple[Figure, np.ndarray]:
    """A figure of ``figsize`` with (n, columns) joint axes: new, or with ``reuse`` the one kept for
    that layout, emptied (:func:`_clear_axes`)."""
    key = (tuple(figsize), n, columns)
    if reuse and key in _CANVASES:
        fig, axes = _CANVASES[key]
        for ax in axes.flat:
            _clear_axes(ax)
        return fig, axes
    fig = new_figure(figsize=figsize)
    axes = _joint_axes(fig, n, columns)
    if reuse:
        _CANVASES[key] = (fig, axes)
    return fig, axes


def _joint_axes(fig: Figure, n: int, columns: int = 1) -> np.ndarray:
    """(n, columns) axes sharing the time axis, xlabel on the bottom row."""
    axes = np.atleast_2d(fig.subplots(n, columns, sharex=True, squeeze=False))
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    return axes


def envelope_rows(column: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Rows of ``y`` that keep its envelope per screen column, in order.

    ``column`` (non-decreasing integers, one per row) is the pixel column each row falls in.
    Each column keeps the first row of its smallest and the first of its largest finite value;
    every non-finite row (a gap in the line) and the first and last rows are kept too. The kept
    rows have, in every column, the same minimum and maximum as all rows: every peak, trough and
    step edge is drawn, with at most two points per column.
    """
    n = len(y)
    finite = np.flatnonzero(np.isfinite(y))
    keep = [np.array([0, n - 1]), np.flatnonzero(~np.isfinite(y))]
    if finite.size:
        yf, cf = y[finite], column[finite]
        starts = np.flatnonzero(np.r_[True, cf[1:] != cf[:-1]])
        owner = np.repeat(np.arange(starts.size), np.diff(np.r_[starts, cf.size]))
        for reduce in (np.minimum, np.maximum):
            hits = np.flatnonzero(yf == reduce.reduceat(yf, starts)[owner])
            _, first = np.unique(owner[hits], return_index=True)
            keep.append(finite[hits[first]])
    return np.unique(np.concatenate(keep))


def screen_points(ax, t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) as drawn in ``ax``: a line of more points than twice the axes' width in pixels is
    thinned to its envelope per pixel column (:func:`envelope_rows`), so a figure's cost stops
    growing with the run's length while every pixel column shows the data's own minimum and
    maximum (a one-sample spike included). Short lines are returned unchanged.

    The axes' position and x limits must be final (:func:`_set_time_axis`): the columns are
    those of the time axis as it will be saved (at :data:`_DPI`, whatever the figure's own dpi).
    """
    fig = ax.figure
    dpi = fig.dpi
    fig.dpi = _DPI  # the columns of the saved figure, through the transform its lines are drawn with
    try:
        if len(t) <= 2 * ax.bbox.width + 2:
            return t, y
        x = ax.transData.transform(np.column_stack([t, np.zeros_like(t)]))[:, 0]
    finally:
        fig.dpi = dpi
    rows = envelope_rows(np.floor(x).astype(np.int64), y)
    return t[rows], y[rows]


def _set_time_axis(axes: np.ndarray, runs: Sequence[RunData]) -> None:
    """Time limits of the shared axis set once, from every run, as autoscaling would set them
    (the data's span and matplotlib's x margin): the pixel columns are then known before any
    line is thinned (:func:`screen_points`)."""
    lo = min(float(r.t[0]) for r in runs)
    hi = max(float(r.t[-1]) for r in runs)
    ax = axes.flat[0]
    if hi > lo:
        margin = ax.margins()[0] * (hi - lo)
        ax.set_xlim(lo - margin, hi + margin)
    else:
        ax.set_autoscalex_on(True)


def _plot_series(ax, runs: Sequence[RunData], key: str, j: int) -> None:
    for run in runs:
        values = getattr(run, key) if key in ("q", "e", "u", "tau") else run.extras[key]
        ax.plot(*screen_points(ax, run.t, values[:, j]), color=colour_for(run.name), linewidth=1.2, label=_label(run),
                gid=run.name)


def _plot_targets(ax, runs: Sequence[RunData], j: int) -> None:
    """q_d of the first run, dashed black; a run whose q_d differs gets its own dashed line."""
    first = runs[0]
    ax.plot(*screen_points(ax, first.t, first.qd[:, j]), label="target $q_d$", gid="target", **TARGET_STYLE)
    for run in runs[1:]:
        same = run.t.shape == first.t.shape and np.allclose(run.t, first.t) and np.allclose(run.qd[:, j], first.qd[:, j])
        if not same:
            ax.plot(*screen_points(ax, run.t, run.qd[:, j]), color=colour_for(run.name), linestyle="--", linewidth=0.8,
                    label=f"target ({run.name})", gid="target")


_YLABELS = {
    "q": "q{j} [rad]",
    "e": "e{j} = qd{j} − q{j} [rad]",
    "u": "u{j} = τm{j} [N·m]",
    "tau": "τ{j} [N·m]",
    "s": "s{j} [rad/s]",
    "d": "d{j} [N·m]",
}


#: A torque axis whose peak exceeds this many times the 99th percentile of |value| gets a
#: symmetric-log y axis, so a few-millisecond spike (e.g. FBL's first step) does not flatten
#: every other controller's curve to a line at zero.
SPIKE_RATIO = 20.0

_SPIKY = ("u", "tau", "s", "d")


def _tame_spikes(ax, runs: Sequence[RunData], key: str, j: int) -> None:
    """Switch ``ax`` to symlog (linear within the 99th percentile) if its data are spiky."""
    if key not in _SPIKY:
        return
    values = np.abs(np.concatenate([(getattr(r, key) if key in ("u", "tau") else r.extras[key])[:, j] for r in runs]))
    values = values[np.isfinite(values)]
    if values.size == 0:
        return
    p99, peak = float(np.percentile(values, 99)), float(values.max())
    if p99 > 0 and peak > SPIKE_RATIO * p99:
        ax.set_yscale("symlog", linthresh=p99)
        ax.set_ylabel(f"{ax.get_ylabel()} (symlog)")


#: Suptitle font size [pt] and the average glyph width of the default font [em]: what
#: :func:`fitted_title` wraps with.
TITLE_PT = 13.0
_GLYPH_EM = 0.56


def fitted_title(title: str, width_in: float, *, fontsize: float = TITLE_PT) -> str:
    """``title`` wrapped at spaces (at most 3 lines, the rest cut with "…") so that it fits a figure
    ``width_in`` inches wide at ``fontsize`` points: a long experiment title is not clipped."""
    import textwrap

    chars = max(20, int((width_in - 0.3) * 72 / (fontsize * _GLYPH_EM)))
    lines = textwrap.wrap(title, chars, break_on_hyphens=False) or [""]
    if len(lines) > 3:
        lines = lines[:3]
        lines[-1] = lines[-1][:chars - 1] + "…"
    return "\n".join(lines)


def _suptitle(fig: Figure, title: str) -> None:
    fig.suptitle(fitted_title(title, fig.get_size_inches()[0]), fontsize=TITLE_PT)


def _fixed_layout(fig: Figure, *, left: float, wspace: float = 0.0) -> None:
    """Margins in inches turned into fractions: a fixed layout costs one draw, where a layout
    engine ("constrained", "tight") draws every figure twice -- most of the time of a reproduce.
    The top margin grows with the lines of the suptitle."""
    w, h = fig.get_size_inches()
    lines = fig.get_suptitle().count("\n") + 1 if fig.get_suptitle() else 1
    top = 0.35 + 0.24 * lines
    fig.subplots_adjust(left=left / w, right=1 - 0.15 / w, bottom=0.55 / h, top=1 - top / h, hspace=0.22,
                        wspace=wspace)


def _series_figure(runs: Sequence[RunData], key: str, title: str, *, targets: bool = False, reuse: bool = False) -> Figure:
    n = runs[0].n
    fig, axes = _canvas((8, 2.4 * n + 0.8), n, 1, reuse=reuse)
    _suptitle(fig, title)
    _fixed_layout(fig, left=0.85)
    _set_time_axis(axes, runs)
    for j in range(n):
        ax = axes[j, 0]
        _plot_series(ax, runs, key, j)
        if targets:
            _plot_targets(ax, runs, j)
        ax.set_ylabel(_YLABELS[key].format(j=j + 1))
        _tame_spikes(ax, runs, key, j)
    axes[0, 0].legend(loc="best", fontsize="small", ncols=2 if len(runs) > 4 else 1)
    return fig


def _comparison_figure(runs: Sequence[RunData], title: str, *, reuse: bool = False) -> Figure:
    """Positions (with target), errors and motor torques of a subset, side by side."""
    n = runs[0].n
    fig, axes = _canvas((14, 2.4 * n + 0.8), n, 3, reuse=reuse)
    _suptitle(fig, title)
    _fixed_layout(fig, left=0.85, wspace=0.28)
    for c in range(3):
        _set_time_axis(axes[:, c], runs)
    for j in range(n):
        for c, key in enumerate(("q", "e", "u")):
            _plot_series(axes[j, c], runs, key, j)
            axes[j, c].set_ylabel(_YLABELS[key].format(j=j + 1))
            _tame_spikes(axes[j, c], runs, key, j)
        _plot_targets(axes[j, 0], runs, j)
    for c, heading in enumerate(("joint positions", "tracking errors", "motor torques")):
        # y given: the title is not re-placed above the tick labels at each draw (they are below;
        # the automatic placement gives the same pixels at a quarter of the figure's draw time)
        axes[0, c].set_title(heading, fontsize="medium", y=1.0)
    axes[0, 0].legend(loc="best", fontsize="small")
    return fig


def check_comparisons(comparisons: Iterable | None) -> list[tuple[str, list[str]]]:
    """``comparisons`` as (figure name, [controller, ...]) pairs, checked: each name must be safe as
    a file name and not a standard figure's (ConfigError otherwise)."""
    return _check_comparisons(comparisons)


def _check_comparisons(comparisons: Iterable | None) -> list[tuple[str, list[str]]]:
    out = []
    for k, item in enumerate(comparisons or ()):
        if not (isinstance(item, (list, tuple)) and len(item) == 2 and isinstance(item[0], str)
                and isinstance(item[1], (list, tuple)) and all(isinstance(c, str) for c in item[1])):
            raise ConfigError(f"comparisons[{k}]: expected (name, [controller, ...]), got {item!r}")
        name, members = item
        if not _SAFE_NAME.match(name):
            raise ConfigError(f"comparisons[{k}]: name {name!r}: expected letters, digits, '_', '-', '.', '+' (it names a file)")
        if name in STANDARD_FIGURES:
            raise ConfigError(f"comparisons[{k}]: name {name!r} is taken by a standard figure ({', '.join(STANDARD_FIGURES)})")
        out.append((name, list(members)))
    return out


def figure_plan(
    runs: Mapping[str, RunData],
    *,
    title: str,
    comparisons: Sequence[tuple[str, Sequence[str]]] | None = None,
    reuse: bool = False,
) -> dict[str, Callable[[], Figure]]:
    """The experiment's figures by file stem, each as a function that draws it (see
    :func:`build_figures`), in the order they are saved; nothing is drawn yet. With ``reuse`` each
    draws into the figure kept for its layout (:func:`_canvas`): save it before drawing the next."""
    if not runs:
        raise ConfigError("runs: expected at least one run, got none")
    groups = _check_comparisons(comparisons)
    ordered = list(runs.values())
    ns = {r.n for r in ordered}
    if len(ns) != 1:
        raise ConfigError(f"runs: expected the same number of joints in every run, got {sorted(ns)}")
    plan: dict[str, Callable[[], Figure]] = {
        "positions": lambda: _series_figure(ordered, "q", f"{title}: joint positions", targets=True, reuse=reuse),
        "errors": lambda: _series_figure(ordered, "e", f"{title}: tracking errors", reuse=reuse),
        "torques": lambda: _series_figure(ordered, "u", f"{title}: motor torques", reuse=reuse),
    }
    for name, members in groups:
        subset = [runs[m] for m in members if m in runs]
        if subset:
            plan[name] = lambda subset=subset: _comparison_figure(subset, f"{title}: {' vs '.join(r.name for r in subset)}",
                                                                  reuse=reuse)
    for key, stem, what in (("s", "sliding", "sliding surfaces"), ("d", "disturbance", "disturbance estimates")):
        having = [r for r in ordered if key in r.extras]
        if having:
            plan[stem] = lambda having=having, key=key, what=what: _series_figure(having, key, f"{title}: {what}", reuse=reuse)
    return plan


def build_figures(
    runs: Mapping[str, RunData],
    *,
    title: str,
    comparisons: Sequence[tuple[str, Sequence[str]]] | None = None,
) -> dict[str, Figure]:
    """The experiment's figures by file stem, without saving them.

    ``positions`` (q_i of every run and the target q_d dashed black), ``errors`` (e_i),
    ``torques`` (motor torque u_i), one figure per comparison group whose controllers are present
    (missing names are skipped, a group with none present is left out), and ``sliding`` /
    ``disturbance`` when some run has ``s`` / ``d`` columns (only those runs are drawn). A line
    of more points than twice its axes' width in pixels is drawn through :func:`screen_points`
    (its envelope per pixel column).
    """
    return {stem: draw() for stem, draw in figure_plan(runs, title=title, comparisons=comparisons).items()}


def save_figure(fig: Figure, path: Path, fmt: str) -> Path:
    """Save ``fig`` to ``path`` atomically: a temp file in the same folder, then os.replace."""
    with atomic_target(path) as tmp:
        fig.savefig(tmp, format=fmt, dpi=_DPI, **_SAVE_OPTIONS.get(fmt, {}))
    return path


def plot_experiment(
    runs: Mapping[str, RunData],
    out_dir: str | Path,
    *,
    title: str,
    fmt: str = "png",
    comparisons: Sequence[tuple[str, Sequence[str]]] | None = None,
    part: tuple[int, int] | None = None,
) -> list[Path]:
    """Write the figures of :func:`build_figures` to ``out_dir/<stem>.<fmt>``; return their paths.

    ``fmt`` is one of ``png``, ``svg``, ``pdf``. Each file is written atomically, so a file under
    its final name is always complete. Each figure is drawn into the figure kept for its layout and
    saved before the next is drawn (the same pixels as :func:`build_figures`' new figures, at
    about two thirds of the time). ``part = (i, k)`` writes only every k-th figure from the i-th on (k processes
    share one experiment's figures).
    """
    if fmt not in FORMATS:
        raise ConfigError(f"fmt: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    plan = list(figure_plan(runs, title=title, comparisons=comparisons, reuse=True).items())
    if part is not None:
        index, parts = part
        plan = plan[index::parts]
    out_dir = Path(out_dir)
    return [save_figure(draw(), out_dir / f"{stem}.{fmt}", fmt) for stem, draw in plan]


def read_plot_config(exp_dir: str | Path) -> tuple[str, list[tuple[str, list[str]]]]:
    """(title, comparisons) from ``exp_dir/plots.json`` if present, else (folder name, [])."""
    exp_dir = Path(exp_dir)
    path = exp_dir / "plots.json"
    if not path.exists():
        return exp_dir.name, []
    data = read_json(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected an object with 'title' and 'comparisons', got {type(data).__name__}")
    unknown = sorted(set(data) - {"title", "comparisons"})
    if unknown:
        raise ConfigError(f"{path}: unknown key {unknown[0]!r}; expected 'title', 'comparisons'")
    title = data.get("title", exp_dir.name)
    if not isinstance(title, str):
        raise ConfigError(f"{path}: title: expected a string, got {title!r}")
    title = printable(title)  # control characters (ANSI escapes) drawn as text, not as missing glyphs
    try:
        comparisons = _check_comparisons(data.get("comparisons", []))
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    return title, comparisons


def report_skipped(skipped: Sequence[tuple[str, str]], what: str) -> None:
    """One stderr line per run left out of ``what`` ("plots", "videos") and why."""
    for name, reason in skipped:
        print(f"jointlab: {what}: left out {name}: {reason}", file=sys.stderr)


def plot_directory(exp_dir: str | Path, *, fmt: str = "png", part: tuple[int, int] | None = None) -> list[Path]:
    """Redraw an experiment folder from its CSVs into ``exp_dir/plots/``; return the files.

    Title and comparison groups come from ``exp_dir/plots.json`` when present:
    ``{"title": "...", "comparisons": [["pp_vs_pp_dr", ["pp", "pp_dr"]], ...]}``. Runs that cannot
    be drawn (no rows: a run stopped at step 0; a binary or malformed file) are left out, one line
    each on stderr; the others are drawn. ConfigError if none can be. ``part``: see
    :func:`plot_experiment` (only part 0 reports the runs left out).
    """
    files, skipped = _draw_directory(exp_dir, fmt=fmt, part=part)
    report_skipped(skipped, "plots")
    return files


def _draw_directory(exp_dir: str | Path, *, fmt: str = "png",
                    part: tuple[int, int] | None = None) -> tuple[list[Path], list[tuple[str, str]]]:
    """:func:`plot_directory` without the stderr lines: (files, the runs left out and why; only
    for part 0), so that a worker process hands them to the command to print."""
    if fmt not in FORMATS:
        raise ConfigError(f"fmt: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    exp_dir = Path(exp_dir)
    runs, skipped = load_runs(exp_dir)
    title, comparisons = read_plot_config(exp_dir)
    files = plot_experiment(runs, exp_dir / "plots", title=title, fmt=fmt, comparisons=comparisons, part=part)
    return files, (skipped if part is None or part[0] == 0 else [])


def _warm() -> None:
    """Worker task, before the first folder arrives: import matplotlib and draw a small figure
    with what the real ones hold (tick labels, a legend with mathtext, a title), so that the
    fonts, the mathtext parser, Agg and the run CSVs' reader are loaded."""
    import io

    fig = new_figure(figsize=(2, 1.5))
    ax = fig.subplots()
    ax.plot([0.0, 1.0], [0.0, 1.0], label="target $q_d$", **TARGET_STYLE)
    ax.set_ylabel("q1 [rad]")
    ax.set_title("warm", fontsize="medium")
    ax.legend(loc="best", fontsize="small")
    fig.suptitle("warm")
    fig.savefig(io.BytesIO(), format="png", dpi=_DPI, **_SAVE_OPTIONS["png"])
    parse_rows(b"0,1\n", 2)  # the run CSVs' reader (pyarrow) loaded too


class PlotPool:
    """Experiment folders drawn (:func:`plot_directory`) in ``workers`` spawned processes while the
    caller goes on, e.g. simulating the next experiment.

    Use as a context manager: :meth:`warm` starts the workers (they import matplotlib) at once,
    :meth:`submit` queues a folder (split over ``parts`` workers), :meth:`wait` returns every
    file drawn so far, raising a worker's error, and :meth:`close` also ends the workers. Leaving
    the block on an exception (an interrupt, a failed figure) stops the workers at once and
    removes this command's temporary files under ``cleanup`` (:func:`jointlab.viz.workers.worker_pool`;
    folders may be added to the list while the pool runs); leaving it normally waits for them.
    With ``workers = 0`` nothing is spawned: folders are drawn in :meth:`wait`, in this process.
    ``nice``: the workers' lower priority (see :func:`~jointlab.viz.workers.worker_pool`).
    """

    def __init__(self, workers: int, *, fmt: str = "png", cleanup: Sequence[str | Path] = (), nice: int = 0):
        if fmt not in FORMATS:
            raise ConfigError(f"fmt: expected one of {', '.join(FORMATS)}, got {fmt!r}")
        self.workers, self.fmt, self.nice = max(0, int(workers)), fmt, nice
        self.cleanup: list[str | Path] = list(cleanup)  # the worker pool reads this list on an error
        self.submitted: list[Path] = []
        self._futures: list = []
        self._pending: list[Path] = []
        self._stack = None
        self._pool = None
        self._closed = False

    def __enter__(self) -> "PlotPool":
        import contextlib

        self._stack = contextlib.ExitStack()
        if self.workers > 0:
            from jointlab.viz.workers import worker_pool

            self._pool = self._stack.enter_context(worker_pool(self.workers, cleanup=self.cleanup, nice=self.nice))
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            try:
                self.wait()
            except BaseException:
                return self._stack.__exit__(*sys.exc_info())
        return self._stack.__exit__(exc_type, exc, tb)

    def close(self) -> list[Path]:
        """:meth:`wait`, then end the workers (the pool takes no more folders); returns the files."""
        files = self.wait()
        if self._stack is not None:
            self._stack.close()
        self._pool, self._closed = None, True
        return files

    def warm(self) -> None:
        """Start every worker now: each imports matplotlib and draws a small figure
        (:func:`_warm`), so that the first folder is drawn at once."""
        if self._pool is not None:
            self._futures += [self._pool.submit(_warm) for _ in range(self.workers)]

    def submit(self, exp_dir: str | Path, *, parts: int = 1) -> None:
        """Queue ``exp_dir`` to be drawn, its figures shared among ``parts`` workers."""
        if self._closed:
            raise RuntimeError("PlotPool.submit after close")
        exp_dir = Path(exp_dir)
        self.submitted.append(exp_dir)
        if self._pool is None:
            self._pending.append(exp_dir)
            return
        import functools

        parts = max(1, min(int(parts), self.workers))
        for i in range(parts):
            part = None if parts == 1 else (i, parts)
            self._futures.append(self._pool.submit(functools.partial(_draw_directory, fmt=self.fmt, part=part), exp_dir))

    def wait(self) -> list[Path]:
        """Every figure file drawn for the folders submitted so far (waits for the workers)."""
        files: list[Path] = []
        while self._pending:
            files += plot_directory(self._pending.pop(0), fmt=self.fmt)
        while self._futures:
            result = self._futures.pop(0).result()
            if result is not None:  # None: a warm-up task
                drawn, skipped = result
                report_skipped(skipped, "plots")  # printed here: a worker's stderr is not the command's
                files += drawn
        return files


def plot_directories(exp_dirs: Sequence[str | Path], *, fmt: str = "png", jobs: int = 1) -> list[Path]:
    """:func:`plot_directory` for several experiment folders, in ``jobs`` processes (spawned, so
    no BLAS or GL state is inherited); a single folder's figures are shared among the workers."""
    exp_dirs = [Path(d) for d in exp_dirs]
    if jobs <= 1:
        return [p for d in exp_dirs for p in plot_directory(d, fmt=fmt)]
    # An interrupt or a failed folder stops the pool at once (queued folders cancelled, workers
    # terminated, their temporary files removed): no waiting for every queued figure.
    with PlotPool(min(jobs, max(len(exp_dirs), jobs)), fmt=fmt, cleanup=[d / "plots" for d in exp_dirs]) as pool:
        for d in exp_dirs:
            pool.submit(d, parts=max(1, jobs // len(exp_dirs)))
        return pool.wait()
