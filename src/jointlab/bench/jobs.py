"""What a user waits for, each beside its baseline in the same benchmark run, as target rows.

:func:`job_targets` times the command line's answers (``jointlab --help``, a missing file, a
malformed file) against ``python -c "import mujoco"``; ``jointlab reproduce --no-video`` against
its closed-loop simulations alone (the same ``simulate()`` calls in this process, no output, no
drawing); the frames per second of reproduce's videos (its video part timed alone, on a copy of
its folder) against ``mujoco.Renderer`` plus the same encoder in as many processes; and one more
control period of ``jointlab run`` against a raw Euler ``mj_step`` of the 2R model. The two
sides of each row are timed alternately, several times, and the row's ratio is the median of the
per-repeat ratios: a machine shared with other work moves both sides, their ratio holds.
Nothing here asserts a time.

``quick=True`` keeps every row but measures smaller jobs (one experiment instead of the report's
eight, one folder's videos instead of reproduce's), with fewer repeats; each row's note says which.
"""

from __future__ import annotations

import contextlib
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Iterator

from jointlab.bench.targets import Target, target
from jointlab.paths import EXPERIMENTS_DIR, MODELS_DIR

#: The control period of the timed runs [s] and the two durations of the run.period rows [s].
PERIOD = 1e-3
RUN_FILES = (("run_40_5s.toml", 40.5), ("run_0_5s.toml", 0.5))
#: Video settings of ``jointlab reproduce`` (viz.video's defaults).
VIDEO_SIZE = (640, 480)
VIDEO_FPS = 30
#: The malformed experiment file of cli.malformed_file (an unclosed array-of-tables header).
MALFORMED_TOML = 'name = "malformed"\nduration = 1.0\n[[controllers]\ntype = "pd"\n'


# --- processes ------------------------------------------------------------------------------------
def _jointlab_command() -> list[str]:
    """How a user starts jointlab: the ``jointlab`` script beside this Python, else ``-m``."""
    script = Path(sys.executable).with_name("jointlab")
    if script.is_file() and os.access(script, os.X_OK):
        return [str(script)]
    return [sys.executable, "-m", "jointlab.cli.main"]


def _short(arg: str, tmp: str) -> str:
    for root, name in ((tmp, "TMP"), (str(EXPERIMENTS_DIR), "experiments")):
        if arg.startswith(root + "/"):
            return f"{name}/{arg[len(root) + 1:]}"
    return arg


