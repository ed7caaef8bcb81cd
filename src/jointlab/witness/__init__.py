"""The authors' own loop as a witness: a port of RickyMexx/ttc-decentralized's MATLAB simulator.

The report this lab reproduces was computed by its authors' MATLAB scripts (``lib_2r/``,
``lib_ctrl/``, ``script_exp/exp_main.m``; Apache-2.0). This package ports that discrete loop as a
reference model beside the analytic 2R (:mod:`jointlab.arm.analytic`), not as a plant: their
semi-implicit Euler at dt = 1 in milliseconds, their g0 = 0.00981, their coefficient formulas, their
clamps (q̈ ±5, q̇ ±5.01, u ±5, q ±2π) and MATLAB's ``place`` as it behaved on their system. It
replays their logged runs row by row (:func:`replay`; a few ship in ``data/``), and it computes
the same figures the lab computes on MuJoCo, on their map and on that map corrected one step at
a time (:func:`ladder`), so that a claim's verdict can say which change moves it. Many runs at once,
the same bits as one by one: :func:`jointlab.witness.batch.run_many`.

    from jointlab import witness
    r = witness.run("pp", experiment="regulation")            # their loop, SI arrays
    r.t, r.q, r.dq, r.u, r.raw.u                                # [s], [rad], [rad/s], [N·m], their units
    for rung in witness.ladder("pp_er", mismatch=True): ...

See docs/witness.md for what was replayed, to what precision, and the findings it supports.
"""

from __future__ import annotations

from jointlab.witness.logs import (
    LogSpec,
    Replay,
    identification_residual,
    load_log,
    log_spec,
    logs_folder,
    mismatch_coefficients,
    replay,
    shipped_logs,
)
from jointlab.witness.loop import (
    CONTROLLERS,
    EXPERIMENTS,
    LADDER,
    AuthorsGains,
    AuthorsTable,
    Rung,
    UndeterminedByLogs,
    WitnessRun,
    controller_torque,
    ladder,
    loop_poles,
    place_authors,
    run,
    state_space,
)
from jointlab.witness.model import AuthorsArm, Corrections, coefficients

__all__ = [
    "CONTROLLERS",
    "EXPERIMENTS",
    "LADDER",
    "AuthorsArm",
    "AuthorsGains",
    "AuthorsTable",
    "Corrections",
    "LogSpec",
    "Replay",
    "Rung",
    "UndeterminedByLogs",
    "WitnessRun",
    "coefficients",
    "controller_torque",
    "identification_residual",
    "ladder",
    "load_log",
    "log_spec",
    "logs_folder",
    "loop_poles",
    "mismatch_coefficients",
    "place_authors",
    "replay",
    "run",
    "shipped_logs",
    "state_space",
]
