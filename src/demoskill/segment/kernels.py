"""The sampler's hot loops as small numba kernels, each with a plain NumPy reference.

- :func:`ar_log_likelihoods`: ``L[t, k] = log N(y_t; A_k x_t, Σ_k)`` for every step and skill.
- :func:`accumulate_stats`: per-skill sufficient statistics from a label vector.
- :func:`log_marginal`: the MNIW marginal likelihood from raw statistics.
- :func:`sequential_allocation`: the split proposal of the split-merge move
  (:func:`allocate_split` and :func:`allocation_stats`: its two halves).

The forward passes of the HMM are in :mod:`demoskill.segment.forward`.

Random numbers come in as uniform arrays drawn by NumPy, so kernels hold no random state and
results are reproducible from the chain's Generator. The ``*_numpy`` functions are the
references the tests compare against (to 1e-10).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from demoskill.exceptions import SegmentationError

_LOG_2PI = math.log(2.0 * math.pi)
_LOG_PI = math.log(math.pi)

_jit = numba.njit(cache=True, nogil=True)


# -- per-skill AR log-likelihoods ------------------------------------------------------------
@_jit
def _whitening_maps(A: np.ndarray, L_sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``B[k] = [L_k^{-1}, -L_k^{-1} A_k]`` stacked as ``(D + Dr, K D)`` and ``log|L_k|``.

    ``L_k^{-1}`` comes from forward substitution on the identity (triangular, well posed).
    """
    K, D, Dr = A.shape
    B = np.zeros((D + Dr, K * D))
    logdet = np.zeros(K)
    Linv = np.zeros((D, D))
    for k in range(K):
        for d in range(D):
            logdet[k] += math.log(L_sigma[k, d, d])
        for c in range(D):  # column c of L^{-1}: solve L w = e_c
            for d in range(D):
                acc = 1.0 if d == c else 0.0
                for j in range(d):
                    acc -= L_sigma[k, d, j] * Linv[j, c]
                Linv[d, c] = acc / L_sigma[k, d, d]
        for d in range(D):
            for j in range(D):
                B[j, k * D + d] = Linv[d, j]
            for j in range(Dr):
                acc = 0.0
                for p in range(D):
                    acc += Linv[d, p] * A[k, p, j]
                B[D + j, k * D + d] = -acc
    return B, logdet


@_jit
def _block_log_densities(W: np.ndarray, logdet: np.ndarray, D: int) -> np.ndarray:
    T = W.shape[0]
    K = logdet.shape[0]
    out = np.empty((T, K))
    for t in range(T):
        for k in range(K):
            quad = 0.0
            for d in range(D):
                w = W[t, k * D + d]
                quad += w * w
            out[t, k] = -0.5 * D * _LOG_2PI - logdet[k] - 0.5 * quad
    return out


#: Rows per block of the likelihood matrix: bounds the whitened residuals kept in memory.
ROW_BLOCK = 8192


def ar_log_likelihoods(design: np.ndarray, A: np.ndarray, L_sigma: np.ndarray) -> np.ndarray:
    r"""``out[t, k] = log N(y_t; A_k x_t, L_k L_kᵀ)`` from the design matrix ``[Y X]``.

    Whitened residuals of all skills come from one matrix product,
    :math:`w_{tk} = L_k^{-1}(y_t - A_k x_t) = [L_k^{-1}, -L_k^{-1}A_k]\,[y_t; x_t]`, and
    :math:`\log N = -\tfrac{D}{2}\log 2\pi - \log|L_k| - \tfrac12 \|w_{tk}\|^2`; the product
    runs over blocks of :data:`ROW_BLOCK` rows so memory stays linear in ``T K``.

    Parameters
    ----------
    design : (T, D + D r) the rows ``[y_t, x_t]`` (``ARData.design``). A : (K, D, D r).
    L_sigma : (K, D, D) lower Cholesky factors of the innovation covariances.

    Returns
    -------
    ndarray, shape (T, K)
    """
    T = design.shape[0]
    K, D = A.shape[0], A.shape[1]
    if K == 0:
        return np.zeros((T, 0))
    B, logdet = _whitening_maps(np.ascontiguousarray(A), np.ascontiguousarray(L_sigma))
    if T <= ROW_BLOCK:
        return _block_log_densities(design @ B, logdet, D)
    out = np.empty((T, K))
    for start in range(0, T, ROW_BLOCK):
        rows = slice(start, min(start + ROW_BLOCK, T))
        out[rows] = _block_log_densities(design[rows] @ B, logdet, D)
    return out


