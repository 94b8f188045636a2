"""Hyperparameter updates: ``gamma`` by Gibbs, ``alpha``, ``kappa`` and ``c`` by Metropolis.

- :math:`\\gamma \\mid F \\sim \\text{Gamma}(a_\\gamma + K_+, b_\\gamma + \\sum_{i=1}^N
  c/(c + i - 1))` (rate parametrisation), from the IBP's :math:`\\gamma^{K_+}
  e^{-\\gamma \\sum_i c/(c+i-1)}`. Demos that own no skill have zero likelihood, so the joint of
  ``(gamma, c, F)`` is the IBP restricted to admissible ``F`` with a constant normaliser: the
  restriction does not change this conditional.
- :math:`\\alpha, \\kappa`: random-walk Metropolis on the log scale (log-normal proposals; the
  Hastings ratio is :math:`x'/x`) on the Gamma prior times the Dirichlet density of the
  transition directions of every owned row,

  .. math::

      \\sum_i K_i \\log\\Gamma(K_i\\alpha + \\kappa) - K_i(K_i - 1)\\log\\Gamma(\\alpha)
      - K_i \\log\\Gamma(\\alpha + \\kappa) + (\\alpha - 1) \\sum_{jk} \\log\\pi^{(i)}_{jk}
      + \\kappa \\sum_j \\log\\pi^{(i)}_{jj};

  the row scales and the auxiliary weights, which carry no data, are redrawn from their prior
  at the start of the next sweep (:func:`demoskill.segment.params.refresh_eta`): a blocked
  update.
- :math:`c`: the same random walk on the Gamma prior times the labelled IBP
  (:func:`densities.log_ibp`).

With known skills (a library) only the new skills' columns enter the IBP terms.

:func:`update_hyperparameters` runs all of them inside the per-sweep kernel of
:mod:`demoskill.segment.params`, from random numbers drawn beforehand;
:func:`update_hyperparameters_numpy` is its reference.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy.special import gammaln

from demoskill.segment.densities import (
    harmonic_c,
    log_gamma_density,
    log_gamma_pdf,
    log_ibp_counts,
)

_jit = numba.njit(cache=True, nogil=True)

#: Order of the hyperparameters in the flags and priors of :func:`update_hyperparameters`.
ORDER = ("gamma", "alpha", "kappa", "c")


@_jit
def log_target_alpha_kappa(
    summaries: np.ndarray, alpha: float, kappa: float, priors: np.ndarray
) -> float:
    """Gamma priors of ``alpha`` (``priors[1]``) and ``kappa`` (``priors[2]``, when
    ``kappa > 0``) times the Dirichlet densities of the owned rows (module docstring);
    ``summaries[i] = (K_i, Σ log π, Σ log π_jj)``."""
    if alpha <= 0 or kappa < 0:
        return -math.inf
    lp = log_gamma_pdf(alpha, priors[1, 0], priors[1, 1])
    if kappa > 0:
        lp += log_gamma_pdf(kappa, priors[2, 0], priors[2, 1])
    lg_a = math.lgamma(alpha)
    lg_ak = math.lgamma(alpha + kappa)
    for i in range(summaries.shape[0]):
        K = summaries[i, 0]
        lp += K * math.lgamma(K * alpha + kappa) - K * (K - 1) * lg_a - K * lg_ak
        lp += (alpha - 1.0) * summaries[i, 1] + kappa * summaries[i, 2]
    return lp


@_jit
def _walk(x: float, lp_x: float, lp_new: float, proposal: float, uniform: float) -> float:
    """One Metropolis decision of the log-scale random walk (Hastings ratio ``x'/x``)."""
    log_a = lp_new - lp_x + math.log(proposal / x)
    return proposal if math.log(uniform) < log_a else x


@_jit
def update_hyperparameters(
    summaries: np.ndarray,
    owners: np.ndarray,
    n_demos: int,
    values: np.ndarray,
    flags: np.ndarray,
    priors: np.ndarray,
    step: float,
    n_steps: int,
    gamma_draw: float,
    normals: np.ndarray,
    uniforms: np.ndarray,
) -> None:
    """All hyperparameter updates of one sweep, in place on ``values = (gamma, alpha, kappa,
    c)``.

    Parameters
    ----------
    summaries : (N, 3) ``(K_i, Σ log π, Σ log π_jj)`` of every demo's owned rows.
    owners : (K_new,) owners of each new (non-library) skill.
    flags : (4,) bool, which of :data:`ORDER` to update. priors : (4, 2) (shape, rate) each.
    step : random-walk standard deviation; n_steps Metropolis steps per parameter.
    gamma_draw : a ``Gamma(a_gamma + K_new, 1)`` draw (``gamma`` is it over the rate).
    normals, uniforms : (3 n_steps,) for the walks of alpha, kappa, c (step s uses entries
        ``3 s``, ``3 s + 1``, ``3 s + 2``).
    """
    gamma, alpha, kappa, c = values[0], values[1], values[2], values[3]
    if flags[0]:
        harmonic = 0.0
        for i in range(n_demos):
            harmonic += c / (c + i)
        gamma = gamma_draw / (priors[0, 1] + harmonic)
    for s in range(n_steps):
        if flags[1]:
            new = alpha * math.exp(step * normals[3 * s])
            alpha = _walk(
                alpha,
                log_target_alpha_kappa(summaries, alpha, kappa, priors),
                log_target_alpha_kappa(summaries, new, kappa, priors),
                new,
                uniforms[3 * s],
            )
        if flags[2] and kappa > 0:
            new = kappa * math.exp(step * normals[3 * s + 1])
            kappa = _walk(
                kappa,
                log_target_alpha_kappa(summaries, alpha, kappa, priors),
                log_target_alpha_kappa(summaries, alpha, new, priors),
                new,
                uniforms[3 * s + 1],
            )
    for s in range(n_steps):
        if flags[3]:
            new = c * math.exp(step * normals[3 * s + 2])
            c = _walk(
                c,
                log_gamma_pdf(c, priors[3, 0], priors[3, 1])
                + log_ibp_counts(owners, n_demos, gamma, c),
                log_gamma_pdf(new, priors[3, 0], priors[3, 1])
                + log_ibp_counts(owners, n_demos, gamma, new),
                new,
                uniforms[3 * s + 2],
            )
    values[0], values[1], values[2], values[3] = gamma, alpha, kappa, c


def update_hyperparameters_numpy(
    summaries, owners, n_demos, values, flags, priors, step, n_steps, gamma_draw, normals, uniforms
) -> None:
    """NumPy reference of :func:`update_hyperparameters` (same arguments, same numbers)."""

    def target_ak(a: float, k: float) -> float:
        if a <= 0 or k < 0:
            return -np.inf
        lp = log_gamma_density(a, *priors[1]) + (log_gamma_density(k, *priors[2]) if k else 0)
        K, sum_all, sum_diag = np.asarray(summaries).T
        norm = K * gammaln(K * a + k) - K * (K - 1) * gammaln(a) - K * gammaln(a + k)
        return float(lp + np.sum(norm + (a - 1) * sum_all + k * sum_diag))

    def target_c(gamma: float, c: float) -> float:
        m = np.asarray(owners, float)
        if np.any(m <= 0):
            return -np.inf
        beta = gammaln(m) + gammaln(n_demos - m + c) - gammaln(n_demos + c)
        ibp = m.size * np.log(gamma * c) - gamma * harmonic_c(n_demos, c) + beta.sum()
        return log_gamma_density(c, *priors[3]) + float(ibp)

    def walk(x, target, normal, uniform):
        new = x * np.exp(step * normal)
        log_a = target(new) - target(x) + np.log(new / x)
        return new if np.log(uniform) < log_a else x

    gamma, alpha, kappa, c = (float(v) for v in values)
    if flags[0]:
        gamma = gamma_draw / (priors[0][1] + harmonic_c(n_demos, c))
    for s in range(n_steps):
        if flags[1]:
            alpha = walk(alpha, lambda a, k=kappa: target_ak(a, k), normals[3 * s], uniforms[3 * s])
        if flags[2] and kappa > 0:
            kappa = walk(
                kappa, lambda k, a=alpha: target_ak(a, k), normals[3 * s + 1], uniforms[3 * s + 1]
            )
    for s in range(n_steps):
        if flags[3]:
            c = walk(c, lambda x: target_c(gamma, x), normals[3 * s + 2], uniforms[3 * s + 2])
    values[:] = gamma, alpha, kappa, c
