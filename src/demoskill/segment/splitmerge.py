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
accepted state's :math:`\\theta` and :math:`\\eta` are redrawn by the sweep's next steps
(``REQUIRED_MOVES``).

With candidate reference frames (:mod:`demoskill.segment.framed`) the target also has the
uniform prior :math:`1/F` of every skill's frame: a split allocates in the frame of the skill
it splits and gives both parts that frame (:math:`\\log\\pi` gains :math:`-\\log F`), and
only two skills of one frame are merged (:math:`+\\log F`); a merge of skills in different
frames has no reverse split and is rejected.

All trials of a sweep are one kernel call (:func:`split_merge_trials`) on copies of the
features, modes and statistics with room for the new skills; a merged skill's column is
emptied and dropped afterwards. The kernel allocates with :func:`kernels.allocate_split`
and sums the new skills' statistics (:func:`kernels.allocation_stats`) only for an accepted
split. Random numbers (:class:`SplitMergeRandoms`) are drawn before it;
:func:`split_merge_numpy` is the reference, the same trials on the chain state one at a time.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numba
import numpy as np

from demoskill.segment import kernels
from demoskill.segment.densities import log_ibp, log_ibp_counts
from demoskill.segment.mniw import MNIWPrior
from demoskill.segment.state import ChainState

if TYPE_CHECKING:
    from demoskill.segment.ardata import ARData
    from demoskill.segment.sampler import SamplerSettings


def prior_constants(prior: MNIWPrior) -> tuple:
    """The arguments of :func:`kernels.log_marginal` that depend on the prior only."""
    pa = prior.arrays
    return (pa.K, pa.MK, pa.MKM, pa.S0, pa.nu0, pa.logdet_K, pa.logdet_S0)


def allocation_constants(prior: MNIWPrior) -> tuple:
    """The prior arguments of :func:`kernels.sequential_allocation`."""
    pa = prior.arrays
    return (pa.chol_K, pa.M, pa.chol_S0, pa.nu0)


def _log_marginal(stats: tuple, k: int, consts: tuple) -> float:
    Sxx, Syx, Syy, n = stats
    return float(kernels.log_marginal(Sxx[k], Syx[k], Syy[k], float(n[k]), *consts))


def _stats_log_marginal(Sxx, Syx, Syy, n, consts) -> float:
    return float(kernels.log_marginal(Sxx, Syx, Syy, float(n), *consts))


def _log_modes(state: ChainState, demos, features, modes, dur: int = 1) -> float:
    K = features.shape[1]
    return sum(
        kernels.log_modes_collapsed(
            modes[d], np.flatnonzero(features[d]), K, state.alpha, state.kappa, dur
        )
        for d in demos
    )


class SplitMergeRandoms(NamedTuple):
    """The random numbers of one sweep's split-merge trials, per trial ``t``: the two anchor
    rows ``anchors[t]`` (distinct, uniform), the owners' visiting order (increasing
    ``keys[t]``), the allocation's uniforms ``allocation[t]`` (one per step), the 50/50
    choice ``coins[t, d]`` of a demo that owns the split skill without using it, and the
    acceptance uniform ``accept[t]``."""

    anchors: np.ndarray
    keys: np.ndarray
    allocation: np.ndarray
    coins: np.ndarray
    accept: np.ndarray


def draw_split_merge_randoms(
    state: ChainState, data: ARData, settings: SamplerSettings, rng: np.random.Generator
) -> SplitMergeRandoms:
    """The random numbers of ``settings.split_merge_trials`` trials, in the fields' order."""
    trials = int(settings.split_merge_trials)
    T = int(data.Y.shape[0])
    N = state.n_demos
    first = rng.integers(T, size=trials)
    second = rng.integers(max(T - 1, 1), size=trials)
    second += second >= first
    uniforms = rng.random((trials, 2 * N + T + 1))  # one call: keys, allocation, coins, accept
    # contiguous copies: the kernel is compiled once for C-order arrays (a slice is C-order or
    # not depending on the number of trials)
    return SplitMergeRandoms(
        np.stack([first, second], axis=1).astype(np.int64),
        np.ascontiguousarray(uniforms[:, :N]),
        np.ascontiguousarray(uniforms[:, N : N + T]),
        np.ascontiguousarray(uniforms[:, N + T : 2 * N + T]),
        np.ascontiguousarray(uniforms[:, -1]),
    )


