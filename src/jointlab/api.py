"""jointlab from Python: load an experiment, swap or add a controller, run it, look at the results.

Five names do it, all importable from :mod:`jointlab`::

    import jointlab
    exp = jointlab.load("regulation_mismatch", controllers=["fbl", "pp"])   # a shipped name or a file
    exp = jointlab.with_controller(exp, "pd", {"kp": 800.0, "kd": 120.0})   # add (or swap by name)
    res = jointlab.run(exp)                                                  # every controller, once
    res["fbl"].q, res["fbl"].frame()                                         # arrays, or a DataFrame
    res.summary()                                                            # the metrics table
    res.plot("positions"); res.video()                                       # a figure; a video inline

A controller is a built-in name, ``"module:Class"``, an entry-point name or a
:class:`~jointlab.control.Controller` subclass itself (see :mod:`jointlab.control` and
docs/controllers.md, the controller author's guide). Runs are written, as ``jointlab run`` writes
them, into ``out`` or a fresh temporary folder (:attr:`Results.folder`), which the figures and videos
are drawn from. A temporary folder is removed when its :class:`Results` is closed
(:meth:`Results.close`, or ``with jointlab.run(exp) as res:``), garbage collected, or at the
interpreter's exit: pass ``out=`` to keep the files.

Signs and units: SI throughout; the tracking error is e = q_d − q [rad] (positive when the joint
is behind its reference: the opposite of the q − q_d of many textbooks); ``u`` is the motor torque
tau_m [N·m], ``tau`` = K_r·tau_m the joint torque.

In Jupyter, :class:`Results` shows its metrics table, and the figures :meth:`Results.plot` returns
display inline as PNG without ``%matplotlib``.
"""

from __future__ import annotations

import dataclasses
import html
import io
import shutil
import tempfile
import weakref
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

from jointlab.control import Gains, controller_class, controller_type
from jointlab.errors import ConfigError, SimulationDiverged
from jointlab.experiments import experiment_file, shipped_experiments
from jointlab.experiments.files import ControllerSpec, Experiment, load_experiment

__all__ = ["Results", "Run", "load", "read_frames", "run", "shipped_experiments", "with_controller"]


def load(source: str | Path, *, controllers: Sequence[str] | None = None) -> Experiment:
    """Read an experiment: a shipped one by name, or any experiment file.

    Parameters
    ----------
    source : str or pathlib.Path
        The name of a shipped experiment (``"regulation"``; :func:`shipped_experiments` lists
        them) or the path of a TOML experiment file. ``module:Class`` controllers in the file
        are looked for beside it first.
    controllers : sequence of str, optional
        Keep only these controller names (the file's order is kept).

    Returns
    -------
    Experiment
        The validated experiment (frozen): arm, mismatch, reference, duration [s], controllers.

    Raises
    ------
    ConfigError
        One line naming the file and the key: unknown name, bad value, unknown controller.

    Examples
    --------
    >>> exp = load("regulation", controllers=["fbl", "pd"])
    >>> [c.label for c in exp.controllers], exp.duration
    (['fbl', 'pd'], 2.0)
    """
    exp = load_experiment(experiment_file(source))
    if controllers is not None:
        if isinstance(controllers, str):
            raise ConfigError(f"controllers: expected a list of names, got the string {controllers!r}")
        try:
            exp = exp.select(list(controllers))
        except ConfigError as exc:  # the selection's message names the command line's flag
            message = str(exc)
            if not message.startswith("--controllers:"):
                raise
            raise ConfigError("controllers" + message[len("--controllers"):]) from None
    return exp


