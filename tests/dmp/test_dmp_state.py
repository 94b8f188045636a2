"""Fitted DMPs saved as state and rebuilt plan exactly as the originals."""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from demoskill.dmp import (
    DMP,
    ComponentwiseQuaternionDMP,
    LogQuaternionDMP,
    PoseDMP,
    QuaternionDMP,
)
from demoskill.dmp.state import dmp_from_state, dmp_to_state
from demoskill.exceptions import DMPError


def _pose_demo(n: int = 40) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 2.0, n)
    s = t / t[-1]
    positions = np.column_stack([0.3 * s, 0.1 * np.sin(np.pi * s), 0.2 - 0.1 * s**2])
    quaternions = Rotation.from_rotvec(np.column_stack([0.4 * s, 0.1 * s, -0.2 * s])).as_quat()
    gripper = (s > 0.6).astype(float)
    return t, np.column_stack([positions, quaternions, gripper])


@functools.cache
def _fitted() -> tuple[object, ...]:
    """Fitted once for all tests (they only read them)."""
    t, values = _pose_demo()
    return (
        DMP().fit(t, values[:, :3]),
        DMP(basis="rbf", n_basis=12).fit([t, t[:30]], [values[:, :3], values[:30, :3]]),
        QuaternionDMP().fit(t, values[:, 3:7]),
        ComponentwiseQuaternionDMP().fit(t, values[:, 3:7]),
        PoseDMP(position_extent=0.8).fit(t, values),
        PoseDMP(orientation="componentwise").fit(t, values[:, :7]),
        LogQuaternionDMP().fit([t, t[:30]], [values[:, 3:7], values[:30, 3:7]]),
        PoseDMP(orientation="quaternion").fit(t, values),
    )


@pytest.mark.parametrize("index", range(8))
def test_rebuilt_dmp_plans_bit_for_bit(index: int) -> None:
    dmp = _fitted()[index]
    meta, arrays = dmp_to_state(dmp)
    # what a task file does: JSON for the description, arrays as they are
    rebuilt = dmp_from_state(json.loads(json.dumps(meta)), dict(arrays))
    assert type(rebuilt) is type(dmp)
    start = np.asarray(dmp.start_, dtype=float)
    goal = np.asarray(dmp.goal_, dtype=float).copy()
    if goal.shape[0] in (3, 7, 8):
        goal[:3] += [0.05, -0.02, 0.01]  # a moved goal, not only the demonstrated one
    a = dmp.plan(start=start, goal=goal, dt=0.05)
    b = rebuilt.plan(start=start, goal=goal, dt=0.05)
    np.testing.assert_array_equal(a.times, b.times)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(rebuilt.weights_, dmp.weights_)


def test_arrays_are_named_by_path() -> None:
    meta, arrays = dmp_to_state(_fitted()[4])
    assert meta["class"] == "PoseDMP"
    assert "position_dmp_/_weights" in arrays and "gripper_dmp_/goal_" in arrays
    assert meta["values"]["channels_"] == {"tuple": list(_fitted()[4].channels_)}


def test_unsupported_values_and_bad_states_are_errors() -> None:
    t, values = _pose_demo()
    dmp = DMP().fit(t, values[:, :3])
    dmp.extra_ = {"a": 1}
    with pytest.raises(DMPError, match="extra_"):
        dmp_to_state(dmp)
    meta, arrays = dmp_to_state(_fitted()[0])
    with pytest.raises(DMPError, match="lacks array"):
        dmp_from_state(meta, {})
    with pytest.raises(DMPError, match="unknown DMP class"):
        dmp_from_state({**meta, "class": "Spline"}, arrays)
    with pytest.raises(DMPError, match="not a valid DMP state"):
        dmp_from_state({"class": "DMP"}, arrays)