def split_merge(
    state: ChainState, data: ARData, settings: SamplerSettings, rng: np.random.Generator
) -> int:
    """Run ``settings.split_merge_trials`` trials in one kernel call; returns how many were
    accepted."""
    if int(settings.split_merge_trials) == 0 or data.Y.shape[0] < 2:
        return 0
    randoms = draw_split_merge_randoms(state, data, settings, rng)
    return apply_split_merge(state, data, settings, randoms)


def apply_split_merge(
    state: ChainState, data: ARData, settings: SamplerSettings, r: SplitMergeRandoms
) -> int:
    """The trials of ``r`` by :func:`split_merge_trials`, written back to the state."""
    N, K = state.features.shape
    F, stats, frames = _with_room(state.features, *state.stats, state.frames, r.accept.size)
    z = state.all_modes()  # the kernel's working copy
    cap = -1 if settings.max_skills is None else int(settings.max_skills)
    accepted, K_new, parent = split_merge_trials(
        data.frame_Y, data.frame_X, frames, data.offsets, z, F, stats, K, state.alpha,
        state.kappa, state.gamma, state.c, state.n_known, cap, prior_constants(settings.prior),
        allocation_constants(settings.prior), r, int(settings.min_duration),
    )  # fmt: skip
    if accepted == 0:
        return 0
    # new skills start with their parent's theta and placeholder weights: the theta and eta
    # moves that must follow redraw them
    for k in range(K, K_new):
        p = int(parent[k])
        placeholders = [(np.ones(k), np.ones(k), 1.0)] * N
        state.append_skill(
            F[:, k], state.A[p].copy(), state.Sigma[p].copy(), placeholders, int(frames[k])
        )
    state.features = F[:, :K_new].copy()
    state.stats = tuple(s[:K_new].copy() for s in stats)  # type: ignore[assignment]
    offsets = data.offsets
    state.modes = [z[offsets[i] : offsets[i + 1]].copy() for i in range(N)]
    keep = state.features.any(axis=0)
    keep[: state.n_known] = True
    state.keep_skills(keep)
    return int(accepted)


_jit = numba.njit(cache=True, nogil=True)


@_jit
def _with_room(features, Sxx, Syx, Syy, n, frames, extra):  # fmt: skip
    """Copies of the features (N, K), statistics (K, ...) and frames (K,) with ``extra``
    empty skills appended (zero columns and entries), for :func:`split_merge_trials`."""
    N, K = features.shape
    room = K + extra
    F = np.zeros((N, room), dtype=np.bool_)
    F[:, :K] = features
    Sxx2 = np.zeros((room, Sxx.shape[1], Sxx.shape[2]))
    Sxx2[:K] = Sxx
    Syx2 = np.zeros((room, Syx.shape[1], Syx.shape[2]))
    Syx2[:K] = Syx
    Syy2 = np.zeros((room, Syy.shape[1], Syy.shape[2]))
    Syy2[:K] = Syy
    n2 = np.zeros(room)
    n2[:K] = n
    frames2 = np.zeros(room, dtype=np.int64)
    frames2[:K] = frames
    return F, (Sxx2, Syx2, Syy2, n2), frames2


