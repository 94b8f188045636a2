"""Feature moves with the mode sequences marginalised: shared flips and unique births/deaths.

Both target :math:`p(F \\mid \\theta, \\eta, y) \\propto p(F \\mid \\gamma, c)
\\prod_i p(y^{(i)} \\mid F_i, \\theta, \\eta^{(i)})`, the likelihood of a demo by the forward
algorithm over the skills it owns (Fox et al. 2009, Sec. 4). Demos own at least one skill.

Shared flip of :math:`f_{ik}` for a skill owned by :math:`m_{-i,k} > 0` other demos (IBP
conditional :math:`p(f_{ik}=1 | F_{-i}) = m_{-i,k}/(N + c - 1)`), accepted with

.. math::

    \\log a_{1 \\to 0} = \\log\\frac{N + c - 1 - m_{-i,k}}{m_{-i,k}}
    + \\log p(y^{(i)} | F', \\cdot) - \\log p(y^{(i)} | F, \\cdot).

Unique features (owned by demo ``i`` only) follow a Poisson process with rate
:math:`\\lambda = \\gamma c / (c + N - 1)` and atoms :math:`\\theta \\sim p_0`. A birth draws
:math:`\\theta^* \\sim q` and fresh prior weights for its transitions; a death removes one of the
``n`` unique skills chosen uniformly. With ``p_b``/``p_d`` the probabilities of choosing birth or
death in a state (``p_b = 1`` when no death is possible),

.. math::

    \\log a_{\\text{birth}} = \\Delta \\log p(y^{(i)}) + \\log\\frac{\\lambda}{n + 1}
    + \\log\\frac{p_0(\\theta^*)}{q(\\theta^*)} + \\log\\frac{p_d(F')}{p_b(F)},

and the inverse ratio for a death. The data-driven ``q`` is the 50/50 mixture of ``p_0`` and
the MNIW posterior given a random window of the demo (``SamplerSettings.birth_window``, 15–100
steps by default); the window depends only on the demo's length, so each window defines a
reversible move and their mixture is too.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from demoskill.segment import forward, kernels
from demoskill.segment.params import draw_theta
from demoskill.segment.state import ChainState

if TYPE_CHECKING:
    from demoskill.segment.ardata import ARData
    from demoskill.segment.sampler import SamplerSettings


def demo_log_likelihood(log_lik: np.ndarray, eta: np.ndarray, active: np.ndarray) -> float:
    """:math:`\\log p(y^{(i)} | F_i, \\theta, \\eta^{(i)})` (forward algorithm)."""
    return float(forward.forward_log_likelihood(log_lik, eta, active.astype(np.int64)))


def sample_shared_features(
    state: ChainState,
    data: ARData,
    settings: SamplerSettings,
    rng: np.random.Generator,
    log_lik: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    r"""One MH flip per (demo, skill owned by another demo); demos in random order, every
    flip of every demo in one kernel call (:func:`forward.shared_flips`).

    Returns
    -------
    demo_ll : (N,)
        Each demo's final :math:`\log p(y^{(i)} | F_i, \theta, \eta^{(i)})`.
    messages : (n_steps, K + 1)
        Each demo's filtered marginals under its final features (for FFBS).
    """
    N, K = state.features.shape
    lik, shift = forward.scaled_likelihoods(log_lik)
    order = rng.permutation(N)
    log_u = np.log1p(-rng.random((N, K)))  # logs of uniforms on (0, 1]
    messages = np.empty((log_lik.shape[0], K + 1))
    demo_ll = forward.shared_flips(
        lik, shift, log_lik, data.offsets, np.stack(state.eta), state.features, order, log_u,
        N + state.c - 1.0, state.n_known, messages,
    )  # fmt: skip
    return demo_ll, messages


def _birth_probability(state: ChainState, i: int, unique: np.ndarray) -> float:
    death_possible = unique.size >= 1 and state.features[i].sum() >= 2
    return 0.5 if death_possible else 1.0


def _unique_skills(state: ChainState, i: int) -> np.ndarray:
    F = state.features
    only_i = F[i] & (F.sum(axis=0) == 1)
    only_i[: state.n_known] = False
    return np.flatnonzero(only_i)


def _proposal(data: ARData, settings: SamplerSettings, i: int, rng: np.random.Generator):
    """The birth proposal for demo ``i``: ``(log q(A, L_sigma), sample())``."""
    pa = settings.prior.arrays
    prior_args = (pa.M, pa.chol_K, pa.chol_S0, pa.nu0)
    if settings.birth_proposal == "prior":
        return (
            lambda A, L: kernels.mniw_log_density(*prior_args, A, L),
            lambda: draw_theta(pa, None, rng),
        )
    T = int(data.lengths[i])
    shortest, longest = settings.birth_window
    length = int(rng.integers(shortest, longest + 1))
    length = min(length, T)
    start = int(rng.integers(0, T - length + 1))
    sl = slice(start, start + length)
    z = np.zeros(length, dtype=np.int64)
    rows = data.design[data.demo_slice(i)][sl]
    Sxx, Syx, Syy, n = kernels.accumulate_stats(rows, z, 1, data.n_dims)
    window = (Sxx[0], Syx[0], Syy[0], float(n[0]))
    post_args = kernels.mniw_posterior(*window, pa.K, pa.MK, pa.MKM, pa.S0, pa.nu0)

    def log_q(A: np.ndarray, L: np.ndarray) -> float:
        return float(
            np.logaddexp(
                kernels.mniw_log_density(*prior_args, A, L),
                kernels.mniw_log_density(*post_args, A, L),
            )
            + math.log(0.5)
        )

    def draw() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return draw_theta(pa, None if rng.random() < 0.5 else window, rng)

    return log_q, draw


def sample_unique_features(
    state: ChainState,
    data: ARData,
    settings: SamplerSettings,
    rng: np.random.Generator,
    log_lik: np.ndarray,
    demo_ll: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One reversible-jump birth or death per demo.

    ``demo_ll`` are the demos' current log-likelihoods if known (from the flips). Returns the
    updated ``log_lik`` and which demos' features changed.
    """
    N = state.n_demos
    changed = np.zeros(N, dtype=bool)
    for i in range(N):
        before = state.n_skills, int(state.features[i].sum())
        unique = _unique_skills(state, i)
        p_birth = _birth_probability(state, i, unique)
        lam = state.gamma * state.c / (state.c + N - 1.0)
        log_q, draw = _proposal(data, settings, i, rng)
        rows = log_lik[data.demo_slice(i)]
        active = state.active(i)
        if demo_ll is None:
            ll = demo_log_likelihood(rows, state.eta[i], active)
        else:
            ll = float(demo_ll[i])
        if rng.random() < p_birth:
            log_lik = _try_birth(state, data, settings, rng, log_lik, i, unique, p_birth, lam,
                                 log_q, draw, ll)  # fmt: skip
        else:
            log_lik = _try_death(state, data, settings, rng, log_lik, i, unique, lam, log_q, ll)
        changed[i] = (state.n_skills, int(state.features[i].sum())) != before
    return log_lik, changed


