"""The benchmark suite: every figure measured beside its baseline, in one process, as ratios.

A noisy machine moves both the figure and its baseline; their ratio holds. Each measurement is
repeated; the median and the spread (min-max) are reported. Nothing here asserts a time.
"""

from __future__ import annotations

import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np

from jointlab.control import make_controller
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.arm.params import ArmParams
from jointlab.plant.mujoco_plant import Plant
from jointlab.sim.references import Sinusoid, report_eq27
from jointlab.sim import simulate
from jointlab.sim.loop import CHECK_EVERY

REPO = Path(__file__).resolve().parents[3]
from jointlab.paths import EXPERIMENTS_DIR  # noqa: E402  (the shipped experiments/, also in a wheel)

#: Controllers of the single-run benchmark, with the gains that make them distinct where needed.
SINGLE_RUN_CASES: tuple[tuple[str, str, dict | None], ...] = (
    ("pd", "pd", None),
    ("pid", "pid", None),
    ("pp", "pp", None),
    ("pp_sm", "pp_sm", None),
    ("pp_sm (no d)", "pp_sm", {"disturbance_rejection": False}),
    ("lqr", "lqr", None),
    ("fbl", "fbl", None),
    ("pd_g", "pd_g", None),
    ("pp_dr", "pp_dr", None),
)


@dataclass
class Measure:
    """A figure and its baseline, median and spread over repeats [µs per step unless stated]."""

    name: str
    value: float
    baseline: float
    ratio: float
    spread: tuple[float, float]
    unit: str = "µs/step"
    note: str = ""


@dataclass
class Report:
    machine: dict
    single: list[Measure] = field(default_factory=list)
    integration: list[Measure] = field(default_factory=list)
    scaling: list[dict] = field(default_factory=list)
    batch: list[dict] = field(default_factory=list)
    jobs: list[dict] = field(default_factory=list)
    peer: dict | None = None
    targets: list[dict] = field(default_factory=list)
    profiles: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def machine() -> dict:
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    from jointlab.experiments.runner import versions

    return {"cpu": cpu, "cores": os.cpu_count(), **versions()}


def _raw_step_time(plant: Plant, steps: int) -> float:
    """µs per control period of a bare ``mj_step`` loop on the same plant (its ``substeps``
    physics steps a period, as the closed loop integrates it), zero control."""
    m, d, k = plant.model, plant.data, plant.substeps
    mujoco.mj_resetData(m, d)
    step = mujoco.mj_step
    t0 = time.perf_counter()
    for _ in range(steps):
        step(m, d, k)
    return (time.perf_counter() - t0) / steps * 1e6


def _paired(run: Callable[[], float], base: Callable[[], float], repeats: int) -> tuple[float, float, list[float]]:
    """Alternate figure and baseline ``repeats`` times; median figure, median baseline, ratios."""
    values, bases = [], []
    for _ in range(repeats):
        bases.append(base())
        values.append(run())
    ratios = [v / b for v, b in zip(values, bases)]
    return statistics.median(values), statistics.median(bases), ratios


def _reference_for(n: int, q0: np.ndarray):
    """The report's eq. 27 on the 2R; elsewhere a small sinusoid about ``q0`` on every joint."""
    if n == 2:
        return report_eq27()
    return Sinusoid(offset=tuple(q0), amplitude=(0.05,) * n, omega=(3.0,) * n, phase=(0.0,) * n)


def _start_pose(plant: Plant) -> np.ndarray:
    """A pose to run about: q = 0 on the 2R (the report's start), hanging straight down on planar
    chains, the model's keyframe/home (qpos0) otherwise."""
    n = plant.n
    if n == 2:
        return np.zeros(2)
    if plant.params is not None:
        q = np.zeros(n)
        q[0] = -np.pi / 2
        return q
    return np.asarray(plant.model.qpos0, dtype=float).copy()


def _timed(plant: Plant, ctrl, ref, steps: int, q0: np.ndarray, notes: list[str], label: str) -> Callable[[], float]:
    def run() -> float:
        t0 = time.perf_counter()
        traj = simulate(plant, ctrl, ref, duration=steps * 1e-3, q0=q0)[0]
        elapsed = time.perf_counter() - t0
        if not traj.complete and label not in notes:
            notes.append(label)
        return elapsed / traj.t.size * 1e6

    return run


