"""The benchmark's targets: each a ratio measured beside its baseline, met or marked missed.

Every target of the suite is one :class:`Target` row of the report (``benchmarks.json`` key
``"targets"``): what was measured, against which baseline, the ratio and the bound it must meet,
and, for a missed target, the profile of where the time goes. :data:`TARGET_IDS` lists every row
the suite must carry; a test checks the JSON against it (it times nothing).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

#: Controllers whose loop overhead must stay within 1.0 raw Euler step, and the model-based ones
#: (or with pp_dr's disturbance term) within 2.0.
LOOP_LIGHT = ("pd", "pid", "pp", "lqr", "pp_sm (no d)")
LOOP_HEAVY = ("fbl", "pd_g", "pp_dr", "pp_sm")
LOOP_ARMS = ("2R", "7R")

#: The batched throughput targets: nsim, and the controllers held to 0.8× or 0.4× raw.
BATCH_NSIM = 256
BATCH_LIGHT = ("pd", "pid", "pp", "lqr", "pp_sm (no d)")
BATCH_HEAVY = ("fbl", "pd_g", "pp_dr", "pp_sm")


def _loop_ids() -> list[str]:
    return [f"loop.{arm}.{c}" for arm in LOOP_ARMS for c in LOOP_LIGHT + LOOP_HEAVY]


#: Every target row a full ``jointlab bench`` run must carry.
TARGET_IDS: tuple[str, ...] = (
    "cli.help",
    "cli.missing_file",
    "cli.malformed_file",
    "job.reproduce_no_video",
    "job.video_fps",
    "page.write",
    "page.plots_cpu",
    "page.browser_cpu",
    *_loop_ids(),
    "run.period.pp",
    "run.period.fbl",
    *[f"batch.{c}" for c in BATCH_LIGHT + BATCH_HEAVY],
    "peer.rtb.pd_g",
    "peer.drake.pd_g",
    "peer.drake.fbl",
    "boundaries",
)


@dataclass
class Target:
    """One target row.

    Attributes:
        id: stable identifier (one of :data:`TARGET_IDS`).
        goal: the target in words, e.g. ``"jointlab --help ≤ 1.5× python -c 'import mujoco'"``.
        value: the measured ratio (NaN when the case could not run; then ``met`` is False).
        limit: the bound on ``value``. sense: ``"<="`` (value must not exceed it) or ``">="``.
        measured, baseline: what was timed on each side, with units (free-form figures).
        met: whether value satisfies the bound.
        profile: for a missed target, where the time goes (a short text); else None.
        note: anything else (the machine, why a case was skipped).
    """

    id: str
    goal: str
    value: float
    limit: float
    sense: str = "<="
    measured: dict[str, Any] = field(default_factory=dict)
    baseline: dict[str, Any] = field(default_factory=dict)
    met: bool = False
    profile: str | None = None
    note: str = ""

    def __post_init__(self) -> None:
        if self.sense not in ("<=", ">="):
            raise ValueError(f"sense: expected '<=' or '>=', got {self.sense!r}")
        v = float(self.value)
        self.value = v
        self.met = math.isfinite(v) and (v <= self.limit if self.sense == "<=" else v >= self.limit)

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["value"] = None if not math.isfinite(self.value) else self.value
        return out

    @property
    def verdict(self) -> str:
        return "met" if self.met else "missed"


def target(id: str, goal: str, value: float, limit: float, *, sense: str = "<=", measured: dict | None = None,
           baseline: dict | None = None, profile: str | None = None, note: str = "") -> Target:
    """A :class:`Target`, its ``met`` judged from value and limit; a profile is kept only when missed."""
    row = Target(id, goal, value, limit, sense, measured or {}, baseline or {}, note=note)
    row.profile = None if row.met else (profile or "no profile taken")
    return row


def missing(rows: list[dict]) -> list[str]:
    """The target ids of :data:`TARGET_IDS` absent from ``rows`` (dicts from ``Target.to_dict``)."""
    have = {r.get("id") for r in rows}
    return [i for i in TARGET_IDS if i not in have]
