"""The SO(3) DMP's Runge–Kutta loop: a small numba kernel and its plain NumPy reference.

Both integrate, for a batch of plans, the ODE of :class:`demoskill.dmp.quaternion.QuaternionRollout`
in rotation-vector coordinates around the goal (Ude et al. 2014 in the form of Niekum et al.
2012, eq. 1–2):

.. math::

    \\tau^2 \\dot\\omega = K (-\\varphi - e_0 s + f(s)) - D \\tau \\omega, \\qquad
    \\dot\\varphi = J_l^{-1}(\\varphi)\\, \\omega
                  = \\omega - \\tfrac12 \\varphi \\times \\omega
                    + c(\\theta)\\, \\varphi \\times (\\varphi \\times \\omega)

with ``c(θ) = 1/θ² - (1 + cos θ) / (2 θ sin θ)`` (series ``1/12 + θ²/720`` for ``θ < 1e-4``),
by classical RK4 with step ``h``; after each step ``φ`` is wrapped to ``|φ| ≤ π``. The phase
``s`` and forcing ``f`` are given on the half-step grid ``t_0 + i h / 2``. The kernel
(:func:`integrate_so3`) is what plans use; :func:`integrate_so3_numpy` is the reference it is
tested against (about 20x slower for one plan).
"""

from __future__ import annotations

import math

import numba
import numpy as np

_jit = numba.njit(cache=True, nogil=True)


