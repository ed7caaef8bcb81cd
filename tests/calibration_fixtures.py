"""The module-scoped fixtures of the calibration tests (tests/test_identify.py,
tests/test_calibrate_robot.py): one calibration file loaded and calibrated once per module."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from jointlab.studies.calibration import calibrate, load_calibration


def calibration_fixtures(path: Path):
    """The fixtures ``cfg`` (the calibration file ``path``, with no URDF to write) and ``result``
    (its calibration), module-scoped; assign them as ``cfg, result = calibration_fixtures(CAL)``."""

    @pytest.fixture(scope="module")
    def cfg():
        return dataclasses.replace(load_calibration(path), urdf=None)

    @pytest.fixture(scope="module")
    def result(cfg):
        return calibrate(cfg)

    return cfg, result
