"""Basis functions of the DMP forcing term, as functions of the movement's progress.

Both bases are evaluated on the *scaled time* ``u = t / τ``, which is a function of the phase,
``u = ln(s) / (-α)`` for ``s = exp(-α t / τ)``, so the forcing term depends on the phase only.
``u`` is clamped to ``[0, 1]``: after ``t = τ`` the basis holds its end value and the factor ``s``
in ``f(s) = s Σ_i w_i ψ_i`` fades it out smoothly (Niekum's ROS code switches ``f`` off at
``t = τ``, which makes the acceleration jump).
"""

from __future__ import annotations

import numpy as np

BASES = ("fourier", "rbf")


def fourier_basis(u: np.ndarray, n_basis: int) -> np.ndarray:
    """The univariate Fourier (cosine) basis of Konidaris et al. (2011).

    .. math:: \\psi_i(u) = \\cos(i \\pi u), \\quad i = 0, \\dots, N - 1

    Parameters
    ----------
    u : (m,) scaled time, clamped to ``[0, 1]``.
    n_basis : N, the number of basis functions.

    Returns
    -------
    (m, N) basis values.
    """
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    return np.cos(np.pi * np.outer(u, np.arange(n_basis)))


def rbf_centres_widths(n_basis: int, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """Centres in phase, equally spaced in time over ``[0, τ]``, and widths from their spacing.

    .. math:: c_i = e^{-\\alpha i / (N - 1)}, \\quad h_i = 1 / (c_{i+1} - c_i)^2
    """
    if n_basis == 1:
        return np.array([np.exp(-alpha / 2)]), np.array([1.0])
    centres = np.exp(-alpha * np.linspace(0.0, 1.0, n_basis))
    gaps = np.abs(np.diff(centres))
    widths = 1.0 / np.append(gaps, gaps[-1]) ** 2
    return centres, widths


def rbf_basis(u: np.ndarray, n_basis: int, alpha: float) -> np.ndarray:
    """Normalised Gaussian radial basis functions in the phase (Ijspeert et al. 2013).

    .. math:: \\psi_i(s) = \\frac{\\exp(-h_i (s - c_i)^2)}{\\sum_j \\exp(-h_j (s - c_j)^2)},
              \\quad s = e^{-\\alpha u}

    Parameters
    ----------
    u : (m,) scaled time, clamped to ``[0, 1]``.
    n_basis : N.
    alpha : the canonical system's decay constant.

    Returns
    -------
    (m, N) basis values; every row sums to one.
    """
    s = np.exp(-alpha * np.clip(np.asarray(u, dtype=float), 0.0, 1.0))
    centres, widths = rbf_centres_widths(n_basis, alpha)
    log_act = -widths * (s[:, None] - centres) ** 2
    # Subtract the row maximum before exp so the normalisation never divides by an underflow.
    act = np.exp(log_act - log_act.max(axis=1, keepdims=True))
    return act / act.sum(axis=1, keepdims=True)


def basis_matrix(kind: str, u: np.ndarray, n_basis: int, alpha: float) -> np.ndarray:
    """Basis values ``(m, n_basis)`` of the named basis (``"fourier"`` or ``"rbf"``) at ``u``."""
    if kind == "fourier":
        return fourier_basis(u, n_basis)
    return rbf_basis(u, n_basis, alpha)