#: The experiments whose arm, reference, start and gains the single-run benchmark times.
SINGLE_RUN_EXPERIMENTS = (("2R", "tracking.toml"), ("7R iiwa14", "iiwa14_tracking.toml"))


def _experiment_cases():
    """(label, plant, model, reference, q0, gains by controller type) for each timed experiment."""
    from jointlab.experiments.files import load_experiment
    from jointlab.experiments.runner import controller_model_of, plant_of

    out = []
    for label, name in SINGLE_RUN_EXPERIMENTS:
        exp = load_experiment(EXPERIMENTS_DIR / name)
        model, _ = controller_model_of(exp)
        gains: dict[str, dict] = {}
        for spec in exp.controllers:
            gains.setdefault(spec.type, dict(spec.gains))
        out.append((label, plant_of(exp), model, exp.reference, np.array(exp.q0), gains))
    return out


def _chain(n: int) -> ArmParams:
    """A planar chain for timing: the report's links, K_r = 100 (with K_r = 4 a long chain's
    coupling swamps the decentralized model and pole placement diverges within milliseconds)."""
    return ArmParams.planar(n, gear_ratios=(100.0,) * n)


def _poles(n: int) -> list[float]:
    base = [-13.0, -15.0, -11.0, -18.0]
    return [base[i % 4] * (1 + 0.01 * i) for i in range(2 * n)]


def _gains_for(ctype: str, gains: dict | None, n: int) -> dict | None:
    gains = dict(gains or {})
    if ctype in ("pp", "pp_dr", "pp_sm") and n != 2:
        gains.setdefault("poles", _poles(n))
    return gains or None


def bench_single(report: Report, *, quick: bool) -> None:
    steps = 2000 if quick else 10000
    repeats = 3 if quick else 7
    incomplete: list[str] = []
    for label, plant, model, ref, q0, file_gains in _experiment_cases():
        for name, ctype, extra in SINGLE_RUN_CASES:
            gains = {**file_gains.get(ctype, {}), **(extra or {})}
            ctrl = make_controller(ctype, gains or None, model, dt=1e-3)
            run = _timed(plant, ctrl, ref, steps, q0, incomplete, f"{label} {name}")
            value, base, ratios = _paired(run, lambda: _raw_step_time(plant, steps), repeats)
            report.single.append(Measure(f"{label} {name}", value, base, statistics.median(ratios), (min(ratios), max(ratios)),
                                         note="closed loop with logging vs raw mj_step loop of the same plant, per control period"))
    for label in incomplete:
        report.notes.append(f"{label}: the timed run stopped early (diverged); its µs/step is over the rows it ran")


def _euler_plant(exp) -> Plant:
    """``exp``'s plant integrated by one Euler ``mj_step`` per control period (the unit of the
    loop-overhead targets: the cheapest period MuJoCo can take)."""
    import dataclasses

    from jointlab.experiments.models import plant as plant_of_experiment

    options = dataclasses.replace(exp.plant, integrator="Euler", substeps=1)
    return plant_of_experiment(dataclasses.replace(exp, plant=options))


def _cpu_per_row(fn: Callable[[], int]) -> float:
    """CPU seconds per row of ``fn`` (which returns the rows it ran): ``time.process_time``, which
    another process on the other core does not inflate."""
    t0 = time.process_time()
    rows = fn()
    return (time.process_time() - t0) / max(rows, 1)


def _profile_text(plant: Plant, ctrl, ref, q0: np.ndarray, rows: int) -> str:
    """Where one period's time goes: the six largest own times of a cProfile run, µs per row
    (profiler overhead included)."""
    import cProfile
    import pstats

    profiler = cProfile.Profile()
    profiler.enable()
    simulate(plant, ctrl, ref, duration=rows * plant.control_period, q0=q0)
    profiler.disable()
    stats = sorted(pstats.Stats(profiler).stats.items(), key=lambda kv: kv[1][2], reverse=True)[:6]
    return "; ".join(f"{Path(fn).name}:{line}({func}) {tt / rows * 1e6:.2f} µs" for (fn, line, func), (_, _, tt, _, _) in stats)


