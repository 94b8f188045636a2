"""Orientation DMP in the tangent space at the goal: the paper's linear DMP on a rotation vector.

The orientation is written relative to the goal, ``q = exp(φ / 2) ⊗ g`` (``φ`` the rotation
vector from ``g`` to ``q``, world frame; :mod:`demoskill.dmp.tangent`), and ``φ`` follows the
paper's DMP (Niekum et al. 2012, eqs. 1–3) with goal ``0``:

.. math::

    \\tau \\dot v = -K \\varphi - D v - K (0 - \\varphi_0) s + K f(s), \\qquad
    \\tau \\dot\\varphi = v

the formulation of Koutras and Doulgeri (2019) and of Abu-Dakka and Kyrki (2020), who write
the DMP in the tangent space of the goal through the logarithmic map. Every planned sample is a
unit quaternion, the goal is ``φ = 0`` whatever the path, and, unlike Ude et al. (2014), whose
state derivative is the angular velocity (``φ̇ = J_l⁻¹(φ) ω``), the system is linear: it is
integrated exactly, fitted by the trajectory fit (the plan is linear in the weights) and ends
with the same goal-reaching phase as positions. On the path of a demonstration, ``φ`` is the
continuous branch of the logarithm relative to the segment's last sample, so the fit never sees
a jump.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from demoskill.dmp._validate import as_points, as_segments, broadcast_rows, positive, thresholds
from demoskill.dmp.degenerate import warn_short_segments
from demoskill.dmp.dmp import (
    DMP,
    FIT_TOLERANCE,
    MAX_DURATION_FACTOR,
    THRESHOLD_FRACTION,
    LinearRollout,
)
from demoskill.dmp.quaternion import ORIENTATION_SCALE, as_unit_quaternions, mean_quaternion
from demoskill.dmp.tangent import (
    angular_from_tangent,
    quaternions_from_tangent,
    rotation_vector_to,
    tangent_from_angular,
    tangent_path,
)
from demoskill.exceptions import DMPError


class LogQuaternionDMP(DMP):
    """Orientation DMP on the rotation vector relative to the goal (see the module).

    Same settings as :class:`~demoskill.dmp.DMP` (without amplitude scaling).
    ``fit(times, quaternions)`` takes ``(n, 4)`` x y z w rows (or lists of them, any norm and
    sign); ``plan`` returns a :class:`~demoskill.dmp.Trajectory` of unit quaternions ``(m, 4)``
    with ``q̇`` and ``q̈``. In ``plan``, ``initial_velocity`` is the angular velocity ``ω(0)``
    (3,), rad/s, world frame; ``threshold`` (``arrival="spring"``) the allowed final angle in
    radians (default 1 % of the largest of the rotation's extent, the start-to-goal angle and
    1 rad).

    Attributes
    ----------
    weights_ : (n_basis_, 3). start_, goal_ : (4,) unit quaternions (mean over segments).
    tangent_start_ : (3,) mean rotation vector from each segment's goal to its start.
    range_ : (3,) largest range of the rotation vector per axis (rad).
    initial_velocity_ : (3,) mean angular velocity at the start, rad/s (world frame).
    Others as in :class:`~demoskill.dmp.DMP`.
    """

    def __init__(
        self,
        n_basis: int | None = None,
        basis: str = "fourier",
        stiffness: float = 100.0,
        damping: float | None = None,
        convergence: float = 0.95,
        regularization: float = 1e-10,
        smoothing_window: int | None = None,
        fit_method: str = "trajectory",
        fit_tolerance: float = FIT_TOLERANCE,
    ) -> None:
        super().__init__(
            n_basis,
            basis,
            stiffness,
            damping,
            convergence,
            regularization,
            smoothing_window,
            False,
            fit_method,
            fit_tolerance,
        )

    def fit(self, times: Any, quaternions: Any, name: str | None = None) -> LogQuaternionDMP:
        """Learn from one segment ``(n,)``, ``(n, 4)`` or lists of them; returns self."""
        return self._fit(times, quaternions, name, check_short=True)

    def _fit(
        self, times: Any, quaternions: Any, name: str | None, check_short: bool
    ) -> LogQuaternionDMP:
        owner = type(self).__name__
        self._check_settings()
        segments = as_segments(times, quaternions, owner)
        if check_short:
            warn_short_segments([t for t, _ in segments], name, owner)
        unit = [
            as_unit_quaternions(q, f"{owner}.fit: segment {i}") for i, (_, q) in enumerate(segments)
        ]
        tangent = [tangent_path(q, q[-1]) for q in unit]
        times_ = [t for t, _ in segments]
        prepared = [self._derivatives(t, phi) for t, phi in zip(times_, tangent, strict=True)]
        self._fit_derivatives(prepared, name)  # in the tangent space: goal 0
        self.tangent_start_ = self.start_
        self.start_ = mean_quaternion(np.array([q[0] for q in unit]))
        self.goal_ = mean_quaternion(np.array([q[-1] for q in unit]))
        omega = [
            angular_from_tangent(d.positions[0], d.velocities[0], np.zeros(3))[0] for d in prepared
        ]
        self.initial_velocity_ = np.mean(omega, axis=0)
        return self

    def _prepare(
        self,
        starts: Any,
        goals: Any,
        tau: Any,
        dt: Any,
        threshold: Any,
        max_duration: Any,
        initial_velocities: Any,
    ) -> tuple[Any, float, float, float]:
        self._check_fitted()
        q0, g, w0 = broadcast_rows(
            [
                _unit(as_points(starts, self.start_, None, "start"), "start"),
                _unit(as_points(goals, self.goal_, None, "goal"), "goal"),
                as_points(initial_velocities, np.zeros(3), None, "initial angular velocity"),
            ],
            ["start", "goal", "initial angular velocity"],
        )
        tau = positive(tau, self.tau_, "tau")
        dt = positive(dt, self.dt_, "dt")
        max_duration = positive(max_duration, MAX_DURATION_FACTOR * tau, "max_duration")
        phi0 = nearest_branch(rotation_vector_to(g, q0), self.tangent_start_)
        phi_dot0, _ = tangent_from_angular(phi0, w0, np.zeros_like(w0))
        rollout = TangentRollout(self, phi0, np.zeros_like(phi0), phi_dot0, tau, dt, g)
        angle = np.linalg.norm(phi0, axis=1, keepdims=True)
        scale = np.maximum(np.maximum(np.linalg.norm(self.range_), angle), ORIENTATION_SCALE)
        rollout.thresholds = thresholds(
            threshold, THRESHOLD_FRACTION * scale, "threshold (radians)"
        )
        return rollout, tau, dt, max_duration


def nearest_branch(phi: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``φ`` or the same rotation the long way round (``φ - 2π φ/|φ|``), whichever is nearer
    ``reference``: a demonstration that turned more than half a turn to its goal is planned
    the same way round (its forcing term was fitted on that branch)."""
    angle = np.linalg.norm(phi, axis=-1, keepdims=True)
    safe = np.where(angle > 1e-12, angle, 1.0)
    other = phi - 2.0 * np.pi * phi / safe
    closer = np.linalg.norm(other - reference, axis=-1) < np.linalg.norm(phi - reference, axis=-1)
    return np.where((closer & (angle[..., 0] > 1e-12))[..., None], other, phi)


