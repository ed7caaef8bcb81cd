"""One law per controller: a batch member is its single run, bit for bit, on the 2R and the 7R.

Every controller of the shipped tracking experiments (and every other registered one) runs the
whole experiment once alone (``simulate`` of one controller, one ``MjData`` stepped by ``mj_step``)
and once inside a batch of 8 (``simulate`` of eight, on ``mujoco.batch``) whose members have
different mismatch draws, so different controller models and gains. Rows, torques, internals and stops must be identical.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from jointlab.control import REGISTRY, make_controller
from jointlab.experiments import models
from jointlab.experiments.files import ControllerSpec, load_experiment
from jointlab.sim import simulate

ROOT = Path(__file__).resolve().parents[1]
BATCH = 8
FILES = {"2R": "tracking_mismatch.toml", "7R": "iiwa14_tracking_mismatch.toml"}


def specs(exp) -> list[ControllerSpec]:
    """The file's controllers, plus every registered type it does not run (default gains), plus
    pp_dr with eq. 12's measured q̈ (a filter state in the law) when the file has none."""
    out = list(exp.controllers)
    present = {s.type for s in out}
    out += [ControllerSpec(label=name, type=name) for name in sorted(REGISTRY) if name not in present]
    if not any(s.gains.get("acceleration") == "measured" for s in out):
        dr = next(s for s in out if s.type == "pp_dr")
        out.append(ControllerSpec(label="pp_dr_measured", type="pp_dr", gains={**dr.gains, "acceleration": "measured"}))
    return out


def draws(exp) -> list:
    """The experiment with BATCH different mismatch seeds."""
    return [dataclasses.replace(exp, mismatch=dataclasses.replace(exp.mismatch, seed=exp.mismatch.seed + i))
            for i in range(BATCH)]


def assert_identical(single, member, label):
    assert member.complete == single.complete and member.failure == single.failure, label
    for name in ("t", "q", "dq", "qd", "dqd", "u", "tau"):
        np.testing.assert_array_equal(getattr(member, name), getattr(single, name), err_msg=f"{label}: {name}")
    assert sorted(member.extras) == sorted(single.extras), label
    for name, arr in single.extras.items():
        np.testing.assert_array_equal(member.extras[name], arr, err_msg=f"{label}: {name}")


@pytest.mark.slow
@pytest.mark.parametrize("arm", sorted(FILES))
def test_every_controller_in_a_batch_of_mismatch_draws_is_its_single_run(arm):
    exp = load_experiment(ROOT / "experiments" / FILES[arm])
    assert exp.mismatch is not None
    cases = draws(exp)
    ctrl_models = [models.controller_model(e) for e in cases]
    assert len({float(m.mass_matrix(np.array(exp.q0)).sum()) for m in ctrl_models}) == BATCH  # 8 different beliefs
    plant = models.plant(exp)
    dt = plant.control_period
    for spec in specs(exp):
        ctrls = [make_controller(spec.type, spec.gains, m, dt=dt) for m in ctrl_models]
        batch = simulate(plant, ctrls, exp.reference, duration=exp.duration, q0=np.array(exp.q0), dq0=np.array(exp.dq0))
        for i in range(BATCH):
            single = simulate(models.plant(exp), ctrls[i], exp.reference, duration=exp.duration,
                              q0=np.array(exp.q0), dq0=np.array(exp.dq0))[0]
            assert single.t.size > 1
            assert_identical(single, batch[i], f"{arm} {spec.label} draw {i}")