def _process(label: str, argv: list[str], *, tmp: str = "/nonexistent", cwd: str | None = None,
             env: dict | None = None) -> dict:
    """Wall time, CPU time (its own and its children's, from wait4) and peak memory of one process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=cwd, env=env)
    stderr = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.stderr:
        proc.stderr.close()
    shown = argv[len(_jointlab_command()):] if argv[:len(_jointlab_command())] == _jointlab_command() else None
    command = ("jointlab " + " ".join(_short(a, tmp) for a in shown)) if shown is not None else " ".join(
        _short(a, tmp) for a in ([Path(argv[0]).name] + argv[1:]))
    out = {"job": label, "command": command, "wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime,
           "peak_rss_mb": usage.ru_maxrss / 1024, "exit": proc.returncode}
    if proc.returncode != 0:
        out["error"] = stderr.strip().splitlines()[-1] if stderr.strip() else ""
    return out


def _median_job(runs: list[dict], **extra) -> dict:
    """The repeat of median wall time, with how many repeats there were and their wall range."""
    ordered = sorted(runs, key=lambda r: r["wall_s"])
    job = dict(ordered[(len(ordered) - 1) // 2])
    job.update(repeats=len(runs), wall_min_s=ordered[0]["wall_s"], wall_max_s=ordered[-1]["wall_s"], **extra)
    return job


def _spread(ratios: list[float]) -> list[float]:
    finite = [r for r in ratios if math.isfinite(r)]
    return [min(finite), max(finite)] if finite else [math.nan, math.nan]


def _machine() -> str:
    try:
        load = ", load average %.2f" % os.getloadavg()[0]
    except OSError:
        load = ""
    return f"machine: {os.cpu_count()} cores{load} at the start of the row"


def _top_imports(argv: list[str], cwd: str, count: int = 4) -> str:
    """The ``count`` heaviest imports (cumulative) of a process, from ``python -X importtime``."""
    base = [sys.executable, "-X", "importtime", "-m", "jointlab.cli.main", *argv[len(_jointlab_command()):]]
    proc = subprocess.run(base, capture_output=True, text=True, cwd=cwd)
    rows = []
    for line in proc.stderr.splitlines():
        if line.startswith("import time:") and "|" in line:
            _, cumulative, name = (s.strip() for s in line[len("import time:"):].split("|"))
            if cumulative.isdigit() and name.count(".") == 0:  # top-level packages only
                rows.append((int(cumulative), name))
    rows.sort(reverse=True)
    return "heaviest imports: " + ", ".join(f"{name} {us / 1e3:.0f} ms" for us, name in rows[:count])


# --- command line ---------------------------------------------------------------------------------
def _cli_targets(tmp: str, *, repeats: int, jobs: list[dict]) -> list[Target]:
    jl = _jointlab_command()
    bad = Path(tmp) / "malformed.toml"
    bad.write_text(MALFORMED_TOML)
    cases = (
        ("cli.help", "jointlab --help", [*jl, "--help"], 0),
        ("cli.missing_file", "jointlab run nowhere.toml (no such file)", [*jl, "run", "nowhere.toml"], 2),
        ("cli.malformed_file", "jointlab run malformed.toml (not valid TOML)", [*jl, "run", str(bad)], 2),
    )
    base_argv = [sys.executable, "-c", "import mujoco"]
    note = _machine()
    runs: dict[str, list[dict]] = {c[0]: [] for c in cases}
    bases: dict[str, list[dict]] = {c[0]: [] for c in cases}
    for _ in range(repeats):
        for key, _, argv, _ in cases:  # baseline, then the case: alternately
            bases[key].append(_process("python -c 'import mujoco'", base_argv, tmp=tmp, cwd=tmp))
            runs[key].append(_process(key, argv, tmp=tmp, cwd=tmp))
    rows = []
    for key, what, argv, code in cases:
        ratios = [r["wall_s"] / b["wall_s"] for r, b in zip(runs[key], bases[key])]
        exits = sorted({r["exit"] for r in runs[key]})
        value = statistics.median(ratios) if exits == [code] else math.nan
        wrong = "" if exits == [code] else f"; exit codes {exits}, expected {code} (row marked missed)"
        job = _median_job(runs[key])
        jobs.append(job)
        profile = None
        if not (math.isfinite(value) and value <= 1.5):
            profile = _top_imports(argv, tmp)
        rows.append(target(
            key, f"{what} answers within 1.5x the time of python -c 'import mujoco'", value, 1.5,
            measured={"command": job["command"], "wall_s": statistics.median(r["wall_s"] for r in runs[key]),
                      "exit": exits, "ratio_spread": _spread(ratios)},
            baseline={"command": "python -c 'import mujoco'",
                      "wall_s": statistics.median(b["wall_s"] for b in bases[key])},
            profile=profile,
            note=f"{note}; median of {repeats} alternated pairs of processes (wall, start to exit){wrong}"))
    return rows


# --- simulations alone ----------------------------------------------------------------------------
@contextlib.contextmanager
def _simulate_timer() -> Iterator[list[float]]:
    """Sum the time spent in ``simulate()`` by the runner and the reproduction's claims."""
    from jointlab.experiments import reproduction, runner

    total = [0.0]
    original = runner.simulate

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            total[0] += time.perf_counter() - t0

    saved = (runner.simulate, reproduction.simulate)
    runner.simulate = reproduction.simulate = timed
    try:
        yield total
    finally:
        runner.simulate, reproduction.simulate = saved


#: The controllers of the quick bench's stand-in for reproduce (tracking, with two comparisons).
QUICK_CONTROLLERS = ("fbl", "pd", "pp", "pp_sm")


