"""The numba kernels agree with their NumPy references (1e-10) and with brute force."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from demoskill.segment import kernels
from demoskill.segment.densities import log_modes_collapsed
from demoskill.segment.mniw import MNIWPrior, SufficientStats, log_marginal_likelihood
from demoskill.segment.splitmerge import allocation_constants


def _random_theta(rng: np.random.Generator, K: int, D: int, Dr: int):
    A = 0.5 * rng.standard_normal((K, D, Dr))
    G = rng.standard_normal((K, D, D))
    Sigma = G @ G.transpose(0, 2, 1) + 0.3 * np.eye(D)
    return A, Sigma, np.linalg.cholesky(Sigma)


def _random_hmm(rng: np.random.Generator, T: int, K: int):
    log_lik = 3.0 * rng.standard_normal((T, K))
    eta = rng.gamma(1.0, size=(K + 2, K + 2))
    trans = eta[:K, :K] / eta[:K, :K].sum(axis=1, keepdims=True)
    return log_lik, eta, trans


def test_ar_log_likelihoods_match_numpy_and_scipy(rng: np.random.Generator) -> None:
    Y = rng.standard_normal((40, 3))
    X = rng.standard_normal((40, 6))
    A, Sigma, L = _random_theta(rng, 4, 3, 6)
    fast = kernels.ar_log_likelihoods(np.hstack([Y, X]), A, L)
    ref = kernels.ar_log_likelihoods_numpy(Y, X, A, L)
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-10)
    k = 2
    direct = stats.multivariate_normal(np.zeros(3), Sigma[k]).logpdf(Y - X @ A[k].T)
    np.testing.assert_allclose(fast[:, k], direct, atol=1e-10)


def test_accumulate_stats_matches_numpy(rng: np.random.Generator) -> None:
    Y = rng.standard_normal((30, 2))
    X = rng.standard_normal((30, 4))
    z = rng.integers(-1, 3, size=30)
    for fast, ref in zip(
        kernels.accumulate_stats(np.hstack([Y, X]), z, 3, Y.shape[1]),
        kernels.accumulate_stats_numpy(Y, X, z, 3),
        strict=True,
    ):
        np.testing.assert_allclose(fast, ref, atol=1e-10)


def test_log_modes_collapsed_kernel_matches_numpy(rng: np.random.Generator) -> None:
    active = np.array([0, 2, 3], dtype=np.int64)
    z = active[rng.integers(0, 3, size=25)]
    fast = kernels.log_modes_collapsed(z, active, 5, 0.7, 3.0)
    assert fast == pytest.approx(log_modes_collapsed(z, active, 5, 0.7, 3.0), abs=1e-10)


def test_log_modes_collapsed_by_monte_carlo(rng: np.random.Generator) -> None:
    # p(z | alpha, kappa) = E_pi[(1/K) prod_t pi_{z_{t-1} z_t}], rows pi_j ~ Dir(alpha + kappa e_j)
    active = np.array([0, 1], dtype=np.int64)
    z = np.array([0, 0, 1, 1, 1, 0])
    alpha, kappa = 1.5, 2.0
    n = 200000
    values = np.full(n, 1.0 / 2)
    for j in range(2):
        pi = rng.dirichlet(alpha + kappa * np.eye(2)[j], size=n)
        for t in range(1, z.size):
            if z[t - 1] == j:
                values *= pi[:, z[t]]
    estimate = np.log(values.mean())
    se = values.std() / values.mean() / np.sqrt(n)
    exact = log_modes_collapsed(z, active, 2, alpha, kappa)
    assert abs(estimate - exact) < 5 * se


def test_log_marginal_kernel_matches_mniw(rng: np.random.Generator) -> None:
    prior = MNIWPrior(0.1 * rng.standard_normal((2, 4)), 0.5 * np.eye(4), 4.0, np.eye(2))
    pa = prior.arrays
    Y = rng.standard_normal((8, 2))
    X = rng.standard_normal((8, 4))
    ss = SufficientStats.from_data(Y, X)
    fast = kernels.log_marginal(ss.Sxx, ss.Syx, ss.Syy, ss.n, pa.K, pa.MK, pa.MKM, pa.S0, pa.nu0,
                                pa.logdet_K, pa.logdet_S0)  # fmt: skip
    assert fast == pytest.approx(log_marginal_likelihood(prior, ss), abs=1e-10)


def test_sequential_allocation_predictives_sum_to_marginals(rng: np.random.Generator) -> None:
    # the rank-one-updated predictive terms must add up to each new skill's marginal likelihood
    prior = MNIWPrior(0.1 * rng.standard_normal((3, 3)), 0.4 * np.eye(3), 5.0, 0.7 * np.eye(3))
    Y = rng.standard_normal((120, 3))
    X = rng.standard_normal((120, 3))
    steps = np.arange(10, 110, dtype=np.int64)
    starts = np.zeros(steps.size, dtype=np.int64)
    starts[[0, 50]] = 1
    fixed = np.full(steps.size, -1, dtype=np.int64)
    fixed[3], fixed[70] = 0, 1
    none = np.full(steps.size, -1, dtype=np.int64)
    out = kernels.sequential_allocation(
        Y, X, steps, starts, fixed, none, rng.random(steps.size), 1.0, 10.0,
        *allocation_constants(prior),
    )  # fmt: skip
    labels, log_q, Sxx, Syx, Syy, n, log_marg = out
    assert labels[3] == 0 and labels[70] == 1
    assert set(np.unique(labels)) == {0, 1}
    for c in range(2):
        rows = steps[labels == c]
        ss = SufficientStats.from_data(Y[rows], X[rows])
        np.testing.assert_allclose(Sxx[c], ss.Sxx, atol=1e-10)
        np.testing.assert_allclose(Syx[c], ss.Syx, atol=1e-10)
        np.testing.assert_allclose(Syy[c], ss.Syy, atol=1e-10)
        assert n[c] == rows.size
        assert log_marg[c] == pytest.approx(log_marginal_likelihood(prior, ss), abs=1e-8)
    # evaluating the same labels gives the same proposal probability (the merge's reverse)
    again = kernels.sequential_allocation(
        Y, X, steps, starts, fixed, labels, np.zeros(steps.size), 1.0, 10.0,
        *allocation_constants(prior),
    )  # fmt: skip
    np.testing.assert_array_equal(again[0], labels)
    assert again[1] == pytest.approx(log_q, abs=1e-10)
    assert log_q < 0