def bench_loop_targets(report: Report, *, quick: bool) -> None:
    """Per-period overhead of the closed loop in raw Euler steps, on the 2R and the 7R.

    Overhead = (CPU time of a ``simulate`` row − CPU time of a raw ``mj_step`` row) / the raw row,
    on the experiment's plant integrated by one Euler step per period (then the raw row is the unit
    itself, and the overhead, which the integrator does not change, is not buried under RK4's
    cost). The raw loop replays the run's own torques from the same start (``ctrl[:] = u_k``, then
    ``mj_step``): MuJoCo's cost depends on the state (the 7R's contacts), so the baseline steps the
    same trajectory. Repeats alternate the two sides; the median of the per-repeat figures is
    reported.
    """
    from jointlab.bench import targets as tg
    from jointlab.experiments.files import load_experiment
    from jointlab.experiments.runner import controller_model_of

    steps = 2000 if quick else 10000
    repeats = 3 if quick else 9
    for arm, name in (("2R", "tracking.toml"), ("7R", "iiwa14_tracking.toml")):
        exp = load_experiment(EXPERIMENTS_DIR / name)
        plant = _euler_plant(exp)
        model, _ = controller_model_of(exp)
        q0 = np.array(exp.q0)
        file_gains: dict[str, dict] = {}
        for spec in exp.controllers:
            file_gains.setdefault(spec.type, dict(spec.gains))
        m, d = plant.model, plant.data

        for case in tg.LOOP_LIGHT + tg.LOOP_HEAVY:
            ctype, extra = next((c, g) for n, c, g in SINGLE_RUN_CASES if n == case)
            ctrl = make_controller(ctype, {**file_gains.get(ctype, {}), **(extra or {})} or None, model, dt=plant.control_period)
            U = simulate(plant, ctrl, exp.reference, duration=steps * plant.control_period, q0=q0)[0].u  # also compiles

            def run() -> int:
                return simulate(plant, ctrl, exp.reference, duration=steps * plant.control_period, q0=q0)[0].t.size

            def raw() -> int:
                plant.reset(q0)
                step, ctrl_in = mujoco.mj_step, d.ctrl
                for u_k in U[:-1]:
                    ctrl_in[:] = u_k
                    step(m, d, 1)
                return len(U) - 1

            loop_t, raw_t, overheads = [], [], []
            for _ in range(repeats):
                r = _cpu_per_row(raw)
                s = _cpu_per_row(run)
                loop_t.append(s)
                raw_t.append(r)
                overheads.append((s - r) / r)
            limit = 1.0 if case in tg.LOOP_LIGHT else 2.0
            value = statistics.median(overheads)
            profile = None if value <= limit else _profile_text(plant, ctrl, exp.reference, q0, steps)
            report.targets.append(tg.target(
                f"loop.{arm}.{case}", f"{arm} {case}: loop overhead per period ≤ {limit:g} raw Euler mj_step", value, limit,
                measured={"us_per_period": statistics.median(loop_t) * 1e6, "overhead_spread": [min(overheads), max(overheads)]},
                baseline={"raw_euler_us_per_period": statistics.median(raw_t) * 1e6},
                profile=profile, note=f"{exp.name}: {steps} rows, Euler x1 plant, CPU time").to_dict())


def bench_integration(report: Report, *, quick: bool) -> None:
    """One control period of the default plant integration (``DEFAULT_INTEGRATOR`` in
    ``DEFAULT_SUBSTEPS`` steps) against one Euler ``mj_step`` of the whole period, same model, zero
    control, from the timed experiments' start (the cost column of ``jointlab check --convergence``)."""
    import dataclasses

    from jointlab.experiments.files import load_experiment
    from jointlab.experiments.runner import plant_of
    from jointlab.plant.options import DEFAULT_INTEGRATOR, DEFAULT_SUBSTEPS

    periods = 1000 if quick else 5000
    repeats = 3 if quick else 7
    default = f"{DEFAULT_INTEGRATOR} x{DEFAULT_SUBSTEPS}"
    for label, name in SINGLE_RUN_EXPERIMENTS:
        exp = load_experiment(EXPERIMENTS_DIR / name)
        opts = dataclasses.replace(exp.plant, integrator=DEFAULT_INTEGRATOR, substeps=DEFAULT_SUBSTEPS)
        plant = plant_of(dataclasses.replace(exp, plant=opts))
        euler = plant_of(dataclasses.replace(exp, plant=dataclasses.replace(opts, integrator="Euler", substeps=1)))
        value, base, ratios = _paired(lambda: _raw_step_time(plant, periods), lambda: _raw_step_time(euler, periods), repeats)
        report.integration.append(Measure(f"{label} {default}", value, base, statistics.median(ratios), (min(ratios), max(ratios)),
                                          unit="µs/period", note="default plant integration vs one Euler mj_step of the period"))