def simulations_alone(names: tuple[str, ...], *, claims: bool, controllers: tuple[str, ...] | None = None) -> float:
    """Seconds the closed-loop simulations of the shipped experiments ``names`` take in this process:
    every controller of each (as ``jointlab run``/``reproduce`` runs them) and, with ``claims``,
    the extra runs the reproduction's claims make; only the ``simulate()`` calls are timed (no
    output is written, nothing is drawn; building plants and controllers is not counted)."""
    from jointlab.experiments import reproduction, runner
    from jointlab.experiments.files import load_experiment

    exps = [load_experiment(EXPERIMENTS_DIR / f"{name}.toml") for name in names]
    if controllers is not None:
        exps = [exp.select(list(controllers)) for exp in exps]
    prepared = [runner.prepare(exp) for exp in exps]
    with _simulate_timer() as total:
        results = {exp.name: runner.run_experiment(exp, prepared=ready) for exp, ready in zip(exps, prepared)}
        if claims:
            reproduction.evaluate(results)
    return total[0]


def _reproduce_target(tmp: str, *, quick: bool, repeats: int, jobs: list[dict]) -> tuple[Target, dict]:
    from jointlab.experiments import REPORT_EXPERIMENTS

    jl = _jointlab_command()
    note = _machine()
    if quick:
        names, claims = ("tracking",), False
        label = "run tracking (4 controllers) --no-video (quick)"
        argv = lambda k: [*jl, "run", "tracking", "--controllers", ",".join(QUICK_CONTROLLERS), "--no-video",  # noqa: E731
                          "--out", f"{tmp}/job{k}"]
        scope = (f"quick: `jointlab run tracking --controllers {','.join(QUICK_CONTROLLERS)} --no-video` against those "
                 "4 simulate() calls; the full bench times `jointlab reproduce --no-video`")
    else:
        names, claims = REPORT_EXPERIMENTS, True
        label = "reproduce --no-video"
        argv = lambda k: [*jl, "reproduce", "--no-video", "--out", f"{tmp}/job{k}"]  # noqa: E731
        scope = (f"`jointlab reproduce --no-video` (its {len(REPORT_EXPERIMENTS)} experiments, the reproduction "
                 "table and the page) against the same simulate() calls in the bench's process: every controller "
                 "of each experiment and the extra runs of the reproduction's claims")
    runs, bases = [], []
    for k in range(repeats):
        bases.append(simulations_alone(names, claims=claims, controllers=QUICK_CONTROLLERS if quick else None))
        runs.append(_process(label, argv(k), tmp=tmp))
    ratios = [r["wall_s"] / b for r, b in zip(runs, bases)]
    exits = sorted({r["exit"] for r in runs})
    value = statistics.median(ratios) if exits == [0] else math.nan
    job = _median_job(runs, simulations_alone_s=statistics.median(bases))
    jobs.append(job)
    wall = statistics.median(r["wall_s"] for r in runs)
    sims = statistics.median(bases)
    profile = (f"simulations {sims:.1f} s of {wall:.1f} s wall ({job['cpu_s']:.1f} s CPU over the job's processes); "
               "the rest is start-up, building and checking plants and controllers, CSV/JSON, the claims' own work "
               "and drawing the figures (in worker processes, overlapped with the simulations)")
    row = target("job.reproduce_no_video",
                 "jointlab reproduce --no-video within 2x the time its closed-loop simulations take alone",
                 value, 2.0,
                 measured={"command": job["command"], "wall_s": wall, "cpu_s": job["cpu_s"], "exit": exits,
                           "ratio_spread": _spread(ratios)},
                 baseline={"what": "the same simulate() calls in one process, no output", "seconds": sims},
                 profile=profile,
                 note=f"{note}; {scope}; median of {repeats} alternated pairs"
                      + ("" if exits == [0] else f"; exit codes {exits} (row marked missed)"))
    return row, {"out": f"{tmp}/job0", "quick": quick}


# --- videos ---------------------------------------------------------------------------------------
_RENDER_SCRIPT = r"""
import json, sys
import numpy as np, mujoco, mediapy, imageio_ffmpeg
xml, fps, flags_off, videos = sys.argv[1], float(sys.argv[2]), [f for f in sys.argv[3].split(",") if f], json.loads(sys.argv[4])
mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
model = mujoco.MjModel.from_xml_path(xml)
data = mujoco.MjData(model)
camera = "front" if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "front") >= 0 else -1
phase = np.arange(model.nq)
for out, frames, width, height in videos:
    with mujoco.Renderer(model, height, width) as renderer, mediapy.VideoWriter(out, (height, width), codec="h264", fps=fps) as video:
        for k in range(frames):
            data.qpos[:] = 0.8 * np.sin(0.05 * k + phase)
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=camera)
            for name in flags_off:
                renderer.scene.flags[getattr(mujoco.mjtRndFlag, name)] = 0
            video.add_image(renderer.render())
"""


