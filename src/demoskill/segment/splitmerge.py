"""Sequentially-allocated split-merge moves on the features and modes (Hughes et al. 2012).

The move targets the collapsed posterior with :math:`\\theta` and :math:`\\eta` integrated out,

.. math::

    \\log \\pi(F, z) = \\log p(F \\mid \\gamma, c) + \\sum_i \\log p(z^{(i)} \\mid F_i, \\alpha,
    \\kappa) + \\sum_k \\log p(Y_k \\mid X_k),

(:func:`densities.log_ibp`, :func:`densities.log_modes_collapsed`, the MNIW marginal
likelihood). Two anchor steps are drawn uniformly from all steps. If both carry skill ``k``,
propose to split it: the anchors seed two new skills, then the demos owning ``k`` are visited
in random order and each of their ``k`` steps is allocated to one of the two in time order
(:func:`kernels.sequential_allocation`); a demo owns the new skills it uses, and a demo that
owns ``k`` without using it gets one of the two at random (probability 1/2). If the anchors
carry different skills, propose the deterministic merge. With :math:`q` the probability of
the split allocation,

.. math::

    \\log a_{\\text{split}} = \\log\\pi(\\text{split}) - \\log\\pi(\\text{merged}) - \\log q,
    \\qquad
    \\log a_{\\text{merge}} = \\log\\pi(\\text{merged}) - \\log\\pi(\\text{split}) + \\log q,

the merge's :math:`q` being that of the split which would recreate the current state (zero,
and the merge rejected, when a demo's ownership is not what that split could produce). The
accepted state's :math:`\\theta` and :math:`\\eta` are redrawn by the sweep's next steps.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from demoskill.segment import kernels
from demoskill.segment.densities import log_ibp
from demoskill.segment.mniw import MNIWPrior
from demoskill.segment.state import ChainState

if TYPE_CHECKING:
    from demoskill.segment.ardata import ARData
    from demoskill.segment.sampler import SamplerSettings


def prior_constants(prior: MNIWPrior) -> tuple:
    """The arguments of :func:`kernels.log_marginal` that depend on the prior only."""
    MK = prior.M @ prior.K
    return (
        np.ascontiguousarray(prior.K),
        np.ascontiguousarray(MK),
        np.ascontiguousarray(MK @ prior.M.T),
        np.ascontiguousarray(prior.S0),
        float(prior.nu0),
        float(np.linalg.slogdet(prior.K)[1]),
        float(np.linalg.slogdet(prior.S0)[1]),
    )


def allocation_constants(prior: MNIWPrior) -> tuple:
    """The prior arguments of :func:`kernels.sequential_allocation`."""
    return (
        np.ascontiguousarray(np.linalg.cholesky(prior.K)),
        np.ascontiguousarray(prior.M),
        np.ascontiguousarray(np.linalg.cholesky(prior.S0)),
        float(prior.nu0),
    )


def _log_marginal(stats: tuple, k: int, consts: tuple) -> float:
    Sxx, Syx, Syy, n = stats
    return float(kernels.log_marginal(Sxx[k], Syx[k], Syy[k], float(n[k]), *consts))


def _stats_log_marginal(Sxx, Syx, Syy, n, consts) -> float:
    return float(kernels.log_marginal(Sxx, Syx, Syy, float(n), *consts))


def _log_modes(state: ChainState, demos, features, modes) -> float:
    K = features.shape[1]
    return sum(
        kernels.log_modes_collapsed(
            modes[d], np.flatnonzero(features[d]), K, state.alpha, state.kappa
        )
        for d in demos
    )


def split_merge(
    state: ChainState, data: ARData, settings: SamplerSettings, rng: np.random.Generator
) -> int:
    """Run ``settings.split_merge_trials`` trials; returns how many were accepted."""
    consts = (prior_constants(settings.prior), allocation_constants(settings.prior))
    accepted = 0
    for _ in range(settings.split_merge_trials):
        accepted += _trial(state, data, settings, rng, consts)
    return accepted


def _trial(state, data, settings, rng, consts) -> bool:
    T = data.Y.shape[0]
    if T < 2:
        return False
    r1, r2 = (int(r) for r in rng.choice(T, size=2, replace=False))
    z_all = np.concatenate(state.modes)
    k1, k2 = int(z_all[r1]), int(z_all[r2])
    if k1 < state.n_known or k2 < state.n_known:
        return False
    if k1 == k2:
        if settings.max_skills is not None and state.n_skills >= settings.max_skills:
            return False
        return _split(state, data, rng, consts, k1, r1, r2, z_all)
    return _merge(state, data, rng, consts, k1, k2, r1, r2, z_all)


def _allocation_inputs(state, data, order, skills, r1, r2, z_all):
    """Rows of ``skills`` demo by demo in ``order`` (time order within a demo) and flags."""
    mask = z_all == skills[0]
    for k in skills[1:]:
        mask |= z_all == k
    rows_all = np.flatnonzero(mask)
    bounds = np.searchsorted(rows_all, data.offsets)
    rows = [rows_all[bounds[d] : bounds[d + 1]] for d in order]
    counts = [r.size for r in rows]
    steps = np.concatenate(rows).astype(np.int64) if rows else np.zeros(0, dtype=np.int64)
    starts = np.zeros(steps.size, dtype=np.int64)
    first = np.cumsum([0, *counts[:-1]])
    starts[first[np.asarray(counts) > 0]] = 1
    given = np.where(z_all[steps] == skills[0], 0, 1).astype(np.int64)
    fixed = np.full(steps.size, -1, dtype=np.int64)
    fixed[steps == r1] = 0
    fixed[steps == r2] = 1
    return steps, starts, fixed, given, counts


def _split(state, data, rng, consts, k, r1, r2, z_all) -> bool:
    F = state.features
    order = rng.permutation(np.flatnonzero(F[:, k]))
    steps, starts, fixed, _, counts = _allocation_inputs(state, data, order, [k], r1, r2, z_all)
    u = rng.random(steps.size)
    none = np.full(steps.size, -1, dtype=np.int64)
    labels, log_q, Sxx2, Syx2, Syy2, n2, log_marg = kernels.sequential_allocation(
        data.Y, data.X, steps, starts, fixed, none, u, state.alpha, state.kappa, *consts[1]
    )
    K = state.n_skills
    new_F = np.concatenate([F, np.zeros((F.shape[0], 1), dtype=bool)], axis=1)
    new_modes = list(state.modes)
    offset = 0
    for d, cnt in zip(order, counts, strict=True):
        lab = labels[offset : offset + cnt]
        offset += cnt
        if cnt == 0:
            use_a = rng.random() < 0.5
            log_q += math.log(0.5)
            new_F[d, k], new_F[d, K] = use_a, not use_a
            continue
        new_F[d, k], new_F[d, K] = bool(np.any(lab == 0)), bool(np.any(lab == 1))
        z = state.modes[d].copy()
        pos = np.flatnonzero(z == k)
        z[pos[lab == 1]] = K
        new_modes[d] = z
    nk = state.n_known  # known columns are unchanged by the move; their IBP terms cancel
    log_pi = (
        log_ibp(new_F[:, nk:], state.gamma, state.c)
        - log_ibp(F[:, nk:], state.gamma, state.c)
        + _log_modes(state, order, new_F, new_modes)
        - _log_modes(state, order, F, state.modes)
        + log_marg[0]
        + log_marg[1]
        - _log_marginal(state.stats, k, consts[0])
    )
    log_a = log_pi - log_q
    if not (log_a >= 0 or rng.random() < math.exp(log_a)):
        return False
    owners_b = new_F[:, K].copy()
    # placeholders: the eta move that must follow (REQUIRED_MOVES) redraws the owned blocks
    # and the next sweep's refresh the auxiliary entries
    etas = [(np.ones(K), np.ones(K), 1.0)] * state.n_demos
    state.append_skill(owners_b, state.A[k].copy(), state.Sigma[k].copy(), etas)
    state.features[:, k] = new_F[:, k]
    state.modes = new_modes
    for s, new in zip(state.stats, (Sxx2, Syx2, Syy2, n2), strict=True):
        s[k] = new[0]
        s[K] = new[1]
    return True


def _merge(state, data, rng, consts, ka, kb, r1, r2, z_all) -> bool:
    F = state.features
    owners = F[:, ka] | F[:, kb]
    order = rng.permutation(np.flatnonzero(owners))
    steps, starts, fixed, given, counts = _allocation_inputs(
        state, data, order, [ka, kb], r1, r2, z_all
    )
    log_q = 0.0
    offset = 0
    for d, cnt in zip(order, counts, strict=True):
        lab = given[offset : offset + cnt]
        offset += cnt
        own = (bool(F[d, ka]), bool(F[d, kb]))
        if cnt == 0:
            if own == (True, True):
                return False  # no split could produce this state
            log_q += math.log(0.5)
        elif own != (bool(np.any(lab == 0)), bool(np.any(lab == 1))):
            return False
    keep = np.ones(state.n_skills, dtype=bool)
    keep[kb] = False
    merged_F = F.copy()
    merged_F[:, ka] = owners
    merged_F = merged_F[:, keep]
    new_index = np.cumsum(keep) - 1
    new_index[kb] = new_index[ka]
    merged_modes = [new_index[z] for z in state.modes]
    Sxx, Syx, Syy, n = state.stats
    m_stats = (Sxx[ka] + Sxx[kb], Syx[ka] + Syx[kb], Syy[ka] + Syy[kb], n[ka] + n[kb])
    nk = state.n_known  # known columns are unchanged by the move; their IBP terms cancel
    log_pi = (
        log_ibp(merged_F[:, nk:], state.gamma, state.c)
        - log_ibp(F[:, nk:], state.gamma, state.c)
        + _log_modes(state, order, merged_F, merged_modes)
        - _log_modes(state, order, F, state.modes)
        + _stats_log_marginal(*m_stats, consts[0])
        - _log_marginal(state.stats, ka, consts[0])
        - _log_marginal(state.stats, kb, consts[0])
    )
    # log q <= 0: decide against the uniform first and skip the allocation when it cannot win
    log_u = math.log(rng.random())
    if log_pi + log_q < log_u:
        return False
    u = np.zeros(steps.size)
    _, log_alloc, _, _, _, _, _ = kernels.sequential_allocation(
        data.Y, data.X, steps, starts, fixed, given, u, state.alpha, state.kappa, *consts[1]
    )
    if log_pi + log_q + log_alloc < log_u:
        return False
    for s, new in zip(state.stats, m_stats, strict=True):
        s[ka] = new
    state.features[:, ka] = owners
    state.keep_skills(keep)  # drops kb and relabels; kb's steps must become ka first
    state.modes = merged_modes
    return True
