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
reversible move and their mixture is too. A birth's transition weights are prior draws: from
and to the demo's skills and to itself (they enter its likelihood); the other demos' weights
of the new skill are auxiliary, redrawn by the eta move's refresh before any use
(``REQUIRED_MOVES``).

With candidate reference frames (:mod:`demoskill.segment.framed`) the newborn's frame is drawn
from its uniform prior (the factors cancel) and the window posterior is taken in that frame;
a death evaluates the proposal at the dying skill's frame.

Every birth and death of a sweep is one kernel call (:func:`births_and_deaths`, reference
:func:`births_and_deaths_numpy`) fed by the random numbers of :func:`draw_birth_randoms`; it
leaves each demo's filtered marginals under its new features for FFBS.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numba
import numpy as np

from demoskill.segment import forward, kernels
from demoskill.segment.state import ChainState

if TYPE_CHECKING:
    from demoskill.segment.ardata import ARData
    from demoskill.segment.sampler import SamplerSettings

_jit = numba.njit(cache=True, nogil=True)
_TINY = np.finfo(float).tiny


# -- shared features ----------------------------------------------------------------------------
class FlipResult(NamedTuple):
    """What the shared-feature flips leave for the births and FFBS.

    ``demo_ll`` (N,): each demo's final :math:`\\log p(y^{(i)} | F_i, \\theta, \\eta^{(i)})`;
    ``messages`` (n_steps, (K + 1) d): its filtered marginals under its final features (the
    states of :func:`forward.expanded_chain`, ``d`` the minimum duration); ``lik``,
    ``shift``: :func:`forward.scaled_likelihoods` of the log densities; ``eta`` (N, K, K):
    the demos' transition weights stacked (the flips leave them as they were).
    """

    demo_ll: np.ndarray
    messages: np.ndarray
    lik: np.ndarray
    shift: np.ndarray
    eta: np.ndarray


def sample_shared_features(
    state: ChainState,
    data: ARData,
    settings: SamplerSettings,
    rng: np.random.Generator,
    log_lik: np.ndarray,
) -> FlipResult:
    """One MH flip per (demo, skill owned by another demo); demos in random order, every
    flip of every demo in one kernel call (:func:`forward.shared_flips`)."""
    N, K = state.features.shape
    lik, shift = forward.scaled_likelihoods(log_lik)
    order = rng.permutation(N)
    log_u = np.log1p(-rng.random((N, K)))  # logs of uniforms on (0, 1]
    dur = int(settings.min_duration)
    messages = np.empty((log_lik.shape[0], forward.message_width(K + 1, dur)))
    eta = np.stack(state.eta)
    demo_ll = forward.shared_flips(
        lik, shift, log_lik, data.offsets, eta, state.features, order, log_u,
        N + state.c - 1.0, state.n_known, messages, dur,
    )  # fmt: skip
    return FlipResult(demo_ll, messages, lik, shift, eta)


# -- unique features: births and deaths ---------------------------------------------------------
class BirthRandoms(NamedTuple):
    """The random numbers of one :func:`births_and_deaths` call, per demo ``i``.

    ``move[i] < p_birth`` chooses a birth; the data-driven window is rows ``start[i]`` to
    ``start[i] + length[i]`` of the demo; ``frame[i]`` is a newborn's reference frame (uniform;
    all 0 without frames); ``mixture[i] >= 0.5`` draws the newborn's
    ``theta`` from the window posterior (else the prior) with the Bartlett numbers ``chi2[i]``,
    ``normals[i]``; ``fresh_off`` holds ``2 K_i`` Gamma(alpha) weights per demo (from the new
    skill to the demo's skills, then to it) and ``fresh_diag[i]`` its Gamma(alpha + kappa)
    self weight; ``death[i]`` picks the unique skill a death removes; ``accept[i]`` decides.
    """

    move: np.ndarray
    start: np.ndarray
    length: np.ndarray
    frame: np.ndarray
    mixture: np.ndarray
    chi2: np.ndarray
    normals: np.ndarray
    fresh_off: np.ndarray
    fresh_diag: np.ndarray
    death: np.ndarray
    accept: np.ndarray


