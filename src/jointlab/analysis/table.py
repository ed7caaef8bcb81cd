"""The predicted-against-measured table of docs/boundaries.md, on the report's 2R and the iiwa 14.

``python -m jointlab.analysis`` prints it (markdown); ``tests/test_linear_model.py`` checks
every row (the first ones in CI, the rest in the slow set). Each row is one controller, one
plant, one feature and the range searched; the prediction comes from
:func:`~jointlab.analysis.predict_boundary`, the bracket from
:func:`~jointlab.analysis.measure_boundary` (MuJoCo runs judged by
:func:`~jointlab.analysis.stability`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from jointlab.analysis.boundaries import FEATURES, Boundary, measure_boundary, predict_boundary

#: The report's regulation pose [rad].
UP = (math.pi / 2, -math.pi / 2)
#: The 2R's elastic drive of the "realistic" preset (jointlab.plant.presets): spring [N·m/rad],
#: damper [N·m·s/rad] (ζ = 0.05 of the rotor's critical damping), RK4 in 2 substeps.
ELASTIC = {"joint_stiffness": (1e5,), "joint_damping": (12.6491,), "integrator": "RK4", "substeps": 2}
#: The "realistic" preset's speed estimate: the backward difference, low-passed at 100 Hz.
SENSING = {"velocity": "difference", "velocity_cutoff_hz": 100.0}
PD = {"kp": 500.0, "kd": 100.0}
MEASURED = {"acceleration": "measured"}
#: experiments/regulation.toml's pid and lqr (its header gives their origin).
PID = {"kp": 1000.0, "ki": 1000.0, "kd": 200.0}
LQR = {"Q": [1e4, 1e4, 10.0, 10.0], "R": 1.0}


@dataclass(frozen=True)
class Row:
    """One row: controller type and gains, plant ("rigid", "elastic", "sensing") and model ("nominal",
    "mismatched": the report's n_r = 0.5, seed 1), feature and search range, the pose q_d [rad]."""

    controller: str
    gains: Mapping[str, Any] | None
    plant: str
    model: str
    feature: str
    lo: float
    hi: float
    q_d: tuple[float, ...] | None = UP
    arm: str = "2R"

    @property
    def label(self) -> str:
        extra = "" if self.model == "nominal" else f", {self.model} model"
        return f"{self.controller} ({self.arm}, {self.plant}{extra})"


#: The iiwa 14's rows run the shipped experiment's own controllers, plant and pose.
IIWA = "iiwa14_regulation"

#: pp_dr's measured-q̈ loop is tightest at q2 = 0 (the λ of its docstring): it regulates there.
ROWS = (
    Row("pd", PD, "rigid", "nominal", "delay_periods", 0, 200),
    Row("pd", PD, "elastic", "nominal", "gain_scale", 1.0, 100.0),
    Row("fbl", None, "rigid", "nominal", "gain_scale", 0.1, 100.0, None, "iiwa14"),
    Row("fbl", None, "rigid", "nominal", "gain_scale", 0.1, 100.0),
    Row("pd", PD, "rigid", "nominal", "control_period", 1e-3, 0.2),
    Row("pd", PD, "rigid", "nominal", "gain_scale", 1.0, 1000.0),
    Row("pp", None, "rigid", "nominal", "control_period", 1e-3, 0.5),
    Row("pp", None, "rigid", "nominal", "delay_periods", 0, 400),
    Row("fbl", None, "rigid", "nominal", "delay_periods", 0, 100),
    Row("pp", None, "elastic", "nominal", "control_period", 2e-4, 2e-3),
    Row("pp_dr", None, "elastic", "nominal", "control_period", 2e-4, 2e-3),
    Row("pp_dr", MEASURED, "rigid", "nominal", "acceleration_cutoff_hz", 1.0, 1000.0, (0.0, 0.0)),
    Row("pp_dr", MEASURED, "rigid", "mismatched", "acceleration_cutoff_hz", 1.0, 1000.0, (0.0, 0.0)),
    Row("fbl", None, "sensing", "nominal", "velocity_cutoff_hz", 0.5, 1000.0),
    Row("pid", PID, "rigid", "nominal", "delay_periods", 0, 200),
    Row("pid", PID, "rigid", "nominal", "gain_scale", 1.0, 100.0),
    Row("lqr", LQR, "rigid", "nominal", "delay_periods", 0, 200),
    Row("pd", None, "rigid", "nominal", "delay_periods", 0, 200, None, "iiwa14"),
    Row("pp", None, "rigid", "nominal", "control_period", 1e-3, 0.2, None, "iiwa14"),
)
#: How many of :data:`ROWS` the fast tests check (the rest are in the slow set).
FAST = 3


def build(row: Row):
    """(controller, plant, q_d) of a row: on the report's 2R, or the iiwa 14's shipped experiment
    :data:`IIWA` (its controller of that name, its plant, its reference pose)."""
    if row.arm == "iiwa14":
        import jointlab
        from jointlab.experiments.runner import prepare

        exp = jointlab.load(IIWA)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            prepared = prepare(exp)
        controller = {label: c for label, c, _ in prepared.built}[row.controller]
        q_d = tuple(float(v) for v in exp.reference.sample(np.array([0.0])).q[0])
        return controller, prepared.plant, q_d
    from jointlab.arm.params import ArmParams, perturb
    from jointlab.control import make_controller
    from jointlab.model.pinocchio_model import ControllerModel
    from jointlab.plant.mujoco_plant import Plant
    from jointlab.plant.options import PlantOptions

    arm = ArmParams()
    model = ControllerModel.from_params(perturb(arm, 0.5, 1) if row.model == "mismatched" else arm)
    options = {"rigid": None, "elastic": PlantOptions(**ELASTIC), "sensing": PlantOptions(**SENSING)}[row.plant]
    plant = Plant.from_params(arm, options=options)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return make_controller(row.controller, row.gains, model, dt=plant.control_period), plant, row.q_d


def compute(row: Row) -> tuple[Boundary, Boundary]:
    """(predicted, measured) boundaries of a row."""
    controller, plant, q_d = build(row)
    predicted = predict_boundary(controller, plant, row.feature, q_d=q_d, lo=row.lo, hi=row.hi)
    measured = measure_boundary(controller, plant, row.feature, q_d=q_d, lo=row.lo, hi=row.hi)
    return predicted, measured


def markdown(results) -> str:
    """The table of (row, predicted, measured) triples, as markdown."""
    lines = ["| row | feature | predicted | measured stable | measured unstable | in the bracket | within 10 % |",
             "|---|---|---|---|---|---|---|"]
    for row, p, m in results:
        unit = FEATURES[row.feature].unit
        fmt = (lambda v: "—" if v is None else f"{v:.4g}")
        found = m.found and p.found
        inside = "yes" if found and m.contains(p.value) else "no"
        near = "yes" if found and m.contains(p.value, rel=0.1) else "no"
        lines.append(f"| {row.label} | {row.feature} [{unit}] | {fmt(p.value)} | {fmt(m.stable_value)} | "
                     f"{fmt(m.unstable_value)} | {inside} | {near} |")
    return "\n".join(lines)