def with_controller(
    exp: Experiment,
    controller: str | type,
    gains: Gains | Mapping[str, Any] | None = None,
    *,
    name: str | None = None,
) -> Experiment:
    """``exp`` with one more controller, or with the controller of the same name replaced.

    Parameters
    ----------
    exp : Experiment
        From :func:`load`.
    controller : str or type
        A built-in name (``"pd"``), ``"module:Class"``, an entry-point name, or a
        :class:`~jointlab.control.Controller` subclass (e.g. one defined in a notebook).
    gains : Gains or mapping, optional
        The controller's gains record, or a table of its fields (units as the class documents:
        e.g. ``{"kp": 500.0, "kd": 100.0}`` in N·m/rad and N·m·s/rad for ``pd``); None for its
        defaults. Unknown fields are refused here, values when the controller is built.
    name : str, optional
        The run's label (file names, plots, :class:`Results` keys); default the class's ``name``.
        An existing label is replaced in place (a swap), a new one appended.

    Returns
    -------
    Experiment
        A new experiment; ``exp`` is unchanged.

    Examples
    --------
    >>> exp = with_controller(load("regulation", controllers=["fbl"]), "pd", {"kp": 800.0}, name="pd_stiff")
    >>> [(c.label, str(c.type)) for c in exp.controllers]
    [('fbl', 'fbl'), ('pd_stiff', 'pd')]
    """
    ctype = controller_type(controller)
    where = f"controller {name or ctype}"
    cls = controller_class(ctype, where=where)
    label = name if name is not None else cls.name
    from jointlab.io.validate import check_name

    label = check_name("name", label)
    if gains is None:
        table: Mapping[str, Any] = {}
    elif isinstance(gains, Gains):
        if not isinstance(gains, cls.gains_type):
            raise ConfigError(f"{where}: expected gains of type {cls.gains_type.__name__}, got {type(gains).__name__}")
        table = gains.to_dict()
    elif isinstance(gains, Mapping):
        table = dict(gains)
        cls.gains_type.from_mapping(table, where=where)  # unknown fields refused now
    else:
        raise ConfigError(f"{where}: gains: expected a Gains record or a mapping, got {type(gains).__name__}")
    spec = ControllerSpec(label=label, type=ctype, gains=table)
    specs = list(exp.controllers)
    labels = [s.label for s in specs]
    if label in labels:
        specs[labels.index(label)] = spec
    else:
        specs.append(spec)
    return dataclasses.replace(exp, controllers=tuple(specs))


@dataclasses.dataclass(frozen=True, eq=False)
class Run:
    """One controller's run: the logged arrays (one row per control step) and its metrics.

    Attributes
    ----------
    label : str
        The controller's name in the experiment.
    type : str
        Its class's ``name`` (``"fbl"``, or a user class's own).
    trajectory : jointlab.sim.loop.Trajectory
        Every logged array (the run's member of the :class:`jointlab.sim.Runs` that
        :func:`jointlab.sim.simulate` returns); the shortcuts below are views of it.
    metrics : dict
        rms_e1..n, max_error, final_error [rad], settling_time [s], effort [N²·m²·s],
        peak_torque [N·m], complete, failure.
    warnings : list of str
        What the design or the plant checks reported.
    """

    label: str
    type: str
    trajectory: Any
    metrics: dict[str, Any]
    warnings: tuple[str, ...] = ()

    @property
    def t(self) -> np.ndarray:
        """Time [s], (N,)."""
        return self.trajectory.t

    @property
    def q(self) -> np.ndarray:
        """Joint positions [rad], (N, n)."""
        return self.trajectory.q

    @property
    def dq(self) -> np.ndarray:
        """Joint velocities [rad/s], (N, n)."""
        return self.trajectory.dq

    @property
    def qd(self) -> np.ndarray:
        """Reference positions [rad], (N, n)."""
        return self.trajectory.qd

    @property
    def e(self) -> np.ndarray:
        """Tracking error q_d − q [rad], (N, n)."""
        return self.trajectory.e

    @property
    def u(self) -> np.ndarray:
        """Motor torque tau_m [N·m], (N, n)."""
        return self.trajectory.u

    @property
    def tau(self) -> np.ndarray:
        """Joint torque K_r·tau_m [N·m], (N, n)."""
        return self.trajectory.tau

    @property
    def complete(self) -> bool:
        """Whether the run reached its end (else it stopped where it diverged)."""
        return bool(self.trajectory.complete)

    def columns(self) -> dict[str, np.ndarray]:
        """The run as named 1-D columns, as in its CSV: t, q1..qn, dq1.., qd1.., dqd1.., e1..,
        u1.., tau1.., then internals (s1.., d1..) [SI units].

        Examples
        --------
        >>> res = run(load("regulation", controllers=["pd"]))  # doctest: +SKIP
        >>> list(res["pd"].columns())[:3]  # doctest: +SKIP
        ['t', 'q1', 'q2']
        """
        return self.trajectory.columns()

    def frame(self):
        """The run as a pandas DataFrame indexed by t [s], one column per :meth:`columns` entry.

        Needs pandas (``pip install 'jointlab[notebook]'``).

        Examples
        --------
        >>> df = run(load("regulation", controllers=["pd"]))["pd"].frame()  # doctest: +SKIP
        >>> df[["q1", "q2"]].iloc[-1]  # doctest: +SKIP
        """
        pd = _pandas()
        cols = self.columns()
        return pd.DataFrame({k: v for k, v in cols.items() if k != "t"}, index=pd.Index(cols["t"], name="t"))


