"""``python -m jointlab.witness``: the replay of the shipped logs and the difference ladder's figures.

Prints two markdown tables: each shipped log replayed from rest and row by row (max |Δq| [rad]),
and, for every controller and experiment the authors' scripts pair (nominal and mismatch), one
figure per ladder rung: the largest |q_d − q| [rad] over the run's second half (regulation and
hold: the settled offset; tracking: the tracking error), with "div@k" where the run diverged at row k and "n/d" where the rung cannot be
computed (the mismatch's perturbed masses and lengths are not in the logs).
"""

from __future__ import annotations

import numpy as np

from jointlab.witness.logs import replay, shipped_logs
from jointlab.witness.loop import CONTROLLERS, EXPERIMENTS, LADDER, ladder


def _figure(rung) -> str:
    r = rung.run
    if r is None:
        return "n/d"
    if r.diverged_row is not None:
        return f"div@{r.diverged_row}"
    half = len(r.t) // 2
    return f"{np.abs(r.qd[half:] - r.q[half:]).max():.3g}"


def main() -> None:
    print("| log | from rest | row by row |\n|---|---|---|")
    for name in shipped_logs():
        free, row = replay(name, mode="free"), replay(name, mode="row")
        print(f"| {name} | {free.max_q:.1e} | {row.max_q:.1e} |")
    print()
    print("| controller | experiment | mismatch | " + " | ".join(name for name, _, _ in LADDER) + " |")
    print("|---|---|---|" + "---|" * len(LADDER))
    for mismatch in (False, True):
        for experiment in EXPERIMENTS:
            for controller in CONTROLLERS:
                if controller == "free" and (mismatch or experiment != "regulation"):
                    continue
                if (controller == "gravity") != (experiment == "hold"):  # the scripts' pairings
                    continue
                rungs = ladder(controller, experiment=experiment, mismatch=mismatch)
                cells = [_figure(r) if r.applies or k == 0 else "=" for k, r in enumerate(rungs)]
                print(f"| {controller} | {experiment} | {'yes' if mismatch else 'no'} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
