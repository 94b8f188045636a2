"""Orientations as rotation vectors in the tangent space at a goal, with their time derivatives.

A unit quaternion near a goal ``g`` is written ``q = exp(φ / 2) ⊗ g`` with ``φ`` the rotation
vector (world frame) from ``g`` to ``q``; ``φ = 0`` is the goal and ``‖φ‖`` the angle to it. Its
world-frame angular velocity is ``ω = J_l(φ) φ̇`` with the left Jacobian of SO(3)

.. math::

    J_l(\\varphi) = I + a(\\theta) [\\varphi]_\\times + b(\\theta) [\\varphi]_\\times^2, \\quad
    a = \\frac{1 - \\cos\\theta}{\\theta^2}, \\quad b = \\frac{\\theta - \\sin\\theta}{\\theta^3},
    \\quad \\theta = \\lVert\\varphi\\rVert

and ``ω̇ = J_l φ̈ + J̇_l φ̇``. Then ``q̇ = ½ ω ⊗ q`` and ``q̈ = ½ (ω̇ ⊗ q + ω ⊗ q̇)``. Below
:data:`SERIES_ANGLE` the coefficients are their Taylor series (the closed forms cancel).
"""

from __future__ import annotations

import numpy as np

from demoskill.rotations import (
    make_quaternions_continuous,
    quaternion_conjugate,
    quaternion_exp,
    quaternion_log,
    quaternion_multiply,
)

#: Angle (rad) below which the Jacobian's coefficients use their Taylor series.
SERIES_ANGLE = 0.05


def _coefficients(theta: np.ndarray) -> tuple[np.ndarray, ...]:
    """``a, b, a'/θ, b'/θ`` of :math:`J_l` at angles ``theta`` (any shape)."""
    t = np.asarray(theta, dtype=float)
    small = t < SERIES_ANGLE
    s = np.where(small, 1.0, t)  # safe angle for the closed forms
    t2 = t * t
    a = np.where(small, 0.5 - t2 / 24 + t2**2 / 720 - t2**3 / 40320, (1 - np.cos(s)) / s**2)
    b = np.where(small, 1 / 6 - t2 / 120 + t2**2 / 5040 - t2**3 / 362880, (s - np.sin(s)) / s**3)
    da = np.where(
        small,
        -1 / 12 + t2 / 180 - t2**2 / 6720,
        np.sin(s) / s**3 - 2 * (1 - np.cos(s)) / s**4,
    )
    db = np.where(
        small,
        -1 / 60 + t2 / 1260 - t2**2 / 60480,
        (1 - np.cos(s)) / s**4 - 3 * (s - np.sin(s)) / s**5,
    )
    return a, b, da, db


def left_jacobian(phi: np.ndarray) -> np.ndarray:
    """:math:`J_l(\\varphi)` ``(..., 3, 3)`` of rotation vectors ``(..., 3)``."""
    phi = np.asarray(phi, dtype=float)
    a, b, _, _ = _coefficients(np.linalg.norm(phi, axis=-1))
    cross = _skew(phi)
    return np.eye(3) + a[..., None, None] * cross + b[..., None, None] * (cross @ cross)


def angular_from_tangent(
    phi: np.ndarray, phi_dot: np.ndarray, phi_ddot: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World-frame ``ω`` and ``ω̇`` ``(..., 3)`` of ``exp(φ(t))`` from ``φ, φ̇, φ̈``."""
    a, b, da, db = _coefficients(np.linalg.norm(phi, axis=-1))
    a, b, da, db = (c[..., None] for c in (a, b, da, db))
    cross = np.cross(phi, phi_dot)
    double = np.cross(phi, cross)
    omega = phi_dot + a * cross + b * double
    along = np.sum(phi * phi_dot, axis=-1, keepdims=True)  # θ θ̇
    j_dot = da * along * cross + db * along * double + b * np.cross(phi_dot, cross)
    j_ddot = phi_ddot + a * np.cross(phi, phi_ddot) + b * np.cross(phi, np.cross(phi, phi_ddot))
    return omega, j_ddot + j_dot


def tangent_from_angular(
    phi: np.ndarray, omega: np.ndarray, omega_dot: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`angular_from_tangent`: ``φ̇ = J_l⁻¹ ω``, ``φ̈ = J_l⁻¹ (ω̇ - J̇_l φ̇)``."""
    jac = left_jacobian(phi)
    phi_dot = np.linalg.solve(jac, omega[..., None])[..., 0]
    _, drift = angular_from_tangent(phi, phi_dot, np.zeros_like(phi))
    phi_ddot = np.linalg.solve(jac, (omega_dot - drift)[..., None])[..., 0]
    return phi_dot, phi_ddot


def quaternions_from_tangent(
    phi: np.ndarray, phi_dot: np.ndarray, phi_ddot: np.ndarray, goal: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``q = exp(φ/2) ⊗ g``, ``q̇`` and ``q̈`` ``(..., 4)`` (x y z w) from tangent states."""
    q = quaternion_multiply(quaternion_exp(0.5 * phi), goal)
    omega, omega_dot = angular_from_tangent(phi, phi_dot, phi_ddot)
    q_dot = 0.5 * quaternion_multiply(_pure(omega), q)
    q_ddot = 0.5 * (
        quaternion_multiply(_pure(omega_dot), q) + quaternion_multiply(_pure(omega), q_dot)
    )
    return q, q_dot, q_ddot


def tangent_path(quaternions: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Rotation vectors ``(n, 3)`` from ``goal`` to each of ``quaternions`` ``(n, 4)``.

    The relative rotations ``q ⊗ ḡ`` are made sign-continuous from the goal backwards, so the
    path is continuous even where it turns more than π away from the goal (the short-way
    logarithm would jump there).
    """
    relative = quaternion_multiply(quaternions, quaternion_conjugate(goal)[None, :])
    backwards = make_quaternions_continuous(relative[::-1])
    if backwards[0, 3] < 0:
        backwards = -backwards
    return 2.0 * quaternion_log(backwards[::-1])


def rotation_vector_to(goal: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rotation vector ``(..., 3)`` from ``goal`` to ``q``, the short way (``|φ| <= π``)."""
    relative = quaternion_multiply(q, quaternion_conjugate(goal))
    relative = np.where(relative[..., 3:4] < 0, -relative, relative)
    return 2.0 * quaternion_log(relative)


def _skew(v: np.ndarray) -> np.ndarray:
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def _pure(v: np.ndarray) -> np.ndarray:
    return np.concatenate([v, np.zeros((*v.shape[:-1], 1))], axis=-1)