class Results(Mapping):
    """The runs of one experiment by controller label, with the folder they were written to.

    ``results["fbl"]`` is a :class:`Run`; iteration gives the labels in the file's order.

    In Jupyter it shows as a table of the metrics (units in the headers). When :func:`run` wrote
    into a temporary folder (no ``out=``), :meth:`close` removes it, and so does garbage collection
    or the interpreter's exit; ``with run(exp) as res:`` closes at the block's end. The arrays stay
    readable after that, the figures and videos (drawn from the folder) do not.

    Attributes
    ----------
    experiment : Experiment
        What was run.
    folder : pathlib.Path
        ``<out>/<experiment name>/``: CSV and JSON per run, summary, plant.xml, and the plots and
        videos once drawn.
    temporary : bool
        Whether the folder is a temporary one this object removes.
    """

    def __init__(self, experiment: Experiment, folder: Path, runs: Sequence[Run], result: Any, *,
                 temporary: Path | None = None):
        self.experiment = experiment
        self.folder = Path(folder)
        self._runs = {r.label: r for r in runs}
        self._result = result
        self.temporary = temporary is not None
        self._cleanup = (weakref.finalize(self, shutil.rmtree, str(temporary), ignore_errors=True)
                         if temporary is not None else None)

    def close(self) -> None:
        """Remove the temporary folder now (nothing for a folder given as ``out=``)."""
        if self._cleanup is not None:
            self._cleanup()

    def __enter__(self) -> "Results":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def _check_folder(self) -> None:
        if not self.folder.is_dir():
            raise ConfigError(f"folder: {self.folder} was removed (a temporary folder of a closed Results); "
                              "expected run(exp, out=...) to keep the files for figures and videos")

    def __getitem__(self, label: str) -> Run:
        try:
            return self._runs[label]
        except KeyError:
            raise KeyError(f"{label!r}: no such run; expected one of: {', '.join(self._runs)}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._runs)

    def __len__(self) -> int:
        return len(self._runs)

    def __repr__(self) -> str:
        from jointlab.experiments.runner import format_summary

        return f"{self.experiment.name}: {self.experiment.description}\n{format_summary(self._result)}"

    def _repr_html_(self) -> str:
        """The metrics table as HTML (what Jupyter shows), one row per controller, units in the headers."""
        rows = [{"controller": r.label, "type": r.type, **r.metrics} for r in self._runs.values()]
        keys: list[str] = []
        for row in rows:
            keys += [k for k in row if k not in keys]
        head = "".join(f"<th>{html.escape(_header(k))}</th>" for k in keys)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(_cell(row.get(k)))}</td>" for k in keys) + "</tr>"
                       for row in rows)
        title = html.escape(f"{self.experiment.name}: {self.experiment.description}")
        return (f'<div class="jointlab-results"><p><b>{title}</b></p><table><thead><tr>{head}</tr></thead>'
                f"<tbody>{body}</tbody></table><p><code>{html.escape(str(self.folder))}</code></p></div>")

    def summary(self):
        """The metrics of every run as a pandas DataFrame, one row per controller (index: label).

        Columns: type, rms_e1..n, max_error, final_error [rad], settling_time [s], effort
        [N²·m²·s], peak_torque [N·m], complete, failure. Needs pandas (``pip install 'jointlab[notebook]'``).

        Examples
        --------
        >>> run(load("regulation", controllers=["fbl"])).summary().loc["fbl", "final_error"] < 1e-3  # doctest: +SKIP
        True
        """
        pd = _pandas()
        rows = [{"controller": r.label, "type": r.type, **r.metrics} for r in self._runs.values()]
        return pd.DataFrame(rows).set_index("controller")

    def figures(self) -> dict[str, Any]:
        """Every figure of the experiment by name (``positions``, ``errors``, ``torques``, the
        file's comparisons, ``sliding`` / ``disturbance`` where present), as matplotlib Figures."""
        from jointlab.io.runs import load_experiment as load_folder
        from jointlab.viz.plots import build_figures, read_plot_config

        self._check_folder()
        _inline_figures()
        title, comparisons = read_plot_config(self.folder)
        return build_figures(load_folder(self.folder), title=title, comparisons=comparisons)

    def plot(self, name: str = "positions", *, save: bool = False, fmt: str = "png"):
        """One figure of the runs: q, e, u against t for every controller, or a comparison.

        Parameters
        ----------
        name : str
            ``"positions"`` (q [rad] with q_d dashed), ``"errors"`` (e [rad]), ``"torques"``
            (tau_m [N·m]), a comparison group of the file, ``"sliding"`` or ``"disturbance"``.
        save : bool
            Also write it to ``folder/plots/<name>.<fmt>``.
        fmt : str
            ``png``, ``svg`` or ``pdf``.

        Returns
        -------
        matplotlib.figure.Figure

        Examples
        --------
        >>> fig = run(load("regulation", controllers=["fbl", "pd"])).plot("errors")  # doctest: +SKIP
        """
        figures = self.figures()
        if name not in figures:
            raise ConfigError(f"name: no figure {name!r}; expected one of: {', '.join(figures)}")
        fig = figures[name]
        if save:
            from jointlab.viz.plots import save_figure

            (self.folder / "plots").mkdir(exist_ok=True)
            save_figure(fig, self.folder / "plots" / f"{name}.{fmt}", fmt)
        return fig

    def video(
        self,
        controllers: Sequence[str] | None = None,
        *,
        fps: float = 30,
        size: tuple[int, int] = (640, 480),
        show: bool = True,
    ) -> Path:
        """Render the runs (the arm, a ghost at q_d, the tip's trail) and show the video inline.

        Parameters
        ----------
        controllers : sequence of str, optional
            Which runs (default all); two or more are shown side by side in one grid video.
        fps : float
            Frames per second [1/s]; frame k shows the row nearest t = k/fps.
        size : (int, int)
            Width and height [px] of one run's video (the grid's cells are about half that).
        show : bool
            Display it with ``mediapy.show_video`` (in a notebook: a playing video).

        Returns
        -------
        pathlib.Path
            The MP4 file shown: ``videos/<label>.mp4`` for one run, ``videos/grid.mp4`` for more.

        Raises
        ------
        RenderError
            No off-screen OpenGL backend works here (one line with the fix).

        Examples
        --------
        >>> run(load("regulation", controllers=["fbl", "pd"])).video(fps=10)  # doctest: +SKIP
        """
        from jointlab.viz.video import render_directory

        self._check_folder()
        names = list(self._runs) if controllers is None else [str(c) for c in controllers]
        unknown = [c for c in names if c not in self._runs]
        if unknown or not names:
            raise ConfigError(f"controllers: unknown {', '.join(map(repr, unknown)) or 'none given'}; expected some of: {', '.join(self._runs)}")
        files = render_directory(self.folder, controllers=names, fps=fps, size=size, grid=len(names) > 1, progress=False)
        path = files[-1]  # the grid comes last when there is one
        if show:
            from jointlab.viz.video import _mediapy

            _mediapy().show_video(read_frames(path), fps=fps)
        return path