def _render_baseline(videos: list[tuple[int, int, int]], processes: int, tmp: str, *, fps=VIDEO_FPS) -> dict:
    """Wall time of ``processes`` fresh Python processes that write the same videos as jointlab
    (``videos``: (frames, width, height) of each file), each frame one render of the 2R arm jointlab's
    videos show (the same MJCF, camera and scene flags) by a bare ``mujoco.Renderer`` at the file's
    size, encoded with the encoder jointlab uses (mediapy's H.264 writer on imageio-ffmpeg's ffmpeg,
    the same fps), the files shared among the processes longest first, start-up included."""
    import json

    from jointlab.arm.mjcf import arm_mjcf
    from jointlab.arm.params import ArmParams
    from jointlab.viz.frames import FAST_FLAGS_OFF

    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "egl")  # jointlab's headless default when MUJOCO_GL is unset
    xml = Path(tmp) / "baseline_arm.xml"
    xml.write_text(arm_mjcf(ArmParams()))
    shares: list[list] = [[] for _ in range(max(1, processes))]
    load = [0] * len(shares)
    for i, (frames, width, height) in sorted(enumerate(videos), key=lambda v: -v[1][0] * v[1][1] * v[1][2]):
        k = load.index(min(load))
        shares[k].append([f"{tmp}/baseline{i}.mp4", frames, width, height])
        load[k] += frames * width * height
    t0 = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, "-c", _RENDER_SCRIPT, str(xml), str(fps), ",".join(FAST_FLAGS_OFF),
                               json.dumps(share)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
             for share in shares if share]
    errors = []
    for p in procs:
        _, err = p.communicate()
        if p.returncode != 0:
            errors.append((err.decode(errors="replace").strip().splitlines() or ["?"])[-1])
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "frames": sum(v[0] for v in videos), "files": len(videos), "processes": len(procs),
            "errors": errors}


def video_files(folder: str | Path) -> list[tuple[int, int, int]]:
    """(frames, width, height) of each MP4 video under ``folder`` (frames counted by decoding)."""
    import imageio_ffmpeg

    out = []
    for video in sorted(Path(folder).rglob("*.mp4")):
        reader = imageio_ffmpeg.read_frames(str(video))
        width, height = next(reader)["size"]
        reader.close()
        out.append((imageio_ffmpeg.count_frames_and_secs(str(video))[0], int(width), int(height)))
    return out


#: The video part of ``jointlab reproduce`` alone: the call its write_media makes after the runs
#: and figures, over the experiment folders given, in a fresh process (start-up included).
_VIDEO_PART_SCRIPT = r"""
import sys
from jointlab.viz.video import render_directories
render_directories(sys.argv[2:], jobs=int(sys.argv[1]))
"""