@_jit
def _alive_counts(F: np.ndarray, K: int, first: int, extra: np.ndarray) -> np.ndarray:
    """Owners of the columns ``first..K-1`` that have owners, then ``extra``'s if it has any
    (the labelled IBP of the live new skills)."""
    N = F.shape[0]
    out = np.empty(K - first + 1)
    n = 0
    for k in range(first, K):
        m = 0.0
        for i in range(N):
            m += F[i, k]
        if m > 0:
            out[n] = m
            n += 1
    m = 0.0
    for i in range(extra.shape[0]):
        m += extra[i]
    if m > 0:
        out[n] = m
        n += 1
    return out[:n]


@_jit
def _demo_log_modes(z, r0, r1, F, d, K, alpha, kappa, dur) -> float:
    active = np.flatnonzero(F[d, :K])
    return kernels.log_modes_collapsed(z[r0:r1], active, K, alpha, kappa, dur)


@_jit
def _current_log_modes(cache, z, offsets, F, d, K, alpha, kappa, dur) -> float:
    """:func:`_demo_log_modes` of demo ``d`` in the current state, kept in ``cache[d]`` (NaN:
    not computed since the demo last changed). It does not depend on ``K``."""
    if np.isnan(cache[d]):
        cache[d] = _demo_log_modes(z, offsets[d], offsets[d + 1], F, d, K, alpha, kappa, dur)
    return cache[d]


@_jit
def _skill_marginal(cache, stats, k, marginal) -> float:
    """:func:`kernels.log_marginal` of skill ``k``'s statistics, kept in ``cache[k]`` (NaN:
    not computed since the skill last changed)."""
    if np.isnan(cache[k]):
        Sxx, Syx, Syy, ns = stats
        cache[k] = kernels.log_marginal(Sxx[k], Syx[k], Syy[k], ns[k], *marginal)
    return cache[k]


@_jit
def _steps_of(z, offsets, order, ka, kb, r1, r2):
    """Rows with label ``ka`` or ``kb``, demo by demo in ``order`` and in time order within a
    demo, and the allocation flags (see :func:`kernels.sequential_allocation`)."""
    total = 0
    for d in order:
        for row in range(offsets[d], offsets[d + 1]):
            if z[row] == ka or z[row] == kb:
                total += 1
    steps = np.empty(total, dtype=np.int64)
    starts = np.zeros(total, dtype=np.int64)
    fixed = np.full(total, -1, dtype=np.int64)
    given = np.empty(total, dtype=np.int64)
    counts = np.zeros(order.shape[0], dtype=np.int64)
    s = 0
    for j in range(order.shape[0]):
        d = order[j]
        for row in range(offsets[d], offsets[d + 1]):
            if z[row] == ka or z[row] == kb:
                steps[s] = row
                starts[s] = 1 if counts[j] == 0 else 0
                given[s] = 0 if z[row] == ka else 1
                if row == r1:
                    fixed[s] = 0
                elif row == r2:
                    fixed[s] = 1
                counts[j] += 1
                s += 1
    return steps, starts, fixed, given, counts


@_jit
def _order(F, k1, k2, keys):
    N = F.shape[0]
    demos = np.array([d for d in range(N) if F[d, k1] or F[d, k2]], dtype=np.int64)
    return demos[np.argsort(keys[demos], kind="mergesort")]


