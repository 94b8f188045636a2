"""Synthetic data from the BP-AR-HMM, for recovery tests, benchmarks and the Geweke test.

Two generators:

- :func:`sample_bparhmm` draws demonstrations from a BP-AR-HMM with hand-made, clearly distinct
  and stable skills (damped rotations at well-separated frequencies, different noise levels),
  sticky transitions and a chosen feature ownership. Its labels are the ground truth for
  recovery.
- :func:`sample_data_given_state` draws the observations of the model given a complete sampler
  state (modes and AR parameters): the "data given parameters" half of Geweke's
  successive-conditional simulator (Geweke 2004, "Getting it right").

The AR model of order r (Fox et al. 2014): ``y_t = A_k [y_{t-1}; ...; y_{t-r}] + e_t``,
``e_t ~ N(0, Sigma_k)`` with ``k = z_t``. The first r rows of a demonstration only condition the
rest; their label is the label of row r (0-based), as the segmenter reports it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from demoskill._random import SeedLike, as_generator
from demoskill.exceptions import SegmentationError


@dataclass(frozen=True, eq=False)
class SyntheticParams:
    """The parameters :func:`sample_bparhmm` drew the data from.

    Attributes
    ----------
    A : ndarray, shape (n_skills, dim, dim * order)
        AR matrices; every companion matrix has spectral radius < 1.
    Sigma : ndarray, shape (n_skills, dim, dim)
        Innovation covariances.
    ownership : ndarray of bool, shape (n_demos, n_skills)
        Which demo may use which skill (the feature matrix F).
    transitions : tuple of ndarray
        Per demo the (n_skills, n_skills) transition matrix; rows and columns of skills the demo
        does not own are zero.
    """

    A: np.ndarray
    Sigma: np.ndarray
    ownership: np.ndarray
    transitions: tuple[np.ndarray, ...]


def companion_spectral_radius(A: np.ndarray) -> float:
    """Spectral radius of the companion matrix of one AR matrix ``A`` (dim, dim * order)."""
    dim, width = A.shape
    companion = np.zeros((width, width))
    companion[:dim] = A
    companion[dim:, :-dim] = np.eye(width - dim)
    return float(np.max(np.abs(np.linalg.eigvals(companion))))


def _distinct_ar_matrices(
    n_skills: int, dim: int, order: int, rng: np.random.Generator
) -> np.ndarray:
    """Damped rotations at well-separated frequencies in a random orthonormal basis.

    Skill k rotates each 2-D block of the state by the angle ``omega_k`` per step, damped by
    ``rho_k`` in [0.90, 0.98]; the frequencies are spread over (0.1 pi, 0.9 pi) so that skills
    differ clearly in dynamics. For ``order > 1`` the extra lags get small coefficients that keep
    the companion matrix stable.
    """
    omegas = np.linspace(0.1 * np.pi, 0.9 * np.pi, n_skills)
    rng.shuffle(omegas)
    rhos = rng.uniform(0.90, 0.98, n_skills)
    A = np.zeros((n_skills, dim, dim * order))
    for k in range(n_skills):
        block = np.zeros((dim, dim))
        for j in range(0, dim - 1, 2):
            c, s = np.cos(omegas[k]), np.sin(omegas[k])
            block[j : j + 2, j : j + 2] = rhos[k] * np.array([[c, -s], [s, c]])
        if dim % 2:
            block[-1, -1] = rhos[k] * np.cos(omegas[k])
        basis, _ = np.linalg.qr(rng.standard_normal((dim, dim)))
        first = basis @ block @ basis.T
        A[k, :, :dim] = first
        for lag in range(1, order):
            A[k, :, lag * dim : (lag + 1) * dim] = -0.05 * first / lag
        while companion_spectral_radius(A[k]) >= 0.99:
            A[k] *= 0.95
    return A


def _default_ownership(n_demos: int, n_skills: int, rng: np.random.Generator) -> np.ndarray:
    """Uneven sharing: each demo owns 2..n_skills skills, every skill is owned by some demo."""
    while True:
        sizes = rng.integers(min(2, n_skills), n_skills + 1, size=n_demos)
        owned = np.zeros((n_demos, n_skills), dtype=bool)
        for i, size in enumerate(sizes):
            owned[i, rng.choice(n_skills, size=size, replace=False)] = True
        if owned.any(axis=0).all():
            return owned


def _sticky_transitions(
    owned: np.ndarray, self_transition: float, rng: np.random.Generator
) -> np.ndarray:
    """Transition matrix over the owned skills: ``self_transition`` on the diagonal, the rest
    spread over the other owned skills by a Dirichlet(1) draw."""
    n_skills = owned.size
    active = np.flatnonzero(owned)
    P = np.zeros((n_skills, n_skills))
    if active.size == 1:
        P[active[0], active[0]] = 1.0
        return P
    for j in active:
        others = active[active != j]
        P[j, others] = (1.0 - self_transition) * rng.dirichlet(np.ones(others.size))
        P[j, j] = self_transition
    return P


def _markov_modes(P: np.ndarray, owned: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    active = np.flatnonzero(owned)
    z = np.empty(n, dtype=np.int64)
    z[0] = rng.choice(active)
    for t in range(1, n):
        z[t] = rng.choice(P.shape[0], p=P[z[t - 1]])
    return z


def _noise_scale(state: Any, i: int) -> float:
    scales = getattr(state, "noise_scales", None)
    return 1.0 if scales is None else float(scales[i])


def _simulate_ar(
    A: np.ndarray,
    Sigma: np.ndarray,
    modes: np.ndarray,
    initial: np.ndarray,
    rng: np.random.Generator,
) -> np.ndarray:
    """Run ``y_t = A_{z_t} ytilde_t + e_t`` from the ``order`` initial rows."""
    order, dim = initial.shape
    chol = np.linalg.cholesky(Sigma)
    y = np.empty((order + modes.size, dim))
    y[:order] = initial
    for t, k in enumerate(modes, start=order):
        lagged = y[t - order : t][::-1].reshape(-1)  # [y_{t-1}; ...; y_{t-r}]
        y[t] = A[k] @ lagged + chol[k] @ rng.standard_normal(dim)
    return y


def _lengths(lengths: int | Sequence[int], n_demos: int, order: int) -> list[int]:
    if np.ndim(lengths) == 0:
        out = [int(lengths)] * n_demos
    else:
        out = [int(n) for n in lengths]
    if len(out) != n_demos:
        raise SegmentationError(f"{len(out)} lengths given for {n_demos} demonstrations")
    for i, n in enumerate(out):
        if n <= order:
            raise SegmentationError(f"lengths[{i}] = {n}; must exceed the AR order {order}")
    return out


def sample_bparhmm(
    n_demos: int,
    lengths: int | Sequence[int],
    dim: int,
    n_skills: int,
    ownership: np.ndarray | None = None,
    order: int = 1,
    seed: SeedLike = None,
    *,
    self_transition: float = 0.96,
    noise_scale: float = 0.5,
    require_all_used: bool = True,
) -> tuple[list[np.ndarray], list[np.ndarray], SyntheticParams]:
    """Demonstrations drawn from a BP-AR-HMM with known, clearly distinct skills.

    Parameters
    ----------
    n_demos : int
        Number of demonstrations N.
    lengths : int or sequence of int
        Rows per demonstration (each > ``order``).
    dim : int
        Dimension D of each row.
    n_skills : int
        Number of skills K.
    ownership : ndarray of bool, shape (n_demos, n_skills), optional
        Feature matrix F; default: uneven random sharing, each demo owning at least two skills
        and every skill owned by some demo.
    order : int
        AR order r.
    seed : None, int, SeedSequence or Generator
        Randomness.
    self_transition : float
        Probability of staying in the current skill (mean segment length
        ``1 / (1 - self_transition)`` steps).
    noise_scale : float
        Standard deviation of the innovations of the quietest skill; skill k's covariance is
        ``(noise_scale * s_k)^2 R_k`` with ``s_k`` in [1, 2] and ``R_k`` a random correlation.
    require_all_used : bool
        Redraw a demo's modes (up to 100 times) until it uses every skill it owns, so that the
        ground truth has no owned-but-unused skills.

    Returns
    -------
    arrays : list of ndarray, shape (lengths[i], dim)
    true_labels : list of int ndarray, shape (lengths[i],)
        The skill of every row; the first ``order`` rows carry the label of row ``order``.
    params : SyntheticParams
    """
    rng = as_generator(seed)
    if n_demos < 1 or dim < 1 or n_skills < 1 or order < 1:
        raise SegmentationError(
            f"n_demos, dim, n_skills and order must be >= 1; got {n_demos}, {dim}, {n_skills}, "
            f"{order}"
        )
    if not 0.0 <= self_transition < 1.0:
        raise SegmentationError(f"self_transition must be in [0, 1); got {self_transition}")
    sizes = _lengths(lengths, n_demos, order)
    owned = _check_ownership(ownership, n_demos, n_skills, rng)
    A = _distinct_ar_matrices(n_skills, dim, order, rng)
    Sigma = np.empty((n_skills, dim, dim))
    scales = np.linspace(1.0, 2.0, n_skills)
    rng.shuffle(scales)
    for k in range(n_skills):
        G = rng.standard_normal((dim, dim + 2))
        cov = G @ G.T
        d = np.sqrt(np.diag(cov))
        Sigma[k] = (noise_scale * scales[k]) ** 2 * (0.5 * cov / np.outer(d, d) + 0.5 * np.eye(dim))
    arrays, labels, transitions = [], [], []
    for i, n in enumerate(sizes):
        P = _sticky_transitions(owned[i], self_transition, rng)
        for _ in range(100):
            z = _markov_modes(P, owned[i], n - order, rng)
            if not require_all_used or np.unique(z).size == owned[i].sum():
                break
        initial = noise_scale * rng.standard_normal((order, dim))
        arrays.append(_simulate_ar(A, Sigma, z, initial, rng))
        labels.append(np.concatenate([np.full(order, z[0]), z]))
        transitions.append(P)
    return arrays, labels, SyntheticParams(A, Sigma, owned, tuple(transitions))


def _check_ownership(
    ownership: np.ndarray | None, n_demos: int, n_skills: int, rng: np.random.Generator
) -> np.ndarray:
    if ownership is None:
        return _default_ownership(n_demos, n_skills, rng)
    owned = np.asarray(ownership, dtype=bool)
    if owned.shape != (n_demos, n_skills):
        raise SegmentationError(
            f"ownership must have shape ({n_demos}, {n_skills}); got {owned.shape}"
        )
    if not owned.any(axis=1).all():
        empty = int(np.flatnonzero(~owned.any(axis=1))[0])
        raise SegmentationError(f"ownership row {empty} owns no skill")
    return owned


def sample_data_given_state(
    state: Any,
    lengths: Sequence[int],
    rng: SeedLike,
    initial: Sequence[np.ndarray] | None = None,
) -> list[np.ndarray]:
    """Observations drawn from the AR emission model given a complete sampler state.

    Parameters
    ----------
    state : ChainState-like
        Needs ``modes`` (list of int arrays, one per demo, length ``lengths[i] - order``, indexing
        rows of ``A``), ``A`` (K, D, D r) and ``Sigma`` (K, D, D); with ``noise_scales`` (not
        ``None``) demo ``i``'s noise is ``noise_scales[i] Sigma_k``
        (:mod:`demoskill.segment.noise`).
    lengths : sequence of int
        Rows T_i per demonstration.
    rng : None, int, SeedSequence or Generator
    initial : sequence of ndarray, shape (order, D), optional
        The conditioning rows of each demo (not modelled by the BP-AR-HMM); default zeros.

    Returns
    -------
    list of ndarray, shape (lengths[i], D)
    """
    rng = as_generator(rng)
    A = np.asarray(state.A, dtype=float)
    Sigma = np.asarray(state.Sigma, dtype=float)
    dim = A.shape[1]
    order = A.shape[2] // dim
    out = []
    for i, n in enumerate(lengths):
        z = np.asarray(state.modes[i], dtype=np.int64)
        if z.size != n - order:
            raise SegmentationError(
                f"state.modes[{i}] has {z.size} steps; expected {n - order} for {n} rows"
            )
        start = np.zeros((order, dim)) if initial is None else np.asarray(initial[i], float)
        out.append(_simulate_ar(A, Sigma * _noise_scale(state, i), z, start, rng))
    return out
