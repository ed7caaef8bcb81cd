"""The boundaries file kind (``jointlab boundaries``), composed from the shared sections: each row
names a base experiment file, one of its controllers, a feature and the range searched, with
optional ``[plant]`` keys (the shared :class:`~jointlab.schema.sections.PlantTable`) and gains over
the base file's. The feature's name is checked against :data:`jointlab.analysis.boundaries.FEATURES`
(read when a file is validated, so importing the schema stays light)."""

from __future__ import annotations

from typing import Annotated, Any, Optional

from pydantic import BeforeValidator, Field, model_validator

from jointlab.schema.core import Doc, FilePath, Name, Number, Numbers, Section, Text, fail, non_empty, shown
from jointlab.schema.sections import MAX_DURATION, PlantTable

#: Most rows of a boundaries file.
MAX_ROWS = 1000


def _feature(value: Any) -> str:
    from jointlab.analysis.boundaries import FEATURES

    if not isinstance(value, str) or value not in FEATURES:
        fail(f"unknown feature {shown(value)}; expected one of: {', '.join(FEATURES)}")
    return value


def _gains(value: Any) -> dict:
    if not isinstance(value, dict):
        fail(f"expected a table of gains, got {shown(value)}")
    return value


Feature = Annotated[str, BeforeValidator(_feature), Doc("feature name", "", "delay_periods, control_period, gain_scale, "
                                                         "joint_stiffness, velocity_cutoff_hz, acceleration_cutoff_hz")]


class BoundaryRow(Section):
    """One row: a controller of a base experiment, the feature varied and its search range."""

    TABLE = "a table with experiment, controller, feature, lo and hi"
    experiment: FilePath(what="a path to an experiment file", missing="experiment file") = Field(
        description="the base experiment file (arm or robot, mismatch, plant, constant reference), relative to the file")
    controller: Name = Field(description="the label of one of its [[controllers]]")
    feature: Feature = Field(description="what is varied (docs/boundaries.md)")
    lo: Number(ge=0) = Field(description="the search range's low end, in the feature's unit (> 0 unless a delay)")
    hi: Number(gt=0) = Field(description="its high end (> lo)")
    arm: Optional[Name] = Field(None, description="the arm's label in the table (default the robot's model name or nR)")
    q_d: Optional[Numbers(unit="rad")] = Field(None, description="the pose regulated to [rad] (default the base file's constant reference)")
    gains: Optional[Annotated[dict, BeforeValidator(_gains), Doc("table of gains")]] = Field(
        None, description="gains over the base controller's (checked by its Gains)")
    plant: Optional[PlantTable] = Field(None, description="[plant] keys over the base file's")
    duration: Optional[Number(gt=0, le=MAX_DURATION, unit="s")] = Field(None, description="each trial's run [s] (default the file's)")

    @model_validator(mode="after")
    def _range(self) -> "BoundaryRow":
        from jointlab.analysis.boundaries import FEATURES

        f = FEATURES[self.feature]
        for key in ("lo", "hi"):
            v = getattr(self, key)
            if f.integer and not float(v).is_integer():
                fail(f"expected a whole number of {f.unit} for {self.feature}, got {shown(v)}", key=key)
            if not f.integer and v == 0:
                fail(f"expected a value > 0 {f.unit} for {self.feature} (the search is geometric), got {shown(v)}", key=key)
        if self.hi <= self.lo:
            fail(f"expected hi > lo = {self.lo:g}, got {shown(self.hi)}", key="hi")
        return self


def _rows(value: Any) -> Any:
    return non_empty(value, "a non-empty array of tables ([[rows]])", most=MAX_ROWS, of="rows")


class BoundariesFile(Section):
    """Stability boundaries: rows predicted on the linear sampled-data model and bracketed on
    MuJoCo by a batched bisection (``jointlab boundaries``, docs/boundaries.md)."""

    name: Name = Field(description="the study's name")
    description: Text = Field("", description="one line")
    duration: Number(gt=0, le=MAX_DURATION, unit="s") = Field(3.0, description="each trial's run [s] (at least 200 control periods)")
    perturbation: Number(gt=0, le=0.5, unit="rad") = Field(0.02, description="each trial starts this far from its rest point, every joint [rad]")
    rel_tol: Number(gt=0, le=0.5) = Field(0.02, description="the measured bracket's relative width (delays: adjacent whole numbers)")
    rows: Annotated[tuple[BoundaryRow, ...], BeforeValidator(_rows)] = Field(description="the rows")


__all__ = ["BoundariesFile", "BoundaryRow", "MAX_ROWS"]
