"""The mathematics of the paper's DMP as pure functions on arrays.

Transformation and canonical systems (Niekum et al. 2012, eqs. 1–3):

.. math::

    \\tau \\dot v = K (g - x) - D v - K (g - x_0) s + K f(s), \\qquad
    \\tau \\dot x = v, \\qquad \\tau \\dot s = -\\alpha s

Written for ``x`` and ``ẋ = v / τ`` (so an initial velocity ``ẋ0`` is ``v0 = τ ẋ0``), this is a
linear time-invariant system driven by a known input, because the phase ``s(t) = e^{-α t/τ}`` and
hence ``f`` do not depend on the state:

.. math::

    \\ddot x = -\\frac{K}{\\tau^2} x - \\frac{D}{\\tau} \\dot x + u(t), \\qquad
    u(t) = \\frac{K}{\\tau^2} \\bigl(g - (g - x_0) s(t) + f(s(t))\\bigr)

It is integrated exactly for an input that is linear between sub-steps (first-order hold,
a matrix exponential), so planning is stable for any step and any stiffness.
"""

from __future__ import annotations

import contextlib
import functools
import math
from collections.abc import Iterator

import numpy as np
from scipy.signal import lfilter
from threadpoolctl import ThreadpoolController


def forcing_target(
    tau: float,
    stiffness: float,
    damping: float,
    phase: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray,
    accelerations: np.ndarray,
) -> np.ndarray:
    """The forcing term a demonstration needs (Niekum et al. 2012, eq. 4).

    .. math:: f_{target}(s) = \\frac{\\tau^2 \\ddot x + \\tau D \\dot x}{K} - (g - x) + (g - x_0) s

    with ``x0 = x[0]`` and ``g = x[-1]``.

    Parameters
    ----------
    tau : seconds. stiffness, damping : K and D.
    phase : (n,) s at the samples.
    positions, velocities, accelerations : (n, d).

    Returns
    -------
    (n, d) targets.
    """
    start, goal = positions[0], positions[-1]
    return (
        (tau**2 * accelerations + tau * damping * velocities) / stiffness
        - (goal - positions)
        + (goal - start) * phase[:, None]
    )


@functools.cache
def _controller() -> ThreadpoolController:
    return ThreadpoolController()


@contextlib.contextmanager
def single_threaded() -> Iterator[None]:
    """Run LAPACK on one thread: for the small matrices of a fit, starting threads costs more
    than it saves (tens of milliseconds for a 100 x 100 SVD on a loaded machine)."""
    with _controller().limit(limits=1, user_api="blas"):
        yield