@_jit
def split_merge_trials(
    Ys, Xs, frames, offsets, z, F, stats, K, alpha, kappa, gamma, c, n_known, max_skills,
    marginal, allocation, r, dur=1,
):  # fmt: skip
    """Every split-merge trial of a sweep (module docstring), in place on the labels ``z``,
    the features ``F`` (N, room), ``stats`` (room, ...) and ``frames`` (room,) whose first
    ``K`` columns are the chain's; a split adds column ``K``, ``K + 1``, ... in the frame of
    the skill it splits; a merge empties the second skill's. ``Ys``, ``Xs`` are
    ``(F, n_steps, ·)``: the data seen from every frame (:attr:`ARData.frame_Y`).

    ``marginal`` and ``allocation`` are :func:`prior_constants` and
    :func:`allocation_constants`; ``r`` is :class:`SplitMergeRandoms`.

    Returns
    -------
    accepted : int
    K : int, the columns in use.
    parent : (room,) for each new column the skill it was split from.
    """
    Sxx, Syx, Syy, ns = stats
    N = F.shape[0]
    log_F = math.log(Ys.shape[0])  # the frame prior of one skill is 1 / F
    parent = np.full(F.shape[1], -1, dtype=np.int64)
    none = np.empty(0, dtype=np.bool_)
    live = 0
    for k in range(K):
        if F[:, k].any():
            live += 1
    accepted = 0
    # terms of the current state, computed when first needed and kept until an accepted
    # trial changes them: each demo's log p(z | F), each skill's log marginal, the IBP term
    modes_now = np.full(N, np.nan)
    marginal_now = np.full(F.shape[1], np.nan)
    log_ibp_old = np.nan
    for t in range(r.accept.shape[0]):
        r1, r2 = r.anchors[t, 0], r.anchors[t, 1]
        k1, k2 = z[r1], z[r2]
        if k1 < n_known or k2 < n_known:
            continue
        if np.isnan(log_ibp_old):
            log_ibp_old = log_ibp_counts(_alive_counts(F, K, n_known, none), N, gamma, c)
        log_u = math.log(r.accept[t])
        if k1 == k2:
            if max_skills >= 0 and live >= max_skills:
                continue
            k = k1
            f = frames[k]
            order = _order(F, k, k, r.keys[t])
            steps, starts, fixed, _, counts = _steps_of(z, offsets, order, k, k, r1, r2)
            labels, log_q, _, log_marg = kernels.allocate_split(
                Ys[f], Xs[f], steps, starts, fixed, np.full(steps.shape[0], -1, dtype=np.int64),
                r.allocation[t, : steps.shape[0]], alpha, kappa, *allocation,
            )  # fmt: skip
            new_F = F.copy()
            new_z = z.copy()
            s = 0
            for j in range(order.shape[0]):
                d = order[j]
                if counts[j] == 0:
                    use_a = r.coins[t, d] < 0.5
                    log_q += math.log(0.5)
                    new_F[d, k], new_F[d, K] = use_a, not use_a
                    continue
                has0 = False
                has1 = False
                for _ in range(counts[j]):
                    if labels[s] == 1:
                        new_z[steps[s]] = K
                        has1 = True
                    else:
                        has0 = True
                    s += 1
                new_F[d, k], new_F[d, K] = has0, has1
            log_pi = (
                log_ibp_counts(_alive_counts(new_F, K, n_known, new_F[:, K]), N, gamma, c)
                - log_ibp_old
                + log_marg[0]
                + log_marg[1]
                - _skill_marginal(marginal_now, stats, k, marginal)
                - log_F  # the new skill's frame prior
            )
            for d in order:
                r0_, r1_ = offsets[d], offsets[d + 1]
                log_pi += _demo_log_modes(new_z, r0_, r1_, new_F, d, K + 1, alpha, kappa, dur)
                log_pi -= _current_log_modes(modes_now, z, offsets, F, d, K, alpha, kappa, dur)
            if not log_u < log_pi - log_q:
                continue
            for d in order:
                modes_now[d] = np.nan
            marginal_now[k] = np.nan
            log_ibp_old = np.nan
            # the new skills' statistics, summed as sequential_allocation does: accepted only
            Sxx2, Syx2, Syy2, n2 = kernels.allocation_stats(Ys[f], Xs[f], steps, fixed, labels)
            F[:, :] = new_F
            z[:] = new_z
            Sxx[k], Syx[k], Syy[k], ns[k] = Sxx2[0], Syx2[0], Syy2[0], n2[0]
            Sxx[K], Syx[K], Syy[K], ns[K] = Sxx2[1], Syx2[1], Syy2[1], n2[1]
            parent[K] = k
            frames[K] = f
            K += 1
            live += 1
            accepted += 1
        else:
            ka, kb = k1, k2
            if frames[ka] != frames[kb]:
                continue  # no split (which keeps the frame) could produce this pair
            f = frames[ka]
            order = _order(F, ka, kb, r.keys[t])
            steps, starts, fixed, given, counts = _steps_of(z, offsets, order, ka, kb, r1, r2)
            log_q = 0.0
            feasible = True
            s = 0
            for j in range(order.shape[0]):
                d = order[j]
                has0 = False
                has1 = False
                for _ in range(counts[j]):
                    if given[s] == 0:
                        has0 = True
                    else:
                        has1 = True
                    s += 1
                if counts[j] == 0:
                    if F[d, ka] and F[d, kb]:
                        feasible = False  # no split could produce this state
                        break
                    log_q += math.log(0.5)
                elif F[d, ka] != has0 or F[d, kb] != has1:
                    feasible = False
                    break
            if not feasible:
                continue
            merged_F = F.copy()
            for d in order:
                merged_F[d, ka] = True
            merged_F[:, kb] = False
            merged_z = z.copy()
            for row in range(z.shape[0]):
                if z[row] == kb:
                    merged_z[row] = ka
            m_stats = (Sxx[ka] + Sxx[kb], Syx[ka] + Syx[kb], Syy[ka] + Syy[kb], ns[ka] + ns[kb])
            log_pi = (
                log_ibp_counts(_alive_counts(merged_F, K, n_known, none), N, gamma, c)
                - log_ibp_old
                + kernels.log_marginal(*m_stats, *marginal)
                - _skill_marginal(marginal_now, stats, ka, marginal)
                - _skill_marginal(marginal_now, stats, kb, marginal)
                + log_F  # one frame prior fewer
            )
            for d in order:
                r0_, r1_ = offsets[d], offsets[d + 1]
                log_pi += _demo_log_modes(merged_z, r0_, r1_, merged_F, d, K, alpha, kappa, dur)
                log_pi -= _current_log_modes(modes_now, z, offsets, F, d, K, alpha, kappa, dur)
            # log q <= 0: decide against the uniform first, skip the allocation if it cannot win
            if log_pi + log_q < log_u:
                continue
            _, log_alloc, _, _ = kernels.allocate_split(
                Ys[f], Xs[f], steps, starts, fixed, given, np.zeros(steps.shape[0]), alpha, kappa,
                *allocation,
            )  # fmt: skip
            if log_pi + log_q + log_alloc < log_u:
                continue
            for d in order:
                modes_now[d] = np.nan
            marginal_now[ka] = np.nan
            marginal_now[kb] = np.nan
            log_ibp_old = np.nan
            F[:, :] = merged_F
            z[:] = merged_z
            Sxx[ka], Syx[ka], Syy[ka], ns[ka] = m_stats
            Sxx[kb], Syx[kb], Syy[kb], ns[kb] = 0.0, 0.0, 0.0, 0.0
            live -= 1
            accepted += 1
    return accepted, K, parent