@_jit
def skill_log_densities(design: np.ndarray, A: np.ndarray, L_sigma: np.ndarray) -> np.ndarray:
    """``(T,)``: :math:`\\log N(y_t; A x_t, L L^T)` of one skill ``(A, L_sigma)`` for the rows
    of ``design = [Y X]`` (a birth's new column): one product with its whitening map."""
    D, Dr = A.shape
    B, logdet = _whitening_maps(A.reshape(1, D, Dr), L_sigma.reshape(1, D, D))
    W = np.dot(design, B)
    return _block_log_densities(W, logdet, D)[:, 0]


def ar_log_likelihoods_numpy(
    Y: np.ndarray, X: np.ndarray, A: np.ndarray, L_sigma: np.ndarray
) -> np.ndarray:
    """NumPy reference of :func:`ar_log_likelihoods` (from ``Y`` and ``X``, skill by skill)."""
    from scipy.linalg import solve_triangular

    out = np.empty((Y.shape[0], A.shape[0]))
    for k in range(A.shape[0]):
        R = Y - X @ A[k].T
        W = solve_triangular(L_sigma[k], R.T, lower=True)
        logdet = np.sum(np.log(np.diag(L_sigma[k])))
        out[:, k] = -0.5 * Y.shape[1] * _LOG_2PI - logdet - 0.5 * np.sum(W * W, axis=0)
    return out


