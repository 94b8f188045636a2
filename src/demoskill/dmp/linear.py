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

import math

import numpy as np
from scipy.signal import lfilter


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


def solve_weights(
    design: np.ndarray,
    targets: np.ndarray,
    regularization: float,
    rcond: float = 1e-13,
    constraint: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Ridge least squares with a pseudo-inverse cut-off, through the Gram matrix's eigenbasis.

    .. math:: W = V \\,\\mathrm{diag}\\Bigl(\\frac{1}{\\lambda_k + \\mu}\\Bigr) V^T A^T F,
              \\quad A^T A = V \\,\\mathrm{diag}(\\lambda_k)\\, V^T, \\quad
              \\mu = \\text{regularization} \\cdot \\lambda_1

    (``λ_k = σ_k²``, the squared singular values of ``A``; ``λ_1`` the largest); directions
    with ``λ_k <= rcond λ_1`` are dropped (ill-conditioned bases). The Gram matrix is only
    ``N x N``, which is cheaper than an SVD of the tall design.

    Parameters
    ----------
    design : (m, N) rows ``s ψ(u)`` (or basis responses). targets : (m, d).
    regularization : ridge penalty relative to the largest eigenvalue of ``AᵀA``.
    constraint : optional ``(b (N,), a (d,))``: the solution satisfies ``bᵀ W = a`` exactly
        (the minimiser of the same objective on that affine subspace, by a rank-one update
        ``W = W0 + M b (bᵀ M b)⁻¹ (a - bᵀ W0)`` with ``M`` the regularised inverse).

    Returns
    -------
    (N, d) weights.
    """
    gram = design.T @ design
    eigenvalues, vectors = np.linalg.eigh(gram)
    top = eigenvalues[-1] if eigenvalues.size else 0.0
    if top <= 0.0:
        return np.zeros((design.shape[1], targets.shape[1]))
    keep = eigenvalues > rcond * top
    gain = np.where(keep, 1.0 / (np.where(keep, eigenvalues, 1.0) + regularization * top), 0.0)
    weights = vectors @ (gain[:, None] * (vectors.T @ (design.T @ targets)))
    if constraint is None:
        return weights
    b, a = constraint
    m_b = vectors @ (gain * (vectors.T @ b))
    denominator = float(b @ m_b)
    if denominator <= 1e-12 * float(b @ b) * gain.max():
        return weights  # b lies in the discarded directions: nothing to enforce
    return weights + np.outer(m_b, (a - b @ weights) / denominator)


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
