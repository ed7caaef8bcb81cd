"""The prose of docs/boundaries.md that does not come from boundaries.json: the command, the
stable column, the model, the operating point, the classifier and the worked elastic example
(:func:`jointlab.analysis.report.markdown` fills in the command, the table and the findings)."""

INTRO = """# Stability boundaries, predicted and measured

This page explains `jointlab.analysis`: the linear sampled-data model of a row (one controller
regulating one plant), the classifier that says whether a run was stable (the `stable` column of
every run's summary), and the bisections that find where one feature of the row turns it
unstable, on the model and on MuJoCo. It is written by `{command}` from its `boundaries.json`;
the figures in the explanation below come from the tests named beside them.

## The command

`jointlab boundaries FILE --out DIR [--executor local|dask://HOST:PORT]` reads a boundaries file
(its keys: docs/files.md, "boundaries"; the shipped one: `experiments/boundaries.toml`). Each
`[[rows]]` entry names a base experiment file, one of its controllers, a feature and the range
searched, and may add `[plant]` keys, gains or a pose `q_d` over the base file's. For each row the
command predicts the boundary on the linear model (`predict_boundary`, bisection of the spectral
radius to a quarter of `rel_tol`, 0.5 %; in a worker process of its own, beside the runs), then brackets it on MuJoCo: a bisection to a relative bracket of `rel_tol` (2 %;
adjacent whole numbers for delays) whose trials are short runs from the variant's rest point moved
by `perturbation` (0.02 rad) on every joint, for `duration` (3 s) or 200 control periods, judged
by the `stable` column of a run's summary. The rows' bisections advance together: each step's
trials of every row run as one `jointlab.sim.simulate` batch per plant (rows on the same
base plant share its MuJoCo model, and a gain scale or a filter cutoff of the law keeps it; a
delay, a period, a speed filter or a spring is a plant of its own), in the command's process or
on a Dask scheduler (`--executor dask://HOST:PORT`).

It writes, in DIR: `boundaries.json`, a list of rows with `controller`, `arm`, `feature`, `unit`,
`predicted`, `stable_value`, `unstable_value`, `stable` and `unstable` (the paths, relative to DIR,
of the two bracketing experiment files: `jointlab run` on the first says stable in its summary, on
the second unstable or not complete), `within_10pct`, `inside`, the trials and a `note` (a
prediction outside its bracket, kept, marked and explained; "no boundary in range");
`boundaries.md` (this page) and `boundaries.png` (the figure). A file naming an unknown feature, or a feature that does not apply to its controller or plant,
is a one-line error (`jointlab: error: <file>: rows[i]...: <what> (<expected>)`, exit 2) before
any output; a range whose ends agree (both stable or both unstable) gives a row marked "no
boundary in range", with no bracketing files.

## A run says whether it was stable

`jointlab run` writes a `stable` column in `summary.csv` and `summary.md`, and a `stability`
record in each run's JSON (`stable`, `kind`, the envelope's `rate` [1/s], `rate_per_period` and
`growth_per_period`): `jointlab.analysis.stability.run_verdict`, which is `stability_of` on the
run (below, "Was a run stable?"). A run whose reference moves is judged on its speed error with
floors of 1 mrad and 0.05 rad/s (`TRACKING_FLOORS`), so that a sampled law's forced tracking
error counts as rest. `complete` is not enough: one period past pd's delay edge a run stays
bounded and complete, and its `stable` is false.

## Asking where your own controller's boundary lies

```python
import math
from jointlab.arm.params import ArmParams
from jointlab.control import make_controller
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.plant.mujoco_plant import Plant
from jointlab.analysis import linear_loop, predict_boundary, measure_boundary

arm = ArmParams()                                   # the report's 2R
plant = Plant.from_params(arm)                      # MuJoCo, with its [plant] options
pd = make_controller("pd", {{"kp": 500.0, "kd": 100.0}}, ControllerModel.from_params(arm), dt=1e-3)
q_d = (math.pi / 2, -math.pi / 2)

loop = linear_loop(pd, plant, q_d=q_d, start=(0.0, 0.0))
loop.spectral_radius, loop.poles, loop.margins, loop.rest.offset, loop.start_linear
predict_boundary(pd, plant, "delay_periods", q_d=q_d)          # on the linear model
measure_boundary(pd, plant, "delay_periods", q_d=q_d)          # on MuJoCo runs
```

Any controller works, a user's included: the law is read through its public
`Controller.compute` (see "The law" below for the laws with states of their own).

## The model

`linear_loop(controller, plant, *, q_d, options=None, q_op=None, start=None, margins=True)`
returns a `LinearLoop` record: the discrete closed loop (a python-control `StateSpace` at the
control period: input a motor-torque disturbance at the plant input, outputs the raw encoder
reading and speed), its poles, the spectral radius (stable iff < 1) and `growth_per_second`
= ln(radius)/dt, the loop-at-a-time margins, the rest point, and the poles of the same plant and
law without sampling (`continuous_poles`). It is built from five blocks, each read from the code
that runs the loop (`jointlab.sim.loop`: measure at t_k, command, apply the command of d periods
ago, hold it over the period):

1. **Plant.** MuJoCo's own model at the rest point (q*, 0): M(q*) from `mj_fullM`, the Jacobians
   of the passive minus bias force by central differences of `mj_forward` (gravity's ∂g/∂q, the
   joints' viscous friction, an elastic drive's spring and damper), the motor torque through the
   actuators' gear. The rotor inertia K_r²J_m is the joint's armature, or the rotor's own degree of
   freedom where the joint is elastic (the encoder then reads the rotor, as
   `jointlab.plant.chain.Chain` measures it). Zero-order hold at the control period,
   `control.c2d(..., "zoh")`: the loop holds the torque over the period, so on a rigid arm the
   discrete plant is exact (the test `test_linear_loop_follows_mujoco_from_a_small_start` follows
   MuJoCo step by step to 2e-7 rad for 200 periods).
2. **Sensors.** With `velocity = "difference"` the speed is `Sensors`' filter,
   v_k = v_{{k−1}} + α[(y_k − y_{{k−1}})/T − v_{{k−1}}], α = 1 − exp(−2π f_c T) (α = 1 without a
   cutoff); `test_sensor_block_is_the_plants_velocity_filter` holds the block equal to the plant's
   class to 1e-10. Encoder steps and noise are left out.
3. **The law.** Its Jacobian ∂τ_m/∂(q, q̇) by central differences of `compute` at the rest
   point: exactly the gains for the affine laws (pd's −K_p/K_r, −K_d/K_r; pp's and lqr's −K·K_r,
   checked against `describe()["K"]`), the local Jacobian of fbl's and pd_g's model terms. The
   laws' own states are added where the built-in laws have them: pid's integral (the torque uses
   ∫e before the period's increment) and the measured-acceleration filter of pp_dr (and lqr,
   pp_sm with d̂ on the measured q̈), â_k = â_{{k−1}} + α_c[(q̇_k − q̇_{{k−1}})/T − â_{{k−1}}], whose
   torque is K_r⁻¹(M̂(q*) − M̄)â. A user's law with hidden states of its own is seen as static.
4. **Delay.** z⁻ᵈ on each motor torque (d·n shift-register states).
5. **Closed loop.** `control.feedback(P, H, sign=+1)` with H = delay · law · sensors.

Left out, because they are not linear: torque limits and the torque-speed line, dry friction,
quantization. Margins: python-control's `stability_margins` (`returnall`) on each joint's loop
broken at the plant input with the other joints' loops closed; `Margins` keeps the upper and
lower gain margins and the shortest delay margin. They are classical: they judge the loop only
when the broken loop is itself stable, and python-control can miss a phase crossing at exactly
the Nyquist frequency (an upper gain margin reported as inf). The spectral radius always judges.
On the rigid 2R pd's joint-2 delay margin is 42.5 periods against the eigenvalue edge of 41 (both
joints delayed at once); on a one-joint arm the margin and the edge agree within one period
(`test_margins_of_one_joint_agree_with_the_delay_boundary`).

## The operating point

A regulation loop settles at the law's static equilibrium, not at q_d. `rest_point` solves it by
Newton's method on MuJoCo's positions, rotors included: passive − bias + gear·τ_m(q_meas, 0) = 0
(for pd, K_p e = g(q); a law with an integrator reads q_d instead). On the 2R at
q_d = (π/2, −π/2) pd (K_p = 500 N·m/rad, K_d = 100 N·m·s/rad) rests 0.135 rad from q_d, and that
moves its edges: linearized at q_d its delay edge is 39 periods and its period edge 54.1 ms, at
the rest point 41 periods and 57.3 ms (5 %), which is what MuJoCo measures (41; 57.2-57.8 ms).
An elastic drive's springs are stretched by the gravity torque at rest
(`test_elastic_rest_point_stretches_the_springs_by_the_gravity_torque`).

`linear_loop(..., start=q0)` says whether a start q0 leaves the linear region: it linearizes along
the straight way from q* to q0 and records the largest relative change of the closed-loop matrix,
‖A_cl(q) − A_cl(q*)‖ / ‖A_cl(q*) − I‖, and the largest spectral radius met; `start_linear` is true
when the change stays ≤ 10 % and the radius on the same side of 1. pd's start of the report's
regulation, q0 = (0, 0), changes the matrix by 2.5 (250 %): that run's transient is not described
by the model at its rest point. A start 0.01 rad from rest changes it by less than 10 %.

## Was a run stable?

`stability(t, e, dq, *, dt, dqd=None, complete=True, ...)` (or `stability_of(trajectory)`)
returns a `Stability` record: `stable`,
`kind` (settled, decaying, sustained, growing, diverged), the envelope's rate [1/s], per period,
and the growth factor per period (comparable with the model's spectral radius). The envelope, on
the run after its first half, is sqrt(ω²|e − e*|² + |q̇|²) sample by sample: e* the error's mean
over whole periods at the end (a constant offset, pd's gravity offset, is rest), ω the dominant
frequency, which makes one mode's envelope nearly flat over its cycle; the rate is the
least-squares slope of its logarithm (or over the last third, when larger, if the window holds a
whole oscillation or its speed did not fall from the window's first third to its last: a slow
approach seen turning at its overshoot, pd's 2 s regulation from q = 0, is judged over the whole
window).

Stable means: complete and finite, and at rest (below 1e-6 rad and 1e-5 rad/s) or decaying by at
least 10 % over the window. `complete` is not enough: one period past pd's delay edge (42 periods)
an 8 s run stays bounded (0.27 rad, 9 rad/s) and reports complete, and it is a limit cycle, not a
stable loop: the linear loop's growing mode is caught by gravity's sine and the Coriolis terms,
its amplitude belongs to the nonlinearity, and a larger start or a payload tips it into
divergence. Such runs are "sustained" or "growing", never stable
(`test_real_run_past_the_delay_edge_is_complete_but_not_stable`). A run whose speed envelope ends
above that of its first stretch has grown, whatever its late envelope does.

A regulation run whose error strays from where it ends farther than ten times its start's
distance from there is not stable either ("growing"; `run_verdict`'s `excursion`): past its
cutoff pp_dr's measured-q̈ loop bursts from a 0.02 rad start into large motions that calm down,
far from the linear regime, before growing again. The command's trials and `measure_boundary`
(the Python API, one run at a time) start each run at the variant's own rest point moved by
0.02 rad on every joint, at rest, for 3 s or 200 control periods; `measure_boundary` applies the
same excursion bound against the perturbation itself.

## Worked example: the elastic bound

The realism ladder's elastic rung (the 2R's preset: k = 1e5 N·m/rad between rotor and link,
damping 12.65 N·m·s/rad, K_r = 4, J_m = 1e-2 kg·m², so the rotor is J_r = K_r²J_m = 0.16 kg·m²
seen from the joint) makes pp, pp_dr and fbl diverge at 1 kHz. The spring is not the reason; the
sampling is. The encoder sits on the rotor. Above the spring's frequency the rotor moves alone,
and velocity feedback k_d on a lone inertia J_r, sampled with the torque held over T, multiplies
the speed each period by 1 − k_d T / J_r: stable while

    k_d · T / (K_r² J_m) < 2      (joint side; on the motor side K_v · T / J_m < 2).

Continuous-time feedback on the rotor has no such limit: the model's `continuous_poles` stay in
the left half-plane for pd's gains scaled by 1, 10, 100 and 1000
(`test_elastic_bound_is_sampled_data_not_elastic`). On the rigid arm the same loop sees the
whole link inertia (M_jj ≥ 3.5 kg·m²) instead of 0.16 kg·m², 20 times more room.

The model and MuJoCo, on the elastic 2R at q_d = (π/2, −π/2):

| | bound from the formula | linear model | MuJoCo (stable / unstable) |
|---|---|---|---|
| pd (k_d = 100 N·m·s/rad), gain scale at T = 1 ms | 2 J_r/(k_d T) = 3.2 | 3.033 | 2.996 / 3.051 |
| pd, gain scale at T = 0.5 ms | 6.4 | 2 × the 1 ms edge, within 10 % (test) | — |
| pp (K_v = 29.4 N·m·s/rad on motor 1), period | 2 J_m/K_v = 0.68 ms | 0.665 ms | 0.656 / 0.668 ms |
| pp_dr (same K), period | 0.68 ms | 0.665 ms | 0.656 / 0.668 ms |

(The model's edge sits 2-6 % inside the formula's: the spring and the link still load the rotor
at its Nyquist frequency.) At 1 ms pp and pp_dr have a pole at z = −1.996, the rotor's
sign-alternating mode; at a 0.5 ms control period their spectral radius is 0.996 and they keep
their rigid results (`test_pp_is_unstable_on_the_elastic_2r_at_1ms_and_stable_at_half`). fbl's
outer loop (k_d = 300 1/s times M(q), some 5000 N·m·s/rad on the joint) is far past the bound at
both periods (spectral radius 29 at 1 ms, 15 at 0.5 ms). So the ladder's verdict "elastic joints
destabilise every controller whose velocity gain exceeds 2·J_rotor/dt" is a property of 1 kHz
rotor-velocity feedback with the report's light rotor, not of elastic joints.
"""

