"""Orientation DMPs for unit quaternions (x y z w).

:class:`QuaternionDMP` is the DMP on SO(3) of Ude et al. (2014), in the paper's form: with
angular velocity ``ω`` (world frame, rad/s), ``η = τ ω`` and the rotation vector from ``q`` to the
goal ``e(q) = 2 log(g ⊗ q̄)`` (the short way),

.. math::

    \\tau \\dot\\eta = K e(q) - D \\eta - K e(q_0) s + K f(s), \\qquad
    \\tau \\dot q = \\tfrac12 \\eta \\otimes q

which is eq. 1–2 of Niekum et al. (2012) with ``g - x`` replaced by the logarithmic map. It is
integrated exactly as that ODE in rotation-vector coordinates around the goal (see
:class:`QuaternionRollout`), so plans are unit quaternions by construction.

:class:`ComponentwiseQuaternionDMP` is what the paper did: one DMP per quaternion component,
after making the demonstration's signs continuous, with every planned sample renormalised.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from demoskill.dmp._validate import (
    as_points,
    as_segments,
    broadcast_rows,
    positive,
    thresholds,
)
from demoskill.dmp.degenerate import warn_short_segments
from demoskill.dmp.derivatives import Derivatives
from demoskill.dmp.dmp import (
    DMP,
    FIT_TOLERANCE,
    MAX_DURATION_FACTOR,
    THRESHOLD_FRACTION,
    LinearRollout,
)
from demoskill.dmp.rollout import check_substeps
from demoskill.dmp.so3_kernel import integrate_so3
from demoskill.dmp.tangent import quaternions_from_tangent, tangent_from_angular
from demoskill.exceptions import DMPError, InvalidDemonstrationError
from demoskill.rotations import (
    make_quaternions_continuous,
    normalize_quaternions,
    quaternion_conjugate,
    quaternion_exp,
    quaternion_log,
    quaternion_multiply,
)

#: Smallest rotation scale (radians) of the default orientation threshold.
ORIENTATION_SCALE = 1.0


def rotation_to(goal: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rotation vector ``(..., 3)`` from ``q`` to ``goal`` (world frame), the short way.

    .. math:: e = 2 \\log(g \\otimes \\bar q), \\text{ with the sign of } g \\otimes \\bar q
              \\text{ chosen so that its } w \\ge 0
    """
    delta = quaternion_multiply(goal, quaternion_conjugate(q))
    delta = np.where(delta[..., 3:4] < 0, -delta, delta)
    return 2.0 * quaternion_log(delta)


def pure(v: np.ndarray) -> np.ndarray:
    """The pure quaternion ``(v, 0)`` of vectors ``(..., 3)``."""
    return np.concatenate([v, np.zeros((*v.shape[:-1], 1))], axis=-1)


def as_unit_quaternions(values: np.ndarray, where: str) -> np.ndarray:
    """``(n, 4)`` x y z w rows, normalised and sign-continuous; an error for (near) zero rows."""
    if values.shape[1] != 4:
        raise InvalidDemonstrationError(
            f"{where}: quaternions need 4 columns (qx qy qz qw); got {values.shape[1]}"
        )
    norms = np.linalg.norm(values, axis=1)
    if np.any(norms < 1e-6):
        row = int(np.flatnonzero(norms < 1e-6)[0])
        raise InvalidDemonstrationError(f"{where}: quaternion at row {row} has norm ~0")
    return make_quaternions_continuous(values / norms[:, None])


def orientation_derivatives(derivatives: Derivatives) -> Derivatives:
    """Angular velocity and acceleration from smoothed quaternion components.

    With ``q̇ = ½ ω ⊗ q``: ``ω = 2 vec(q̇ ⊗ q̄)`` and ``ω̇ = 2 vec(q̈ ⊗ q̄)`` (the real part of
    ``q̇ ⊗ conj(q̇)`` carries no rotation). Positions are renormalised.
    """
    q = normalize_quaternions(derivatives.positions)
    conj = quaternion_conjugate(q)
    omega = 2.0 * quaternion_multiply(derivatives.velocities, conj)[:, :3]
    omega_dot = 2.0 * quaternion_multiply(derivatives.accelerations, conj)[:, :3]
    return Derivatives(derivatives.times, q, omega, omega_dot)


def mean_quaternion(quaternions: np.ndarray) -> np.ndarray:
    """Sign-aligned normalised mean of unit quaternions ``(k, 4)`` (exact for k = 1)."""
    ref = quaternions[0]
    aligned = np.where((quaternions @ ref)[:, None] < 0, -quaternions, quaternions)
    return normalize_quaternions(aligned.mean(axis=0))