def _fit_exponent(xs: list[float], ys: list[float]) -> float:
    """Slope of log y against log x (least squares)."""
    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


def bench_scaling(report: Report, *, quick: bool) -> None:
    steps = 1000 if quick else 5000
    joints = (2, 4, 7) if quick else (2, 4, 7, 14, 20)
    incomplete: list[str] = []
    for ctype in ("pp", "fbl"):
        rows = []
        for n in joints:
            p = _chain(n)
            plant, model = Plant.from_params(p), ControllerModel.from_params(p)
            ctrl = make_controller(ctype, _gains_for(ctype, None, n), model, dt=1e-3)
            q0 = _start_pose(plant)
            run = _timed(plant, ctrl, _reference_for(n, q0), steps, q0, incomplete, f"scaling {ctype} n={n}")
            value, base, _ = _paired(run, lambda: _raw_step_time(plant, steps), 3)
            rows.append({"joints": n, "step_us": value, "raw_us": base, "overhead_us": max(value - base, 1e-3)})
        exponent = _fit_exponent([r["joints"] for r in rows], [r["overhead_us"] for r in rows])
        report.scaling.append({"controller": ctype, "rows": rows, "overhead_exponent": exponent})
    for label in incomplete:
        report.notes.append(f"{label}: the timed run stopped early (diverged)")


BATCH_CASES: tuple[tuple[str, str, dict | None], ...] = SINGLE_RUN_CASES


def _raw_batch_rate(plant: Plant, nsim: int, steps: int) -> float:
    """Simulation-steps (control periods) per second of bare batched stepping with a trivial vectorized PD."""
    from mujoco.batch import Batch

    batch = Batch(plant.model, nsim, 2)
    qpos, qvel, ctrl = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")
    substeps = plant.substeps  # one control period, as the closed loop integrates it
    t0 = time.perf_counter()
    for _ in range(steps):
        np.multiply(qpos, -50.0, out=ctrl)
        ctrl -= 5.0 * qvel
        batch.step(None, substeps)
    return nsim * steps / (time.perf_counter() - t0)


def bench_batch(report: Report, *, quick: bool) -> None:
    """Batched throughput (simulation-steps per second) on ``mujoco.batch.Batch`` against raw
    batched stepping of the same model, and the same cases as a loop of single runs."""
    from jointlab.bench import targets as tg
    params = ArmParams()
    plant, model = Plant.from_params(params), ControllerModel.from_params(params)
    ref = report_eq27()
    sizes = (1, 16, 256) if quick else (1, 16, 256, 1024)
    duration = 0.2 if quick else 1.0
    steps = int(round(duration / 1e-3))
    for label, ctype, gains in BATCH_CASES:
        for nsim in sizes:
            if ctype == "fbl" and nsim > 256 and quick:
                continue
            controllers = [make_controller(ctype, gains, model, dt=1e-3) for _ in range(nsim)]
            t0 = time.perf_counter()
            simulate(plant, controllers, ref, duration=duration, q0=np.zeros(2), keep="summaries")
            rate = nsim * (steps + 1) / (time.perf_counter() - t0)
            base = _raw_batch_rate(plant, nsim, steps)
            report.batch.append({"case": label, "nsim": nsim, "steps_per_s": rate, "baseline_steps_per_s": base,
                                 "ratio": base / rate})
            if nsim == tg.BATCH_NSIM:
                limit = 0.8 if label in tg.BATCH_LIGHT else 0.4
                report.targets.append(tg.target(
                    f"batch.{label}", f"{label}: batched throughput at nsim = {nsim} ≥ {limit:g}× raw mujoco.batch", rate / base,
                    limit, sense=">=", measured={"sim_steps_per_s": rate}, baseline={"raw_batch_sim_steps_per_s": base},
                    profile="per period: the law on (B, n) (a compiled kernel for the linear laws; one Pinocchio call per "
                            "simulation for the model-based ones), the row copy, and the block check every "
                            f"{CHECK_EVERY} rows").to_dict())
        # the same work as a loop of single runs, for comparison
        nsim = 16
        ctrl = make_controller(ctype, gains, model, dt=1e-3)
        t0 = time.perf_counter()
        for _ in range(nsim):
            simulate(plant, ctrl, ref, duration=duration, q0=np.zeros(2))
        rate = nsim * (steps + 1) / (time.perf_counter() - t0)
        report.batch.append({"case": f"{label} (loop of single runs)", "nsim": nsim, "steps_per_s": rate,
                             "baseline_steps_per_s": _raw_batch_rate(plant, nsim, steps), "ratio": float("nan")})


