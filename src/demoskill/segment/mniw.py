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
        s0_factor: float = 2.5,
        k_factor: float = 0.1,
        extra_dof: float = 2.0,
    ) -> MNIWPrior:
        """Data-scaled defaults (Fox et al. toolbox; Niekum et al. 2012 used its mocap values).

        .. math::

            \\nu_0 = D + \\text{extra\\_dof}, \\quad
            S_0 = \\text{s0\\_factor}\\,(\\nu_0 - D - 1)\\,\\operatorname{cov}(\\Delta y), \\quad
            M = 0, \\quad K = \\text{k\\_factor}\\, I_{Dr},

        with :math:`\\operatorname{cov}(\\Delta y)` the covariance of the first differences of
        all sequences pooled (never across two sequences). The prior mean of :math:`\\Sigma` is
        then ``s0_factor`` times that covariance; with :math:`\\nu_0 = D + 2` it weighs as two
        pseudo-steps, so it mostly sets how coarse skills are where data are few: a skill
        with ``n`` steps has a posterior noise scale of about ``(S0 + n R) / n`` for a
        within-skill residual covariance ``R``, so short skills are made noisier (and hence
        merged) more than long ones. Because the demonstrations are normalised so that
        :math:`\\operatorname{cov}(\\Delta y) = I`, the same factor means the same thing on any
        data set: the prior noise of a skill is that many times the noise of a random walk.

        How the factor was chosen (``docs/segmentation.md`` has the table): Fox's toolbox
        uses ``0.75``, Hughes' NPBayesHMM ``0.5`` (``k_factor = 0.5``); on mocap6 both grow
        18–22 skills for 12 behaviours. Over 2.5, 5 and 10, on mocap6, the synthetic draws of
        :func:`~demoskill.segment.synthetic.sample_bparhmm` and the simulated pick-and-place
        demonstrations, 2.5 did best on the first two (mocap6 chains 0.25–0.37, best chain
        0.30; synthetic Hamming <= 0.031; 5 gives 0.31–0.41 and <= 0.035). On
        pick-and-place no value tried gives both few segments and skills shared with the fast
        demonstration (see the doc). The pooled
        AR-residual covariance was tried as the scale instead of :math:`\\operatorname{cov}
        (\\Delta y)`; on these data sets it is 0.93–0.95 times the latter, so it only
        rescales the factor.

        Parameters
        ----------
        arrays : sequence of ndarray, each (T_i, D)
        order : int
            AR order ``r``.
        """
        data = [np.asarray(a, dtype=float) for a in arrays]
        if not data or any(a.ndim != 2 for a in data):
            raise DemoskillError("MNIWPrior.from_data needs a list of (T_i, D) arrays")
        D = data[0].shape[1]
        diffs = np.concatenate([np.diff(a, axis=0) for a in data], axis=0)
        if diffs.shape[0] < 2:
            raise DemoskillError("MNIWPrior.from_data needs at least three rows of data")
        cov = np.atleast_2d(np.cov(diffs, rowvar=False, bias=True))
        # a channel that never moves would make S0 singular: floor its variance
        floor = 1e-6 * max(float(np.trace(cov)) / D, 1e-12)
        cov = cov + floor * np.eye(D)
        nu0 = D + float(extra_dof)
        dof_scale = nu0 - D - 1 if nu0 - D - 1 > 0 else 1.0
        S0 = float(s0_factor) * dof_scale * cov
        Dr = D * int(order)
        return cls(np.zeros((D, Dr)), float(k_factor) * np.eye(Dr), nu0, S0)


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
