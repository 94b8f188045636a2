"""Gibbs updates of the transition weights ``eta`` and the AR parameters ``theta``.

Transition weights (Fox et al. 2014, written as scale times direction): each owned row is
:math:`\\eta^{(i)}_j = S\\,\\pi^{(i)}_j` with, under the prior, :math:`S \\sim
\\text{Gamma}(K_i\\alpha + \\kappa, 1)` independent of :math:`\\pi^{(i)}_j \\sim
\\text{Dir}(\\alpha + \\kappa e_j)`. The modes only see :math:`\\pi`, so

.. math::

    \\pi^{(i)}_j \\mid z \\sim \\text{Dir}(n^{(i)}_j + \\alpha + \\kappa e_j), \\qquad
    S \\sim \\text{Gamma}(K_i \\alpha + \\kappa, 1),

with :math:`n^{(i)}_{jk}` the transition counts; entries outside the owned block are fresh
prior draws. AR parameters: :math:`\\theta_k \\mid z, y` from the MNIW posterior of the
skill's statistics (the prior when it has no steps).
"""

from __future__ import annotations

import numpy as np

from demoskill.segment import kernels
from demoskill.segment.mniw import MNIWPrior, PriorArrays
from demoskill.segment.state import ChainState, _positive, prior_eta, transition_counts


def sample_eta(state: ChainState, rng: np.random.Generator) -> None:
    """Redraw every demo's transition weights given its modes."""
    K = state.n_skills
    for i in range(state.n_demos):
        active = state.active(i)
        eta = prior_eta(K, state.alpha, state.kappa, rng)
        counts = transition_counts(state.modes[i], active, K)
        Ka = active.size
        conc = counts + state.alpha + state.kappa * np.eye(Ka)
        directions = _positive(rng.gamma(conc))
        directions /= directions.sum(axis=1, keepdims=True)
        scale = rng.gamma(Ka * state.alpha + state.kappa, size=(Ka, 1))
        eta[np.ix_(active, active)] = _positive(scale * directions)
        state.eta[i] = eta


def refresh_eta_scales(state: ChainState, rng: np.random.Generator) -> None:
    """Keep each owned row's direction; redraw its scale and all other entries from the prior.

    Used after ``alpha`` or ``kappa`` changed (the directions carry the data).
    """
    K = state.n_skills
    for i in range(state.n_demos):
        active = state.active(i)
        Ka = active.size
        block = state.eta[i][np.ix_(active, active)]
        directions = block / block.sum(axis=1, keepdims=True)
        eta = prior_eta(K, state.alpha, state.kappa, rng)
        scale = rng.gamma(Ka * state.alpha + state.kappa, size=(Ka, 1))
        eta[np.ix_(active, active)] = _positive(scale * directions)
        state.eta[i] = eta


def draw_theta(
    pa: PriorArrays,
    stats: tuple[np.ndarray, np.ndarray, np.ndarray, float] | None,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, Sigma, chol(Sigma))`` from the MNIW posterior of raw ``stats`` (prior if None).

    Same draws, in the same order, as :func:`mniw.sample_theta` of :func:`mniw.posterior`.
    """
    if stats is None or stats[3] <= 0:
        Mn, L_K, L_S, nu = pa.M, pa.chol_K, pa.chol_S0, pa.nu0
    else:
        Mn, L_K, L_S, nu = kernels.mniw_posterior(*stats, pa.K, pa.MK, pa.MKM, pa.S0, pa.nu0)
    D, Dr = Mn.shape
    chi2 = rng.chisquare(nu - np.arange(D))
    lower = rng.standard_normal(D * (D - 1) // 2)
    Z = rng.standard_normal((D, Dr))
    return kernels.mniw_draw(Mn, L_K, L_S, chi2, lower, Z)


def sample_theta_all(state: ChainState, prior: MNIWPrior, rng: np.random.Generator) -> None:
    """Draw every skill's ``(A, Sigma)`` from its MNIW posterior."""
    Sxx, Syx, Syy, n = state.stats
    pa = prior.arrays
    for k in range(state.n_known, state.n_skills):
        A, Sigma, L = draw_theta(pa, (Sxx[k], Syx[k], Syy[k], float(n[k])), rng)
        state.A[k], state.Sigma[k], state.L_sigma[k] = A, Sigma, L
    state.theta_version += 1