def _short(arg: str) -> str:
    """A path inside the repository, relative to it (for the tables)."""
    return arg[len(str(REPO)) + 1:] if arg.startswith(str(REPO) + "/") else arg


def _job(label: str, args: list[str]) -> dict:
    """Wall time, CPU time and peak memory (its own, from wait4) of one ``jointlab`` process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "jointlab.cli.main", *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    stderr = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - t0
    out = {"job": label, "command": "jointlab " + " ".join(_short(a) for a in args if not a.startswith("/tmp")),
           "wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime, "peak_rss_mb": usage.ru_maxrss / 1024,
           "exit": proc.returncode}
    if proc.returncode != 0:
        out["error"] = stderr.strip().splitlines()[-1] if stderr.strip() else ""
    return out


def bench_jobs(report: Report, *, quick: bool) -> None:
    """Sweeps of 100, 1,000 and 10,000 runs as processes (not in quick mode): wall, CPU, peak memory."""
    if quick:
        return
    with tempfile.TemporaryDirectory() as tmp:
        sweeps = EXPERIMENTS_DIR / "bench"
        for runs in (100, 1000, 10000):
            report.jobs.append(_job(f"{runs}-run sweep", ["sweep", str(sweeps / f"sweep_{runs}.toml"), "--out", f"{tmp}/s{runs}", "--yes"]))
        small, large = (next(j for j in report.jobs if j["job"] == f"{r}-run sweep") for r in (100, 10000))
        report.notes.append(f"peak memory of a 10,000-run sweep / a 100-run sweep: {large['peak_rss_mb'] / small['peak_rss_mb']:.2f} "
                            "(peak RSS is that of the job's largest process, from wait4; workers stream chunk summaries to disk)")


def bench_external_targets(report: Report, *, quick: bool) -> None:
    """The whole-job and command-line targets (:mod:`jointlab.bench.jobs`) and the peers
    (:mod:`jointlab.bench.peer`), each row measured beside its baseline there."""
    from jointlab.bench import jobs, peer

    rows, job_table = jobs.job_targets(quick=quick)
    report.targets += [r.to_dict() for r in rows]
    report.jobs += job_table
    rows, details = peer.peer_targets(quick=quick)
    report.targets += [r.to_dict() for r in rows]
    report.peer = details
    from jointlab.bench.boundaries import boundaries_target

    report.targets.append(boundaries_target(quick=quick).to_dict())


def run(*, quick: bool) -> Report:
    report = Report(machine=machine())
    bench_loop_targets(report, quick=quick)
    bench_single(report, quick=quick)
    bench_integration(report, quick=quick)
    bench_scaling(report, quick=quick)
    bench_batch(report, quick=quick)
    bench_jobs(report, quick=quick)
    bench_external_targets(report, quick=quick)
    from jointlab.bench.targets import TARGET_IDS

    order = {t: i for i, t in enumerate(TARGET_IDS)}
    report.targets.sort(key=lambda r: order.get(r["id"], len(order)))
    return report


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.3g}"
    if isinstance(v, list):
        return "–".join(_fmt(x) for x in v)
    return str(v)


def _targets_markdown(report: Report) -> list[str]:
    """The targets table (ratios first), then the profile of each missed one."""
    if not report.targets:
        return []
    met = sum(1 for r in report.targets if r["met"])
    lines = ["## Targets", "", f"{met} of {len(report.targets)} met. value = the ratio the goal bounds.", "",
             "| target | goal | value | bound | verdict | measured | baseline |", "|---|---|---|---|---|---|---|"]
    for r in report.targets:
        value = "n/a" if r["value"] is None else f"{r['value']:.2f}"
        verdict = "met" if r["met"] else "**missed**"
        measured = ", ".join(f"{k} {_fmt(v)}" for k, v in r["measured"].items())
        baseline = ", ".join(f"{k} {_fmt(v)}" for k, v in r["baseline"].items())
        lines.append(f"| {r['id']} | {r['goal']} | {value} | {r['sense']} {r['limit']:g} | {verdict} | {measured} | {baseline} |")
    missed = [r for r in report.targets if not r["met"]]
    if missed:
        lines += ["", "### Missed: where the time goes", ""]
        for r in missed:
            note = f" ({r['note']})" if r.get("note") else ""
            lines.append(f"- **{r['id']}**{note}: {r['profile']}")
    return lines


def to_markdown(report: Report, *, command: str) -> str:
    m = report.machine
    lines = [
        "# Benchmarks",
        "",
        f"Command: `{command}`. Machine: {m['cpu']}, {m['cores']} cores; Python {m['python']}, MuJoCo {m['mujoco']}, "
        f"Pinocchio {m['pinocchio']}, python-control {m['control']}, NumPy {m['numpy']}.",
        "Each figure is measured beside its baseline in the same process, alternately; medians, with the",
        "min-max of the per-repeat ratios. Read the ratios: absolute times move by 4× between machines and weeks.",
        "",
    ] + _targets_markdown(report) + [
        "",
        "## Closed-loop step against a raw `mj_step` loop",
        "",
        "The raw loop integrates the same plant over the same control period (its substeps), with zero control.",
        "",
        "| case | µs/step | raw mj_step µs/step | ratio | ratio spread |",
        "|---|---|---|---|---|",
    ]
    for s in report.single:
        lines.append(f"| {s.name} | {s.value:.2f} | {s.baseline:.2f} | {s.ratio:.2f} | {s.spread[0]:.2f}-{s.spread[1]:.2f} |")
    if report.integration:
        lines += ["", "## Plant integration: one control period at the default against Euler x1", "",
                  "The default (`jointlab.plant.options`, chosen by `jointlab check --convergence`) against one Euler "
                  "`mj_step` of the whole 1 ms period on the same model, zero control.", "",
                  "| case | µs/period | Euler x1 µs/period | ratio | ratio spread |", "|---|---|---|---|---|"]
        for s in report.integration:
            lines.append(f"| {s.name} | {s.value:.2f} | {s.baseline:.2f} | {s.ratio:.2f} | {s.spread[0]:.2f}-{s.spread[1]:.2f} |")
    lines += ["", "## Scaling with the number of joints (planar chains)", ""]
    for sc in report.scaling:
        cells = ", ".join(f"n={r['joints']}: {r['step_us']:.2f} µs (raw {r['raw_us']:.2f})" for r in sc["rows"])
        lines.append(f"- {sc['controller']}: {cells}; per-step overhead ~ n^{sc['overhead_exponent']:.2f}")
    if report.batch:
        lines += ["", "## Batched throughput (2R, eq. 27 tracking, metrics streamed)", "",
                  "Baseline: raw `mujoco.batch.Batch` stepping of the same model with a trivial vectorized PD; "
                  "ratio = baseline / jointlab (lower is better).", "",
                  "| case | nsim | jointlab sim-steps/s | raw batch sim-steps/s | ratio |", "|---|---|---|---|---|"]
        for b in report.batch:
            ratio = "" if math.isnan(b["ratio"]) else f"{b['ratio']:.2f}"
            lines.append(f"| {b['case']} | {b['nsim']} | {b['steps_per_s']:.3g} | {b['baseline_steps_per_s']:.3g} | {ratio} |")
    if report.jobs:
        lines += ["", "## Whole jobs (as processes)", "", "| job | wall [s] | CPU [s] | peak RSS [MB] | exit | extra |",
                  "|---|---|---|---|---|---|"]
        for j in report.jobs:
            extra = f"{j['video_frames']} frames, {j['video_frames'] / j['wall_s']:.0f} frames/s overall" if "video_frames" in j else ""
            lines.append(f"| `{j['command']}` | {j['wall_s']:.1f} | {j['cpu_s']:.1f} | {j['peak_rss_mb']:.0f} | {j['exit']} | {extra} |")
    if report.peer:
        lines += ["", "## Peer", "", "```", json.dumps(report.peer, indent=1), "```"]
    if report.notes:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in report.notes]
    return "\n".join(lines) + "\n"


def to_json(report: Report) -> str:
    return json.dumps(asdict(report), indent=2, default=float) + "\n"
