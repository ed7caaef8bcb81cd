"""Shared fixtures: the nominal 2R arm, its plant and model, and the experiment folder."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("MPLBACKEND", "Agg")

import pytest  # noqa: E402

from jointlab.model.pinocchio_model import ControllerModel  # noqa: E402
from jointlab.arm.params import ArmParams  # noqa: E402
from jointlab.plant.mujoco_plant import Plant  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
EXPERIMENTS = REPO / "experiments"


@pytest.fixture(scope="session", autouse=True)
def _design_cache(tmp_path_factory):
    """Designs are cached in a folder of the test session (inherited by the commands tests start),
    never in the user's cache folder; a JOINTLAB_CACHE_DIR already set is kept."""
    if "JOINTLAB_CACHE_DIR" not in os.environ:
        os.environ["JOINTLAB_CACHE_DIR"] = str(tmp_path_factory.mktemp("design-cache"))
    yield


@pytest.fixture
def arm() -> ArmParams:
    return ArmParams()


@pytest.fixture
def plant(arm) -> Plant:
    return Plant.from_params(arm)


@pytest.fixture
def model(arm) -> ControllerModel:
    return ControllerModel.from_params(arm)