def draw_birth_randoms(
    state: ChainState, data: ARData, settings: SamplerSettings, rng: np.random.Generator
) -> BirthRandoms:
    """The random numbers of :func:`births_and_deaths` (the four uniforms in one call; the
    frames drawn only when there are several, so a run without frames draws what it did)."""
    N = state.n_demos
    T = np.diff(data.offsets)  # int64, as the integers drawn below
    D, Dr = settings.prior.n_dims, settings.prior.n_regressors
    move, mixture, death, accept = rng.random((4, N))  # one call for the four uniforms
    shortest, longest = settings.birth_window
    length = np.minimum(rng.integers(shortest, longest + 1, size=N, dtype=np.int64), T)
    start = rng.integers(0, T - length + 1, dtype=np.int64)
    if data.n_frames > 1:
        frame = rng.integers(data.n_frames, size=N).astype(np.int64)
    else:
        frame = np.zeros(N, dtype=np.int64)
    if settings.birth_proposal == "data":  # the window posterior's degrees of freedom
        nu = settings.prior.nu0 + length * (mixture >= 0.5)
    else:
        nu = np.full(N, settings.prior.nu0)
    chi2 = rng.chisquare(np.subtract.outer(nu, np.arange(D)))
    normals = rng.standard_normal((N, D * (D - 1) // 2 + D * Dr))
    fresh_off = rng.standard_gamma(state.alpha, size=2 * int(state.features.sum()))
    fresh_diag = rng.standard_gamma(state.alpha + state.kappa, size=N)
    return BirthRandoms(
        move, start, length, frame, mixture, chi2, normals, fresh_off, fresh_diag, death, accept
    )


class BirthOutcome(NamedTuple):
    """What :func:`births_and_deaths` did per demo: ``kind[i]`` is 0 (nothing), 1 (a birth:
    its ``A``, ``Sigma``, ``L_sigma``, reference frame ``frame[i]`` and the weights
    ``eta_out[i, :K_i]`` from it to the demo's skills, ``eta_in[i, :K_i]`` to it,
    ``eta_self[i]``) or 2 (the death of skill ``killed[i]``, already cleared from the
    features)."""

    kind: np.ndarray
    killed: np.ndarray
    A: np.ndarray
    Sigma: np.ndarray
    L_sigma: np.ndarray
    eta_out: np.ndarray
    eta_in: np.ndarray
    eta_self: np.ndarray
    frame: np.ndarray


@_jit
def _log_add_half(a: float, b: float) -> float:
    """``log(exp(a) / 2 + exp(b) / 2)``."""
    m = max(a, b)
    return m + math.log(0.5 * math.exp(a - m) + 0.5 * math.exp(b - m))


@_jit
def _window_posterior(design, start, length, D, K_prior, MK, MKM, S0, nu0):
    """The MNIW posterior ``(M, chol K, chol S0, nu)`` of the rows ``start .. start + length``
    of ``design`` (``[Y X]``), from their Gram matrix."""
    window = design[start : start + length]
    G = np.dot(window.T, window)
    return kernels.mniw_posterior(
        G[D:, D:].copy(), G[:D, D:].copy(), G[:D, :D].copy(), float(length), K_prior, MK, MKM,
        S0, nu0,
    )  # fmt: skip


@_jit
def births_and_deaths(
    lik, shift, log_lik, designs, frames, offsets, features, eta, A, L_sigma, demo_ll, n_known,
    lam, max_skills, data_proposal, prior, r, messages, dur=1,
):  # fmt: skip
    """One reversible-jump birth or death per demo, in demo order (module docstring).

    Parameters
    ----------
    lik, shift, log_lik : :func:`forward.scaled_likelihoods` and the log densities (n_steps,
        K); every pass is a :func:`forward.forward_scaled`, a birth's against the larger of
        the row's shift and the newborn's density. designs : (F, n_steps, D + D r), the
        ``[Y X]`` rows seen from every frame (:attr:`ARData.frame_design`). frames : (K,)
        each skill's frame. offsets : (N + 1,).
    features : (N, K) bool, deaths are cleared in place. eta : (N, K, K). A, L_sigma : (K, ...).
    demo_ll : (N,) each demo's current log likelihood (NaN: computed here); updated in place.
    lam : the birth rate :math:`\\gamma c / (c + N - 1)`. max_skills : cap on ``K+`` (< 0:
        none). data_proposal : the windowed mixture (else the prior).
    prior : ``(M, chol_K, chol_S0, nu0, K, MK, MKM, S0)``. r : :class:`BirthRandoms`.
    messages : (n_steps, >= (K + 1) dur) receives the filtered marginals of every demo whose
        likelihood is computed here (the base pass, or an accepted move's).
    dur : the minimum duration of a run (steps; :func:`forward.expanded_chain`).

    Returns
    -------
    tuple
        The fields of :class:`BirthOutcome`.
    """
    N, K = features.shape
    D, Dr = A.shape[1], A.shape[2]
    M, chol_K, chol_S0, nu0, K_prior, MK, MKM, S0 = prior
    per_skill = D * (D - 1) // 2
    kind = np.zeros(N, dtype=np.int64)
    killed = np.full(N, -1, dtype=np.int64)
    new_A = np.zeros((N, D, Dr))
    new_Sigma = np.zeros((N, D, D))
    new_L = np.zeros((N, D, D))
    max_owned = 1
    for i in range(N):
        max_owned = max(max_owned, int(features[i].sum()))
    eta_out = np.zeros((N, max_owned))
    eta_in = np.zeros((N, max_owned))
    eta_self = np.zeros(N)
    new_frame = np.zeros(N, dtype=np.int64)
    owners = np.zeros(K, dtype=np.int64)
    for i in range(N):
        for k in range(K):
            owners[k] += features[i, k]
    live = 0
    for k in range(K):
        live += owners[k] > 0
    fresh = 0
    for i in range(N):
        r0, r1 = offsets[i], offsets[i + 1]
        rows, scaled, sh = log_lik[r0:r1], lik[r0:r1], shift[r0:r1]
        owned = np.flatnonzero(features[i])
        Ka = owned.shape[0]
        unique = np.array([k for k in owned if k >= n_known and owners[k] == 1], dtype=np.int64)
        n_u = unique.shape[0]
        p_birth = 0.5 if (n_u >= 1 and Ka >= 2) else 1.0
        ll = demo_ll[i]
        if not np.isfinite(ll):
            ll = forward.forward_scaled(scaled, sh, rows, eta[i], owned, messages[r0:r1], dur)
            demo_ll[i] = ll
        # the proposal: the prior, or the 50/50 mixture with the posterior of a window seen
        # from the newborn's (uniform) frame, or the dying skill's
        Mw, LKw, LSw, nuw = M, chol_K, chol_S0, nu0
        if r.move[i] < p_birth:
            take = fresh
            fresh += 2 * Ka
            if max_skills >= 0 and live >= max_skills:
                continue
            f = r.frame[i]
            if data_proposal:
                Mw, LKw, LSw, nuw = _window_posterior(
                    designs[f], r0 + r.start[i], r.length[i], D, K_prior, MK, MKM, S0, nu0
                )
            lower = r.normals[i, :per_skill].copy()
            Z = r.normals[i, per_skill:].copy().reshape(D, Dr)
            if data_proposal and r.mixture[i] >= 0.5:
                A_new, S_new, L_new = kernels.mniw_draw(Mw, LKw, LSw, r.chi2[i], lower, Z)
            else:
                A_new, S_new, L_new = kernels.mniw_draw(M, chol_K, chol_S0, r.chi2[i], lower, Z)
            new = kernels.skill_log_densities(designs[f, r0:r1], A_new, L_new)
            logs, lik_b, shift_b = _with_newborn(rows, scaled, sh, owned, new)
            W = np.empty((Ka + 1, Ka + 1))
            for a in range(Ka):
                for b in range(Ka):
                    W[a, b] = eta[i, owned[a], owned[b]]
                W[Ka, a] = max(r.fresh_off[take + a], _TINY)
                W[a, Ka] = max(r.fresh_off[take + Ka + a], _TINY)
            W[Ka, Ka] = max(r.fresh_diag[i], _TINY)
            lp0 = kernels.mniw_log_density(M, chol_K, chol_S0, nu0, A_new, L_new)
            log_q = lp0
            if data_proposal:
                lpw = kernels.mniw_log_density(Mw, LKw, LSw, nuw, A_new, L_new)
                log_q = _log_add_half(lp0, lpw)
            # the reverse death is chosen with probability 1/2 (possible after a birth); the
            # pass stops once the skills' largest densities show that the birth cannot be
            # accepted (forward.scaled_pass), as a death's below
            rest = math.log(lam / (n_u + 1)) + lp0 - log_q + math.log(0.5 / p_birth)
            both = np.arange(Ka + 1)
            alpha = np.empty((r1 - r0, forward.message_width(Ka + 1, dur)))
            ll_new = forward.scaled_pass(
                lik_b, shift_b, logs, forward.transition_matrix(W, both), both, alpha,
                forward.largest_log_density(logs, both), math.log(r.accept[i]) + ll - rest, dur,
            )  # fmt: skip
            log_a = ll_new - ll + rest
            if math.log(r.accept[i]) < log_a:
                kind[i] = 1
                new_A[i], new_Sigma[i], new_L[i] = A_new, S_new, L_new
                eta_out[i, :Ka] = W[Ka, :Ka]
                eta_in[i, :Ka] = W[:Ka, Ka]
                eta_self[i] = W[Ka, Ka]
                new_frame[i] = f
                messages[r0:r1, : alpha.shape[1]] = alpha
                demo_ll[i] = ll_new
                live += 1
        else:
            fresh += 2 * Ka
            k = unique[min(int(r.death[i] * n_u), n_u - 1)]
            if data_proposal:
                Mw, LKw, LSw, nuw = _window_posterior(
                    designs[frames[k]], r0 + r.start[i], r.length[i], D, K_prior, MK, MKM, S0,
                    nu0,
                )  # fmt: skip
            remaining = np.array([j for j in owned if j != k], dtype=np.int64)
            lp0 = kernels.mniw_log_density(M, chol_K, chol_S0, nu0, A[k], L_sigma[k])
            log_q = lp0
            if data_proposal:
                lpw = kernels.mniw_log_density(Mw, LKw, LSw, nuw, A[k], L_sigma[k])
                log_q = _log_add_half(lp0, lpw)
            # the reverse birth: chosen with p_b of the smaller state, one of n_u newborns
            p_after = 0.5 if (n_u - 1 >= 1 and Ka - 1 >= 2) else 1.0
            # the pass stops once the remaining skills' largest densities show that the death
            # cannot be accepted (forward.scaled_pass): a rejection either way, so the results
            # are those of a full pass
            rest = -math.log(lam / n_u) + log_q - lp0 + math.log(p_after / 0.5)
            alpha = np.empty((r1 - r0, forward.message_width(Ka - 1, dur)))
            ll_new = forward.scaled_pass(
                scaled, sh, rows, forward.transition_matrix(eta[i], remaining), remaining, alpha,
                forward.largest_log_density(rows, remaining), math.log(r.accept[i]) + ll - rest,
                dur,
            )  # fmt: skip
            log_a = ll_new - ll + rest
            if math.log(r.accept[i]) < log_a:
                kind[i] = 2
                killed[i] = k
                features[i, k] = False
                owners[k] -= 1
                live -= 1
                messages[r0:r1, : alpha.shape[1]] = alpha
                demo_ll[i] = ll_new
    return kind, killed, new_A, new_Sigma, new_L, eta_out, eta_in, eta_self, new_frame


@_jit
def _with_newborn(rows, scaled, shift, owned, new):
    """The demo's densities of its skills and a newborn's, as log values and scaled against
    ``max(shift_t, new_t)`` (one exponential per step for the old columns)."""
    T, Ka = rows.shape[0], owned.shape[0]
    logs = np.empty((T, Ka + 1))
    lik = np.empty((T, Ka + 1))
    m = np.empty(T)
    for t in range(T):
        m[t] = max(shift[t], new[t])
        factor = math.exp(shift[t] - m[t])
        for a in range(Ka):
            logs[t, a] = rows[t, owned[a]]
            lik[t, a] = scaled[t, owned[a]] * factor
        logs[t, Ka] = new[t]
        lik[t, Ka] = math.exp(new[t] - m[t])
    return logs, lik, m


def births_and_deaths_numpy(
    lik, shift, log_lik, designs, frames, offsets, features, eta, A, L_sigma, demo_ll, n_known,
    lam, max_skills, data_proposal, prior, r, messages, dur=1,
):  # fmt: skip
    """NumPy reference of :func:`births_and_deaths` (``mniw`` and log-sum-exp passes)."""
    from demoskill.segment.mniw import MNIWPrior, SufficientStats, log_density, posterior

    N = features.shape[0]
    D, Dr = A.shape[1], A.shape[2]
    M, _, _, nu0, K_prior, _, _, S0 = prior
    base = MNIWPrior(M, K_prior, nu0, S0)
    per_skill = D * (D - 1) // 2
    out_kind, killed = np.zeros(N, dtype=np.int64), np.full(N, -1, dtype=np.int64)
    new_A, new_Sigma, new_L = np.zeros((N, D, Dr)), np.zeros((N, D, D)), np.zeros((N, D, D))
    width = max(1, int(features.sum(axis=1).max()))
    eta_out, eta_in, eta_self = np.zeros((N, width)), np.zeros((N, width)), np.zeros(N)
    new_frame = np.zeros(N, dtype=np.int64)
    live = int(features.any(axis=0).sum())
    fresh = 0

    def draw(post: MNIWPrior, i: int):
        B = np.zeros((D, D))
        B[np.diag_indices(D)] = np.sqrt(r.chi2[i])
        B[np.tril_indices(D, -1)] = r.normals[i, :per_skill]
        G = np.linalg.solve(B, np.linalg.cholesky(post.S0).T).T
        Sigma = G @ G.T
        L = np.linalg.cholesky(Sigma)
        Z = r.normals[i, per_skill:].reshape(D, Dr)
        return post.M + L @ np.linalg.solve(np.linalg.cholesky(post.K).T, Z.T).T, Sigma, L

    for i in range(N):
        rows = log_lik[offsets[i] : offsets[i + 1]]
        owned = np.flatnonzero(features[i])
        Ka = owned.size
        owners = features.sum(axis=0)
        unique = np.array([k for k in owned if k >= n_known and owners[k] == 1], dtype=int)
        n_u = unique.size
        p_birth = 0.5 if (n_u >= 1 and Ka >= 2) else 1.0
        if not np.isfinite(demo_ll[i]):
            demo_ll[i] = forward.forward_log_likelihood_numpy(rows, eta[i], owned, dur)
        ll = demo_ll[i]

        def window_posterior(frame: int, i: int = i) -> MNIWPrior:
            """The posterior given demo ``i``'s window seen from ``frame``."""
            rows_design = designs[frame][offsets[i] : offsets[i + 1]]
            window = rows_design[r.start[i] : r.start[i] + r.length[i]]
            return posterior(base, SufficientStats.from_data(window[:, :D], window[:, D:]))

        def log_q(A_k, Sigma_k, frame: int) -> float:
            lp0 = log_density(base, A_k, Sigma_k)
            if not data_proposal:
                return lp0
            post = window_posterior(frame)
            return float(np.logaddexp(lp0, log_density(post, A_k, Sigma_k)) + np.log(0.5))

        if r.move[i] < p_birth:
            take = fresh
            fresh += 2 * Ka
            if max_skills >= 0 and live >= max_skills:
                continue
            f = int(r.frame[i])  # uniform, the frame prior: its factors cancel
            rows_design = designs[f][offsets[i] : offsets[i + 1]]
            use_window = data_proposal and r.mixture[i] >= 0.5
            A_new, S_new, L_new = draw(window_posterior(f) if use_window else base, i)
            column = kernels.ar_log_likelihoods_numpy(
                rows_design[:, :D], rows_design[:, D:], A_new[None], L_new[None]
            )
            W = np.empty((Ka + 1, Ka + 1))
            W[:Ka, :Ka] = eta[i][np.ix_(owned, owned)]
            W[Ka, :Ka] = np.maximum(r.fresh_off[take : take + Ka], _TINY)
            W[:Ka, Ka] = np.maximum(r.fresh_off[take + Ka : take + 2 * Ka], _TINY)
            W[Ka, Ka] = max(r.fresh_diag[i], _TINY)
            both = np.hstack([rows[:, owned], column])
            ll_new = forward.forward_log_likelihood_numpy(both, W, np.arange(Ka + 1), dur)
            lp0 = log_density(base, A_new, S_new)
            log_a = ll_new - ll + np.log(lam / (n_u + 1)) + lp0 - log_q(A_new, S_new, f)
            log_a += np.log(0.5 / p_birth)
            if np.log(r.accept[i]) < log_a:
                out_kind[i] = 1
                new_A[i], new_Sigma[i], new_L[i] = A_new, S_new, L_new
                eta_out[i, :Ka], eta_in[i, :Ka], eta_self[i] = W[Ka, :Ka], W[:Ka, Ka], W[Ka, Ka]
                new_frame[i] = f
                demo_ll[i] = ll_new
                live += 1
        else:
            fresh += 2 * Ka
            k = unique[min(int(r.death[i] * n_u), n_u - 1)]
            remaining = owned[owned != k]
            ll_new = forward.forward_log_likelihood_numpy(rows, eta[i], remaining, dur)
            Sigma_k = L_sigma[k] @ L_sigma[k].T
            lp0 = log_density(base, A[k], Sigma_k)
            p_after = 0.5 if (n_u - 1 >= 1 and Ka - 1 >= 2) else 1.0
            log_a = ll_new - ll - np.log(lam / n_u) + log_q(A[k], Sigma_k, int(frames[k])) - lp0
            log_a += np.log(p_after / 0.5)
            if np.log(r.accept[i]) < log_a:
                out_kind[i], killed[i] = 2, k
                features[i, k] = False
                demo_ll[i] = ll_new
                live -= 1
    return out_kind, killed, new_A, new_Sigma, new_L, eta_out, eta_in, eta_self, new_frame


def sample_unique_features(
    state: ChainState,
    data: ARData,
    settings: SamplerSettings,
    rng: np.random.Generator,
    log_lik: np.ndarray,
    flips: FlipResult | None = None,
    kernel=births_and_deaths,
) -> np.ndarray:
    """One reversible-jump birth or death per demo, all in one kernel call.

    ``flips`` is what :func:`sample_shared_features` left (the demos' log likelihoods,
    filtered marginals and scaled densities), if it ran. Returns the filtered marginals of
    every demo under its new features (for FFBS). ``kernel`` is :func:`births_and_deaths` or
    its NumPy reference.
    """
    N, K = state.features.shape
    randoms = draw_birth_randoms(state, data, settings, rng)
    if flips is None:
        lik, shift = forward.scaled_likelihoods(log_lik)
        demo_ll = np.full(N, np.nan)
        messages = np.empty(
            (log_lik.shape[0], forward.message_width(K + 1, int(settings.min_duration)))
        )
        eta = np.stack(state.eta)
    else:
        demo_ll, messages, lik, shift, eta = flips
    pa = settings.prior.arrays
    prior = (pa.M, pa.chol_K, pa.chol_S0, pa.nu0, pa.K, pa.MK, pa.MKM, pa.S0)
    lam = state.gamma * state.c / (state.c + N - 1.0)
    cap = -1 if settings.max_skills is None else int(settings.max_skills)
    outcome = BirthOutcome(
        *kernel(
            lik, shift, log_lik, data.frame_design, state.frames, data.offsets, state.features,
            eta, state.A, state.L_sigma, demo_ll, state.n_known, lam, cap,
            settings.birth_proposal == "data", prior, randoms, messages,
            int(settings.min_duration),
        )
    )  # fmt: skip
    kinds = outcome.kind.tolist()
    for i in (i for i, kind in enumerate(kinds) if kind == 1):
        owned = state.active(i)
        K_now = state.n_skills
        weights = []
        for d in range(N):
            row, col, own = np.ones(K_now), np.ones(K_now), 1.0
            if d == i:
                row[owned] = outcome.eta_out[i, : owned.size]
                col[owned] = outcome.eta_in[i, : owned.size]
                own = float(outcome.eta_self[i])
            weights.append((row, col, own))
        owners = np.zeros(N, dtype=bool)
        owners[i] = True
        state.append_skill(owners, outcome.A[i], outcome.Sigma[i], weights, int(outcome.frame[i]))
    if 2 in kinds:
        keep = state.features.any(axis=0)
        keep[: state.n_known] = True
        state.keep_skills(keep)
    return messages