def read_frames(path: str | Path) -> np.ndarray:
    """The frames of a video file as a (K, H, W, 3) uint8 array (decoded by imageio-ffmpeg).

    Examples
    --------
    >>> frames = read_frames(run(load("regulation", controllers=["pd"])).video(show=False))  # doctest: +SKIP
    """
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    width, height = meta["size"]
    return np.stack([np.frombuffer(frame, np.uint8).reshape(height, width, 3) for frame in reader])


def run(exp: Experiment, *, out: str | Path | None = None, raise_on_failure: bool = False) -> Results:
    """Run every controller of ``exp`` against its MuJoCo plant and write the runs to disk.

    Parameters
    ----------
    exp : Experiment
        From :func:`load` / :func:`with_controller`.
    out : str or pathlib.Path, optional
        Folder to write ``<out>/<experiment name>/`` into (as ``jointlab run --out``), kept. By
        default a new temporary folder (:attr:`Results.folder`), removed when the Results is
        closed, garbage collected or at the interpreter's exit.
    raise_on_failure : bool
        Raise :class:`~jointlab.errors.SimulationDiverged` if a run stopped early (its state left
        the bounded region, its torque was not finite, or its law raised); by default such a run
        keeps its rows up to the stop, is marked incomplete, and the others still run.

    Returns
    -------
    Results
        The runs by controller label.

    Raises
    ------
    ConfigError
        A gain out of range, or a plant its physics step cannot integrate (before any run).
    SimulationDiverged
        With ``raise_on_failure``: the first run that stopped, its step and time [s].

    Examples
    --------
    >>> res = run(load("regulation", controllers=["fbl"]))  # doctest: +SKIP
    >>> res["fbl"].e[-1]  # final error [rad]  # doctest: +SKIP
    """
    if not isinstance(exp, Experiment):
        raise ConfigError(f"exp: expected an Experiment (from jointlab.load), got {type(exp).__name__}")
    from jointlab.experiments.runner import run_and_write

    temporary = None if out is not None else Path(tempfile.mkdtemp(prefix=f"jointlab-{exp.name}-"))
    base = Path(out) if out is not None else temporary
    try:
        result = run_and_write(exp, base, echo=lambda _line: None)
    except BaseException:
        if temporary is not None:
            shutil.rmtree(temporary, ignore_errors=True)
        raise
    runs = [
        Run(label=r.label, type=r.controller.name, trajectory=r.trajectory, metrics=r.metrics.row(), warnings=tuple(r.warnings))
        for r in result.runs
    ]
    if raise_on_failure:
        for r in result.runs:
            traj = r.trajectory
            if not traj.complete:
                step = len(traj.t)
                raise SimulationDiverged(
                    f"{exp.name}/{r.label}: {traj.failure}", step=step, time=step * r.controller.dt,
                    label=r.label, kind=traj.failure_kind or "diverged",
                )
    return Results(exp, base / exp.name, runs, result, temporary=temporary)


