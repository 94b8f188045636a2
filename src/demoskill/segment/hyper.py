"""Hyperparameter updates: ``gamma`` by Gibbs, ``alpha``, ``kappa`` and ``c`` by Metropolis.

- :math:`\\gamma \\mid F \\sim \\text{Gamma}(a_\\gamma + K_+, b_\\gamma + \\sum_{i=1}^N
  c/(c + i - 1))` (rate parametrisation), from the IBP's :math:`\\gamma^{K_+}
  e^{-\\gamma \\sum_i c/(c+i-1)}`.
- :math:`\\alpha, \\kappa`: random-walk Metropolis on the log scale (log-normal proposals; the
  Hastings ratio is :math:`x'/x`) on the Gamma prior times the Dirichlet density of the
  transition directions of every owned row; the row scales and the auxiliary weights are then
  redrawn from their prior given the new values (a blocked update, since they carry no data).
- :math:`c`: the same random walk on the labelled IBP (:func:`densities.log_ibp`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from scipy.special import gammaln

from demoskill.segment.densities import harmonic_c, log_gamma_density, log_ibp
from demoskill.segment.params import refresh_eta_scales
from demoskill.segment.state import ChainState

if TYPE_CHECKING:
    from demoskill.segment.sampler import SamplerSettings


def sample_gamma(state: ChainState, settings: SamplerSettings, rng: np.random.Generator) -> None:
    """Gibbs draw of ``gamma`` from its Gamma conditional given ``F`` and ``c``.

    Demos that own no skill have zero likelihood, so the joint of ``(gamma, c, F)`` is the
    IBP restricted to admissible ``F`` with a constant normaliser: the restriction does not
    change this conditional.
    """
    shape, rate = settings.gamma_prior
    N = state.n_demos
    K_new = state.n_skills - state.n_known  # library skills are not part of the IBP here
    state.gamma = float(rng.gamma(shape + K_new, 1.0 / (rate + harmonic_c(N, state.c))))


def _direction_summaries(state: ChainState) -> np.ndarray:
    """Per demo ``(K_i, Σ_jk log π_jk, Σ_j log π_jj)`` of the owned transition directions."""
    out = np.empty((state.n_demos, 3))
    for i in range(state.n_demos):
        active = state.active(i)
        block = state.eta[i][np.ix_(active, active)]
        log_pi = np.log(block / block.sum(axis=1, keepdims=True))
        out[i] = active.size, log_pi.sum(), np.trace(log_pi)
    return out


def _log_target_alpha_kappa(
    summaries: np.ndarray, alpha: float, kappa: float, settings: SamplerSettings
) -> float:
    r"""Gamma priors times :math:`\prod_{i,j} \text{Dir}(\pi^{(i)}_j; \alpha + \kappa e_j)`."""
    if alpha <= 0 or kappa < 0:
        return -math.inf
    lp = log_gamma_density(alpha, *settings.alpha_prior)
    if kappa > 0:
        lp += log_gamma_density(kappa, *settings.kappa_prior)
    K, sum_all, sum_diag = summaries.T
    log_norm = (
        K * gammaln(K * alpha + kappa) - K * (K - 1) * gammaln(alpha) - K * gammaln(alpha + kappa)
    )
    return float(lp + np.sum(log_norm + (alpha - 1.0) * sum_all + kappa * sum_diag))


def _log_walk(x: float, log_target, step: float, rng: np.random.Generator) -> float:
    proposal = x * math.exp(step * rng.standard_normal())
    log_a = log_target(proposal) - log_target(x) + math.log(proposal / x)
    if log_a >= 0 or rng.random() < math.exp(log_a):
        return proposal
    return x


def sample_alpha_kappa(
    state: ChainState, settings: SamplerSettings, rng: np.random.Generator
) -> None:
    summaries = _direction_summaries(state)
    for _ in range(settings.hyper_mh_steps):
        if "alpha" in settings.sample_hyper:
            new = _log_walk(
                state.alpha,
                lambda a: _log_target_alpha_kappa(summaries, a, state.kappa, settings),
                settings.hyper_step,
                rng,
            )
            state.alpha = new
        if "kappa" in settings.sample_hyper and state.kappa > 0:
            new = _log_walk(
                state.kappa,
                lambda k: _log_target_alpha_kappa(summaries, state.alpha, k, settings),
                settings.hyper_step,
                rng,
            )
            state.kappa = new
    refresh_eta_scales(state, rng)


def sample_c(state: ChainState, settings: SamplerSettings, rng: np.random.Generator) -> None:
    def log_target(c: float) -> float:
        new_features = state.features[:, state.n_known :]
        return log_gamma_density(c, *settings.c_prior) + log_ibp(new_features, state.gamma, c)

    for _ in range(settings.hyper_mh_steps):
        state.c = _log_walk(state.c, log_target, settings.hyper_step, rng)


def sample_hyper(state: ChainState, settings: SamplerSettings, rng: np.random.Generator) -> None:
    """All the hyperparameter updates named in ``settings.sample_hyper``."""
    if "gamma" in settings.sample_hyper:
        sample_gamma(state, settings, rng)
    if "alpha" in settings.sample_hyper or "kappa" in settings.sample_hyper:
        sample_alpha_kappa(state, settings, rng)
    if "c" in settings.sample_hyper:
        sample_c(state, settings, rng)