def _try_birth(state, data, settings, rng, log_lik, i, unique, p_birth, lam, log_q, draw, ll):
    if settings.max_skills is not None and state.n_skills >= settings.max_skills:
        return log_lik
    A, Sigma, L = draw()
    K = state.n_skills
    sl = data.demo_slice(i)
    new_col = kernels.ar_log_likelihoods(data.design[sl], A[None], L[None])
    rows = np.concatenate([log_lik[sl], new_col], axis=1)
    eta_i = np.empty((K + 1, K + 1))
    eta_i[:K, :K] = state.eta[i]
    fresh = _fresh_eta_entries(K, state.alpha, state.kappa, rng)
    eta_i[K, :K], eta_i[:K, K], eta_i[K, K] = fresh
    active = np.append(state.active(i), K)
    ll_new = demo_log_likelihood(rows, eta_i, active)
    pa = settings.prior.arrays
    log_prop = kernels.mniw_log_density(pa.M, pa.chol_K, pa.chol_S0, pa.nu0, A, L) - log_q(A, L)
    # the reverse death is chosen with probability 1/2 (a death is possible after a birth)
    log_a = ll_new - ll + math.log(lam / (unique.size + 1)) + log_prop + math.log(0.5 / p_birth)
    if not (log_a >= 0 or rng.random() < math.exp(log_a)):
        return log_lik
    owners = np.zeros(state.n_demos, dtype=bool)
    owners[i] = True
    etas = [
        fresh if d == i else _fresh_eta_entries(K, state.alpha, state.kappa, rng)
        for d in range(state.n_demos)
    ]
    state.append_skill(owners, A, Sigma, etas)
    full_col = kernels.ar_log_likelihoods(data.design, A[None], L[None])
    return np.concatenate([log_lik, full_col], axis=1)


def _try_death(state, data, settings, rng, log_lik, i, unique, lam, log_q, ll):
    if unique.size == 0 or state.features[i].sum() < 2:
        return log_lik
    k = int(unique[rng.integers(unique.size)])
    F_i = state.features[i].copy()
    F_i[k] = False
    rows = log_lik[data.demo_slice(i)]
    ll_new = demo_log_likelihood(rows, state.eta[i], np.flatnonzero(F_i))
    pa = settings.prior.arrays
    A, L = state.A[k], state.L_sigma[k]
    log_prop = log_q(A, L) - kernels.mniw_log_density(pa.M, pa.chol_K, pa.chol_S0, pa.nu0, A, L)
    # reverse birth: chosen with p_b of the smaller state, new skill one of n - 1 + 1 = n
    death_possible_after = (unique.size - 1) >= 1 and F_i.sum() >= 2
    p_birth_after = 0.5 if death_possible_after else 1.0
    log_a = ll_new - ll - math.log(lam / unique.size) + log_prop + math.log(p_birth_after / 0.5)
    if not (log_a >= 0 or rng.random() < math.exp(log_a)):
        return log_lik
    keep = np.ones(state.n_skills, dtype=bool)
    keep[k] = False
    state.keep_skills(keep)
    return log_lik[:, keep]


def _fresh_eta_entries(
    K: int, alpha: float, kappa: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, float]:
    """Prior weights for a new skill: to the K old ones, from them, and to itself."""
    tiny = np.finfo(float).tiny
    row = np.maximum(rng.gamma(alpha, size=K), tiny)
    col = np.maximum(rng.gamma(alpha, size=K), tiny)
    diag = max(float(rng.gamma(alpha + kappa)), tiny)
    return row, col, diag
