"""Gibbs updates of the transition weights ``eta`` and the AR parameters ``theta``, and the
one compiled kernel that runs them with the hyperparameter updates once per sweep.

Transition weights (Fox et al. 2014, written as scale times direction): each owned row is
:math:`\\eta^{(i)}_j = S\\,\\pi^{(i)}_j` with, under the prior, :math:`S \\sim
\\text{Gamma}(K_i\\alpha + \\kappa, 1)` independent of :math:`\\pi^{(i)}_j \\sim
\\text{Dir}(\\alpha + \\kappa e_j)`. The modes only see :math:`\\pi`, so

.. math::

    \\pi^{(i)}_j \\mid z \\sim \\text{Dir}(n^{(i)}_j + \\alpha + \\kappa e_j), \\qquad
    S \\sim \\text{Gamma}(K_i \\alpha + \\kappa, 1),

with :math:`n^{(i)}_{jk}` the transition counts; entries outside the owned block are
auxiliary prior draws :math:`\\text{Gamma}(\\alpha + \\kappa[j = k], 1)`. The directions are
drawn after the modes (:func:`eta_directions`, as part of :func:`update_parameters`); the scales
and the auxiliary entries carry no data and are drawn once per sweep, at its start
(:func:`refresh_eta`), with the ``alpha`` and ``kappa`` of the previous sweep's hyperparameter
update. Nothing between the two uses them, so this is the same blocked Gibbs update as drawing
them together, made once instead of twice.

A Dirichlet row is drawn from Gamma variables, and a :math:`\\text{Gamma}(\\beta + n)` with
integer ``n`` is a :math:`\\text{Gamma}(\\beta)` plus ``n`` standard exponentials: one prior
Gamma per owned entry and one exponential per transition of the modes, all drawn before the
kernel runs.

AR parameters: :math:`\\theta_k \\mid z, y` from the MNIW posterior of the skill's statistics
(the prior when it has no steps; with a library, the library's statistics are added for the
known skills).

Random numbers, drawn from the chain's Generator in this order by :func:`draw_randoms`: the
off-diagonal and the diagonal Gamma variables of the directions, the exponentials, the
chi-square and normal variables of the MNIW draws (:func:`kernels.mniw_draw` order, skill by
skill), the Gamma variable of ``gamma``, the normals and uniforms of the hyperparameter walks.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numba
import numpy as np

from demoskill.exceptions import SegmentationError
from demoskill.segment import kernels
from demoskill.segment.duration import free_steps
from demoskill.segment.hyper import ORDER, update_hyperparameters, update_hyperparameters_numpy
from demoskill.segment.mniw import PriorArrays
from demoskill.segment.state import ChainState

if TYPE_CHECKING:
    from demoskill.segment.sampler import SamplerSettings

_jit = numba.njit(cache=True, nogil=True)
_TINY = np.finfo(float).tiny


# -- transition weights -------------------------------------------------------------------------
def refresh_eta(state: ChainState, rng: np.random.Generator) -> None:
    """Redraw the owned rows' scales and every auxiliary entry of ``eta`` from their prior.

    Keeps each owned row's direction (it carries the data); see the module docstring.
    """
    N, K = state.features.shape
    if K == 0:
        return
    F = state.features
    eta = np.stack(state.eta)
    aux = _standard_gamma(rng, state.alpha, (N, K, K))
    diagonal = rng.standard_gamma(state.alpha + state.kappa, (N, K))
    # one shape per demo, broadcast over its K rows (drawn in the order of an (N, K) array)
    scales = rng.standard_gamma((F.sum(axis=1) * state.alpha + state.kappa)[:, None], (N, K))
    _scale_owned_rows(eta, F, aux, diagonal, scales)
    state.eta = list(eta)


def _standard_gamma(rng: np.random.Generator, shape: float, size: tuple) -> np.ndarray:
    """``Gamma(shape, 1)`` draws; below shape 1 as :math:`\\text{Gamma}(a + 1)\\,U^{1/a}`
    (Stuart 1962), which NumPy draws faster than its small-shape rejection sampler."""
    if shape >= 1.0:
        return rng.standard_gamma(shape, size)
    return rng.standard_gamma(shape + 1.0, size) * rng.random(size) ** (1.0 / shape)


@_jit
def _scale_owned_rows(
    eta: np.ndarray, features: np.ndarray, aux: np.ndarray, diagonal: np.ndarray, scales
) -> None:
    """In place: each demo's owned rows become direction times ``scales``, every other entry
    the auxiliary draw ``aux`` off the diagonal and ``diagonal`` on it (floored at the
    smallest positive float)."""
    N, K = features.shape
    for i in range(N):
        for j in range(K):
            total = 0.0
            if features[i, j]:
                for k in range(K):
                    if features[i, k]:
                        total += eta[i, j, k]
            for k in range(K):
                if features[i, j] and features[i, k]:
                    eta[i, j, k] = max(eta[i, j, k] / total * scales[i, j], _TINY)
                elif j == k:
                    eta[i, j, k] = max(diagonal[i, j], _TINY)
                else:
                    eta[i, j, k] = max(aux[i, j, k], _TINY)


def _scale_owned_rows_numpy(eta, features, aux, diagonal, scales) -> None:
    """NumPy reference of :func:`_scale_owned_rows`."""
    N, K = features.shape
    for i in range(N):
        owned = np.outer(features[i], features[i])
        rows = np.where(owned, eta[i], 0.0).sum(axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            scaled = eta[i] / rows * scales[i][:, None]
        other = aux[i].copy()
        other[np.diag_indices(K)] = diagonal[i]
        eta[i] = np.maximum(np.where(owned, scaled, other), _TINY)


@_jit
def eta_directions(
    features: np.ndarray,
    z: np.ndarray,
    offsets: np.ndarray,
    eta: np.ndarray,
    alpha: float,
    kappa: float,
    off_diagonal: np.ndarray,
    diagonal: np.ndarray,
    exponentials: np.ndarray,
    free: np.ndarray,
) -> np.ndarray:
    """Draw every demo's owned transition directions into ``eta`` (N, K, K), in place.

    ``off_diagonal`` and ``diagonal`` are ``Gamma(alpha)`` and ``Gamma(alpha + kappa)``
    variables, one per owned entry (demo by demo, row-major), ``exponentials`` one per
    transition of ``z`` (demo by demo, in time order). Returns the per-demo summaries
    ``(K_i, Σ log π, Σ log π_jj)`` of the hyperparameter update.

    Raises ``SegmentationError`` when ``z`` uses a skill the demo does not own.
    """
    N, K = features.shape
    summaries = np.zeros((N, 3))
    pos = np.empty(K, dtype=np.int64)
    used_off = 0
    used_diag = 0
    used_exp = 0
    for i in range(N):
        active = np.flatnonzero(features[i])
        Ka = active.shape[0]
        pos[:] = -1
        for a in range(Ka):
            pos[active[a]] = a
        w = np.empty((Ka, Ka))
        for a in range(Ka):
            for b in range(Ka):
                if a == b:
                    w[a, b] = diagonal[used_diag]
                    used_diag += 1
                else:
                    w[a, b] = off_diagonal[used_off]
                    used_off += 1
        for t in range(offsets[i], offsets[i + 1] - 1):
            a, b = pos[z[t]], pos[z[t + 1]]
            if a < 0 or b < 0:
                raise SegmentationError("modes use a skill outside the demo's active skills")
            if free[t]:  # a transition of the minimum-duration chain (duration.free_steps)
                w[a, b] += exponentials[used_exp]
            used_exp += 1
        if offsets[i + 1] > offsets[i] and pos[z[offsets[i + 1] - 1]] < 0:
            raise SegmentationError("modes use a skill outside the demo's active skills")
        log_sum = 0.0
        log_diag = 0.0
        for a in range(Ka):
            total = 0.0
            for b in range(Ka):
                w[a, b] = max(w[a, b], _TINY)
                total += w[a, b]
            for b in range(Ka):
                p = max(w[a, b] / total, _TINY)
                eta[i, active[a], active[b]] = p
                log_sum += math.log(p)
                if a == b:
                    log_diag += math.log(p)
        summaries[i, 0] = Ka
        summaries[i, 1] = log_sum
        summaries[i, 2] = log_diag
    return summaries


def eta_directions_numpy(
    features, z, offsets, eta, alpha, kappa, off_diagonal, diagonal, exponentials, free=None
) -> np.ndarray:
    """NumPy reference of :func:`eta_directions`."""
    N = features.shape[0]
    summaries = np.zeros((N, 3))
    used = [0, 0, 0]
    for i in range(N):
        active = np.flatnonzero(features[i])
        Ka = active.size
        eye = np.eye(Ka, dtype=bool)
        w = np.empty((Ka, Ka))
        w[~eye] = off_diagonal[used[0] : used[0] + Ka * (Ka - 1)]
        w[eye] = diagonal[used[1] : used[1] + Ka]
        used[0] += Ka * (Ka - 1)
        used[1] += Ka
        zi = z[offsets[i] : offsets[i + 1]]
        pos = np.full(features.shape[1], -1)
        pos[active] = np.arange(Ka)
        if np.any(pos[zi] < 0):
            raise SegmentationError("modes use a skill outside the demo's active skills")
        n = max(zi.size - 1, 0)
        counted = np.ones(n, bool) if free is None else free[offsets[i] : offsets[i] + n]
        np.add.at(
            w,
            (pos[zi[:-1]][counted], pos[zi[1:]][counted]),
            exponentials[used[2] : used[2] + n][counted],
        )
        used[2] += n
        w = np.maximum(w, _TINY)
        p = np.maximum(w / w.sum(axis=1, keepdims=True), _TINY)
        eta[i][np.ix_(active, active)] = p
        summaries[i] = Ka, np.log(p).sum(), np.log(np.diag(p)).sum()
    return summaries


# -- AR parameters ------------------------------------------------------------------------------
@_jit
def theta_draws(
    Sxx: np.ndarray,
    Syx: np.ndarray,
    Syy: np.ndarray,
    n: np.ndarray,
    extra_Sxx: np.ndarray,
    extra_Syx: np.ndarray,
    extra_Syy: np.ndarray,
    extra_n: np.ndarray,
    K_prior: np.ndarray,
    MK: np.ndarray,
    MKM: np.ndarray,
    S0: np.ndarray,
    nu0: float,
    chi2: np.ndarray,
    normals: np.ndarray,
    A: np.ndarray,
    Sigma: np.ndarray,
    L_sigma: np.ndarray,
) -> None:
    """Draw every skill's ``(A, Sigma)`` from its MNIW posterior into ``A``, ``Sigma``,
    ``L_sigma``; skill ``k < len(extra_n)`` adds the ``extra`` statistics (a library's).

    ``chi2`` holds ``D`` and ``normals`` ``D (D - 1) / 2 + D Dr`` numbers per skill, in the
    order of :func:`kernels.mniw_draw`.
    """
    K, D, Dr = Syx.shape
    per_skill = D * (D - 1) // 2
    for k in range(K):
        sxx, syx, syy, nk = Sxx[k].copy(), Syx[k].copy(), Syy[k].copy(), n[k]
        if k < extra_n.shape[0]:
            sxx += extra_Sxx[k]
            syx += extra_Syx[k]
            syy += extra_Syy[k]
            nk += extra_n[k]
        Mn, L_K, L_S, _ = kernels.mniw_posterior(sxx, syx, syy, nk, K_prior, MK, MKM, S0, nu0)
        base = k * (per_skill + D * Dr)
        lower = normals[base : base + per_skill]
        Z = normals[base + per_skill : base + per_skill + D * Dr].copy().reshape(D, Dr)
        A[k], Sigma[k], L_sigma[k] = kernels.mniw_draw(
            Mn, L_K, L_S, chi2[k * D : (k + 1) * D], lower, Z
        )


def theta_draws_numpy(
    Sxx, Syx, Syy, n, extra_Sxx, extra_Syx, extra_Syy, extra_n, K_prior, MK, MKM, S0, nu0,
    chi2, normals, A, Sigma, L_sigma,
) -> None:  # fmt: skip
    """NumPy reference of :func:`theta_draws` (``mniw.posterior`` and the Bartlett
    decomposition with the given numbers)."""
    from scipy.linalg import solve_triangular

    from demoskill.segment.mniw import MNIWPrior, SufficientStats, posterior

    K, D, Dr = Syx.shape
    M = np.linalg.solve(K_prior, MK.T).T
    prior = MNIWPrior(M, K_prior, nu0, S0)
    per_skill = D * (D - 1) // 2
    for k in range(K):
        stats = SufficientStats(Sxx[k], Syx[k], Syy[k], float(n[k]))
        if k < len(extra_n):
            stats = stats + SufficientStats(extra_Sxx[k], extra_Syx[k], extra_Syy[k], extra_n[k])
        post = posterior(prior, stats)
        base = k * (per_skill + D * Dr)
        B = np.zeros((D, D))
        B[np.diag_indices(D)] = np.sqrt(chi2[k * D : (k + 1) * D])
        B[np.tril_indices(D, -1)] = normals[base : base + per_skill]
        G = solve_triangular(B, np.linalg.cholesky(post.S0).T, lower=True).T
        Sigma[k] = G @ G.T
        L_sigma[k] = np.linalg.cholesky(Sigma[k])
        Z = normals[base + per_skill : base + per_skill + D * Dr].reshape(D, Dr)
        ZL = solve_triangular(np.linalg.cholesky(post.K), Z.T, lower=True, trans="T").T
        A[k] = post.M + L_sigma[k] @ ZL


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


# -- the per-sweep kernel -----------------------------------------------------------------------
class ParameterRandoms(NamedTuple):
    """The random numbers of one :func:`parameter_kernel` call (module docstring)."""

    off_diagonal: np.ndarray
    diagonal: np.ndarray
    exponentials: np.ndarray
    chi2: np.ndarray
    normals: np.ndarray
    gamma_draw: float
    walk_normals: np.ndarray
    walk_uniforms: np.ndarray


@_jit
def parameter_kernel(
    features, z, offsets, eta, stats, extra, prior, do_eta, do_theta, values, flags, priors,
    step, n_steps, n_known, randoms, A, Sigma, L_sigma, free,
) -> None:  # fmt: skip
    """eta directions, theta draws and the hyperparameter updates of one sweep, in place.

    ``stats`` and ``extra`` are ``(Sxx, Syx, Syy, n)`` tuples (the chain's and the library's),
    ``prior`` is ``(K, MK, MKM, S0, nu0)``, ``values`` the ``(gamma, alpha, kappa, c)`` to
    update, ``flags``/``priors`` as in :func:`hyper.update_hyperparameters`.
    """
    N, K = features.shape
    summaries = np.zeros((N, 3))
    if do_eta:
        summaries = eta_directions(
            features, z, offsets, eta, values[1], values[2], randoms[0], randoms[1], randoms[2],
            free,
        )  # fmt: skip
    elif flags[1] or flags[2]:
        summaries = _direction_summaries(features, eta)
    if do_theta:
        theta_draws(*stats, *extra, *prior, randoms[3], randoms[4], A, Sigma, L_sigma)
    owners = np.zeros(K - n_known)
    for k in range(n_known, K):
        for i in range(N):
            owners[k - n_known] += features[i, k]
    update_hyperparameters(
        summaries, owners, N, values, flags, priors, step, n_steps, randoms[5], randoms[6],
        randoms[7],
    )  # fmt: skip


@_jit
def _direction_summaries(features: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """``(K_i, Σ log π, Σ log π_jj)`` of the current owned rows (row-normalised ``eta``)."""
    N = features.shape[0]
    out = np.zeros((N, 3))
    for i in range(N):
        active = np.flatnonzero(features[i])
        for a in range(active.shape[0]):
            total = 0.0
            for b in range(active.shape[0]):
                total += eta[i, active[a], active[b]]
            for b in range(active.shape[0]):
                v = math.log(eta[i, active[a], active[b]] / total)
                out[i, 1] += v
                if a == b:
                    out[i, 2] += v
        out[i, 0] = active.shape[0]
    return out


def parameter_kernel_numpy(
    features, z, offsets, eta, stats, extra, prior, do_eta, do_theta, values, flags, priors,
    step, n_steps, n_known, randoms, A, Sigma, L_sigma, free,
) -> None:  # fmt: skip
    """NumPy reference of :func:`parameter_kernel`."""
    N = features.shape[0]
    if do_eta:
        summaries = eta_directions_numpy(
            features, z, offsets, eta, values[1], values[2], *randoms[:3], free
        )
    else:
        summaries = np.zeros((N, 3))
        for i in range(N):
            a = np.flatnonzero(features[i])
            block = eta[i][np.ix_(a, a)]
            log_pi = np.log(block / block.sum(axis=1, keepdims=True))
            summaries[i] = a.size, log_pi.sum(), np.trace(log_pi)
    if do_theta:
        theta_draws_numpy(*stats, *extra, *prior, randoms[3], randoms[4], A, Sigma, L_sigma)
    owners = features[:, n_known:].sum(axis=0).astype(float)
    update_hyperparameters_numpy(
        summaries, owners, N, values, flags, priors, step, n_steps, *randoms[5:]
    )


def hyper_flags(settings: SamplerSettings) -> np.ndarray:
    """Which of ``hyper.ORDER`` the ``hyper`` move updates."""
    return np.array([name in settings.sample_hyper for name in ORDER])


def hyper_priors(settings: SamplerSettings) -> np.ndarray:
    """``(4, 2)`` (shape, rate) of ``hyper.ORDER``."""
    return np.array([getattr(settings, f"{name}_prior") for name in ORDER], dtype=float)


def draw_randoms(
    state: ChainState,
    settings: SamplerSettings,
    rng: np.random.Generator,
    do_eta: bool,
    do_theta: bool,
    flags: np.ndarray,
    extra_n: np.ndarray,
) -> ParameterRandoms:
    """The random numbers of :func:`parameter_kernel`, in the module docstring's order."""
    F = state.features
    empty = np.zeros(0)
    off, diag, exps = empty, empty, empty
    if do_eta:
        Ka = F.sum(axis=1).tolist()
        off = rng.standard_gamma(state.alpha, size=sum(k * (k - 1) for k in Ka))
        diag = rng.standard_gamma(state.alpha + state.kappa, size=sum(Ka))
        exps = rng.standard_exponential(sum(max(z.size - 1, 0) for z in state.modes))
    chi2, normals = empty, empty
    if do_theta:
        pa = settings.prior.arrays
        D, Dr = pa.M.shape
        n = state.stats[3]
        if extra_n.size:
            n = n.copy()
            n[: extra_n.size] += extra_n
        chi2 = rng.chisquare(np.subtract.outer(pa.nu0 + n, np.arange(D)).ravel())
        normals = rng.standard_normal(n.size * (D * (D - 1) // 2 + D * Dr))
    gamma_draw = 0.0
    if flags[0]:
        k_new = state.n_skills - state.n_known
        gamma_draw = float(rng.standard_gamma(settings.gamma_prior[0] + k_new))
    walks = 3 * int(settings.hyper_mh_steps) if flags[1:].any() else 0
    return ParameterRandoms(
        off, diag, exps, chi2, normals, gamma_draw, rng.standard_normal(walks), rng.random(walks)
    )


def _extra_stats(state: ChainState, settings: SamplerSettings) -> tuple:
    known = settings.known
    D, Dr = settings.prior.n_dims, settings.prior.n_regressors
    if known is None or state.n_known == 0:
        return np.zeros((0, Dr, Dr)), np.zeros((0, D, Dr)), np.zeros((0, D, D)), np.zeros(0)
    return (
        np.ascontiguousarray(known.Sxx, float),
        np.ascontiguousarray(known.Syx, float),
        np.ascontiguousarray(known.Syy, float),
        np.asarray(known.n, float),
    )


def _kernel_constants(state: ChainState, settings: SamplerSettings, hyper: bool) -> tuple:
    """What :func:`parameter_kernel` takes from the settings and the demos' lengths: the
    hyperparameter flags and priors, the library's statistics, the prior's arrays and the
    mode offsets; kept in ``state.cache`` while the settings object, ``hyper``, ``n_known``
    and the lengths stay the same."""
    lengths = tuple(m.size for m in state.modes)
    key = (settings, bool(hyper), state.n_known, lengths)
    cached = state.cache.get("parameter_constants")
    if cached is not None and cached[0][0] is settings and cached[0][1:] == key[1:]:
        return cached[1]
    pa = settings.prior.arrays
    constants = (
        hyper_flags(settings) & hyper,
        hyper_priors(settings),
        _extra_stats(state, settings),
        (pa.K, pa.MK, pa.MKM, pa.S0, pa.nu0),
        np.concatenate([[0], np.cumsum(lengths, dtype=np.int64)]).astype(np.int64),
    )
    state.cache["parameter_constants"] = (key, constants)
    return constants


def update_parameters(
    state: ChainState,
    settings: SamplerSettings,
    rng: np.random.Generator,
    eta: bool = True,
    theta: bool = True,
    hyper: bool = True,
    kernel=parameter_kernel,
) -> None:
    """The ``eta`` directions, ``theta`` and ``hyper`` moves of one sweep, in one kernel call.

    ``state.stats`` must be those of ``state.modes``. ``kernel`` is :func:`parameter_kernel`
    or its NumPy reference.
    """
    flags, priors, extra, prior, offsets = _kernel_constants(state, settings, hyper)
    if not (eta or theta or flags.any()):
        return
    N = state.n_demos
    K = state.n_skills
    randoms = draw_randoms(state, settings, rng, eta, theta, flags, extra[3])
    z = state.all_modes()
    eta3 = np.stack(state.eta) if N else np.zeros((0, K, K))
    values = np.array([state.gamma, state.alpha, state.kappa, state.c])
    kernel(
        state.features, z, offsets, eta3, state.stats, extra, prior, eta, theta, values, flags,
        priors, float(settings.hyper_step), int(settings.hyper_mh_steps), state.n_known,
        randoms, state.A, state.Sigma, state.L_sigma,
        free_steps(z, offsets, int(settings.min_duration)),
    )  # fmt: skip
    state.eta = list(eta3)
    state.gamma, state.alpha, state.kappa, state.c = (float(v) for v in values)
    if theta:
        state.theta_version += 1