def _video_target(tmp: str, *, quick: bool, no_video: dict, jobs: list[dict], repeats: int = 2) -> Target:
    """job.video_fps: jointlab's frames per second against a bare renderer and encoder writing the
    same files, the two timed alternately ``repeats`` times; the value is the median of the
    pairs' ratios."""
    import shutil

    from jointlab.experiments import REPORT_EXPERIMENTS

    jl = _jointlab_command()
    processes = os.cpu_count() or 1  # reproduce and video render with os.cpu_count() workers
    note = _machine()
    source = Path(no_video["out"])
    pairs: list[tuple[dict, dict, list]] = []
    for k in range(repeats):
        folder = Path(tmp) / f"videos{k}"
        shutil.copytree(source, folder)  # reproduce's folder without videos; outside the timing
        if quick:
            argv = [*jl, "video", str(folder / "tracking"), "--controllers", "pp", "--jobs", str(processes)]
            job = _process("video tracking --controllers pp (quick)", argv, tmp=tmp)
        else:
            dirs = [str(folder / name) for name in REPORT_EXPERIMENTS]
            job = _process("reproduce's videos alone", [sys.executable, "-c", _VIDEO_PART_SCRIPT, str(processes), *dirs],
                           tmp=tmp)
            job["command"] = f"python -c <render_directories(reproduce's {len(dirs)} folders, jobs={processes})>"
        videos = video_files(folder) if job["exit"] == 0 else []
        base = _render_baseline(videos or [(1, *VIDEO_SIZE)], min(processes, max(len(videos), 1)), tmp)
        pairs.append((job, base, videos))
        shutil.rmtree(folder, ignore_errors=True)
    if quick:
        definition = ("quick: frames written by `jointlab video` on one run (pp of the tracking folder) / that "
                      "process's wall time, start-up included; the full bench times reproduce's video part")
    else:
        definition = ("frames written by reproduce's video part / its wall time: the call `jointlab reproduce` makes "
                      f"after its runs and figures (viz.video.render_directories over its {len(REPORT_EXPERIMENTS)} experiment "
                      f"folders, {processes} processes), on a copy of the bench's `reproduce --no-video` folder, in a fresh "
                      "process, start-up included")
    ratios, fpss, base_fpss = [], [], []
    for job, base, videos in pairs:
        frames = sum(v[0] for v in videos)
        fps = frames / job["wall_s"] if frames else math.nan
        base_fps = base["frames"] / base["wall_s"] if not base["errors"] else math.nan
        fpss.append(fps)
        base_fpss.append(base_fps)
        ratios.append(fps / base_fps if math.isfinite(fps) and math.isfinite(base_fps) else math.nan)
    job, base, videos = pairs[0]
    frames, files = sum(v[0] for v in videos), len(videos)
    exits = sorted({j["exit"] for j, _, _ in pairs})
    value = statistics.median(ratios) if all(math.isfinite(r) for r in ratios) else math.nan
    median = _median_job([j for j, _, _ in pairs], video_frames=frames, video_files=files)
    jobs.append(median)
    jobs.append({"job": "baseline: mujoco.Renderer + encoder", "command": f"{base['processes']} x python -c <render+encode>",
                 "wall_s": statistics.median(b["wall_s"] for _, b, _ in pairs), "cpu_s": math.nan,
                 "peak_rss_mb": math.nan, "exit": 0 if not any(b["errors"] for _, b, _ in pairs) else 1,
                 "video_frames": base["frames"], "repeats": repeats})
    seconds = statistics.median(j["wall_s"] for j, _, _ in pairs)
    sizes = sorted({f"{w}x{h}" for _, w, h in videos})
    grids = [v for v in videos if (v[1], v[2]) != VIDEO_SIZE]
    errors = [e for _, b, _ in pairs for e in b["errors"]]
    return target(
        "job.video_fps",
        "frames per second of reproduce's videos >= 0.8x mujoco.Renderer plus the encoder, same sizes and processes",
        value, 0.8, sense=">=",
        measured={"command": median["command"], "frames": frames, "files": files, "seconds": seconds,
                  "frames_per_s": statistics.median(fpss), "sizes": sizes, "exit": exits,
                  "ratio_spread": _spread(ratios)},
        baseline={"what": f"{base['processes']} processes writing the same {files} videos (frames and sizes) of jointlab's 2R "
                          "scene (its MJCF, camera, scene flags), one bare mujoco.Renderer render per frame, encoded with "
                          f"mediapy's H.264 writer ({VIDEO_FPS} fps), start-up included",
                  "frames": base["frames"], "seconds": statistics.median(b["wall_s"] for _, b, _ in pairs),
                  "frames_per_s": statistics.median(base_fpss), **({"errors": errors} if errors else {})},
        profile=(f"{frames} frames in {files} files in {seconds:.1f} s; jointlab draws a ghost at q_d, the tip trail and "
                 f"a caption on each frame; its {len(grids)} grid videos render nothing again (each tiles its runs' own "
                 "frames, decoded at half size, under the cells' captions), where the baseline renders a grid frame once "
                 "at its size") if files else "no video was written",
        note=f"{note}; {definition}; median of {repeats} alternated pairs (jointlab, then the baseline); the grid videos' "
             f"frames ({', '.join(sizes)}) are counted one each on both sides")