def integrate_so3_numpy(
    phi: np.ndarray,
    omega: np.ndarray,
    e0: np.ndarray,
    phase: np.ndarray,
    forcing: np.ndarray,
    stiffness: float,
    damping: float,
    tau: float,
    h: float,
    n_sub: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Reference RK4 integration, vectorised over the batch.

    Parameters
    ----------
    phi, omega, e0 : (B, 3) rotation vector from the goal (rad), angular velocity (rad/s) and
        the start's rotation to the goal (rad).
    phase : (2 n + 1,) ``s`` on the half-step grid; forcing : (2 n + 1, 3) ``f(s)`` there.
    stiffness, damping : K and D. tau : seconds. h : step, seconds. n_sub : steps per output.

    Returns
    -------
    phis, omegas : (n / n_sub, B, 3) the state after every ``n_sub``-th step.
    """
    n_steps = (len(phase) - 1) // 2
    outs_phi, outs_omega = [], []
    for j in range(n_steps):
        i = 2 * j
        dw1 = _omega_dot_np(phi, omega, phase[i], forcing[i], e0, stiffness, damping, tau)
        dp1 = phi_dot(phi, omega)
        w2, p2 = omega + 0.5 * h * dw1, phi + 0.5 * h * dp1
        dw2 = _omega_dot_np(p2, w2, phase[i + 1], forcing[i + 1], e0, stiffness, damping, tau)
        dp2 = phi_dot(p2, w2)
        w3, p3 = omega + 0.5 * h * dw2, phi + 0.5 * h * dp2
        dw3 = _omega_dot_np(p3, w3, phase[i + 1], forcing[i + 1], e0, stiffness, damping, tau)
        dp3 = phi_dot(p3, w3)
        w4, p4 = omega + h * dw3, phi + h * dp3
        dw4 = _omega_dot_np(p4, w4, phase[i + 2], forcing[i + 2], e0, stiffness, damping, tau)
        dp4 = phi_dot(p4, w4)
        phi = wrap(phi + h / 6.0 * (dp1 + 2 * dp2 + 2 * dp3 + dp4))
        omega = omega + h / 6.0 * (dw1 + 2 * dw2 + 2 * dw3 + dw4)
        if (j + 1) % n_sub == 0:
            outs_phi.append(phi)
            outs_omega.append(omega)
    return np.stack(outs_phi), np.stack(outs_omega)


def _omega_dot_np(
    phi: np.ndarray,
    omega: np.ndarray,
    s: float,
    f: np.ndarray,
    e0: np.ndarray,
    stiffness: float,
    damping: float,
    tau: float,
) -> np.ndarray:
    """``ω̇ = (K (-φ - e0 s + f) - D τ ω) / τ²``."""
    return (stiffness * (-phi - e0 * s + f) - damping * tau * omega) / tau**2


def phi_dot(phi: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """``J_l^{-1}(φ) ω = ω - ½ φ × ω + c(θ) φ × (φ × ω)`` for ``(..., 3)`` arrays.

    ``c(θ) = 1/θ² - (1 + cos θ) / (2 θ sin θ)`` (its series ``1/12 + θ²/720`` near 0).
    """
    theta = np.sqrt(np.sum(phi * phi, axis=-1, keepdims=True))
    small = theta < 1e-4
    safe = np.where(small, 1.0, theta)
    c = np.where(
        small,
        1.0 / 12.0 + theta**2 / 720.0,
        1.0 / safe**2 - (1.0 + np.cos(safe)) / (2.0 * safe * np.sin(safe)),
    )
    cross = _cross(phi, omega)
    return omega - 0.5 * cross + c * _cross(phi, cross)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (``np.cross`` costs ~10x more for tiny arrays)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def wrap(phi: np.ndarray) -> np.ndarray:
    """The same rotation with ``|φ| ≤ π`` (the short way to the goal, as Ude's ``log`` takes)."""
    theta = np.linalg.norm(phi, axis=-1, keepdims=True)
    over = theta > math.pi
    if not np.any(over):
        return phi
    return np.where(over, phi * (1.0 - 2.0 * math.pi / np.where(over, theta, 1.0)), phi)


@_jit
def integrate_so3(
    phi: np.ndarray,
    omega: np.ndarray,
    e0: np.ndarray,
    phase: np.ndarray,
    forcing: np.ndarray,
    stiffness: float,
    damping: float,
    tau: float,
    h: float,
    n_sub: int,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`integrate_so3_numpy` as a numba kernel (same arguments and results)."""
    n_batch = phi.shape[0]
    n_steps = (phase.shape[0] - 1) // 2
    n_out = n_steps // n_sub
    phis = np.empty((n_out, n_batch, 3))
    omegas = np.empty((n_out, n_batch, 3))
    state = np.empty(6)
    k = np.empty((4, 6))
    trial = np.empty(6)
    for b in range(n_batch):
        state[:3] = phi[b]
        state[3:] = omega[b]
        for j in range(n_steps):
            i = 2 * j
            _derivative(state, phase[i], forcing[i], e0[b], stiffness, damping, tau, k[0])
            for m in range(6):
                trial[m] = state[m] + 0.5 * h * k[0, m]
            _derivative(trial, phase[i + 1], forcing[i + 1], e0[b], stiffness, damping, tau, k[1])
            for m in range(6):
                trial[m] = state[m] + 0.5 * h * k[1, m]
            _derivative(trial, phase[i + 1], forcing[i + 1], e0[b], stiffness, damping, tau, k[2])
            for m in range(6):
                trial[m] = state[m] + h * k[2, m]
            _derivative(trial, phase[i + 2], forcing[i + 2], e0[b], stiffness, damping, tau, k[3])
            for m in range(6):
                state[m] += h / 6.0 * (k[0, m] + 2.0 * k[1, m] + 2.0 * k[2, m] + k[3, m])
            theta = math.sqrt(state[0] ** 2 + state[1] ** 2 + state[2] ** 2)
            if theta > math.pi:
                for m in range(3):
                    state[m] *= 1.0 - 2.0 * math.pi / theta
            if (j + 1) % n_sub == 0:
                row = (j + 1) // n_sub - 1
                phis[row, b] = state[:3]
                omegas[row, b] = state[3:]
    return phis, omegas


@_jit
def _derivative(
    state: np.ndarray,
    s: float,
    f: np.ndarray,
    e0: np.ndarray,
    stiffness: float,
    damping: float,
    tau: float,
    out: np.ndarray,
) -> None:
    """``(φ̇, ω̇)`` of ``state = (φ, ω)`` into ``out`` (6,)."""
    p0, p1, p2 = state[0], state[1], state[2]
    w0, w1, w2 = state[3], state[4], state[5]
    theta = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    if theta < 1e-4:
        c = 1.0 / 12.0 + theta * theta / 720.0
    else:
        c = 1.0 / theta**2 - (1.0 + math.cos(theta)) / (2.0 * theta * math.sin(theta))
    x0 = p1 * w2 - p2 * w1
    x1 = p2 * w0 - p0 * w2
    x2 = p0 * w1 - p1 * w0
    out[0] = w0 - 0.5 * x0 + c * (p1 * x2 - p2 * x1)
    out[1] = w1 - 0.5 * x1 + c * (p2 * x0 - p0 * x2)
    out[2] = w2 - 0.5 * x2 + c * (p0 * x1 - p1 * x0)
    for m in range(3):
        spring = stiffness * (-state[m] - e0[m] * s + f[m])
        out[3 + m] = (spring - damping * tau * state[3 + m]) / tau**2