def split_merge_numpy(
    state: ChainState, data: ARData, settings: SamplerSettings, r: SplitMergeRandoms
) -> int:
    """Reference of :func:`split_merge`: the trials on the chain state one at a time (Python
    around the allocation kernel); returns how many were accepted."""
    consts = (
        prior_constants(settings.prior),
        allocation_constants(settings.prior),
        int(settings.min_duration),
    )
    accepted = 0
    for t in range(r.accept.size):
        accepted += _trial(state, data, settings, r, t, consts)
    return accepted


def _trial(state, data, settings, r, t, consts) -> bool:
    r1, r2 = (int(v) for v in r.anchors[t])
    z_all = np.concatenate(state.modes)
    k1, k2 = int(z_all[r1]), int(z_all[r2])
    if k1 < state.n_known or k2 < state.n_known:
        return False
    if k1 == k2:
        if settings.max_skills is not None and state.n_skills >= settings.max_skills:
            return False
        return _split(state, data, r, t, consts, k1, r1, r2, z_all)
    return _merge(state, data, r, t, consts, k1, k2, r1, r2, z_all)


def _visiting_order(owners: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """The owning demos in increasing ``keys`` (a uniformly random order)."""
    demos = np.flatnonzero(owners)
    return demos[np.argsort(keys[demos], kind="stable")]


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


def _split(state, data, r, t, consts, k, r1, r2, z_all) -> bool:
    F = state.features
    frame = int(state.frames[k])
    view = data.view(frame)
    order = _visiting_order(F[:, k], r.keys[t])
    steps, starts, fixed, _, counts = _allocation_inputs(state, data, order, [k], r1, r2, z_all)
    u = r.allocation[t, : steps.size]
    none = np.full(steps.size, -1, dtype=np.int64)
    labels, log_q, Sxx2, Syx2, Syy2, n2, log_marg = kernels.sequential_allocation(
        view.Y, view.X, steps, starts, fixed, none, u, state.alpha, state.kappa, *consts[1]
    )
    K = state.n_skills
    new_F = np.concatenate([F, np.zeros((F.shape[0], 1), dtype=bool)], axis=1)
    new_modes = list(state.modes)
    offset = 0
    for d, cnt in zip(order, counts, strict=True):
        lab = labels[offset : offset + cnt]
        offset += cnt
        if cnt == 0:
            use_a = r.coins[t, d] < 0.5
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
        + _log_modes(state, order, new_F, new_modes, consts[2])
        - _log_modes(state, order, F, state.modes, consts[2])
        + log_marg[0]
        + log_marg[1]
        - _log_marginal(state.stats, k, consts[0])
        - math.log(data.n_frames)  # the new skill's frame prior
    )
    log_a = log_pi - log_q
    if not math.log(r.accept[t]) < log_a:
        return False
    owners_b = new_F[:, K].copy()
    # placeholders: the eta move that must follow (REQUIRED_MOVES) redraws the owned blocks
    # and the next sweep's refresh the auxiliary entries
    etas = [(np.ones(K), np.ones(K), 1.0)] * state.n_demos
    state.append_skill(owners_b, state.A[k].copy(), state.Sigma[k].copy(), etas, frame)
    state.features[:, k] = new_F[:, k]
    state.modes = new_modes
    for s, new in zip(state.stats, (Sxx2, Syx2, Syy2, n2), strict=True):
        s[k] = new[0]
        s[K] = new[1]
    return True