# --- one more control period of jointlab run ------------------------------------------------------
def raw_euler_step_us(steps: int) -> float:
    """µs of one ``mj_step`` of the 2R model (``Plant.from_params(ArmParams())``) with the Euler
    integrator and the whole control period in one step, zero control."""
    import mujoco

    from jointlab.arm.params import ArmParams
    from jointlab.plant.mujoco_plant import Plant

    plant = Plant.from_params(ArmParams())
    model, data = plant.model, plant.data
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    model.opt.timestep = PERIOD
    mujoco.mj_resetData(model, data)
    step = mujoco.mj_step
    t0 = time.perf_counter()
    for _ in range(steps):
        step(model, data)
    return (time.perf_counter() - t0) / steps * 1e6


def _period_profile(controller: str, long_dir: Path, short_dir: Path, raw_us: float) -> str:
    """Where one more period goes: the closed loop (``simulate()``, the plant's own step included),
    the runner's checks of the run (its integration error, metrics), the CSV text and the figures,
    each timed in this process on the long run against the short one (per extra period, in raw
    Euler steps)."""
    from jointlab.experiments import runner
    from jointlab.experiments.files import load_experiment
    from jointlab.io.outputs import csv_text
    from jointlab.viz.plots import plot_directory

    periods = (RUN_FILES[0][1] - RUN_FILES[1][1]) / PERIOD
    cost: dict[str, list[float]] = {"loop": [], "checks": [], "CSV": [], "figures": []}
    for name, _ in (RUN_FILES[1], RUN_FILES[1], RUN_FILES[0]):  # the short one twice: the first warms up
        exp = load_experiment(EXPERIMENTS_DIR / "bench" / name).select([controller])
        ready = runner.prepare(exp)
        with _simulate_timer() as loop:
            t0 = time.perf_counter()
            result = runner.run_experiment(exp, prepared=ready)
            t1 = time.perf_counter()
        csv_text(result.runs[0].trajectory.columns())
        t2 = time.perf_counter()
        cost["loop"].append(loop[0])
        cost["checks"].append(t1 - t0 - loop[0])
        cost["CSV"].append(t2 - t1)
    for folder in (short_dir, short_dir, long_dir):
        if (folder / f"{controller}.csv").is_file():
            with tempfile.TemporaryDirectory() as scratch:
                import shutil

                copy = Path(scratch) / folder.name
                shutil.copytree(folder, copy, ignore=shutil.ignore_patterns("plots"))
                t0 = time.perf_counter()
                plot_directory(copy)
                cost["figures"].append(time.perf_counter() - t0)
    per = {what: (times[2] - times[1]) / periods * 1e6 for what, times in cost.items() if len(times) == 3}
    parts = [f"{what} {us:.2f} µs ({us / raw_us:.1f} raw steps)" for what, us in per.items()]
    text = (f"per extra period, timed in the bench's process (in-process, no pool): {'; '.join(parts)}; raw Euler "
            f"step {raw_us:.2f} µs")
    if len(per) == 4:
        cores = os.cpu_count() or 1
        floor = period_floor(per["loop"] + per["checks"], per["CSV"] + per["figures"], raw_us, cores)
        text += (f"; lower bound of the row on this host's {cores} cores: {floor:.2f} raw steps (the loop and its checks "
                 "in series, then the CSV and the figures spread perfectly over every core)")
    return text


def period_floor(serial_us: float, outputs_us: float, raw_us: float, cores: int) -> float:
    """The least value a run.period row can read on ``cores`` cores, in raw steps beyond the plant's
    one, for outputs made once the run has ended (as ``jointlab run`` makes them: the figures need
    the whole time series, the CSV is written from the whole run): the closed loop and its checks
    (``serial_us`` a period [µs]) run in series, then the outputs (``outputs_us`` of CPU a period
    [µs]: the CSV and the figures) are at best spread over every core with none idle,
    (serial + outputs / cores - raw) / raw. No scheduling of those outputs gives less; a bound
    below it asks for a faster loop or cheaper outputs, not for more overlap."""
    if cores < 1 or raw_us <= 0:
        raise ValueError(f"cores: expected >= 1 and raw_us > 0, got {cores!r} and {raw_us!r}")
    return (serial_us + outputs_us / cores - raw_us) / raw_us


