"""Matrix-normal inverse-Wishart (MNIW) prior of a vector autoregression and its conjugacy.

Each skill ``k`` of the BP-AR-HMM emits :math:`y_t = A_k \\tilde y_t + e_t`,
:math:`e_t \\sim N(0, \\Sigma_k)`, with :math:`\\tilde y_t = [y_{t-1}; \\dots; y_{t-r}]`
(Fox et al. 2009, 2014). The prior on :math:`\\theta_k = (A_k, \\Sigma_k)` is

.. math::

    \\Sigma \\sim \\mathcal{IW}(\\nu_0, S_0), \\qquad
    A \\mid \\Sigma \\sim \\mathcal{MN}(M, \\Sigma, K^{-1})

(row covariance :math:`\\Sigma`, column precision :math:`K`). Given the steps assigned to the
skill, with sufficient statistics :math:`\\sum \\tilde y \\tilde y^T, \\sum y \\tilde y^T,
\\sum y y^T, n`, the posterior is MNIW again (:func:`posterior`) and the marginal likelihood
with :math:`\\theta` integrated out is closed form (:func:`log_marginal_likelihood`). Every
determinant comes from a Cholesky factor; no explicit inverse is formed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.linalg import cho_solve, solve_triangular
from scipy.special import multigammaln

from demoskill.exceptions import DemoskillError

_LOG_PI = float(np.log(np.pi))
_LOG_2PI = float(np.log(2.0 * np.pi))


def _chol(matrix: np.ndarray, what: str) -> np.ndarray:
    try:
        return np.linalg.cholesky(matrix)
    except np.linalg.LinAlgError:
        raise DemoskillError(f"{what} is not symmetric positive definite") from None


def _logdet_chol(L: np.ndarray) -> float:
    return float(2.0 * np.sum(np.log(np.diag(L))))


class PriorArrays(NamedTuple):
    """Precomputed arrays of an :class:`MNIWPrior` for the numba kernels."""

    M: np.ndarray
    K: np.ndarray
    MK: np.ndarray
    MKM: np.ndarray
    S0: np.ndarray
    nu0: float
    chol_K: np.ndarray
    chol_S0: np.ndarray
    logdet_K: float
    logdet_S0: float


@dataclass(frozen=True, eq=False)
class MNIWPrior:
    """MNIW parameters :math:`(M, K, \\nu_0, S_0)`; a posterior is the same object.

    Parameters
    ----------
    M : ndarray, shape (D, D r)
        Prior mean of the AR matrix ``A``.
    K : ndarray, shape (D r, D r)
        Column precision of ``A`` (symmetric positive definite).
    nu0 : float
        Inverse-Wishart degrees of freedom, ``> D - 1``.
    S0 : ndarray, shape (D, D)
        Inverse-Wishart scale (symmetric positive definite).
    """

    M: np.ndarray
    K: np.ndarray
    nu0: float
    S0: np.ndarray

    def __post_init__(self) -> None:
        M = np.array(self.M, dtype=float)
        K = np.array(self.K, dtype=float)
        S0 = np.array(self.S0, dtype=float)
        if M.ndim != 2 or K.shape != (M.shape[1], M.shape[1]) or S0.shape != (M.shape[0],) * 2:
            raise DemoskillError(
                f"MNIW shapes disagree: M {M.shape}, K {K.shape}, S0 {S0.shape}; expected "
                "M (D, Dr), K (Dr, Dr), S0 (D, D)"
            )
        if not float(self.nu0) > M.shape[0] - 1:
            raise DemoskillError(f"MNIW nu0 must exceed D - 1 = {M.shape[0] - 1}; got {self.nu0}")
        for name, value in (("M", M), ("K", K), ("S0", S0)):
            if not np.all(np.isfinite(value)):
                raise DemoskillError(f"MNIW {name} contains NaN or inf")
            value.flags.writeable = False
        object.__setattr__(self, "M", M)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "S0", S0)
        object.__setattr__(self, "nu0", float(self.nu0))
        object.__setattr__(self, "_chol_K", _chol(K, "MNIW K"))
        object.__setattr__(self, "_chol_S0", _chol(S0, "MNIW S0"))
        MK = M @ K
        # writable copies for the kernels: numba compiles a kernel once per argument type and
        # a read-only array is another type; a pickled prior (a chain in a worker process)
        # comes back writable, so read-only arrays here would cost a second compilation
        arrays = PriorArrays(
            M.copy(), K.copy(), MK, MK @ M.T, S0.copy(), float(self.nu0), self._chol_K,
            self._chol_S0, _logdet_chol(self._chol_K), _logdet_chol(self._chol_S0),
        )  # fmt: skip
        object.__setattr__(self, "arrays", arrays)

    @property
    def n_dims(self) -> int:
        """``D``."""
        return int(self.M.shape[0])

    @property
    def n_regressors(self) -> int:
        """``D r``."""
        return int(self.M.shape[1])

    @classmethod
    def from_data(
        cls,
        arrays: Sequence[np.ndarray],
        order: int = 1,
        *,
        scale: str = "differences",
        s0_factor: float = 2.5,
        k_factor: float = 0.1,
        extra_dof: float = 2.0,
        intercept: bool = False,
    ) -> MNIWPrior:
        """Priors scaled by the data (``docs/segmentation.md`` derives and measures them).

        .. math::

            \\nu_0 = D + \\text{extra\\_dof}, \\quad
            S_0 = \\text{s0\\_factor}\\,(\\nu_0 - D - 1)\\,\\hat R, \\quad
            M = 0, \\quad K = \\text{k\\_factor}\\, I,

        so the prior mean of every skill's noise covariance :math:`\\Sigma` is
        ``s0_factor`` times :math:`\\hat R`, with ``nu0 = D + 2`` worth two pseudo-steps.

        ``scale="residual"`` (default): :math:`\\hat R` is the residual covariance of one
        least-squares AR(r) fit per sequence (with an intercept when the model has one),
        pooled, :math:`\\hat R = \\sum_i E_i^T E_i / \\sum_i (n_i - p)` with ``p`` regressors:
        the innovation covariance the data have when each demonstration is explained by a
        single skill. A prior mean of :math:`\\Sigma` equal to it (factor 1) says: a skill is,
        before seeing its steps, as unpredictable as a whole demonstration; a skill earns its
        place by explaining its steps better. The quantity is the model's own noise for the
        data, so it follows the smoothness and the rate of the recording where the
        first-difference covariance does not: for a single-skill linear system sampled at any
        rate it is that rate's innovation covariance (``tests/segment/test_mniw.py``), and
        rescaling a channel rescales it the same way (the normalised prior is unchanged).

        ``scale="differences"``: :math:`\\hat R = \\operatorname{cov}(\\Delta y)`, the
        covariance of the first differences of all sequences pooled (never across two
        sequences), the choice of Fox et al.'s toolbox (factor 0.75) and of Niekum et al.
        (2012). A random walk's innovation; on smooth data many times a skill's noise.

        Parameters
        ----------
        arrays : sequence of ndarray, each (T_i, D)
        order : int
            AR order ``r``.
        scale : {"residual", "differences"}
        s0_factor, k_factor, extra_dof : float
        intercept : bool
            The model's regressors end with a constant 1 (``K`` gets one more row and column).
        """
        data = [np.asarray(a, dtype=float) for a in arrays]
        if not data or any(a.ndim != 2 for a in data):
            raise DemoskillError("MNIWPrior.from_data needs a list of (T_i, D) arrays")
        if scale not in PRIOR_SCALES:
            raise DemoskillError(
                f"prior scale must be one of {', '.join(PRIOR_SCALES)}; got {scale!r}"
            )
        D = data[0].shape[1]
        diffs = np.concatenate([np.diff(a, axis=0) for a in data], axis=0)
        if diffs.shape[0] < 2:
            raise DemoskillError("MNIWPrior.from_data needs at least three rows of data")
        cov = np.atleast_2d(np.cov(diffs, rowvar=False, bias=True))
        if scale == "residual":
            residual = ar_residual_covariance(data, int(order), intercept)
            cov = cov if residual is None else residual
        cov = cov + _variance_floor(cov, per_channel=scale == "residual")
        nu0 = D + float(extra_dof)
        dof_scale = nu0 - D - 1 if nu0 - D - 1 > 0 else 1.0
        S0 = float(s0_factor) * dof_scale * cov
        Dr = D * int(order) + (1 if intercept else 0)
        return cls(np.zeros((D, Dr)), float(k_factor) * np.eye(Dr), nu0, S0)


#: How :meth:`MNIWPrior.from_data` scales ``S0``.
PRIOR_SCALES = ("residual", "differences")


def ar_residual_covariance(
    arrays: Sequence[np.ndarray], order: int, intercept: bool = False
) -> np.ndarray | None:
    """Pooled residual covariance of one least-squares AR(``order``) fit per sequence.

    :math:`\\hat R = \\sum_i E_i^T E_i / \\sum_i (n_i - p)`, ``E_i`` the residuals of
    regressing :math:`y_t` on :math:`[y_{t-1}; \\dots; y_{t-r}]` (and a constant with
    ``intercept``) over sequence ``i``, ``n_i`` its AR steps and ``p`` the regressors.
    Sequences with no more steps than regressors are skipped; ``None`` if all are.
    """
    total, dof = None, 0
    for a in arrays:
        a = np.asarray(a, dtype=float)
        T, D = a.shape
        p = D * order + (1 if intercept else 0)
        if T - order <= p:
            continue
        Y = a[order:]
        lags = [a[order - j : T - j] for j in range(1, order + 1)]
        if intercept:
            lags.append(np.ones((T - order, 1)))
        X = np.hstack(lags)
        B, *_ = np.linalg.lstsq(X, Y, rcond=None)
        E = Y - X @ B
        total = E.T @ E if total is None else total + E.T @ E
        dof += T - order - p
    if total is None:
        return None
    out = total / dof
    return 0.5 * (out + out.T)


@dataclass(frozen=True, eq=False)
class SufficientStats:
    """Sums over the steps of one skill: ``Sxx = Σ x xᵀ``, ``Syx = Σ y xᵀ``, ``Syy = Σ y yᵀ``.

    ``x`` is the regressor :math:`\\tilde y_t` (length ``D r``), ``y`` the output (length
    ``D``), ``n`` the number of steps. Stats add and subtract (``a + b``, ``a - b``).
    """

    Sxx: np.ndarray
    Syx: np.ndarray
    Syy: np.ndarray
    n: float

    @classmethod
    def zeros(cls, D: int, Dr: int) -> SufficientStats:
        return cls(np.zeros((Dr, Dr)), np.zeros((D, Dr)), np.zeros((D, D)), 0.0)

    @classmethod
    def from_data(cls, Y: np.ndarray, X: np.ndarray) -> SufficientStats:
        """Stats of outputs ``Y`` (n, D) and regressors ``X`` (n, D r)."""
        Y = np.asarray(Y, dtype=float)
        X = np.asarray(X, dtype=float)
        return cls(X.T @ X, Y.T @ X, Y.T @ Y, float(Y.shape[0]))

    def __add__(self, other: SufficientStats) -> SufficientStats:
        return SufficientStats(
            self.Sxx + other.Sxx, self.Syx + other.Syx, self.Syy + other.Syy, self.n + other.n
        )

    def __sub__(self, other: SufficientStats) -> SufficientStats:
        return SufficientStats(
            self.Sxx - other.Sxx, self.Syx - other.Syx, self.Syy - other.Syy, self.n - other.n
        )


def posterior(prior: MNIWPrior, stats: SufficientStats) -> MNIWPrior:
    """The MNIW posterior given the sufficient statistics of a skill's steps.

    .. math::

        S_{xx} = \\textstyle\\sum \\tilde y \\tilde y^T + K, \\quad
        S_{yx} = \\sum y \\tilde y^T + M K, \\quad
        S_{yy} = \\sum y y^T + M K M^T, \\\\
        S_{y|x} = S_{yy} - S_{yx} S_{xx}^{-1} S_{yx}^T, \\quad
        \\Sigma \\mid \\cdot \\sim \\mathcal{IW}(\\nu_0 + n, S_0 + S_{y|x}), \\quad
        A \\mid \\Sigma, \\cdot \\sim \\mathcal{MN}(S_{yx} S_{xx}^{-1}, \\Sigma, S_{xx}^{-1}).
    """
    Sxx, Syx, Sy_x, _ = _posterior_pieces(prior, stats)
    L = _chol(Sxx, "posterior S_xx")
    Mn = cho_solve((L, True), Syx.T).T
    S = prior.S0 + Sy_x
    return MNIWPrior(Mn, Sxx, prior.nu0 + stats.n, 0.5 * (S + S.T))


def _posterior_pieces(
    prior: MNIWPrior, stats: SufficientStats
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    MK = prior.M @ prior.K
    Sxx = stats.Sxx + prior.K
    Syx = stats.Syx + MK
    Syy = stats.Syy + MK @ prior.M.T
    L = _chol(Sxx, "posterior S_xx")
    W = solve_triangular(L, Syx.T, lower=True)  # L^{-1} S_yx^T
    Sy_x = Syy - W.T @ W
    return Sxx, Syx, 0.5 * (Sy_x + Sy_x.T), L


def log_marginal_likelihood(prior: MNIWPrior, stats: SufficientStats) -> float:
    """:math:`\\log p(Y \\mid X)` with :math:`\\theta` integrated out under the MNIW prior.

    .. math::

        -\\tfrac{nD}{2}\\log\\pi + \\tfrac{D}{2}(\\log|K| - \\log|S_{xx}|)
        + \\tfrac{\\nu_0}{2}\\log|S_0| - \\tfrac{\\nu_0+n}{2}\\log|S_0 + S_{y|x}|
        + \\log\\Gamma_D(\\tfrac{\\nu_0+n}{2}) - \\log\\Gamma_D(\\tfrac{\\nu_0}{2})
    """
    D = prior.n_dims
    n = float(stats.n)
    _, _, Sy_x, L = _posterior_pieces(prior, stats)
    L_S = _chol(prior.S0 + Sy_x, "S0 + S_y|x")
    return float(
        -0.5 * n * D * _LOG_PI
        + 0.5 * D * (_logdet_chol(prior._chol_K) - _logdet_chol(L))
        + 0.5 * prior.nu0 * _logdet_chol(prior._chol_S0)
        - 0.5 * (prior.nu0 + n) * _logdet_chol(L_S)
        + multigammaln(0.5 * (prior.nu0 + n), D)
        - multigammaln(0.5 * prior.nu0, D)
    )


def sample_theta(prior: MNIWPrior, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """One draw ``(A, Sigma)`` from an MNIW distribution (a prior or a posterior).

    :math:`\\Sigma` by the Bartlett decomposition of :math:`\\Sigma^{-1} \\sim
    \\mathcal{W}(\\nu, S^{-1})`, then :math:`A = M + L_\\Sigma Z L_K^{-1}` with ``Z`` standard
    normal, ``L`` lower Cholesky factors.

    Returns
    -------
    A : ndarray, shape (D, D r)
    Sigma : ndarray, shape (D, D)
    """
    D = prior.n_dims
    nu = prior.nu0
    B = np.zeros((D, D))
    B[np.diag_indices(D)] = np.sqrt(rng.chisquare(nu - np.arange(D)))
    B[np.tril_indices(D, -1)] = rng.standard_normal(D * (D - 1) // 2)
    # Sigma^{-1} = L_S^{-T} B B^T L_S^{-1}  =>  Sigma = G G^T with G = L_S B^{-T}
    G = solve_triangular(B, prior._chol_S0.T, lower=True).T
    Sigma = G @ G.T
    Sigma = 0.5 * (Sigma + Sigma.T)
    L_sigma = np.linalg.cholesky(Sigma)
    Z = rng.standard_normal(prior.M.shape)
    # (Z L_K^{-1}) = (L_K^{-T} Z^T)^T
    ZL = solve_triangular(prior._chol_K, Z.T, lower=True, trans="T").T
    A = prior.M + L_sigma @ ZL
    return A, Sigma


def log_density(prior: MNIWPrior, A: np.ndarray, Sigma: np.ndarray) -> float:
    """:math:`\\log \\mathcal{IW}(\\Sigma; \\nu, S) + \\log \\mathcal{MN}(A; M, \\Sigma, K^{-1})`.

    Used for the proposal densities of the data-driven births.
    """
    D = prior.n_dims
    Dr = prior.n_regressors
    nu = prior.nu0
    L_sigma = _chol(Sigma, "Sigma")
    logdet_sigma = _logdet_chol(L_sigma)
    # tr(S Sigma^{-1}) = ||L_sigma^{-1} L_S||_F^2
    W = solve_triangular(L_sigma, prior._chol_S0, lower=True)
    log_iw = (
        0.5 * nu * _logdet_chol(prior._chol_S0)
        - 0.5 * nu * D * np.log(2.0)
        - multigammaln(0.5 * nu, D)
        - 0.5 * (nu + D + 1) * logdet_sigma
        - 0.5 * float(np.sum(W * W))
    )
    # tr(K (A-M)^T Sigma^{-1} (A-M)) = ||L_sigma^{-1} (A-M) L_K||_F^2
    R = solve_triangular(L_sigma, (A - prior.M) @ prior._chol_K, lower=True)
    log_mn = (
        -0.5 * D * Dr * _LOG_2PI
        + 0.5 * D * _logdet_chol(prior._chol_K)
        - 0.5 * Dr * logdet_sigma
        - 0.5 * float(np.sum(R * R))
    )
    return float(log_iw + log_mn)


def _variance_floor(cov: np.ndarray, per_channel: bool) -> np.ndarray:
    """A diagonal to add to ``cov`` so that a channel that never moves leaves ``S0`` regular.

    ``per_channel``: each channel's variance times 1e-6 (a channel's units do not matter), a
    still channel (no variance beyond rounding next to the largest) the moving ones' mean.
    Otherwise 1e-6 of the mean variance on every channel (the first-differences prior, whose
    channels the normaliser has already put on one scale).
    """
    variances = np.diag(cov).copy()
    if not per_channel:
        return 1e-6 * max(float(np.trace(cov)) / cov.shape[0], 1e-12) * np.eye(cov.shape[0])
    moving = variances > 1e-12 * max(float(variances.max()), 0.0)
    typical = float(np.mean(variances[moving])) if moving.any() else 1.0
    return np.diag(1e-6 * np.where(moving, variances, max(typical, 1e-12)))