TABLE_INTRO = """The rows are `experiments/boundaries.toml`'s; the 2R regulates at q_d = (π/2, −π/2) (pp_dr's
measured-q̈ rows at q = 0, where that loop is tightest); elastic: the realistic preset's drive
(k = 1e5 N·m/rad, RK4 × 2); sensing: the speed by the backward difference low-passed at 100 Hz;
mismatched: `experiments/regulation_mismatch.toml`'s model. The iiwa 14 rows run
`experiments/iiwa14_regulation.toml`'s own controllers, plant and pose. `python -m jointlab.analysis`
prints analysis.table's rows, the same kind of table computed one row at a time."""

OUTRO = """**A finding: pp_dr's measured-q̈ cutoff.** Its docstring bounds the cutoff by the filter's loop
alone, α(1 − λ) < 2 with λ = eig(M⁻¹(M̂ − M̄)) at q2 = 0: 66 Hz on the exact model, 35 Hz on the
mismatched one. The whole loop says 60.6 Hz and 19.6 Hz, and MuJoCo agrees (60.4-61.3 Hz,
19.2-19.5 Hz). On the exact model pp's own velocity feedback also acts at the Nyquist frequency
and adds to the filter's loop; on the mismatched model a slow mode (about 58 rad/s, near z = 1)
crosses first, well before the filter's sign-alternating mode. The default cutoff, 10 Hz, is a
factor 2 below the mismatched edge, not 3.5.

Not measured here: `joint_stiffness` is predicted (pp at 1 ms on the elastic 2R is stable above
about 5.9e6 N·m/rad, where the rotor follows the link) but springs that stiff need more physics
substeps than the preset's RK4 × 2 can integrate (ω h ≈ 3), so no bracket is given. pd, pp, lqr
and pp_dr have no velocity-cutoff edge between 0.5 and 1000 Hz on the 2R (a marked "no boundary in
range" result).
"""