def solve_weights(
    design: np.ndarray,
    targets: np.ndarray,
    regularization: float,
    rcond: float = 1e-10,
    constraint: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Ridge least squares with a singular-value cut-off and an optional exact linear constraint.

    .. math:: \\min_W \\lVert A W - F \\rVert^2 + \\mu \\lVert W \\rVert^2
              \\quad \\text{s.t. } b^T W = a, \\qquad \\mu = \\text{regularization} \\cdot
              \\sigma_1^2

    The constraint is eliminated exactly: a Householder reflection ``H`` maps ``b`` to a
    multiple of the first unit vector, so ``W = H [c; Z]`` with ``c`` fixed by the constraint
    and ``Z`` free (its columns span the null space of ``bᵀ``); the free part is the ridge
    solution through the SVD of ``A H[:, 1:]``, with singular values ``σ_k <= rcond σ_1``
    dropped. Working on ``A`` itself rather than on ``AᵀA`` keeps the full precision of
    ill-conditioned designs (the basis responses of the trajectory fit span five decades).

    Parameters
    ----------
    design : (m, N) rows ``s ψ(u)`` (or basis responses). targets : (m, d).
    regularization : ridge penalty relative to ``σ_1²``, the largest squared singular value.
    rcond : relative singular-value cut-off.
    constraint : optional ``(b (N,), a (d,))``: the solution satisfies ``bᵀ W = a`` exactly.

    Returns
    -------
    (N, d) weights.
    """
    n_basis = design.shape[1]
    fixed = np.zeros((n_basis, targets.shape[1]))
    free_design, free_targets = design, targets
    reflect = None
    if constraint is not None and np.any(constraint[0]):
        b, a = np.asarray(constraint[0], float), np.asarray(constraint[1], float)
        reflect = householder(b)  # H b = -sign(b0) |b| e0, H symmetric orthogonal
        head = -math.copysign(1.0, b[0]) * float(np.linalg.norm(b))
        fixed = reflect[:, :1] @ (a / head)[None, :]
        free_design = design @ reflect[:, 1:]
        free_targets = targets - design @ fixed
    if free_design.shape[1] == 0:
        return fixed
    u, sv, vt = np.linalg.svd(free_design, full_matrices=False)
    top = sv[0] if sv.size else 0.0
    if top <= 0.0:
        return fixed
    keep = sv > rcond * top
    gain = np.where(keep, sv / (sv**2 + regularization * top**2), 0.0)
    free = vt.T @ (gain[:, None] * (u.T @ free_targets))
    return free if reflect is None else fixed + reflect[:, 1:] @ free


def householder(b: np.ndarray) -> np.ndarray:
    """The reflection ``H = I - 2 v vᵀ / vᵀv`` with ``H b = -sign(b_0) ‖b‖ e_0`` (``(N, N)``)."""
    v = b.astype(float).copy()
    v[0] += math.copysign(float(np.linalg.norm(b)), b[0])
    return np.eye(b.shape[0]) - 2.0 * np.outer(v, v) / float(v @ v)


def fourier_responses(
    u: np.ndarray, n_basis: int, stiffness: float, damping: float, alpha: float
) -> np.ndarray:
    """Exact plan responses ``(m, n_basis)`` to the Fourier basis functions, from rest.

    In scaled time ``u = t / τ`` the transformation system is ``x'' = -K x - D x' + K s ψ_i``
    and ``s ψ_k = e^{-α u} cos(k π u) = Re e^{λ_k u}`` with ``λ_k = -α + j π k``, so the
    response from ``x(0) = x'(0) = 0`` is

    .. math:: R_i(u) = \\mathrm{Re}\\,\\frac{K \\,(e^{\\lambda_i u} - h_{\\lambda_i}(u))}
              {P(\\lambda_i)}, \\qquad P(p) = p^2 + D p + K

    with ``h_λ`` the homogeneous solution with ``h(0) = 1``, ``h'(0) = λ``. Closed form for
    ``u <= 1`` (the basis is held after ``τ``); used to rank basis sizes without integrating.
    """
    lam = -alpha + 1j * np.pi * np.arange(n_basis)
    u = np.asarray(u, dtype=float)[:, None]
    gain = stiffness / (lam**2 + damping * lam + stiffness)
    return np.real(gain * (np.exp(lam * u) - homogeneous(lam, u, stiffness, damping)))


def free_response(
    u: np.ndarray, x0: np.ndarray, goal: np.ndarray, stiffness: float, damping: float, alpha: float
) -> np.ndarray:
    """Exact plan ``(m, d)`` with ``f = 0`` from rest at ``x0`` (input ``K (g - (g - x0) s)``).

    .. math:: x(u) = g + (x_0 - g)\\, h_0(u) - (g - x_0) \\frac{K (e^{-\\alpha u}
              - h_{-\\alpha}(u))}{P(-\\alpha)}
    """
    u = np.asarray(u, dtype=float)[:, None]
    lam = np.array([0.0, -alpha], dtype=complex)
    h = np.real(homogeneous(lam, u, stiffness, damping))  # (m, 2)
    decay = stiffness / (alpha**2 - damping * alpha + stiffness)
    shape = (np.exp(-alpha * u[:, 0]) - h[:, 1]) * decay
    return goal + (x0 - goal) * h[:, :1] - (goal - x0) * shape[:, None]


def homogeneous(lam: np.ndarray, u: np.ndarray, stiffness: float, damping: float) -> np.ndarray:
    """``h_λ(u)``: the unforced motion with ``h(0) = 1`` and ``h'(0) = λ`` (broadcast)."""
    disc = complex(damping**2 - 4.0 * stiffness)
    root = np.sqrt(disc)
    p1, p2 = (-damping + root) / 2.0, (-damping - root) / 2.0
    if abs(p1 - p2) <= 1e-6 * max(abs(p1), 1.0):  # (near) critical damping: a double pole
        p = (p1 + p2) / 2.0
        return np.exp(p * u) * (1.0 + (lam - p) * u)
    a = (lam - p2) / (p1 - p2)
    return a * np.exp(p1 * u) + (1.0 - a) * np.exp(p2 * u)


def step_matrices(
    stiffness: float, damping: float, tau: float, step: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact one-step map of ``z = (x, ẋ)`` under a first-order-hold input.

    .. math:: z_{k+1} = \\Phi z_k + \\gamma_0 u_k + \\gamma_1 (u_{k+1} - u_k) / h

    from the matrix exponential of the system augmented with the input and its slope.

    Returns
    -------
    Phi : (2, 2). gamma0, gamma1 : (2,).
    """
    augmented = np.zeros((4, 4))
    augmented[0, 1] = 1.0
    augmented[1, 0] = -stiffness / tau**2
    augmented[1, 1] = -damping / tau
    augmented[1, 2] = 1.0
    augmented[2, 3] = 1.0
    e = expm_small(augmented * step)
    return e[:2, :2], e[:2, 2], e[:2, 3]


def expm_small(matrix: np.ndarray, n_terms: int = 12) -> np.ndarray:
    """Matrix exponential of a small matrix by scaling and squaring of its Taylor series.

    The matrix is scaled to a 1-norm of at most 1/8, where 12 Taylor terms are exact to
    rounding, then squared back. Equivalent to :func:`scipy.linalg.expm` for the 4 x 4
    matrices used here, but written with :func:`numpy.einsum` so that it never enters a
    multi-threaded BLAS, whose start-up dominates (milliseconds on a loaded machine) for
    matrices this small.
    """
    norm = float(np.max(np.sum(np.abs(matrix), axis=0)))
    n_squarings = max(0, math.ceil(math.log2(norm)) + 3) if norm > 0 else 0
    scaled = matrix / 2.0**n_squarings
    term = np.eye(matrix.shape[0])
    total = term.copy()
    for k in range(1, n_terms):
        term = np.einsum("ij,jk->ik", term, scaled) / k
        total += term
    for _ in range(n_squarings):
        total = np.einsum("ij,jk->ik", total, total)
    return total


def integrate_linear(
    phi: np.ndarray,
    gamma0: np.ndarray,
    gamma1: np.ndarray,
    step: float,
    x0: np.ndarray,
    xdot0: np.ndarray,
    inputs: np.ndarray,
    velocities: bool = True,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Run the exact recurrence over a sequence of inputs, as two second-order IIR filters.

    ``z_k = Σ_{i ≤ k} Φ^{k-i} e_i`` with ``e_0 = z_0`` and ``e_{i+1}`` the input terms of step
    ``i``; by Cayley–Hamilton each entry is :func:`scipy.signal.lfilter` with denominator
    ``det(I - Φ q⁻¹)``, so the loop over time runs in C.

    Parameters
    ----------
    phi, gamma0, gamma1, step : from :func:`step_matrices`.
    x0, xdot0 : (...) state at the first input's time.
    inputs : (m + 1, ...) u at the sub-step times, the first at the state's time.
    velocities : also return ``ẋ`` (else None).

    Returns
    -------
    x, xdot : (m + 1, ...) the state at the input times (the first is the given state).
    """
    slope = np.diff(inputs, axis=0) / step
    drive = [np.empty_like(inputs) for _ in range(2)]
    for row in range(2):
        drive[row][0] = x0 if row == 0 else xdot0
        drive[row][1:] = gamma0[row] * inputs[:-1] + gamma1[row] * slope
    a = [1.0, -(phi[0, 0] + phi[1, 1]), phi[0, 0] * phi[1, 1] - phi[0, 1] * phi[1, 0]]
    x = lfilter([1.0, -phi[1, 1]], a, drive[0], axis=0) + lfilter(
        [0.0, phi[0, 1]], a, drive[1], axis=0
    )
    if not velocities:
        return x, None
    xdot = lfilter([0.0, phi[1, 0]], a, drive[0], axis=0) + lfilter(
        [1.0, -phi[0, 0]], a, drive[1], axis=0
    )
    return x, xdot