def _merge(state, data, r, t, consts, ka, kb, r1, r2, z_all) -> bool:
    if state.frames[ka] != state.frames[kb]:
        return False  # no split (which keeps the frame) could produce this pair
    view = data.view(int(state.frames[ka]))
    F = state.features
    owners = F[:, ka] | F[:, kb]
    order = _visiting_order(owners, r.keys[t])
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
        + _log_modes(state, order, merged_F, merged_modes, consts[2])
        - _log_modes(state, order, F, state.modes, consts[2])
        + _stats_log_marginal(*m_stats, consts[0])
        - _log_marginal(state.stats, ka, consts[0])
        - _log_marginal(state.stats, kb, consts[0])
        + math.log(data.n_frames)  # one frame prior fewer
    )
    # log q <= 0: decide against the uniform first and skip the allocation when it cannot win
    log_u = math.log(r.accept[t])
    if log_pi + log_q < log_u:
        return False
    u = np.zeros(steps.size)
    _, log_alloc, _, _, _, _, _ = kernels.sequential_allocation(
        view.Y, view.X, steps, starts, fixed, given, u, state.alpha, state.kappa, *consts[1]
    )
    if log_pi + log_q + log_alloc < log_u:
        return False
    for s, new in zip(state.stats, m_stats, strict=True):
        s[ka] = new
    state.features[:, ka] = owners
    state.keep_skills(keep)  # drops kb and relabels; kb's steps must become ka first
    state.modes = merged_modes
    return True
