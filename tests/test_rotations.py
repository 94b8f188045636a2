"""Quaternion helpers against SciPy's rotations (an outside reference)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from demoskill.rotations import (
    make_quaternions_continuous,
    quaternion_conjugate,
    quaternion_exp,
    quaternion_log,
    quaternion_multiply,
    quaternion_wxyz_from_xyzw,
    quaternion_xyzw_from_wxyz,
    slerp_quaternions,
)


def test_product_matches_scipy_composition(rng):
    p = Rotation.random(50, random_state=rng.integers(1 << 31)).as_quat()
    q = Rotation.random(50, random_state=rng.integers(1 << 31)).as_quat()
    expected = (Rotation.from_quat(p) * Rotation.from_quat(q)).as_quat()
    got = quaternion_multiply(p, q)
    same = np.minimum(np.abs(got - expected).max(1), np.abs(got + expected).max(1))
    assert same.max() < 1e-12


def test_log_is_half_rotation_vector_and_exp_inverts_it(rng):
    q = Rotation.random(50, random_state=rng.integers(1 << 31)).as_quat()
    q[q[:, 3] < 0] *= -1  # the log map's principal branch has w >= 0
    r = quaternion_log(q)
    np.testing.assert_allclose(2 * r, Rotation.from_quat(q).as_rotvec(), atol=1e-12)
    np.testing.assert_allclose(quaternion_exp(r), q, atol=1e-12)


def test_conjugate_is_inverse(rng):
    q = Rotation.random(10, random_state=rng.integers(1 << 31)).as_quat()
    identity = quaternion_multiply(q, quaternion_conjugate(q))
    np.testing.assert_allclose(identity, np.tile([0, 0, 0, 1.0], (10, 1)), atol=1e-12)


def test_order_conversions_are_inverse():
    q = np.array([0.1, 0.2, 0.3, 0.9])
    np.testing.assert_array_equal(quaternion_wxyz_from_xyzw(q), [0.9, 0.1, 0.2, 0.3])
    np.testing.assert_array_equal(quaternion_xyzw_from_wxyz(quaternion_wxyz_from_xyzw(q)), q)


def test_continuity_removes_sign_flips(rng):
    angles = np.linspace(0, 2.5, 40)
    q = Rotation.from_euler("z", angles[:, None]).as_quat()
    flipped = q * np.where(rng.random(40) < 0.5, -1.0, 1.0)[:, None]
    fixed = make_quaternions_continuous(flipped)
    assert np.all(np.sum(fixed[1:] * fixed[:-1], axis=1) > 0)
    assert np.allclose(np.abs(np.sum(fixed * q, axis=1)), 1.0)


def test_slerp_short_way_and_unit_norm():
    # Two samples 20 degrees apart about z, the second stored with the opposite sign.
    q0 = Rotation.from_euler("z", [0.0]).as_quat()
    q1 = -Rotation.from_euler("z", [np.deg2rad(20)]).as_quat()
    out = slerp_quaternions(np.array([0.0, 1.0]), np.stack([q0, q1]), np.linspace(0, 1, 11))
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-12)
    angles = Rotation.from_quat(out).as_euler("xyz")[:, 2]
    np.testing.assert_allclose(angles, np.deg2rad(np.linspace(0, 20, 11)), atol=1e-12)
