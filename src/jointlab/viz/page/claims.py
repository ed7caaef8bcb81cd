"""The light claims of a plain run folder (``jointlab report --claims``): each claim of
:mod:`jointlab.experiments.claims` judged on the runs the folder holds, where that is possible
without simulating anything.

A claim needs the experiments and runs it names (``regulation``'s ``pd``, ...) as ``jointlab
reproduce`` lays them out (one sub-folder per experiment, one CSV per run). A claim whose runs are
not in the folder, that needs extra simulations (a longer run, a gain series), the controller
model or a field a run's CSV does not hold, is listed as *not computable here*, with why; one
whose arithmetic fails on the runs present is "not decidable", as in ``reproduce``. The result is
``DIR/claims-light.json``, which the page shows as its findings table when ``DIR/claims.json``
(the full records of ``reproduce``) is absent.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterator, Mapping

from jointlab.errors import ConfigError

#: The file ``jointlab report --claims`` writes.
LIGHT = "claims-light.json"


class NotComputableHere(Exception):
    """What a claim needs is not in the folder (a run, an extra simulation, the controller model)."""


class _Run:
    def __init__(self, data: Any):
        self.trajectory = data
        self.label = data.name

    def __getattr__(self, name: str) -> Any:
        raise NotComputableHere(f"needs the run's {name} (only its logged series are in the folder)")


class _Result:
    def __init__(self, name: str, runs: dict[str, Any]):
        self.name, self._runs, self._experiment = name, runs, None

    def by_label(self) -> dict[str, _Run]:
        return _Labels(self.name, {k: _Run(v) for k, v in self._runs.items()})

    @property
    def runs(self) -> list[_Run]:
        return list(self.by_label().values())

    @property
    def experiment(self):
        if self._experiment is None:
            from jointlab.experiments.files import load_experiment
            from jointlab.paths import shipped

            path = shipped("experiments") / f"{self.name}.toml"
            if not path.is_file():
                raise NotComputableHere(f"no shipped experiment file {self.name}.toml")
            self._experiment = load_experiment(path)
        return self._experiment

    @property
    def model(self):
        raise NotComputableHere("needs the controller's model (built by reproduce, not stored in the folder)")

    @property
    def mismatch_info(self):
        raise NotComputableHere("needs the mismatch draw's record")


class _Labels(dict):
    def __init__(self, exp: str, runs: dict[str, _Run]):
        super().__init__(runs)
        self.exp = exp

    def __missing__(self, label: str):
        raise NotComputableHere(f"no run {label!r} in the folder's {self.exp}/")


class _Results(Mapping):
    def __init__(self, results: dict[str, _Result]):
        self._results = results

    def __getitem__(self, exp: str) -> _Result:
        if exp not in self._results:
            raise NotComputableHere(f"no {exp}/ experiment folder here")
        return self._results[exp]

    def __iter__(self) -> Iterator[str]:
        return iter(self._results)

    def __len__(self) -> int:
        return len(self._results)


def _load(root: Path, exp_dirs: list[Path]) -> dict[str, _Result]:
    from jointlab.io.runs import load_experiment

    out = {}
    for exp_dir in exp_dirs:
        try:
            out[exp_dir.name] = _Result(exp_dir.name, load_experiment(exp_dir))
        except (ConfigError, OSError, ValueError):
            continue  # a folder whose runs cannot be read: its claims are not computable here
    return out


def light_claims(root: Path, exp_dirs: list[Path]) -> dict[str, Any]:
    """The light claims of ``root`` (see the module's docstring) as the data of ``claims-light.json``."""
    from jointlab.experiments.claims import CLAIMS, Context
    from jointlab.experiments.claims.common import LABELS, plain

    class _Context(Context):
        def once(self, key, make):
            raise NotComputableHere(f"needs extra simulations ({key}) beyond the folder's runs")

    ctx = _Context(_Results(_load(root, exp_dirs)))
    claims, missing = [], []
    for spec in CLAIMS:
        base = {"id": spec.id, "quote": spec.quote, "claim": spec.claim, "kind": spec.kind}
        try:
            fields = spec.judge(ctx)
        except NotComputableHere as exc:
            missing.append({**base, "why": str(exc)})
            continue
        except (AttributeError, KeyError) as exc:
            missing.append({**base, "why": f"needs data the folder's runs do not hold ({type(exc).__name__}: {exc})"})
            continue
        except Exception as exc:  # noqa: BLE001  - a claim whose figure fails is a marked record, as in reproduce
            fields = {"measured": {}, "threshold": "", "threshold_why": "", "verdict": "not decidable",
                      "why": f"its figure could not be computed: {type(exc).__name__}: {exc}", "gains": "", "figure": ""}
        if fields.get("verdict") not in LABELS:
            fields = {**fields, "verdict": "not decidable"}
        claims.append(plain({**base, **{k: v for k, v in fields.items() if k != "margin"}}))
    counts = {label: sum(c["verdict"] == label for c in claims) for label in LABELS}
    return {"source": "jointlab report --claims: the claims computable from this folder's runs, without new simulations",
            "counts": counts, "claims": claims, "not_computable": missing}
