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
    with pytest.raises(DMPError, match="array '_weights' is missing"):
        dmp_from_state(meta, {})
    with pytest.raises(DMPError, match="unknown DMP class"):
        dmp_from_state({**meta, "class": "Spline"}, arrays)
    with pytest.raises(DMPError, match="field 'values' is missing"):
        dmp_from_state({"class": "DMP"}, arrays)


def test_an_unfitted_dmp_state_reads_back_unfitted() -> None:
    meta, arrays = dmp_to_state(PoseDMP(orientation="quaternion", n_basis=9))
    rebuilt = dmp_from_state(json.loads(json.dumps(meta)), arrays)
    assert vars(rebuilt) == vars(PoseDMP(orientation="quaternion", n_basis=9))
    with pytest.raises(DMPError, match=r"field 'values\.alpha_' is not a field of an unfitted"):
        dmp_from_state({**meta, "values": {**meta["values"], "alpha_": 1.0}}, arrays)


def _edit_values(meta: dict, path: tuple[str, ...], key: str, value: object) -> dict:
    """``meta`` with ``values[key]`` of the part at ``path`` (children names) replaced."""
    meta = json.loads(json.dumps(meta))
    part = meta
    for child in path:
        part = part["children"][child]
    part["values"][key] = value
    return meta


def _scaled(arrays: dict, key: str, factor: float, index: tuple = ()) -> dict:
    out = {k: a.copy() for k, a in arrays.items()}
    out[key][index] *= factor
    return out


#: An edit of a fitted PoseDMP's state (values at a part, or arrays) and the error it must give.
STATE_EDITS = {
    "nan weight": (
        None,
        lambda a: _scaled(a, "position_dmp_/_weights", np.nan, (0, 1)),
        r"array 'position_dmp_/_weights' holds values that are not finite",
    ),
    "zero duration": (
        (("position_dmp_",), "tau_", 0),
        None,
        r"field 'children\.position_dmp_\.values\.tau_' is 0\.0; expected a number > 0",
    ),
    "negative time step": (
        (("position_dmp_",), "dt_", -5),
        None,
        r"field 'children\.position_dmp_\.values\.dt_' is -5\.0; expected a number > 0",
    ),
    "duration not tau": (
        (("gripper_dmp_",), "duration_", 1.5),
        None,
        r"field 'children\.gripper_dmp_\.values\.duration_' is 1\.5; tau_ 2\.0 makes it 2\.0",
    ),
    "string stiffness": (
        (("orientation_dmp_",), "stiffness", "zz"),
        None,
        r"field 'children\.orientation_dmp_\.values\.stiffness' has type string",
    ),
    "alpha not from convergence": (
        (("position_dmp_",), "alpha_", 3.5),
        None,
        r"'children\.position_dmp_\.values\.alpha_' is 3\.5; -ln\(1 - convergence\) with "
        r"convergence 0\.95 makes it 2\.9957",
    ),
    "stiffness the damping does not fit": (
        (("position_dmp_",), "stiffness", 10**30),
        None,
        r"'children\.position_dmp_\.values\.damping_' is 20\.0; 2 sqrt\(stiffness 1e\+30\) makes "
        r"it 2000000000000000\.0",
    ),
    "convergence of 1": (
        ((), "convergence", 1),
        None,
        r"'values\.convergence' is 1\.0; .*\(0, 1\)",
    ),
    "basis count not the weights'": (
        (("orientation_dmp_",), "n_basis_", 10**30),
        None,
        r"'children\.orientation_dmp_\.values\.n_basis_' is 1000000000\.\.\.\(31 digits\)",
    ),
    "more basis functions than weights": (
        (("gripper_dmp_",), "n_basis_", 99),
        None,
        r"'children\.gripper_dmp_\.values\.n_basis_' is 99; array 'gripper_dmp_/_weights' "
        r"has \d+ rows",
    ),
    "dimensions not the weights'": (
        (("gripper_dmp_",), "n_dims_", 2),
        None,
        r"'children\.gripper_dmp_\.values\.n_dims_' is 2; array 'gripper_dmp_/_weights' has 1 col",
    ),
    "goal not a unit quaternion": (
        None,
        lambda a: _scaled(a, "orientation_dmp_/goal_", 1.01),
        r"array 'orientation_dmp_/goal_' is not a unit quaternion x y z w \(norm 1\.01\)",
    ),
    "pose start not its parts'": (
        None,
        lambda a: _scaled(a, "start_", 2.0, (2,)),  # z = 0.2
        r"array 'start_' differs from its parts'",
    ),
    "orientation class not the setting": (
        ((), "orientation", "quaternion"),
        None,
        r"field 'children\.orientation_dmp_\.class' is 'LogQuaternionDMP'; expected QuaternionDMP",
    ),
    "an attribute fit does not make": (
        (("position_dmp_",), "extra_", 1.0),
        None,
        r"'children\.position_dmp_\.values\.extra_' is not a field of a fitted DMP",
    ),
    "gripper range reversed": (
        ((), "gripper_range_", {"tuple": [1.0, 0.0]}),
        None,
        r"'values\.gripper_range_' is \[1\.0, 0\.0\]; expected \[low, high\]",
    ),
}


@pytest.mark.parametrize("case", list(STATE_EDITS))
def test_a_damaged_state_is_refused_by_its_field_without_planning(
    case: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    edit, change_arrays, message = STATE_EDITS[case]
    meta, arrays = dmp_to_state(_fitted()[4])
    meta = json.loads(json.dumps(meta))
    if edit is not None:
        meta = _edit_values(meta, *edit)
    if change_arrays is not None:
        arrays = change_arrays(arrays)

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("reading a DMP state planned a movement")

    for cls in (DMP, PoseDMP, LogQuaternionDMP, QuaternionDMP):
        monkeypatch.setattr(cls, "plan_batch", refuse)
    with pytest.raises(DMPError, match=message) as caught:
        dmp_from_state(meta, arrays)
    text = str(caught.value)
    assert text.startswith(("DMP state: field '", "the DMP's arrays: array '")), text
    assert "\n" not in text