def period_cost(pairs: list[tuple[float, float, float]], periods: float) -> dict:
    """One more control period from alternated pairs of runs: ``pairs`` holds, per pair, the wall
    time of the long run [s], of the short run [s] and the raw Euler step timed around them [µs];
    ``periods`` is how many more periods the long run has. Each pair gives its per-period cost
    [µs] and, as its value, what that adds beyond one raw step, in raw steps:
    (per period - raw) / raw. Returned: ``value`` (the median of the pairs' values),
    ``us_per_period`` and ``raw_us`` (the medians), ``spread`` (the pairs' values, min and max)
    and ``resolved`` (the median per-period cost above the median raw step: start-up noise did
    not drown the periods' cost). A speed of the machine that drifts from pair to pair moves a
    pair's walls and its raw step together, so the pairs' values hold where the difference of
    the fastest walls of each kind, taken from different moments, need not."""
    per = [(long - short) / periods * 1e6 for long, short, _ in pairs]
    values = [(p - raw) / raw for p, (_, _, raw) in zip(per, pairs)]
    us, raw = statistics.median(per), statistics.median(r for _, _, r in pairs)
    return {"value": statistics.median(values), "us_per_period": us, "raw_us": raw, "spread": _spread(values),
            "total_raw_steps": statistics.median(p / r for p, (_, _, r) in zip(per, pairs)), "resolved": us > raw}


def _period_targets(tmp: str, *, repeats: int, jobs: list[dict], profile: bool) -> list[Target]:
    """run.period.pp and run.period.fbl: ``jointlab run`` of the 40.5 s and the 0.5 s file per
    controller, ``repeats`` times (the controllers and the order of the two files alternated),
    each pair of runs bracketed by a raw Euler step timed in this process just before and just
    after it. A pair gives one more period's cost, (its 40.5 s wall - its 0.5 s wall) / 40,000,
    and its ratio to the mean of the two raw steps around it: the machine's speed, which drifts
    by 2x within minutes on a shared host, moves a pair and its raw steps together. The files'
    plant integrates each period in one Euler step, the raw step's own cost, so a pair's value is
    what jointlab adds beyond the plant's own integration: (per period - raw step) / raw step.
    The row's value is the median of the pairs' values."""
    jl = _jointlab_command()
    periods = (RUN_FILES[0][1] - RUN_FILES[1][1]) / PERIOD
    long, short = (name for name, _ in RUN_FILES)
    cases = (("pp", 3.0), ("fbl", 4.0))
    runs: dict[str, dict[str, list[dict]]] = {c: {name: [] for name, _ in RUN_FILES} for c, _ in cases}
    raws: dict[str, list[float]] = {c: [] for c, _ in cases}
    notes = {c: _machine() for c, _ in cases}
    for k in range(repeats):
        for controller, _ in cases:
            before = raw_euler_step_us(20000)
            order = RUN_FILES if k % 2 == 0 else RUN_FILES[::-1]
            for name, _ in order:
                stem = Path(name).stem
                argv = [*jl, "run", str(EXPERIMENTS_DIR / "bench" / name), "--controllers", controller, "--no-video",
                        "--out", f"{tmp}/{controller}{k}{stem}"]
                runs[controller][name].append(_process(f"run {stem} --controllers {controller}", argv, tmp=tmp))
            raws[controller].append((before + raw_euler_step_us(20000)) / 2)
    rows = []
    for controller, limit in cases:
        pairs = list(zip(runs[controller][long], runs[controller][short], raws[controller]))
        exits = {j["exit"] for name in (long, short) for j in runs[controller][name]}
        for name in (long, short):
            jobs.append(_median_job(runs[controller][name]))
        ok = exits == {0}
        cost = period_cost([(a["wall_s"], b["wall_s"], r) for a, b, r in pairs], periods)
        cpu = [(a["cpu_s"] - b["cpu_s"]) / periods * 1e6 for a, b, _ in pairs]
        raw, per_period, resolved = cost["raw_us"], cost["us_per_period"], cost["resolved"]
        value = cost["value"] if ok and resolved else math.nan  # beyond the plant's one Euler step
        where = None
        if profile and not (ok and value <= limit):
            where = _period_profile(controller, Path(f"{tmp}/{controller}0{Path(long).stem}") / Path(long).stem,
                                    Path(f"{tmp}/{controller}0{Path(short).stem}") / Path(short).stem, raw)
        elif not profile:
            where = "quick bench: no profile taken (the full bench splits the period into loop, CSV and figures)"
        rows.append(target(
            f"run.period.{controller}",
            f"one more control period of jointlab run ({controller}; loop, CSV and figures) costs <= {limit:g} raw Euler "
            "steps beyond the plant's own integration (one Euler step)",
            value, limit,
            measured={"command": f"jointlab run experiments/bench/{{run_40_5s,run_0_5s}}.toml --controllers {controller} --no-video",
                      "us_per_period": per_period, "cpu_us_per_period": statistics.median(cpu),
                      "total_raw_steps": cost["total_raw_steps"] if ok and resolved else math.nan,
                      "ratio_spread": cost["spread"],
                      "wall_40_5s_s": statistics.median(a["wall_s"] for a, _, _ in pairs),
                      "wall_0_5s_s": statistics.median(b["wall_s"] for _, b, _ in pairs)},
            baseline={"what": "one mj_step of the 2R, Euler, the whole 1 ms period in one step, in the bench's process, "
                              "timed just before and just after each pair of runs",
                      "us": raw, "us_spread": _spread(raws[controller])},
            profile=where,
            note=f"{notes[controller]}; median over {repeats} alternated pairs of (40.5 s wall - 0.5 s wall) / 40,000 "
                 "periods, each against the raw steps timed around it"
                 + ("" if ok else f"; exit codes {sorted(exits)}")
                 + ("" if resolved else "; unresolved: the 40.5 s runs were not slower than the 0.5 s runs by one raw "
                                        "step a period (start-up noise exceeds the 40,000 periods' cost in so few "
                                        "pairs)")))
    return rows


