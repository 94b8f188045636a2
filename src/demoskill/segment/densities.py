"""Log densities of the BP-AR-HMM's discrete parts: the IBP, the Dirichlet rows, the modes.

- :func:`log_ibp`: the two-parameter Indian buffet process over *labelled* features
  (Ghahramani, Griffiths & Sollich 2007 without the :math:`1/\\prod_h K_h!` of the
  left-ordered classes; it is the density that matches features carrying distinct
  :math:`\\theta` atoms, the representation the sampler uses):

  .. math::

      \\log p(F \\mid \\gamma, c) = K_+ \\log(\\gamma c)
      - \\gamma \\sum_{i=1}^N \\frac{c}{c + i - 1}
      + \\sum_k \\log B(m_k, N - m_k + c).

- :func:`log_modes_collapsed`: :math:`\\log p(z^{(i)} \\mid F_i, \\alpha, \\kappa)` with the
  transition rows integrated out: a uniform first mode and one Dirichlet-multinomial per row,

  .. math::

      -\\log K_i + \\sum_j \\Big[\\log\\Gamma(K_i\\alpha + \\kappa) -
      \\log\\Gamma(K_i\\alpha + \\kappa + n_{j\\cdot}) + \\sum_k \\log\\frac{\\Gamma(\\beta_{jk} +
      n_{jk})}{\\Gamma(\\beta_{jk})}\\Big], \\quad \\beta_{jk} = \\alpha + \\kappa[j = k].

:func:`log_ibp_counts` and :func:`log_gamma_pdf` are the compiled forms the per-sweep kernels
call (:func:`log_ibp` and :func:`log_gamma_density` are their references).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy.special import gammaln

from demoskill.segment.state import transition_counts


def harmonic_c(N: int, c: float) -> float:
    """:math:`\\sum_{i=1}^N c / (c + i - 1)`."""
    return float(np.sum(c / (c + np.arange(N))))


def log_ibp(features: np.ndarray, gamma: float, c: float) -> float:
    """Labelled two-parameter IBP log probability of a binary ``(N, K)`` matrix."""
    N, K = features.shape
    m = features.sum(axis=0).astype(float)
    if np.any(m == 0):
        return -math.inf
    beta = gammaln(m) + gammaln(N - m + c) - gammaln(N + c)
    return float(K * math.log(gamma * c) - gamma * harmonic_c(N, c) + beta.sum())


@numba.njit(cache=True, nogil=True)
def log_ibp_counts(m: np.ndarray, n_demos: int, gamma: float, c: float) -> float:
    """:func:`log_ibp` from the owner counts ``m`` (K,) of the columns (compiled)."""
    K = m.shape[0]
    harmonic = 0.0
    for i in range(n_demos):
        harmonic += c / (c + i)
    out = K * math.log(gamma * c) - gamma * harmonic
    lg_nc = math.lgamma(n_demos + c)
    for k in range(K):
        if m[k] <= 0:
            return -math.inf
        out += math.lgamma(m[k]) + math.lgamma(n_demos - m[k] + c) - lg_nc
    return out


@numba.njit(cache=True, nogil=True)
def log_gamma_pdf(x: float, shape: float, rate: float) -> float:
    """:func:`log_gamma_density` (compiled)."""
    if x <= 0:
        return -math.inf
    return shape * math.log(rate) - math.lgamma(shape) + (shape - 1) * math.log(x) - rate * x


def log_gamma_density(x: float, shape: float, rate: float) -> float:
    """:math:`\\log \\text{Gamma}(x; \\text{shape}, \\text{rate})`."""
    if x <= 0:
        return -math.inf
    return float(shape * math.log(rate) - math.lgamma(shape) + (shape - 1) * math.log(x) - rate * x)


def log_dirichlet_rows(directions: np.ndarray, alpha: float, kappa: float) -> float:
    """:math:`\\sum_j \\log \\text{Dir}(\\pi_j; \\alpha + \\kappa e_j)` for a ``(K, K)`` block."""
    K = directions.shape[0]
    beta = np.full((K, K), alpha) + kappa * np.eye(K)
    return float(
        K * math.lgamma(K * alpha + kappa)
        - gammaln(beta).sum()
        + np.sum((beta - 1.0) * np.log(directions))
    )


def log_modes_collapsed(
    z: np.ndarray, active: np.ndarray, K: int, alpha: float, kappa: float, d: int = 1
) -> float:
    """:math:`\\log p(z^{(i)} | F_i, \\alpha, \\kappa)` with the transitions integrated out,
    runs of at least ``d`` steps (:mod:`demoskill.segment.duration`)."""
    Ka = active.size
    counts = transition_counts(z, active, K, d)
    if counts is None:
        return -math.inf
    beta = np.full((Ka, Ka), alpha) + kappa * np.eye(Ka)
    row = counts.sum(axis=1)
    total = Ka * alpha + kappa
    return float(
        -math.log(Ka)
        + np.sum(math.lgamma(total) - gammaln(total + row))
        + np.sum(gammaln(beta + counts) - gammaln(beta))
    )
