"""MNIW conjugacy checked against brute force: Bayes' identity, quadrature, Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate, stats
from scipy.special import gammaln
from threadpoolctl import threadpool_limits

from demoskill.exceptions import DemoskillError
from demoskill.segment import kernels
from demoskill.segment.mniw import (
    MNIWPrior,
    SufficientStats,
    log_density,
    log_marginal_likelihood,
    posterior,
    sample_theta,
)
from demoskill.segment.params import draw_theta


def _random_prior(rng: np.random.Generator, D: int, Dr: int) -> MNIWPrior:
    G = rng.standard_normal((Dr, Dr))
    H = rng.standard_normal((D, D))
    return MNIWPrior(
        M=0.3 * rng.standard_normal((D, Dr)),
        K=G @ G.T + 0.5 * np.eye(Dr),
        nu0=D + 2.5,
        S0=H @ H.T + np.eye(D),
    )


def _log_lik(Y: np.ndarray, X: np.ndarray, A: np.ndarray, Sigma: np.ndarray) -> float:
    return float(stats.multivariate_normal(np.zeros(Y.shape[1]), Sigma).logpdf(Y - X @ A.T).sum())


def test_marginal_likelihood_satisfies_bayes_identity(rng: np.random.Generator) -> None:
    # log p(Y) = log p(Y | θ) + log p(θ) - log p(θ | Y) for every θ
    D, Dr, n = 2, 3, 7
    prior = _random_prior(rng, D, Dr)
    X = rng.standard_normal((n, Dr))
    Y = rng.standard_normal((n, D))
    ss = SufficientStats.from_data(Y, X)
    post = posterior(prior, ss)
    lm = log_marginal_likelihood(prior, ss)
    for _ in range(3):
        A, Sigma = sample_theta(prior, rng)
        rhs = _log_lik(Y, X, A, Sigma) + log_density(prior, A, Sigma) - log_density(post, A, Sigma)
        assert lm == pytest.approx(rhs, abs=1e-9)


def test_log_density_matches_scipy(rng: np.random.Generator) -> None:
    prior = _random_prior(rng, 2, 2)
    A, Sigma = sample_theta(prior, rng)
    expected = stats.invwishart(prior.nu0, prior.S0).logpdf(Sigma) + stats.matrix_normal(
        prior.M, Sigma, np.linalg.inv(prior.K)
    ).logpdf(A)
    assert log_density(prior, A, Sigma) == pytest.approx(expected, abs=1e-9)


def _grid_joint(prior: MNIWPrior, X: np.ndarray, Y: np.ndarray):
    """D = Dr = 1: p(Y | a, s) p(a, s) on a tensor grid over (a, log s), written out by hand."""
    m, k, nu, S = prior.M[0, 0], prior.K[0, 0], prior.nu0, prior.S0[0, 0]
    a = np.linspace(-8.0, 8.0, 1601)[:, None]
    u = np.linspace(-9.0, 6.0, 1501)[None, :]  # s = exp(u), ds = s du
    s = np.exp(u)
    log_iw = 0.5 * nu * np.log(0.5 * S) - gammaln(0.5 * nu) - (0.5 * nu + 1) * u - 0.5 * S / s
    log_a = -0.5 * np.log(2 * np.pi * s / k) - 0.5 * k * (a - m) ** 2 / s
    resid2 = sum((y - a * x) ** 2 for x, y in zip(X[:, 0], Y[:, 0], strict=True))
    log_lik = -0.5 * len(Y) * np.log(2 * np.pi * s) - 0.5 * resid2 / s
    f = np.exp(log_iw + log_a + log_lik + u)
    return a[:, 0], u[0], f, s


def _integrate(f: np.ndarray, a: np.ndarray, u: np.ndarray) -> float:
    return float(integrate.simpson(integrate.simpson(f, x=u, axis=1), x=a))


def test_marginal_likelihood_by_quadrature() -> None:
    # D = Dr = 1: integrate N(y | a x, s) IW(s) N(a | m, s / k) over (a, s) numerically
    prior = MNIWPrior(M=[[0.2]], K=[[0.7]], nu0=3.0, S0=[[1.3]])
    X = np.array([[0.5], [-1.0], [1.5]])
    Y = np.array([[0.3], [-0.4], [1.1]])
    a, u, f, _ = _grid_joint(prior, X, Y)
    lm = log_marginal_likelihood(prior, SufficientStats.from_data(Y, X))
    assert np.log(_integrate(f, a, u)) == pytest.approx(lm, abs=1e-5)
    # the hand-written grid density is the module's log_density + likelihood
    i, j = 900, 700
    A = np.array([[a[i]]])
    S = np.array([[np.exp(u[j])]])
    expected = log_density(prior, A, S) + _log_lik(Y, X, A, S) + u[j]
    assert np.log(f[i, j]) == pytest.approx(expected, abs=1e-9)


def test_posterior_moments_by_quadrature() -> None:
    prior = MNIWPrior(M=[[0.0]], K=[[0.5]], nu0=4.0, S0=[[2.0]])
    X = np.array([[1.0], [2.0], [-0.5], [0.3]])
    Y = np.array([[0.8], [2.5], [-0.2], [0.1]])
    post = posterior(prior, SufficientStats.from_data(Y, X))
    a, u, f, s = _grid_joint(prior, X, Y)
    z = _integrate(f, a, u)
    mean_a = _integrate(f * a[:, None], a, u) / z
    mean_s = _integrate(f * s, a, u) / z
    assert mean_a == pytest.approx(post.M[0, 0], abs=1e-6)
    assert mean_s == pytest.approx(post.S0[0, 0] / (post.nu0 - 2), rel=1e-5)


def test_sample_theta_moments_by_monte_carlo(rng: np.random.Generator) -> None:
    D, Dr = 2, 2
    base = _random_prior(rng, D, Dr)
    prior = MNIWPrior(base.M, base.K, D + 8.0, base.S0)  # finite variance of Sigma
    with threadpool_limits(limits=1):
        draws = [sample_theta(prior, rng) for _ in range(5000)]
    A = np.stack([d[0] for d in draws])
    Sigma = np.stack([d[1] for d in draws])
    R = A[:, 0, :] - prior.M[0]
    expected_sigma = prior.S0 / (prior.nu0 - D - 1)
    # every statistic's sample mean within 4.5 standard errors of its exact expectation
    samples = {
        "Sigma": (Sigma.reshape(len(draws), -1), expected_sigma.ravel()),
        "A": (A.reshape(len(draws), -1), prior.M.ravel()),
        # E[(A_0 - M_0)^T (A_0 - M_0)] = E[Sigma_00] K^{-1}
        "A row cov": (
            (R[:, :, None] * R[:, None, :]).reshape(len(draws), -1),
            (expected_sigma[0, 0] * np.linalg.inv(prior.K)).ravel(),
        ),
    }
    for name, (values, expected) in samples.items():
        se = values.std(axis=0) / np.sqrt(len(values))
        z = np.abs(values.mean(axis=0) - expected) / se
        assert np.all(z < 4.5), (name, z)


def test_sequential_posterior_equals_batch(rng: np.random.Generator) -> None:
    prior = _random_prior(rng, 2, 4)
    X = rng.standard_normal((9, 4))
    Y = rng.standard_normal((9, 2))
    a = SufficientStats.from_data(Y[:4], X[:4])
    b = SufficientStats.from_data(Y[4:], X[4:])
    batch = posterior(prior, a + b)
    seq = posterior(posterior(prior, a), b)
    np.testing.assert_allclose(seq.M, batch.M, atol=1e-10)
    np.testing.assert_allclose(seq.K, batch.K, atol=1e-10)
    np.testing.assert_allclose(seq.S0, batch.S0, atol=1e-10)
    assert seq.nu0 == batch.nu0
    # and the marginal likelihood factorises: p(Y) = p(Y_a) p(Y_b | Y_a)
    chain = log_marginal_likelihood(prior, a) + log_marginal_likelihood(posterior(prior, a), b)
    assert chain == pytest.approx(log_marginal_likelihood(prior, a + b), abs=1e-9)
    diff = (a + b) - b
    np.testing.assert_allclose(diff.Sxx, a.Sxx, atol=1e-12)
    assert diff.n == a.n


def test_from_data_scales_with_first_difference_covariance(rng: np.random.Generator) -> None:
    arrays = [np.cumsum(rng.standard_normal((50, 3)) * [1.0, 2.0, 0.5], axis=0) for _ in range(2)]
    prior = MNIWPrior.from_data(arrays, order=2, scale="differences", s0_factor=0.5, k_factor=0.3)
    diffs = np.concatenate([np.diff(a, axis=0) for a in arrays])
    cov = np.cov(diffs, rowvar=False, bias=True)
    assert prior.nu0 == 5.0
    np.testing.assert_allclose(prior.S0, 0.5 * cov, rtol=1e-4)
    np.testing.assert_allclose(prior.K, 0.3 * np.eye(6))
    assert prior.M.shape == (3, 6)
    scaled = MNIWPrior.from_data(
        [10.0 * a for a in arrays], order=2, scale="differences", s0_factor=0.5
    )
    np.testing.assert_allclose(scaled.S0, 100.0 * prior.S0, rtol=1e-6)


def test_bad_prior_is_a_clear_error() -> None:
    with pytest.raises(DemoskillError, match="nu0"):
        MNIWPrior(np.zeros((2, 2)), np.eye(2), 0.5, np.eye(2))
    with pytest.raises(DemoskillError, match="shapes"):
        MNIWPrior(np.zeros((2, 2)), np.eye(3), 4.0, np.eye(2))
    with pytest.raises(DemoskillError, match="positive definite"):
        MNIWPrior(np.zeros((2, 2)), np.eye(2), 4.0, -np.eye(2))


# -- the numba fast paths agree with the reference functions ---------------------------------
def test_numba_posterior_draw_and_density_match_reference(rng: np.random.Generator) -> None:
    prior = _random_prior(rng, 3, 3)
    pa = prior.arrays
    X = rng.standard_normal((6, 3))
    Y = rng.standard_normal((6, 3))
    ss = SufficientStats.from_data(Y, X)
    post = posterior(prior, ss)
    Mn, L_K, L_S, nu = kernels.mniw_posterior(ss.Sxx, ss.Syx, ss.Syy, ss.n, pa.K, pa.MK, pa.MKM,
                                              pa.S0, pa.nu0)  # fmt: skip
    np.testing.assert_allclose(Mn, post.M, atol=1e-10)
    np.testing.assert_allclose(L_K @ L_K.T, post.K, atol=1e-10)
    np.testing.assert_allclose(L_S @ L_S.T, post.S0, atol=1e-10)
    assert nu == post.nu0
    A1, S1 = sample_theta(post, np.random.default_rng(5))
    A2, S2, L2 = draw_theta(pa, (ss.Sxx, ss.Syx, ss.Syy, ss.n), np.random.default_rng(5))
    np.testing.assert_allclose(A2, A1, atol=1e-10)
    np.testing.assert_allclose(S2, S1, atol=1e-10)
    np.testing.assert_allclose(L2 @ L2.T, S1, atol=1e-10)
    fast = kernels.mniw_log_density(Mn, L_K, L_S, nu, A1, np.linalg.cholesky(S1))
    assert fast == pytest.approx(log_density(post, A1, S1), abs=1e-10)
    fast_lm = kernels.log_marginal(ss.Sxx, ss.Syx, ss.Syy, ss.n, pa.K, pa.MK, pa.MKM, pa.S0,
                                   pa.nu0, pa.logdet_K, pa.logdet_S0)  # fmt: skip
    assert fast_lm == pytest.approx(log_marginal_likelihood(prior, ss), abs=1e-10)


def _damped_rotation(rate: float, rng: np.random.Generator, seconds: float = 200.0):
    """A 2-D linear SDE dx = B x dt + dW (a 1 Hz rotation damped at 0.5 /s), sampled exactly at
    ``rate`` Hz; returns the sequence and the innovation covariance of that rate."""
    from scipy.linalg import expm

    lam, omega = 0.5, 2.0 * np.pi
    B = np.array([[-lam, -omega], [omega, -lam]])
    dt = 1.0 / rate
    A = expm(B * dt)
    q = (1.0 - np.exp(-2.0 * lam * dt)) / (2.0 * lam)  # the rotation part is orthogonal
    n = int(seconds * rate)
    x = np.zeros((n, 2))
    noise = np.sqrt(q) * rng.standard_normal((n, 2))
    for t in range(1, n):
        x[t] = A @ x[t - 1] + noise[t]
    return x, q * np.eye(2)


def test_residual_scale_is_the_innovation_at_any_rate() -> None:
    """The default S0 follows the model's own noise, whatever the sampling rate; the first
    differences' covariance does not (it mixes in the motion, more at a low rate)."""
    rng = np.random.default_rng(0)
    residual_ratio, difference_ratio = [], []
    for rate in (10.0, 30.0, 100.0):
        x, Q = _damped_rotation(rate, rng)
        halves = [x[: len(x) // 2], x[len(x) // 2 :]]
        prior = MNIWPrior.from_data(halves, scale="residual", s0_factor=1.0)
        mean_sigma = prior.S0 / (prior.nu0 - 2 - 1)
        residual_ratio.append(np.trace(mean_sigma) / np.trace(Q))
        diff = MNIWPrior.from_data(halves, scale="differences", s0_factor=1.0)
        difference_ratio.append(np.trace(diff.S0 / (diff.nu0 - 3)) / np.trace(Q))
    np.testing.assert_allclose(residual_ratio, 1.0, atol=0.05)
    assert difference_ratio[0] > 2.0 * difference_ratio[2]


def test_prior_scale_is_invariant_to_a_channel_rescaling(rng: np.random.Generator) -> None:
    """A channel in millimetres instead of metres: the prior of the normalised data (what the
    estimator uses) is unchanged, for either scale; the residual scale's raw prior scales
    with the channel too (its variance floor is per channel)."""
    from demoskill.preprocess import DifferenceNormalizer

    arrays = [np.cumsum(rng.standard_normal((80, 3)), axis=0) for _ in range(3)]
    C = np.diag([1.0, 1000.0, 1.0])
    rescaled = [a @ C for a in arrays]
    for scale in ("residual", "differences"):
        if scale == "residual":
            raw = MNIWPrior.from_data(arrays, scale=scale)
            raw_mm = MNIWPrior.from_data(rescaled, scale=scale)
            np.testing.assert_allclose(raw_mm.S0, C @ raw.S0 @ C, rtol=1e-6)
        normalised = [DifferenceNormalizer().fit(arrays).transform(a) for a in arrays]
        normalised_mm = [DifferenceNormalizer().fit(rescaled).transform(a) for a in rescaled]
        a = MNIWPrior.from_data(normalised, scale=scale)
        b = MNIWPrior.from_data(normalised_mm, scale=scale)
        np.testing.assert_allclose(a.S0, b.S0, rtol=1e-9)


def test_residual_scale_with_intercept_and_short_sequences(rng: np.random.Generator) -> None:
    from demoskill.segment.mniw import ar_residual_covariance

    a = np.cumsum(rng.standard_normal((60, 2)), axis=0) + 50.0
    plain = ar_residual_covariance([a], 1)
    with_intercept = ar_residual_covariance([a], 1, intercept=True)
    assert np.trace(with_intercept) <= np.trace(plain) * (60 - 3) / (60 - 4) + 1e-12
    assert ar_residual_covariance([a[:3]], 1, intercept=True) is None  # 2 steps, 3 regressors
    prior = MNIWPrior.from_data([a[:3], a[:4]], intercept=True)  # falls back to differences
    assert prior.K.shape == (3, 3) and prior.M.shape == (2, 3)
    with pytest.raises(DemoskillError, match="scale"):
        MNIWPrior.from_data([a], scale="noise")
