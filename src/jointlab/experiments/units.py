"""The one unit rule for the report's numbers: how every gain it prints maps to SI.

The rule
--------
The report's time unit is the **millisecond**: its glossary gives velocities in rad/ms and
accelerations in rad/ms², Table 1 has dt = 1 and T = 2000, and eq. 27's ``i`` counts 1 ms steps.
Lengths are in m and masses in kg (Table 1). A number the report prints is mapped to SI by its
time dimension alone, one factor of 10³ per 1/ms:

=====================  ===============================  ==========================
report quantity        report unit                      SI factor
=====================  ===============================  ==========================
poles p, γ             1/ms                             × 1e3 → 1/s
φ (boundary layer)     rad/ms (S = γe + ė)              × 1e3 → rad/s
FBL K_p                1/ms² (ë + K_d ė + K_p e = 0)    × 1e6 → 1/s²
FBL K_d                1/ms                             × 1e3 → 1/s
PD K_p                 torque/rad                       × :data:`TORQUE` → N·m/rad
PD K_d                 torque·ms/rad                    × :data:`TORQUE` × 1e-3 → N·m·s/rad
K_s                    torque                           × :data:`TORQUE` → N·m
Q on (q_m, q̇_m)        1/rad², ms²/rad²                 × (1, 1, 1e-6, 1e-6)
R on τ_m               1/torque²                        × 1/TORQUE²
=====================  ===============================  ==========================

Torque: the report states no torque unit. The rule **assumes the one its time unit implies**,
kg·m²·ms⁻² = 1e6 N·m (:data:`TORQUE`), the unit in which eq. 1's M q̈ holds with q̈ in rad/ms².
The authors' code contradicts it: its g0 = 0.00981 is 9.81 m/s² divided by 1e3, not 1e6, so its
gravity and friction torques are in 1e3 N·m while its M q̈ is in 1e6 N·m. A gain that carries a
torque (PD's K_p and K_d, K_s, R) therefore has no SI value both readings share;
:data:`TORQUE_ALTERNATIVE` is the other reading, and a claim that turns on such a gain's size
says which it used.

Table 1's F_v = 1 is an arm parameter, not a gain: by :data:`TORQUE` it would be 1e3 N·m·s/rad;
jointlab's arm keeps 1 N·m·s/rad, the number read in SI, which is also what
:data:`TORQUE_ALTERNATIVE` gives (torque·ms/rad × 1e3 N·m × 1e-3 s).

Where the report's gains go
---------------------------
Every gain the report gives is in :data:`REPORT_GAINS` with its origin (table, equation, or the
authors' code where the report's table disagrees with it) and its SI value by this rule. The
shipped experiment files cite this module in their header; each gain there states the report's
number, this rule's SI value, and what the file runs. Where the rule's value cannot run on a 1 ms
loop (it leaves the bounded region within a few steps, measured by the reproduction), or not within
the default plant's integration bound (fbl's: 2.3e-5 rad from DOP853 under mismatch), the file
runs a stated substitute and no verdict on a time the report states rests on the substitute: those
claims (C1, C4) are judged at the rule's values in extra runs. No controller is retuned to a
time the report states.

Examples
--------
>>> si_rate(1.0)          # φ = 1 rad/ms
1000.0
>>> si_poles((-0.5, -0.4))
(-500.0, -400.0)
>>> REPORT_GAINS["fbl_code"].si
(50000.0, 1000.0)
"""

from __future__ import annotations

from dataclasses import dataclass

#: The report's time unit [s].
TIME_UNIT = 1e-3
#: One 1/ms in 1/s.
PER_MS = 1e3
#: The torque unit the rule assumes [N·m]: kg·m²/ms², implied by the millisecond.
TORQUE = 1e6
#: The torque unit the authors' gravity and friction imply [N·m] (g0 = 0.00981, F_v = 1): the
#: contradicting reading, stated beside the rule's where a claim depends on it.
TORQUE_ALTERNATIVE = 1e3


def si_rate(value: float) -> float:
    """A rate in 1/ms (a pole, γ, an FBL K_d, φ in rad/ms) in 1/s (rad/s) [× 1e3]."""
    return float(value) * PER_MS


