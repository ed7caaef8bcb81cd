"""The ``boundaries`` target: ``jointlab boundaries`` within 2x the raw cost of its runs.

The command is timed as a process (start to exit: imports, predictions, rest points, the batched
bisection, the files, the page and its figure). The baseline is the same trials run alone in the
bench's process: each (row, value) the command tried (read from its boundaries.json) as one
:func:`jointlab.sim.simulate` call, only that call timed (building the controller, the plant
and the rest point is not counted).
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

from jointlab.bench.targets import Target, target
from jointlab.paths import EXPERIMENTS_DIR

#: The quick bench's two rows (fbl's delay and gain-scale edges on the rigid 2R).
QUICK_ROWS = """name = "bench_quick"
duration = 3.0

[[rows]]
experiment = "{experiments}/regulation.toml"
controller = "fbl"
feature = "delay_periods"
lo = 0
hi = 100

[[rows]]
experiment = "{experiments}/regulation.toml"
controller = "fbl"
feature = "gain_scale"
lo = 0.1
hi = 100.0
"""


def runs_alone(path: Path, rows_json: list[dict]) -> tuple[float, float, int]:
    """(wall seconds, CPU seconds, count) of the command's trials run one by one with ``simulate``
    (that call timed only)."""
    import numpy as np

    from jointlab.analysis.files import load_rows
    from jointlab.analysis.study import build, trial
    from jointlab.sim import simulate
    from jointlab.sim.loop import mujoco_warnings_to_the_run
    from jointlab.sim.references import Constant

    specs = {s.name: s for s in load_rows(path).rows}
    total, cpu, count = 0.0, 0.0, 0
    for r in rows_json:
        spec = specs[r["row"]]
        for value, _, _ in r["trials"]:
            c, p, q0, duration, _ = trial(spec, value)
            ref = Constant(build(spec).q_d)
            with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"), mujoco_warnings_to_the_run():
                t0, c0 = time.perf_counter(), time.process_time()
                simulate(p, c, ref, duration=duration, q0=q0)
                total += time.perf_counter() - t0
                cpu += time.process_time() - c0
            count += 1
    return total, cpu, count


def boundaries_target(*, quick: bool) -> Target:
    """The ``boundaries`` row: the command's wall time over its trials' raw cost (target <= 2)."""
    from jointlab.bench.jobs import _jointlab_command, _machine, _process

    with tempfile.TemporaryDirectory(prefix="jointlab-bench-boundaries-") as tmp:
        if quick:
            path = Path(tmp) / "quick.toml"
            path.write_text(QUICK_ROWS.format(experiments=EXPERIMENTS_DIR))
        else:
            path = EXPERIMENTS_DIR / "boundaries.toml"
        out = Path(tmp) / "out"
        job = _process("boundaries", [*_jointlab_command(), "boundaries", str(path), "--out", str(out)], tmp=tmp)
        if job["exit"] != 0:
            return target("boundaries", "jointlab boundaries within 2x the raw cost of its runs", float("nan"), 2.0,
                          measured=job, note=f"the command failed: {job.get('error', '')}")
        rows = json.loads((out / "boundaries.json").read_text())
        cost = json.loads((out / "cost.json").read_text())
        alone, alone_cpu, count = runs_alone(path, rows)
    ratio = job["wall_s"] / alone if alone > 0 else float("nan")
    cpu_ratio = job["cpu_s"] / alone_cpu if alone_cpu > 0 else float("nan")
    scope = "quick: 2 rows of the 2R" if quick else f"experiments/boundaries.toml ({len(rows)} rows)"
    return target(
        "boundaries", "jointlab boundaries within 2x the raw cost of its runs", ratio, 2.0,
        measured={"command": job["command"], "wall_s": job["wall_s"], "cpu_s": job["cpu_s"], "trials": cost["trials"],
                  "batches": cost["batches"], "predict_s": cost["predict_s"], "batch_s": cost["batch_s"],
                  "cpu_ratio": cpu_ratio},
        baseline={"what": "the same trials, each one simulate() call in the bench's process, only that call timed",
                  "seconds": alone, "cpu_s": alone_cpu, "runs": count},
        profile=(f"predictions on the linear model {cost['predict_s']:.1f} s, batched runs {cost['batch_s']:.1f} s, "
                 f"of {job['wall_s']:.1f} s wall; the rest is start-up, rest points, files and the figure"),
        note=f"{_machine()}; {scope}; one process timed; the value is wall over wall (cpu_ratio: the command's CPU "
             "time, its worker's included, over the runs' own)")