class QuaternionDMP(DMP):
    """Orientation DMP on SO(3) (Ude et al. 2014) in the paper's form; see the module.

    Same settings as :class:`DMP` (without amplitude scaling). ``fit(times, quaternions)``
    takes ``(n, 4)`` x y z w rows (or lists of them); ``plan`` returns a :class:`Trajectory`
    whose positions are unit quaternions ``(m, 4)``, velocities ``q̇`` and accelerations ``q̈``.
    In ``plan``, ``initial_velocity`` is the angular velocity ``ω(0)`` (3,), rad/s, world
    frame, and ``threshold`` the allowed final angle to the goal in radians (default 1 % of
    the largest of the demonstrated rotation, the start-to-goal angle and 1 rad).

    Attributes
    ----------
    weights_ : (n_basis_, 3). start_, goal_ : (4,) unit quaternions.
    initial_velocity_ : (3,) angular velocity at the start, rad/s (world frame).
    range_ : (1,) the largest rotation (rad) of any demonstration away from its start.
    Others as in :class:`DMP`.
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
            fit_method="forcing",  # the SO(3) system is not linear in the weights
            fit_tolerance=fit_tolerance,
        )

    def fit(self, times: Any, quaternions: Any, name: str | None = None) -> QuaternionDMP:
        """Learn from one segment ``(n,)``, ``(n, 4)`` or lists of them; returns self."""
        return self._fit(times, quaternions, name, check_short=True)

    def _fit(
        self, times: Any, quaternions: Any, name: str | None, check_short: bool
    ) -> QuaternionDMP:
        owner = type(self).__name__
        self._check_settings()
        segments = as_segments(times, quaternions, owner)
        if check_short:
            warn_short_segments([t for t, _ in segments], name, owner)
        smoothed = []
        for i, (t, q) in enumerate(segments):
            q = as_unit_quaternions(q, f"{owner}.fit: segment {i}")
            smoothed.append(orientation_derivatives(self._derivatives(t, q)))
        self._fit_derivatives(smoothed, name)
        return self

    def _fit_method(self) -> str:
        return "forcing"

    def _set_endpoints(self, segments: list[Derivatives], name: str | None = None) -> None:
        self.start_ = mean_quaternion(np.array([d.positions[0] for d in segments]))
        self.goal_ = mean_quaternion(np.array([d.positions[-1] for d in segments]))
        self.n_dims_ = 3
        angles = [
            np.linalg.norm(rotation_to(d.positions[0], d.positions), axis=1) for d in segments
        ]
        self.range_ = np.array([max(float(a.max()) for a in angles)])
        self.initial_velocity_ = np.mean([d.velocities[0] for d in segments], axis=0)
        self.amplitude_ = np.zeros(3)
        self.scaled_ = np.zeros(3, dtype=bool)

    def _segment_amplitudes(self, segments: list[Derivatives]) -> list[np.ndarray]:
        return [np.zeros(3) for _ in segments]

    def _end_forcing(self, segments: list[Derivatives]) -> np.ndarray:
        """``e(q0)``, the rotation from the start to the goal (mean over segments)."""
        return np.mean([rotation_to(d.positions[-1], d.positions[0]) for d in segments], axis=0)

    def _scale(self, amplitude: np.ndarray) -> np.ndarray:
        return np.ones(3)

    def _targets(self, tau: float, phase: np.ndarray, der: Derivatives) -> np.ndarray:
        """``f_target = (τ² ω̇ + τ D ω) / K - e(q) + e(q0) s`` with ``e`` the log map."""
        goal = der.positions[-1]
        error = rotation_to(goal, der.positions)
        return (
            (tau**2 * der.accelerations + tau * self.damping_ * der.velocities) / self.stiffness
            - error
            + error[0] * phase[:, None]
        )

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
        rollout = QuaternionRollout(self, q0, g, w0, tau, dt)
        default = self._default_thresholds(q0, g)
        rollout.thresholds = thresholds(threshold, default, "threshold (radians)")
        return rollout, tau, dt, max_duration

    def _default_thresholds(self, q0: np.ndarray, g: np.ndarray) -> np.ndarray:
        """``c · max(range_, angle(q0, g), 1 rad)`` radians, ``(B, 1)``.

        ``c`` is :data:`~demoskill.dmp.dmp.THRESHOLD_FRACTION`. Angles are absolute, so a
        segment that hardly turns is held to a fraction of a radian (0.01 rad ≈ 0.6° by
        default), not to a fraction of its own tiny rotation.
        """
        angle = np.linalg.norm(rotation_to(g, q0), axis=1, keepdims=True)
        scale = np.maximum(np.maximum(self.range_[None, :], angle), ORIENTATION_SCALE)
        return THRESHOLD_FRACTION * scale


def _unit(q: np.ndarray, what: str) -> np.ndarray:
    norms = np.linalg.norm(q, axis=1, keepdims=True)
    if np.any(norms < 1e-6):
        raise DMPError(f"plan: {what} quaternion has norm ~0: {q.tolist()}")
    return q / norms


class QuaternionRollout:
    """A batch of :class:`QuaternionDMP` plans, integrated in coordinates around the goal.

    With ``q = exp(φ / 2) ⊗ g`` (``φ`` the rotation vector from the goal to ``q``, so
    ``e(q) = -φ`` for ``|φ| ≤ π``), Ude's system is exactly the ODE in ``R⁶``

    .. math::

        \\tau^2 \\dot\\omega = -K \\varphi - D \\tau \\omega - K e(q_0) s + K f(s), \\qquad
        \\dot\\varphi = J_l^{-1}(\\varphi)\\, \\omega

    with the inverse left Jacobian of SO(3). It is integrated with sub-stepped classical
    Runge–Kutta (the numba kernel :func:`~demoskill.dmp.so3_kernel.integrate_so3`); the
    quaternions are formed once per output sample, so they are unit by construction.
    """

    def __init__(
        self,
        dmp: QuaternionDMP,
        q0: np.ndarray,
        goal: np.ndarray,
        omega0: np.ndarray,
        tau: float,
        dt: float,
    ) -> None:
        self.dmp, self.goal, self.tau, self.dt = dmp, goal, tau, dt
        self.e0 = rotation_to(goal, q0)
        h_max = min(tau / (2.0 * max(dmp.n_basis_, 4)), 0.4 * tau / math.sqrt(dmp.stiffness))
        self.n_sub = max(1, math.ceil(dt / h_max - 1e-9))
        check_substeps(self.n_sub, q0.shape[0], tau, dt)
        self.step = dt / self.n_sub
        self.phi, self.omega, self.k = -self.e0, omega0.copy(), 0
        self.omega_dot = np.zeros_like(omega0)
        self.thresholds = np.zeros((q0.shape[0], 1))
        self.peak_speed = np.zeros(q0.shape[0])
        self.peak_acceleration = np.zeros(q0.shape[0])

    def _track(self, omega: np.ndarray, omega_dot: np.ndarray) -> None:
        """Running maxima of ``‖ω‖`` and ``‖ω̇‖`` (the tangent rates near the goal)."""
        n = omega.shape[-2]
        speed = np.linalg.norm(omega, axis=-1).reshape(-1, n).max(axis=0)
        accel = np.linalg.norm(omega_dot, axis=-1).reshape(-1, n).max(axis=0)
        self.peak_speed = np.maximum(self.peak_speed, speed)
        self.peak_acceleration = np.maximum(self.peak_acceleration, accel)

    def _omega_dot(self, phi: np.ndarray, omega: np.ndarray, s: float, f: np.ndarray) -> np.ndarray:
        dmp, tau = self.dmp, self.tau
        spring = dmp.stiffness * (-phi - self.e0 * s + f)
        return (spring - dmp.damping_ * tau * omega) / tau**2

    def _quaternions(
        self, phi: np.ndarray, omega: np.ndarray, omega_dot: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``q``, ``q̇ = ½ ω ⊗ q`` and ``q̈ = ½ (ω̇ ⊗ q + ω ⊗ q̇)`` for states ``(..., 3)``."""
        q = quaternion_multiply(quaternion_exp(0.5 * phi), self.goal)
        q_dot = 0.5 * quaternion_multiply(pure(omega), q)
        q_ddot = 0.5 * (
            quaternion_multiply(pure(omega_dot), q) + quaternion_multiply(pure(omega), q_dot)
        )
        return q, q_dot, q_ddot

    def initial(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        f = self.dmp.forcing(np.zeros(1), self.tau)[0]
        self.omega_dot = self._omega_dot(self.phi, self.omega, 1.0, f)
        self._track(self.omega, self.omega_dot)
        return self._quaternions(self.phi, self.omega, self.omega_dot)

    def advance(self, n_out: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        h = self.step
        n_steps = n_out * self.n_sub
        times = self.k * self.dt + 0.5 * h * np.arange(2 * n_steps + 1)
        phase = np.exp(-self.dmp.alpha_ * times / self.tau)
        forcing = self.dmp.forcing(times, self.tau)
        dmp = self.dmp
        phi_out, omega_out = integrate_so3(
            self.phi,
            self.omega,
            self.e0,
            phase,
            forcing,
            float(dmp.stiffness),
            float(dmp.damping_),
            float(self.tau),
            float(h),
            int(self.n_sub),
        )
        self.phi, self.omega, self.k = phi_out[-1], omega_out[-1], self.k + n_out
        rows = 2 * self.n_sub * np.arange(1, n_out + 1)
        omega_dot = self._omega_dot(
            phi_out, omega_out, phase[rows][:, None, None], forcing[rows][:, None, :]
        )
        self.omega_dot = omega_dot[-1]
        self._track(omega_out, omega_dot)
        return self._quaternions(phi_out, omega_out, omega_dot)

    def distances(self, positions: np.ndarray) -> np.ndarray:
        """Angle (rad) between each planned quaternion and the goal, ``(n, B, 1)``."""
        return np.linalg.norm(rotation_to(self.goal[None], positions), axis=-1, keepdims=True)

    def error_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``φ, φ̇, φ̈`` from ``φ, ω, ω̇`` (``φ̇ = J_l⁻¹(φ) ω``)."""
        return (self.phi.copy(), *tangent_from_angular(self.phi, self.omega, self.omega_dot))

    def from_error(
        self, e: np.ndarray, e_dot: np.ndarray, e_ddot: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return quaternions_from_tangent(e, e_dot, e_ddot, self.goal)


class ComponentwiseQuaternionDMP(DMP):
    """The paper's orientation DMP: one DMP per quaternion component, renormalised plans.

    ``fit`` normalises the demonstration and makes its signs continuous (``q`` and ``-q`` are
    the same rotation, a sign flip would be a jump); ``plan`` picks the signs of the new start
    and goal nearest the demonstration's and renormalises every sample (velocities and
    accelerations are those of the normalised path).
    """

    def fit(
        self, times: Any, quaternions: Any, name: str | None = None
    ) -> ComponentwiseQuaternionDMP:
        """Learn from one segment ``(n,)``, ``(n, 4)`` or lists of them; returns self."""
        return self._fit(times, quaternions, name, check_short=True)

    def _fit(
        self, times: Any, quaternions: Any, name: str | None, check_short: bool
    ) -> ComponentwiseQuaternionDMP:
        owner = type(self).__name__
        segments = as_segments(times, quaternions, owner)
        unit = [
            (t, as_unit_quaternions(q, f"{owner}.fit: segment {i}"))
            for i, (t, q) in enumerate(segments)
        ]
        if len(unit) > 1:
            ref = unit[0][1][0]
            unit = [(t, -q if q[0] @ ref < 0 else q) for t, q in unit]
        return super()._fit([t for t, _ in unit], [q for _, q in unit], name, check_short)

    def _rollout(
        self, x0: np.ndarray, g: np.ndarray, xd0: np.ndarray, tau: float, dt: float
    ) -> LinearRollout:
        x0 = _unit(x0, "start")
        g = _unit(g, "goal")
        x0 = np.where((x0 @ self.start_)[:, None] < 0, -x0, x0)
        g = np.where((g @ self.goal_)[:, None] < 0, -g, g)
        return NormalisedRollout(self, x0, g, xd0, tau, dt, np.ones_like(x0))


class NormalisedRollout(LinearRollout):
    """A :class:`LinearRollout` on quaternion components whose output is renormalised."""

    def initial(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return _normalised(*super().initial())

    def advance(self, n_out: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return _normalised(*super().advance(n_out))

    def from_error(
        self, e: np.ndarray, e_dot: np.ndarray, e_ddot: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return _normalised(*super().from_error(e, e_dot, e_ddot))


def _normalised(
    p: np.ndarray, p_dot: np.ndarray, p_ddot: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n = p / |p|`` with its first two time derivatives (chain rule)."""
    r = np.linalg.norm(p, axis=-1, keepdims=True)
    n = p / r
    r_dot = np.sum(n * p_dot, axis=-1, keepdims=True)
    n_dot = (p_dot - n * r_dot) / r
    r_ddot = np.sum(n_dot * p_dot + n * p_ddot, axis=-1, keepdims=True)
    n_ddot = (p_ddot - n_dot * r_dot - n * r_ddot) / r - n_dot * r_dot / r
    return n, n_dot, n_ddot