def si_rate2(value: float) -> float:
    """A rate squared in 1/ms² (FBL K_p) in 1/s² [× 1e6]."""
    return float(value) * PER_MS**2


def si_poles(poles) -> tuple[float, ...]:
    """Poles in 1/ms to 1/s (real poles; the report prints no complex ones)."""
    return tuple(si_rate(p) for p in poles)


def si_pd(kp: float, kd: float, *, torque: float = TORQUE) -> tuple[float, float]:
    """PD gains (torque/rad, torque·ms/rad) in (N·m/rad, N·m·s/rad) for a torque unit [N·m]."""
    return float(kp) * torque, float(kd) * torque / PER_MS


@dataclass(frozen=True)
class ReportGain:
    """One gain set the report (or the authors' code) gives.

    Attributes:
        name: key in :data:`REPORT_GAINS`.
        controller: the jointlab controller type it belongs to.
        report: the numbers as printed, in the report's units.
        unit: the report's unit of each number.
        si: the numbers by this module's rule, in SI.
        si_unit: the SI unit.
        origin: where the numbers are printed.
    """

    name: str
    controller: str
    report: tuple[float, ...]
    unit: str
    si: tuple[float, ...]
    si_unit: str
    origin: str


def _gains() -> dict[str, ReportGain]:
    g = [
        ReportGain("fbl_table2", "fbl", (1.0, 3.0), "(1/ms², 1/ms)", (si_rate2(1.0), si_rate(3.0)), "(1/s², 1/s)",
                   "report Table 2, row FBL (K_p, K_d) = (1, 3)"),
        ReportGain("fbl_code", "fbl", (0.05, 1.0), "(1/ms², 1/ms)", (si_rate2(0.05), si_rate(1.0)), "(1/s², 1/s)",
                   "authors' script_exp/exp_main.m lines 71-72 (kp_fbl = 0.05, kd_fbl = 1); Table 2 prints this "
                   "pair on its PD row"),
        ReportGain("pd_table2", "pd", (0.05, 1.0), "(torque/rad, torque·ms/rad)", si_pd(0.05, 1.0),
                   "(N·m/rad, N·m·s/rad)", "report Table 2, row PD (K_p, K_d) = (0.05, 1)"),
        ReportGain("pd_code", "pd", (1.0, 3.0), "(torque/rad, torque·ms/rad)", si_pd(1.0, 3.0), "(N·m/rad, N·m·s/rad)",
                   "authors' exp_main.m lines 74-75 (kp_pd = 1, kd_pd = 3); Table 2 prints this pair on its FBL row"),
        ReportGain("pp", "pp", (-1.3, -1.5, -1.1, -1.8), "1/ms", si_poles((-1.3, -1.5, -1.1, -1.8)), "1/s",
                   "report Table 2, PP poles P"),
        ReportGain("pp_er", "pp_dr", (-0.5, -0.4, -0.2, -0.6), "1/ms", si_poles((-0.5, -0.4, -0.2, -0.6)), "1/s",
                   "report Table 2, PP_ER poles P"),
        ReportGain("pp_sm", "pp_sm", (-0.6, -0.3, -0.5, -0.3), "1/ms", si_poles((-0.6, -0.3, -0.5, -0.3)), "1/s",
                   "report Table 2, PP_SM poles P (the authors' code has -0.4 for the last)"),
        ReportGain("phi", "pp_sm", (1.0, 1.0), "rad/ms", (si_rate(1.0), si_rate(1.0)), "rad/s",
                   "report Table 2, PP_SM φ = (1, 1)"),
        ReportGain("lqr_weights", "lqr", (1.0, 2.0, 1.0, 1.0, 1.5, 1.0), "(Q, R) pairs, unit weights", (), "",
                   "report section 4.2: (Q, R) = (1, 2), (1, 1), (1.5, 1); no units and no matrix shape given, "
                   "so only their ratios carry: the files scale one base pair by them"),
    ]
    return {x.name: x for x in g}


#: Every gain set the report gives, by name, with its SI value by the rule.
REPORT_GAINS: dict[str, ReportGain] = _gains()