# --- all of it ------------------------------------------------------------------------------------
def job_targets(*, quick: bool) -> tuple[list[Target], list[dict]]:
    """The target rows cli.help, cli.missing_file, cli.malformed_file, job.reproduce_no_video,
    job.video_fps, page.write, page.plots_cpu and page.browser_cpu (:mod:`jointlab.bench.page`, on reproduce's
    folder), run.period.pp and run.period.fbl, and a table of the jobs timed (one dict per
    job: command, wall_s, cpu_s, peak_rss_mb, exit; the repeat of median wall)."""
    from jointlab.bench.page import page_targets

    rows: list[Target] = []
    jobs: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="jointlab-bench-") as tmp:
        rows += _cli_targets(tmp, repeats=3 if quick else 9, jobs=jobs)
        row, no_video = _reproduce_target(tmp, quick=quick, repeats=1 if quick else 3, jobs=jobs)
        rows.append(row)
        rows.append(_video_target(tmp, quick=quick, no_video=no_video, jobs=jobs))
        rows += page_targets(no_video, jobs=jobs)
        rows += _period_targets(tmp, repeats=2 if quick else 15, jobs=jobs, profile=not quick)
    return rows, jobs


def to_markdown(rows: list[Target], jobs: list[dict]) -> str:
    """The rows and the jobs as Markdown tables (for a quick look; the suite has its own report)."""
    lines = ["| target | ratio | bound | verdict | note |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.id} | {r.value:.3g} | {r.sense} {r.limit:g} | {r.verdict} | {r.note} |")
    lines += ["", "| job | wall [s] | CPU [s] | peak RSS [MB] | exit |", "|---|---|---|---|---|"]
    for j in jobs:
        lines.append(f"| `{j['command']}` | {j['wall_s']:.2f} | {j['cpu_s']:.2f} | {j['peak_rss_mb']:.0f} | {j['exit']} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # pragma: no cover
    import json

    quick = "--quick" in sys.argv[1:]
    targets, table = job_targets(quick=quick)
    print(to_markdown(targets, table))
    if "--json" in sys.argv[1:]:
        print(json.dumps({"targets": [t.to_dict() for t in targets], "jobs": table}, indent=1, default=float))