def _unit(q: np.ndarray, what: str) -> np.ndarray:
    norms = np.linalg.norm(q, axis=1, keepdims=True)
    if np.any(norms < 1e-6):
        raise DMPError(f"plan: {what} quaternion has norm ~0: {q.tolist()}")
    return q / norms


class TangentRollout(LinearRollout):
    """A :class:`LinearRollout` of ``φ`` (goal 0) whose output is the quaternion it stands for."""

    def __init__(
        self,
        dmp: LogQuaternionDMP,
        phi0: np.ndarray,
        zero: np.ndarray,
        phi_dot0: np.ndarray,
        tau: float,
        dt: float,
        orientation_goal: np.ndarray,
    ) -> None:
        super().__init__(dmp, phi0, zero, phi_dot0, tau, dt, np.ones_like(phi0))
        self.orientation_goal = orientation_goal

    def initial(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return quaternions_from_tangent(*super().initial(), self.orientation_goal)

    def advance(self, n_out: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return quaternions_from_tangent(*super().advance(n_out), self.orientation_goal)

    def distances(self, positions: np.ndarray) -> np.ndarray:
        """Angle (rad) between each planned quaternion and the goal, ``(n, B, 1)``."""
        phi = rotation_vector_to(self.orientation_goal[None], positions)
        return np.linalg.norm(phi, axis=-1, keepdims=True)

    def from_error(
        self, e: np.ndarray, e_dot: np.ndarray, e_ddot: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return quaternions_from_tangent(e, e_dot, e_ddot, self.orientation_goal)