#: Units of the metrics, for the table's headers.
_UNITS = {"max_error": "rad", "final_error": "rad", "settling_time": "s", "effort": "N²·m²·s",
          "peak_torque": "N·m"}


def _header(key: str) -> str:
    unit = "rad" if key.startswith("rms_e") else _UNITS.get(key)
    return f"{key} [{unit}]" if unit else key


def _cell(value: Any) -> str:
    if value is None:
        return "—"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (float, np.floating)):
        return "—" if not np.isfinite(value) else f"{float(value):.4g}"
    return str(value)


def _figure_png(fig) -> bytes:
    """A matplotlib Figure as PNG bytes (Agg canvas; no pyplot)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def _inline_figures() -> None:
    """In an IPython kernel, display matplotlib Figures as PNG (what ``%matplotlib inline`` does for
    them), unless a formatter for Figures is already there; outside IPython, nothing."""
    import sys

    if "IPython" not in sys.modules:
        return
    from IPython import get_ipython

    shell = get_ipython()
    if shell is None:
        return
    from matplotlib.figure import Figure

    png = shell.display_formatter.formatters["image/png"]
    try:
        png.lookup_by_type(Figure)
    except KeyError:
        png.for_type(Figure, _figure_png)


def _pandas():
    try:
        import pandas
    except ImportError:
        raise ImportError("this needs pandas: pip install 'jointlab[notebook]' (or pandas)") from None
    return pandas
