"""Closed-loop simulation: references, the one control loop (single and batched drivers), metrics.

The entry point is :func:`simulate` (:mod:`jointlab.sim.entry`; the module is not named after the function, which it would shadow), which returns
:class:`Runs` (:mod:`jointlab.sim.runs`): one result with a batch axis, whose members are
:class:`Trajectory` records. They are imported on first use, so that ``jointlab.sim.references``
and ``jointlab.sim.metrics`` stay light.
"""

from __future__ import annotations

from typing import Any

_LAZY = {"simulate": "jointlab.sim.entry", "Runs": "jointlab.sim.runs", "RunSummary": "jointlab.sim.runs",
         "Trajectory": "jointlab.sim.loop"}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'jointlab.sim' has no attribute {name!r}")
