"""Per-demonstration noise scales (demoskill.segment.noise) against brute force.

The sweep with noise scales is checked by Geweke's test (``test_geweke.py::
test_geweke_noise_scales``); here its pieces: the rescaled data are the weighted regression,
the likelihood of the recorded data is that of noise ``s_i Sigma_k``, the inverse-gamma
conditional is the normalised product of prior and Gaussian densities on a grid, and the
Metropolis step of the relative scales samples its target.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import integrate, stats

from demoskill.segment import noise
from demoskill.segment.ardata import make_ar_data
from demoskill.segment.framed import framed_ar_data
from demoskill.segment.mniw import MNIWPrior
from demoskill.segment.posterior import log_posterior
from demoskill.segment.sampler import SamplerSettings, log_likelihood
from demoskill.segment.state import ChainState, compute_stats

D = 2


def _state(rng: np.random.Generator, lengths, K: int = 2, order: int = 1, extra: int = 0):
    """A random state with every demo owning every skill and random modes."""
    A = 0.3 * rng.standard_normal((K, D, D * order + extra))
    L = np.tril(0.3 * rng.standard_normal((K, D, D))) + np.eye(D)
    Sigma = L @ np.transpose(L, (0, 2, 1))
    return ChainState(
        features=np.ones((len(lengths), K), dtype=bool),
        modes=[rng.integers(0, K, size=n - order) for n in lengths],
        A=A,
        Sigma=Sigma,
        eta=[rng.gamma(2.0, size=(K, K)) for _ in lengths],
        gamma=2.0,
        alpha=1.0,
        kappa=3.0,
        c=1.0,
    )


def test_rescaled_data_is_the_weighted_regression():
    rng = np.random.default_rng(0)
    arrays = [rng.standard_normal((n, D)) for n in (7, 9)]
    origins = np.stack([np.zeros((2, D)), rng.standard_normal((2, D))])  # robot frame, 'o'
    data = framed_ar_data(arrays, 1, origins, ["robot", "o"])
    scales = np.array([0.5, 3.0])
    work = noise.rescaled_data(data, scales)
    for f in range(data.n_frames):
        seen, scaled = data.view(f), work.view(f)
        w = np.repeat(1 / scales, data.lengths)  # weight of each step: 1 / s_i
        np.testing.assert_allclose(scaled.X.T @ scaled.X, (seen.X * w[:, None]).T @ seen.X)
        np.testing.assert_allclose(scaled.Y.T @ scaled.X, (seen.Y * w[:, None]).T @ seen.X)
        np.testing.assert_allclose(scaled.design, np.hstack([scaled.Y, scaled.X]))
        for i in range(2):
            np.testing.assert_allclose(scaled.Ys[i], seen.Ys[i] / np.sqrt(scales[i]))
    # the intercept's constant is divided too: the regression stays linear
    np.testing.assert_allclose(work.X[: data.lengths[0], -1], 1 / np.sqrt(0.5))
    assert work.frame_design.shape == data.frame_design.shape


def test_likelihood_is_that_of_the_scaled_noise():
    """log p(y | F, theta, eta, s) of demo i equals the plain likelihood with every Sigma_k
    multiplied by s_i (one demo at a time, so each has its own scale)."""
    rng = np.random.default_rng(1)
    lengths = (8, 11)
    arrays = [rng.standard_normal((n, D)) for n in lengths]
    state = _state(rng, lengths)
    state.noise_scales = np.array([0.4, 2.5])
    for d in (1, 2):
        total = log_likelihood(state, make_ar_data(arrays, 1), d)
        per_demo = 0.0
        for i, s in enumerate(state.noise_scales):
            one = dataclasses.replace(
                state,
                features=state.features[i : i + 1],
                modes=[state.modes[i]],
                eta=[state.eta[i]],
                Sigma=state.Sigma * s,
                L_sigma=None,
                noise_scales=None,
                cache={},
            )
            per_demo += log_likelihood(one, make_ar_data([arrays[i]], 1), d)
        assert total == pytest.approx(per_demo, rel=1e-10)


def test_conditional_of_a_scale_is_the_normalised_product_on_a_grid():
    rng = np.random.default_rng(2)
    lengths = (30,)
    arrays = [rng.standard_normal((30, D)) * 1.7]
    data = make_ar_data(arrays, 1)
    state = _state(rng, lengths)
    prior = (3.0, 2.0)
    shape, scale = noise.noise_scale_posterior(state, data, prior)
    grid = np.linspace(0.2, 12.0, 4000)
    z = state.modes[0]
    log_p = stats.invgamma.logpdf(grid, prior[0], scale=prior[1])
    for t in range(z.size):
        k = z[t]
        mean = state.A[k] @ data.X[t]
        log_p = log_p + np.array(
            [stats.multivariate_normal.logpdf(data.Y[t], mean, s * state.Sigma[k]) for s in grid]
        )
    brute = np.exp(log_p - log_p.max())
    brute /= integrate.trapezoid(brute, grid)
    exact = stats.invgamma.pdf(grid, shape[0], scale=scale[0])
    np.testing.assert_allclose(brute, exact, atol=2e-3 * exact.max())


def test_anchored_draws_follow_the_conditional():
    rng = np.random.default_rng(3)
    lengths = (12, 20)
    data = make_ar_data([rng.standard_normal((n, D)) for n in lengths], 1)
    state = _state(rng, lengths)
    state.noise_scales = np.ones(2)
    shape, scale = noise.noise_scale_posterior(state, data)
    draws = []
    for _ in range(4000):
        noise.sample_noise_scales(state, data, rng, anchored=True)
        draws.append(state.noise_scales.copy())
    draws = np.array(draws)
    for i in range(2):
        p = stats.kstest(draws[:, i], stats.invgamma(shape[i], scale=scale[i]).cdf).pvalue
        assert p > 0.001


def test_relative_scales_sample_their_target_on_the_plane():
    """Three demos, u = log s on u_1 + u_2 + u_3 = 0: the chain's means of u_1, u_2 and
    u_1^2 against the target integrated on a grid of (u_1, u_2)."""
    rng = np.random.default_rng(4)
    shape = np.array([8.0, 15.0, 30.0])
    scale = np.array([4.0, 30.0, 20.0])
    n = 60000
    pairs = rng.integers(0, 3, size=(n, 2))
    # run one long chain, recording after every step
    s = np.ones(3)
    chain = np.empty((n, 3))
    normals, uniforms = rng.standard_normal(n), rng.random(n)
    for j in range(n):
        s = noise.relative_scales_mh(s, shape, scale, pairs[j : j + 1], normals[j : j + 1],
                                     uniforms[j : j + 1])  # fmt: skip
        chain[j] = np.log(s)
    np.testing.assert_allclose(chain.sum(axis=1), 0.0, atol=1e-9)
    g = np.linspace(-3, 3, 601)
    u1, u2 = np.meshgrid(g, g, indexing="ij")
    u3 = -u1 - u2
    log_t = sum(-a * x - b * np.exp(-x) for a, b, x in zip(shape, scale, (u1, u2, u3), strict=True))
    w = np.exp(log_t - log_t.max())
    w /= w.sum()
    burn = chain[2000:]
    batches = burn[: burn.shape[0] // 50 * 50].reshape(50, -1, 3)
    for name, exact, values in (
        ("u1", np.sum(w * u1), burn[:, 0]),
        ("u2", np.sum(w * u2), burn[:, 1]),
        ("u1^2", np.sum(w * u1**2), burn[:, 0] ** 2),
    ):
        per_batch = values[: batches.shape[0] * batches.shape[1]].reshape(50, -1).mean(axis=1)
        se = per_batch.std(ddof=1) / np.sqrt(50)
        assert abs(values.mean() - exact) < 4 * se + 1e-3, name


def test_posterior_adds_the_prior_and_the_jacobian():
    rng = np.random.default_rng(5)
    lengths = (9, 14)
    data = make_ar_data([rng.standard_normal((n, D)) for n in lengths], 1)
    state = _state(rng, lengths)
    settings = SamplerSettings(
        prior=MNIWPrior(np.zeros((D, D)), 0.1 * np.eye(D), D + 2.0, np.eye(D))
    )
    plain = log_posterior(state, data, settings)
    state.noise_scales = np.array([0.5, 2.0])
    work = noise.rescaled_data(data, state.noise_scales)
    state.stats = compute_stats(state, work)
    scaled = state.copy()
    scaled.noise_scales = None
    expected = (
        log_posterior(scaled, work, settings)
        + noise.log_prior(state.noise_scales, settings.noise_scale_prior)
        - 0.5 * D * np.sum(data.lengths * np.log(state.noise_scales))
    )
    assert log_posterior(state, data, settings) == pytest.approx(expected, rel=1e-12)
    assert log_posterior(state, data, settings) != pytest.approx(plain)
