"""The numba kernels agree with their NumPy references (1e-10) and with brute force."""

from __future__ import annotations

import itertools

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


def test_forward_filter_matches_numpy(rng: np.random.Generator) -> None:
    log_lik, _, trans = _random_hmm(rng, 30, 4)
    alpha, log_norm = kernels.forward_filter(log_lik, trans)
    alpha_ref, log_norm_ref = kernels.forward_filter_numpy(log_lik, trans)
    np.testing.assert_allclose(alpha, alpha_ref, atol=1e-10)
    np.testing.assert_allclose(log_norm, log_norm_ref, atol=1e-10)


def test_forward_total_equals_sum_over_all_paths(rng: np.random.Generator) -> None:
    T, K = 5, 3
    log_lik, _, trans = _random_hmm(rng, T, K)
    total = -np.inf
    for path in itertools.product(range(K), repeat=T):
        lp = -np.log(K) + log_lik[0, path[0]]
        for t in range(1, T):
            lp += np.log(trans[path[t - 1], path[t]]) + log_lik[t, path[t]]
        total = np.logaddexp(total, lp)
    _, log_norm = kernels.forward_filter(log_lik, trans)
    assert log_norm.sum() == pytest.approx(total, abs=1e-10)


def test_forward_log_likelihood_on_active_subset(rng: np.random.Generator) -> None:
    log_lik, eta, _ = _random_hmm(rng, 50, 6)
    active = np.array([0, 2, 5], dtype=np.int64)
    fast = kernels.forward_log_likelihood(log_lik, eta, active)
    ref = kernels.forward_log_likelihood_numpy(log_lik, eta, active)
    assert fast == pytest.approx(ref, abs=1e-10)
    lik, shift = kernels.scaled_likelihoods(log_lik)
    scaled = kernels.forward_log_likelihood_scaled(lik, shift, log_lik, eta, active)
    assert scaled == pytest.approx(ref, abs=1e-10)


def test_scaled_forward_survives_underflow(rng: np.random.Generator) -> None:
    # an unowned skill dominates by 2000 nats: exp(-2000) underflows; the fallback must not
    log_lik, eta, _ = _random_hmm(rng, 20, 4)
    log_lik[:, 3] = log_lik[:, :3].max() + 2000.0
    active = np.array([0, 1, 2], dtype=np.int64)
    lik, shift = kernels.scaled_likelihoods(log_lik)
    scaled = kernels.forward_log_likelihood_scaled(lik, shift, log_lik, eta, active)
    ref = kernels.forward_log_likelihood_numpy(log_lik, eta, active)
    assert np.isfinite(scaled)
    assert scaled == pytest.approx(ref, abs=1e-10)


def test_shared_flips_match_numpy(rng: np.random.Generator) -> None:
    # log_lik of scale 1 so that some flips are accepted and some rejected
    accepted = rejected = 0
    for _ in range(20):
        K = 7
        log_lik = rng.standard_normal((40, K))
        eta = rng.gamma(1.0, size=(K, K))
        owned = rng.random(K) < 0.5
        owned[0] = True
        m_other = rng.integers(0, 3, size=K).astype(float)
        log_u = np.log(rng.random(K))
        lik, shift = kernels.scaled_likelihoods(log_lik)
        fast_owned, ref_owned = owned.copy(), owned.copy()
        fast = kernels.shared_flips(lik, shift, log_lik, eta, fast_owned, m_other, 4.0, log_u, 1)
        ref = kernels.shared_flips_numpy(log_lik, eta, ref_owned, m_other, 4.0, log_u, 1)
        np.testing.assert_array_equal(fast_owned, ref_owned)
        assert fast == pytest.approx(ref, abs=1e-10)
        assert fast_owned.any() and fast_owned[0] == owned[0]  # skill 0 below `first`
        assert np.all(fast_owned[m_other == 0] == owned[m_other == 0])
        changed = fast_owned != owned
        accepted += int(changed.sum())
        rejected += int(((m_other > 0) & ~changed)[1:].sum())
    assert accepted > 0 and rejected > 0


def test_backward_sample_matches_numpy(rng: np.random.Generator) -> None:
    log_lik, _, trans = _random_hmm(rng, 60, 4)
    alpha, _ = kernels.forward_filter(log_lik, trans)
    for _ in range(5):
        u = rng.random(60)
        np.testing.assert_array_equal(
            kernels.backward_sample(alpha, trans, u), kernels.backward_sample_numpy(alpha, trans, u)
        )


def test_ffbs_frequencies_match_exact_posterior(rng: np.random.Generator) -> None:
    T, K = 4, 2
    log_lik, _, trans = _random_hmm(rng, T, K)
    log_lik *= 0.3
    paths = list(itertools.product(range(K), repeat=T))
    logp = []
    for path in paths:
        lp = -np.log(K) + log_lik[0, path[0]]
        for t in range(1, T):
            lp += np.log(trans[path[t - 1], path[t]]) + log_lik[t, path[t]]
        logp.append(lp)
    exact = np.exp(np.array(logp) - np.logaddexp.reduce(logp))
    alpha, _ = kernels.forward_filter(log_lik, trans)
    n = 20000
    index = {p: i for i, p in enumerate(paths)}
    counts = np.zeros(len(paths))
    u = rng.random((n, T))
    for s in range(n):
        counts[index[tuple(kernels.backward_sample(alpha, trans, u[s]))]] += 1
    chi2 = stats.chisquare(counts, n * exact)
    assert chi2.pvalue > 1e-3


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
    labels, log_q, Sxx, _, _, n, log_marg = out
    assert labels[3] == 0 and labels[70] == 1
    assert set(np.unique(labels)) == {0, 1}
    for c in range(2):
        rows = steps[labels == c]
        ss = SufficientStats.from_data(Y[rows], X[rows])
        np.testing.assert_allclose(Sxx[c], ss.Sxx, atol=1e-10)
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
