"""The design cache (jointlab.control.cache): a design made before is read back bit for bit without
importing python-control; any change of input or library, a corrupt entry or a refused design
calls python-control again."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from jointlab.arm.params import ArmParams
from jointlab.control import cache
from jointlab.control.design import JointSpaceLinearModel, linear_model, lqr_gains, place_poles
from jointlab.errors import ConfigError

POLES = [-13.0, -15.0, -11.0, -18.0]


@pytest.fixture
def lin() -> JointSpaceLinearModel:
    return linear_model(ArmParams())


@pytest.fixture
def folder(tmp_path, monkeypatch) -> Path:
    out = tmp_path / "cache"
    monkeypatch.setenv(cache.CACHE_ENV, str(out))
    return out


def _entries(folder: Path) -> list[Path]:
    return sorted(folder.glob("*.npz")) if folder.is_dir() else []


@pytest.mark.parametrize("per_joint", [True, False])
@pytest.mark.parametrize("discrete", [False, True])
def test_a_hit_is_the_computed_design_bit_for_bit(lin, folder, monkeypatch, per_joint, discrete):
    first = place_poles(lin, POLES, per_joint=per_joint, discrete=discrete)
    written = _entries(folder)
    assert written, "a design was not stored"
    second = place_poles(lin, POLES, per_joint=per_joint, discrete=discrete)
    assert _entries(folder) == written  # no new entry: it was a hit
    monkeypatch.setenv(cache.CACHE_ENV, "")
    fresh = place_poles(lin, POLES, per_joint=per_joint, discrete=discrete)
    assert first.K.tobytes() == second.K.tobytes() == fresh.K.tobytes()
    assert np.array_equal(second.poles, fresh.poles)
    requested = np.exp(np.array(POLES) * 1e-3) if discrete else np.array(POLES)
    assert_allclose(np.sort(second.poles.real), np.sort(requested), rtol=1e-9)


@pytest.mark.parametrize("discrete", [False, True])
def test_lqr_hit_is_bit_for_bit(lin, folder, monkeypatch, discrete):
    Q, R = [1e4, 1e4, 1.0, 1.0], 1e-2
    first = lqr_gains(lin, Q, R, discrete=discrete)
    second = lqr_gains(lin, Q, R, discrete=discrete)
    monkeypatch.setenv(cache.CACHE_ENV, "")
    fresh = lqr_gains(lin, Q, R, discrete=discrete)
    for d in (first, second):
        assert d.K.tobytes() == fresh.K.tobytes() and d.S.tobytes() == fresh.S.tobytes()
    # the read-back S still solves the Riccati equation of the model it was stored for
    if not discrete:
        S, A, B = second.S, lin.A, lin.B
        residual = A.T @ S + S @ A - S @ B @ np.linalg.solve(second.R, B.T @ S) + second.Q
        assert np.max(np.abs(residual)) <= 1e-8 * max(1.0, np.max(np.abs(S)))


def test_other_inputs_or_libraries_are_a_miss(lin, folder, monkeypatch):
    place_poles(lin, POLES)
    assert len(_entries(folder)) == 1
    other = place_poles(lin, [-13.0, -15.0, -11.0, -19.0])
    assert len(_entries(folder)) == 2
    assert_allclose(np.sort(other.poles.real), [-19.0, -15.0, -13.0, -11.0], rtol=1e-9)
    cache.library_versions.cache_clear()
    monkeypatch.setattr(cache, "library_versions", lambda: ("0.0.0", "0.0.0", "0.0.0"))
    place_poles(lin, POLES)
    assert len(_entries(folder)) == 3


@pytest.mark.parametrize("damage", ["garbage", "truncated", "empty", "other key"])
def test_a_damaged_entry_is_ignored_and_rewritten(lin, folder, damage):
    good = place_poles(lin, POLES)
    (entry,) = _entries(folder)
    raw = entry.read_bytes()
    if damage == "garbage":
        entry.write_bytes(b"\x00not an npz file" * 10)
    elif damage == "truncated":
        entry.write_bytes(raw[: len(raw) // 2])
    elif damage == "empty":
        entry.write_bytes(b"")
    else:  # a valid entry of another design, under this design's name
        place_poles(lin, [-1.0, -2.0, -3.0, -4.0])
        (other,) = [p for p in _entries(folder) if p != entry]
        entry.write_bytes(other.read_bytes())
    again = place_poles(lin, POLES)
    assert again.K.tobytes() == good.K.tobytes()
    assert entry.read_bytes() == raw  # rewritten whole


def test_cache_off_writes_nothing(lin, tmp_path, monkeypatch):
    monkeypatch.setenv(cache.CACHE_ENV, "")
    monkeypatch.chdir(tmp_path)
    place_poles(lin, POLES)
    assert cache.cache_dir() is None and list(tmp_path.iterdir()) == []


def test_an_unwritable_cache_folder_leaves_the_design_uncached(lin, tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv(cache.CACHE_ENV, str(blocker / "designs"))
    design = place_poles(lin, POLES)
    assert_allclose(np.sort(design.poles.real), np.sort(POLES), rtol=1e-9)
    assert blocker.read_text() == "not a folder"


def test_a_refused_design_is_refused_again(lin, folder):
    b = lin.B.copy()
    b[:, 1] = 0.0
    broken = JointSpaceLinearModel(A=lin.A, B=b, M_m=lin.M_m, F_m=lin.F_m, gear_ratios=lin.gear_ratios)
    for _ in range(2):
        with pytest.raises(ConfigError, match="not controllable"):
            place_poles(broken, POLES, per_joint=False)
    assert _entries(folder) == []
    # python-control returns a gain for weights that leave q_m free; jointlab's stability check
    # refuses it, from a fresh design and from the stored one alike
    for _ in range(2):
        with pytest.raises(ConfigError, match="not asymptotically stable"):
            lqr_gains(lin, [0.0, 0.0, 1.0, 1.0], 1.0)


_PROBE = """
import json, sys
from jointlab.arm.params import ArmParams
from jointlab.control.design import linear_model, place_poles
d = place_poles(linear_model(ArmParams()), [-13.0, -15.0, -11.0, -18.0], discrete=True)
print(json.dumps({"control": "control" in sys.modules, "K": d.K.tobytes().hex()}))
"""


def test_a_second_process_places_the_poles_without_importing_python_control(folder):
    env = {**os.environ, cache.CACHE_ENV: str(folder)}
    runs = [json.loads(subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, env=env,
                                      check=True).stdout.strip().splitlines()[-1]) for _ in range(2)]
    assert runs[0]["control"] is True, "the first design must call python-control"
    assert runs[1]["control"] is False, "a cached design imported python-control"
    assert runs[0]["K"] == runs[1]["K"]


def test_the_cache_keeps_at_most_max_entries(lin, folder, monkeypatch):
    monkeypatch.setattr(cache, "MAX_ENTRIES", 4)
    first = [-1.0, -2.0, -3.0, -4.0]
    place_poles(lin, first)
    (oldest,) = _entries(folder)
    os.utime(oldest, (1.0, 1.0))  # written long ago
    for k in range(4):
        place_poles(lin, [-1.0, -2.0, -3.0, -5.0 - k])
    kept = _entries(folder)
    assert len(kept) == 3 and oldest not in kept  # 5 > 4: pruned to 3/4 of 4, the oldest first
    again = place_poles(lin, first)  # a pruned design is a miss, designed again
    assert_allclose(np.sort(again.poles.real), np.sort(first), rtol=1e-9)


def test_the_default_folder_is_the_users_cache_folder(monkeypatch, tmp_path):
    monkeypatch.delenv(cache.CACHE_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    folder = cache.cache_dir()
    if sys.platform.startswith("linux"):
        assert folder == tmp_path / "xdg" / "jointlab" / "designs"
    assert folder is not None and folder.name == "designs"