# -- sufficient statistics -------------------------------------------------------------------
@_jit
def accumulate_stats(
    design: np.ndarray, z: np.ndarray, K: int, D: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-skill ``Σ x xᵀ`` (K, Dr, Dr), ``Σ y xᵀ`` (K, D, Dr), ``Σ y yᵀ`` (K, D, D), ``n`` (K,).

    The rows of ``design = [Y X]`` are grouped by skill (a counting sort; steps with
    ``z[t] < 0`` are skipped) and each group's Gram matrix :math:`W_k^T W_k` is one BLAS
    product, whose blocks are the three sums.
    """
    T, W = design.shape
    n = np.zeros(K)
    for t in range(T):
        if z[t] >= 0:
            n[z[t]] += 1.0
    start = np.zeros(K + 1, dtype=np.int64)
    for k in range(K):
        start[k + 1] = start[k] + int(n[k])
    fill = start[:K].copy()
    grouped = np.empty((start[K], W))
    for t in range(T):
        k = z[t]
        if k >= 0:
            grouped[fill[k]] = design[t]
            fill[k] += 1
    Dr = W - D
    Sxx = np.zeros((K, Dr, Dr))
    Syx = np.zeros((K, D, Dr))
    Syy = np.zeros((K, D, D))
    for k in range(K):
        if start[k + 1] > start[k]:
            rows = grouped[start[k] : start[k + 1]]
            G = np.dot(rows.T, rows)
            Syy[k] = G[:D, :D]
            Syx[k] = G[:D, D:]
            Sxx[k] = G[D:, D:]
    return Sxx, Syx, Syy, n


def accumulate_stats_numpy(
    Y: np.ndarray, X: np.ndarray, z: np.ndarray, K: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """NumPy reference of :func:`accumulate_stats`."""
    Sxx = np.stack([X[z == k].T @ X[z == k] for k in range(K)]) if K else np.zeros((0,) * 3)
    Syx = np.stack([Y[z == k].T @ X[z == k] for k in range(K)]) if K else np.zeros((0,) * 3)
    Syy = np.stack([Y[z == k].T @ Y[z == k] for k in range(K)]) if K else np.zeros((0,) * 3)
    n = np.array([np.sum(z == k) for k in range(K)], dtype=float)
    return Sxx, Syx, Syy, n


# -- MNIW marginal likelihood from raw statistics --------------------------------------------
@_jit
def _cholesky_logdet(Ain: np.ndarray, L: np.ndarray) -> float:
    """Lower Cholesky factor of ``Ain`` into ``L``; returns ``log|Ain|`` (-inf if not PD)."""
    n = Ain.shape[0]
    logdet = 0.0
    for j in range(n):
        s = Ain[j, j]
        for p in range(j):
            s -= L[j, p] * L[j, p]
        if s <= 0.0:
            return -np.inf
        L[j, j] = math.sqrt(s)
        logdet += 2.0 * math.log(L[j, j])
        for i in range(j + 1, n):
            s = Ain[i, j]
            for p in range(j):
                s -= L[i, p] * L[j, p]
            L[i, j] = s / L[j, j]
        for i in range(j):
            L[i, j] = 0.0
    return logdet


@_jit
def _log_multigamma(a: float, D: int) -> float:
    out = 0.25 * D * (D - 1) * _LOG_PI
    for j in range(D):
        out += math.lgamma(a - 0.5 * j)
    return out


@_jit
def log_marginal(
    Sxx: np.ndarray,
    Syx: np.ndarray,
    Syy: np.ndarray,
    n: float,
    K: np.ndarray,
    MK: np.ndarray,
    MKM: np.ndarray,
    S0: np.ndarray,
    nu0: float,
    logdet_K: float,
    logdet_S0: float,
) -> float:
    """MNIW :math:`\\log p(Y|X)` from raw statistics (see ``mniw.log_marginal_likelihood``).

    ``MK = M K`` and ``MKM = M K Mᵀ`` are precomputed, as are ``log|K|`` and ``log|S0|``.
    """
    D, Dr = Syx.shape
    Sxx_p = Sxx + K
    L = np.empty((Dr, Dr))
    logdet_xx = _cholesky_logdet(Sxx_p, L)
    # W = L^{-1} S_yx^T (Dr, D)
    W = np.empty((Dr, D))
    for c in range(D):
        for i in range(Dr):
            acc = Syx[c, i] + MK[c, i]
            for p in range(i):
                acc -= L[i, p] * W[p, c]
            W[i, c] = acc / L[i, i]
    S = np.empty((D, D))
    for a in range(D):
        for b in range(D):
            acc = S0[a, b] + Syy[a, b] + MKM[a, b]
            for p in range(Dr):
                acc -= W[p, a] * W[p, b]
            S[a, b] = acc
    LS = np.empty((D, D))
    logdet_S = _cholesky_logdet(S, LS)
    return (
        -0.5 * n * D * _LOG_PI
        + 0.5 * D * (logdet_K - logdet_xx)
        + 0.5 * nu0 * logdet_S0
        - 0.5 * (nu0 + n) * logdet_S
        + _log_multigamma(0.5 * (nu0 + n), D)
        - _log_multigamma(0.5 * nu0, D)
    )


# -- split proposal: sequential allocation ---------------------------------------------------
@_jit
def _chol_rank1_update(L: np.ndarray, v: np.ndarray) -> None:
    """In place: ``L`` becomes the Cholesky factor of ``L Lᵀ + v vᵀ`` (``v`` is overwritten)."""
    n = L.shape[0]
    for k in range(n):
        r = math.sqrt(L[k, k] * L[k, k] + v[k] * v[k])
        inv_diag = 1.0 / L[k, k]
        c = r * inv_diag
        s = v[k] * inv_diag
        inv_c = 1.0 / c
        L[k, k] = r
        for i in range(k + 1, n):
            L[i, k] = (L[i, k] + s * v[i]) * inv_c
            v[i] = c * v[i] - s * L[i, k]


@_jit
def _forward_subst(L: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    n = L.shape[0]
    for i in range(n):
        acc = b[i]
        for p in range(i):
            acc -= L[i, p] * out[p]
        out[i] = acc / L[i, i]


@_jit
def _backward_subst_t(L: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """Solve ``Lᵀ out = b``."""
    n = L.shape[0]
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for p in range(i + 1, n):
            acc -= L[p, i] * out[p]
        out[i] = acc / L[i, i]


@_jit
def _predictive(Lxx, Mn, LS, half_logdet, lg_diff, nu0, n, y, x, w, e, u):
    r"""Log predictive density (matrix-t) of ``y`` given ``x`` and one cluster's posterior.

    .. math::

        -\tfrac{D}{2}\log\pi - \tfrac{D}{2}\log(1 + h)
        - \tfrac{\nu_0 + n + 1}{2}\log\big(1 + \tfrac{q}{1 + h}\big) - \tfrac12\log|S_n|
        + \log\Gamma(\tfrac{\nu_0 + n + 1}{2}) - \log\Gamma(\tfrac{\nu_0 + n + 1 - D}{2}),

    :math:`h = x^T S_{xx}^{-1} x`, :math:`e = y - M_n x`, :math:`q = e^T S_n^{-1} e`. It is
    the increment of :func:`log_marginal` when the step joins the cluster. ``half_logdet`` is
    :math:`\tfrac12\log|S_n|` and ``lg_diff`` the difference of the two log-gammas (both kept
    by the caller). Leaves ``w = L_{xx}^{-1} x`` and ``e`` in the work arrays.
    """
    D = y.shape[0]
    Dr = x.shape[0]
    _forward_subst(Lxx, x, w)
    h = 0.0
    for j in range(Dr):
        h += w[j] * w[j]
    for d in range(D):
        acc = y[d]
        for j in range(Dr):
            acc -= Mn[d, j] * x[j]
        e[d] = acc
    _forward_subst(LS, e, u)
    q = 0.0
    for d in range(D):
        q += u[d] * u[d]
    a = nu0 + n + 1.0
    return (
        -0.5 * D * _LOG_PI
        - 0.5 * D * math.log1p(h)
        - 0.5 * a * math.log1p(q / (1.0 + h))
        - half_logdet
        + lg_diff
    ), h


@_jit
def _absorb(Lxx, Mn, LS, x, w, e, h, g, v, ve) -> float:
    r"""Add a step to a cluster: rank-one updates of ``S_xx``, ``M_n`` and ``S_n``; returns
    the new :math:`\tfrac12\log|S_n|`."""
    D = e.shape[0]
    Dr = x.shape[0]
    _backward_subst_t(Lxx, w, g)  # g = S_xx^{-1} x
    inv = 1.0 / (1.0 + h)
    for d in range(D):
        ed = e[d] * inv
        for j in range(Dr):
            Mn[d, j] += ed * g[j]
    for j in range(Dr):
        v[j] = x[j]
    _chol_rank1_update(Lxx, v)
    scale = math.sqrt(inv)
    for d in range(D):
        ve[d] = e[d] * scale
    _chol_rank1_update(LS, ve)
    half_logdet = 0.0
    for d in range(D):
        half_logdet += math.log(LS[d, d])
    return half_logdet


@_jit
def _add_step(Sxx, Syx, Syy, ns, c, y, x):
    D = y.shape[0]
    Dr = x.shape[0]
    for a in range(Dr):
        for b in range(Dr):
            Sxx[c, a, b] += x[a] * x[b]
    for a in range(D):
        for b in range(Dr):
            Syx[c, a, b] += y[a] * x[b]
        for b in range(D):
            Syy[c, a, b] += y[a] * y[b]
    ns[c] += 1.0


@_jit
def allocate_split(
    Y: np.ndarray,
    X: np.ndarray,
    steps: np.ndarray,
    demo_start: np.ndarray,
    fixed: np.ndarray,
    given: np.ndarray,
    u: np.ndarray,
    alpha: float,
    kappa: float,
    chol_K: np.ndarray,
    M: np.ndarray,
    chol_S0: np.ndarray,
    nu0: float,
) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """:func:`sequential_allocation` without the statistics of the two new skills (only
    their sizes): ``(labels, log_q, n, log_marg)``; :func:`allocation_stats` adds them up
    when they are needed (an accepted split)."""
    n_steps = steps.shape[0]
    D = Y.shape[1]
    Dr = X.shape[1]
    ns = np.zeros(2)
    Lxx = np.empty((2, Dr, Dr))
    Mn = np.empty((2, D, Dr))
    LS = np.empty((2, D, D))
    for c in range(2):
        Lxx[c] = chol_K
        Mn[c] = M
        LS[c] = chol_S0
    w = np.empty((2, Dr))
    e = np.empty((2, D))
    hs = np.empty(2)
    work_u = np.empty(D)
    g = np.empty(Dr)
    v = np.empty(Dr)
    ve = np.empty(D)
    log_marg = np.zeros(2)
    labels = np.full(n_steps, -1, dtype=np.int64)
    # half log-determinants of S_n, and the log-gamma differences by cluster size
    half_logdet = np.zeros(2)
    for c in range(2):
        for d in range(D):
            half_logdet[c] += math.log(chol_S0[d, d])
    lg_diff = np.empty(n_steps + 1)
    for k in range(n_steps + 1):
        a = nu0 + k + 1.0
        lg_diff[k] = math.lgamma(0.5 * a) - math.lgamma(0.5 * (a - D))
    for s in range(n_steps):
        c = fixed[s]
        if c >= 0:
            row = steps[s]
            nc = int(ns[c])
            lp, h = _predictive(Lxx[c], Mn[c], LS[c], half_logdet[c], lg_diff[nc], nu0, ns[c],
                                Y[row], X[row], w[c], e[c], work_u)  # fmt: skip
            log_marg[c] += lp
            half_logdet[c] = _absorb(Lxx[c], Mn[c], LS[c], X[row], w[c], e[c], h, g, v, ve)
            ns[c] += 1.0
    counts = np.zeros((2, 2))
    log_q = 0.0
    logw = np.empty(2)
    lps = np.empty(2)
    for s in range(n_steps):
        if demo_start[s] == 1:
            counts[:, :] = 0.0
        prev = -1
        if s > 0 and demo_start[s] == 0 and steps[s - 1] == steps[s] - 1:
            prev = labels[s - 1]
        row = steps[s]
        if fixed[s] >= 0:
            c = fixed[s]
        else:
            for c2 in range(2):
                lps[c2], hs[c2] = _predictive(Lxx[c2], Mn[c2], LS[c2], half_logdet[c2],
                                              lg_diff[int(ns[c2])], nu0, ns[c2], Y[row],
                                              X[row], w[c2], e[c2], work_u)  # fmt: skip
                logw[c2] = lps[c2]
                if prev >= 0:
                    logw[c2] += math.log(counts[prev, c2] + alpha + (kappa if prev == c2 else 0.0))
            m = max(logw[0], logw[1])
            lse = m + math.log(math.exp(logw[0] - m) + math.exp(logw[1] - m))
            if given[s] >= 0:
                c = given[s]
            else:
                c = 0 if u[s] < math.exp(logw[0] - lse) else 1
            log_q += logw[c] - lse
            log_marg[c] += lps[c]
            half_logdet[c] = _absorb(Lxx[c], Mn[c], LS[c], X[row], w[c], e[c], hs[c], g, v, ve)
            ns[c] += 1.0
        labels[s] = c
        if prev >= 0:
            counts[prev, c] += 1.0
    return labels, log_q, ns, log_marg


@_jit
def sequential_allocation(
    Y: np.ndarray,
    X: np.ndarray,
    steps: np.ndarray,
    demo_start: np.ndarray,
    fixed: np.ndarray,
    given: np.ndarray,
    u: np.ndarray,
    alpha: float,
    kappa: float,
    chol_K: np.ndarray,
    M: np.ndarray,
    chol_S0: np.ndarray,
    nu0: float,
) -> tuple[np.ndarray, float, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""Allocate the steps of a skill being split between two new skills ``0`` and ``1``.

    The steps are visited in the order given (demo by demo, in time order within a demo).
    Steps with ``fixed >= 0`` (the two anchors) are placed first and never drawn. Each other
    step goes to ``c`` with probability proportional to the collapsed predictive density
    :math:`p(y_t | x_t, \text{steps already in } c)` (:func:`_predictive`, kept up to date
    by rank-one Cholesky updates) times a sticky transition weight
    :math:`n_{z_{t-1} c} + \alpha + \kappa [z_{t-1} = c]` when the previous step of the same
    demo is one of the reallocated steps (counts within the current demo), 1 otherwise.

    Parameters
    ----------
    steps : (n,) row indices into ``Y``/``X``, in visiting order.
    demo_start : (n,) 1 where a new demo starts (counts reset), else 0.
    fixed : (n,) -1, or the forced label (anchors).
    given : (n,) -1 to sample; else the label to evaluate (the reverse of a merge).
    u : (n,) uniforms.
    chol_K, M, chol_S0, nu0 : the MNIW prior (Cholesky factors of ``K`` and ``S0``).

    Returns
    -------
    labels : (n,) 0 or 1.
    log_q : float, log probability of the labels under this proposal.
    Sxx, Syx, Syy, n : raw statistics of the two new skills.
    log_marg : (2,) their MNIW log marginal likelihoods (sums of the predictive terms).
    """
    labels, log_q, _, log_marg = allocate_split(
        Y, X, steps, demo_start, fixed, given, u, alpha, kappa, chol_K, M, chol_S0, nu0
    )
    Sxx, Syx, Syy, ns = allocation_stats(Y, X, steps, fixed, labels)
    return labels, log_q, Sxx, Syx, Syy, ns, log_marg


@_jit
def allocation_stats(
    Y: np.ndarray, X: np.ndarray, steps: np.ndarray, fixed: np.ndarray, labels: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Raw statistics ``(Sxx, Syx, Syy, n)`` of the two skills of a split's ``labels``, summed
    in the order :func:`allocate_split` allocates the steps (the anchors, ``fixed >= 0``,
    first, then the others in visiting order), as :func:`sequential_allocation` returns
    them."""
    D = Y.shape[1]
    Dr = X.shape[1]
    Sxx = np.zeros((2, Dr, Dr))
    Syx = np.zeros((2, D, Dr))
    Syy = np.zeros((2, D, D))
    ns = np.zeros(2)
    for s in range(steps.shape[0]):
        if fixed[s] >= 0:
            _add_step(Sxx, Syx, Syy, ns, fixed[s], Y[steps[s]], X[steps[s]])
    for s in range(steps.shape[0]):
        if fixed[s] < 0:
            _add_step(Sxx, Syx, Syy, ns, labels[s], Y[steps[s]], X[steps[s]])
    return Sxx, Syx, Syy, ns


# -- MNIW posterior, draws and densities (the fast paths of ``mniw``) ------------------------
@_jit
def _lower_solve_matrix(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``L^{-1} B`` for lower-triangular ``L`` (n, n) and ``B`` (n, m).

    Row by row, all ``m`` columns at once (independent chains, contiguous rows); every entry
    takes the operations of forward substitution in their order.
    """
    n, m = B.shape
    out = np.empty((n, m))
    for i in range(n):
        for c in range(m):
            out[i, c] = B[i, c]
        for p in range(i):
            lip = L[i, p]
            for c in range(m):
                out[i, c] -= lip * out[p, c]
        for c in range(m):
            out[i, c] /= L[i, i]
    return out


@_jit
def _lower_t_solve_matrix(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``L^{-T} B`` for lower-triangular ``L`` (n, n) and ``B`` (n, m): :func:`_backward_subst_t`
    of every column, row by row over all columns at once (the same operations per entry)."""
    n, m = B.shape
    out = np.empty((n, m))
    for i in range(n - 1, -1, -1):
        for c in range(m):
            out[i, c] = B[i, c]
        for p in range(i + 1, n):
            lpi = L[p, i]
            for c in range(m):
                out[i, c] -= lpi * out[p, c]
        for c in range(m):
            out[i, c] /= L[i, i]
    return out


@_jit
def _cholesky(Ain: np.ndarray) -> np.ndarray:
    L = np.zeros_like(Ain)
    _cholesky_logdet(Ain, L)
    return L


@_jit
def mniw_posterior(
    Sxx: np.ndarray,
    Syx: np.ndarray,
    Syy: np.ndarray,
    n: float,
    K: np.ndarray,
    MK: np.ndarray,
    MKM: np.ndarray,
    S0: np.ndarray,
    nu0: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Posterior ``(M_n, chol(S_xx), chol(S0 + S_y|x), nu0 + n)`` from raw statistics."""
    D, Dr = Syx.shape
    L = _cholesky(Sxx + K)
    W = _lower_solve_matrix(L, (Syx + MK).T)  # (Dr, D)
    G = _lower_t_solve_matrix(L, W)  # column d: L^{-T} W[:, d]
    Mn = np.empty((D, Dr))
    for d in range(D):
        for j in range(Dr):
            Mn[d, j] = G[j, d]
    S = np.empty((D, D))
    for a in range(D):
        for b in range(a + 1):
            acc = S0[a, b] + Syy[a, b] + MKM[a, b]
            for p in range(Dr):
                acc -= W[p, a] * W[p, b]
            # symmetric by construction: the lower triangle mirrored
            S[a, b] = acc
            S[b, a] = acc
    return Mn, L, _cholesky(S), nu0 + n


@_jit
def mniw_draw(
    Mn: np.ndarray,
    L_K: np.ndarray,
    L_S: np.ndarray,
    chi2: np.ndarray,
    lower_normals: np.ndarray,
    Z: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, Sigma, chol(Sigma))`` from the MNIW with mean ``Mn``, ``chol(K)``, ``chol(S)``.

    Uses the same random numbers, in the same order, as :func:`mniw.sample_theta`:
    ``chi2[d] ~ χ²(ν - d)``, the strictly lower Bartlett normals (row-major) and ``Z`` (D, Dr).
    """
    D, Dr = Mn.shape
    B = np.zeros((D, D))
    idx = 0
    for i in range(D):
        B[i, i] = math.sqrt(chi2[i])
        for j in range(i):
            B[i, j] = lower_normals[idx]
            idx += 1
    Gt = _lower_solve_matrix(B, L_S.T.copy())  # B^{-1} L_S^T = G^T
    Sigma = np.empty((D, D))
    for a in range(D):
        for b in range(a + 1):
            acc = 0.0
            for p in range(D):
                acc += Gt[p, a] * Gt[p, b]
            Sigma[a, b] = acc
            Sigma[b, a] = acc
    L_sigma = _cholesky(Sigma)
    G = _lower_t_solve_matrix(L_K, np.ascontiguousarray(Z.T))  # column d: L_K^{-T} Z[d]
    ZL = np.empty((D, Dr))
    for d in range(D):
        for j in range(Dr):
            ZL[d, j] = G[j, d]
    A = Mn.copy()
    for d in range(D):
        for p in range(d + 1):  # L_sigma is lower triangular
            ld = L_sigma[d, p]
            for j in range(Dr):
                A[d, j] += ld * ZL[p, j]
    return A, Sigma, L_sigma


@_jit
def mniw_log_density(
    M: np.ndarray, L_K: np.ndarray, L_S: np.ndarray, nu: float, A: np.ndarray, L_sigma: np.ndarray
) -> float:
    """:math:`\\log \\mathcal{IW}(\\Sigma; \\nu, S) + \\log \\mathcal{MN}(A; M, \\Sigma, K^{-1})`.

    ``L_K``, ``L_S``, ``L_sigma`` are lower Cholesky factors of ``K``, ``S`` and ``Sigma``.
    """
    D, Dr = M.shape
    logdet_sigma = 0.0
    logdet_S = 0.0
    logdet_K = 0.0
    for d in range(D):
        logdet_sigma += 2.0 * math.log(L_sigma[d, d])
        logdet_S += 2.0 * math.log(L_S[d, d])
    for j in range(Dr):
        logdet_K += 2.0 * math.log(L_K[j, j])
    W = _lower_solve_matrix(L_sigma, L_S)
    AM_LK = np.zeros((D, Dr))  # (A - M) L_K, L_K lower triangular
    for d in range(D):
        for p in range(Dr):
            v = A[d, p] - M[d, p]
            for j in range(p + 1):
                AM_LK[d, j] += v * L_K[p, j]
    R = _lower_solve_matrix(L_sigma, AM_LK)
    log_iw = (
        0.5 * nu * logdet_S
        - 0.5 * nu * D * math.log(2.0)
        - _log_multigamma(0.5 * nu, D)
        - 0.5 * (nu + D + 1) * logdet_sigma
        - 0.5 * np.sum(W * W)
    )
    log_mn = -0.5 * D * Dr * _LOG_2PI + 0.5 * D * logdet_K - 0.5 * Dr * logdet_sigma
    return log_iw + log_mn - 0.5 * np.sum(R * R)


# -- collapsed mode-sequence probability -----------------------------------------------------
@_jit
def log_modes_collapsed(
    z: np.ndarray, active: np.ndarray, K: int, alpha: float, kappa: float, d: int = 1
) -> float:
    """:math:`\\log p(z | F_i, \\alpha, \\kappa)`, transitions integrated out (see densities),
    with runs of at least ``d`` steps (:mod:`~demoskill.segment.duration`: only free
    transitions count; ``-inf`` when a run but the last is shorter).

    Raises ``SegmentationError`` when ``z`` uses a skill outside ``active``.
    """
    Ka = active.shape[0]
    pos = np.full(K, -1, dtype=np.int64)
    for a in range(Ka):
        pos[active[a]] = a
    for t in range(z.shape[0]):
        if z[t] < 0 or z[t] >= K or pos[z[t]] < 0:
            raise SegmentationError("modes use a skill outside the demo's active skills")
    counts = np.zeros((Ka, Ka))
    run = 0
    for t in range(z.shape[0] - 1):
        run = run + 1 if t > 0 and z[t] == z[t - 1] else 1
        if run >= d:
            counts[pos[z[t]], pos[z[t + 1]]] += 1.0
        elif z[t + 1] != z[t]:
            return -np.inf  # a run shorter than d that is not the last
    total = Ka * alpha + kappa
    out = -math.log(Ka)
    lg_a = math.lgamma(alpha)
    lg_ak = math.lgamma(alpha + kappa)
    for j in range(Ka):
        row = 0.0
        for k in range(Ka):
            n = counts[j, k]
            if n > 0:
                row += n
                if j == k:
                    out += math.lgamma(alpha + kappa + n) - lg_ak
                else:
                    out += math.lgamma(alpha + n) - lg_a
        if row > 0:
            out += math.lgamma(total) - math.lgamma(total + row)
    return out
