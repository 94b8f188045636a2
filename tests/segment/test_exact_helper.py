"""Checks of the enumeration helper itself (tests/segment/_exact.py), independent of the sampler."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
from _exact import (
    TinyModel,
    ar1_design,
    canonical_key,
    class_log_weight,
    exact_posterior,
    log_ibp_labelled,
    log_marginal_likelihood,
    log_modes_given_features,
    pooled_chi_square,
)
from scipy import integrate, stats
from scipy.special import logsumexp

DATA = [np.array([0.0, 1.0, -0.8, 1.5]), np.array([0.5, 0.4, -1.2, -0.3])]


def test_marginal_likelihood_matches_numerical_integration():
    model = TinyModel(M=0.3, K=0.7, nu0=3.5, S0=1.3)
    x = np.array([0.5, -1.0, 0.2])
    y = np.array([0.9, -0.4, 0.1])

    # brute force: a dense grid over (a, log s2), vectorised
    a = np.linspace(-12, 12, 2401)[:, None]
    u = np.linspace(-9, 6, 1501)[None, :]
    s2 = np.exp(u)
    log_joint = stats.invgamma.logpdf(s2, model.nu0 / 2, scale=model.S0 / 2) + u
    log_joint = log_joint + stats.norm.logpdf(a, model.M, np.sqrt(s2 / model.K))
    for xt, yt in zip(x, y, strict=True):
        log_joint = log_joint + stats.norm.logpdf(yt, a * xt, np.sqrt(s2))
    value = integrate.trapezoid(integrate.trapezoid(np.exp(log_joint), u[0], axis=1), a[:, 0])
    assert log_marginal_likelihood(y, x, model) == pytest.approx(math.log(value), abs=1e-5)


def test_ibp_labelled_probabilities_sum_to_one():
    # N = 2: a labelled matrix is a sequence of K+ columns from {10, 01, 11}; group by counts.
    for model in (TinyModel(gamma=1.3, c=1.0), TinyModel(gamma=0.7, c=2.5)):
        total = []
        for k_plus in range(0, 30):
            for n10 in range(k_plus + 1):
                for n01 in range(k_plus - n10 + 1):
                    n11 = k_plus - n10 - n01
                    F = np.array([[1, 0]] * n10 + [[0, 1]] * n01 + [[1, 1]] * n11, bool).T
                    F = F.reshape(2, k_plus)
                    arrangements = math.lgamma(k_plus + 1) - sum(
                        math.lgamma(n + 1) for n in (n10, n01, n11)
                    )
                    total.append(arrangements + log_ibp_labelled(F, model))
        assert math.exp(logsumexp(total)) == pytest.approx(1.0, abs=1e-10)


def test_ibp_single_demo_is_poisson():
    # N = 1: K+ ~ Poisson(gamma); one labelled matrix of K+ ones has prob Poisson(K+) (1 order).
    model = TinyModel(gamma=1.7, c=1.0)
    for k in range(1, 5):
        F = np.ones((1, k), bool)
        assert log_ibp_labelled(F, model) == pytest.approx(stats.poisson.logpmf(k, 1.7))


def test_modes_probability_sums_to_one():
    model = TinyModel(alpha=0.8, kappa=3.0)
    F = np.array([[1, 0, 1], [1, 1, 1]], bool)
    total = []
    for z0 in np.ndindex(3, 3, 3):
        for z1 in np.ndindex(3, 3):
            total.append(log_modes_given_features([np.array(z0), np.array(z1)], F, model))
    assert math.exp(logsumexp(total)) == pytest.approx(1.0, abs=1e-12)


def test_canonical_key_is_permutation_invariant():
    rng = np.random.default_rng(0)
    F = np.array([[1, 0, 1, 1], [1, 1, 0, 1]], bool)
    z = [np.array([0, 0, 2]), np.array([3, 0, 3])]  # column 1 owned but unused
    key = canonical_key(F, z)
    for _ in range(10):
        perm = rng.permutation(4)
        inverse = np.argsort(perm)
        assert canonical_key(F[:, perm], [inverse[zi] for zi in z]) == key
    assert key[1] == ((0, 1),)


def test_closed_form_class_weight_matches_labelled_sum():
    model = TinyModel()
    probs = exact_posterior(DATA, model)
    assert sum(probs.values()) == pytest.approx(1.0)
    ys, xs = ar1_design(DATA)
    keys = list(probs)
    lw = np.array([class_log_weight(k, ys, xs, model) for k in keys])
    closed = np.exp(lw - logsumexp(lw))
    np.testing.assert_allclose(closed, [probs[k] for k in keys], rtol=1e-10, atol=1e-15)
    # two owned-but-unused features of the same pattern: the 1/2! of the closed form matters
    assert any(len(k[1]) == 2 and k[1][0] == k[1][1] for k in keys)


def test_pooled_chi_square_detects_wrong_frequencies():
    rng = np.random.default_rng(1)
    probs = {("a",): 0.5, ("b",): 0.3, ("c",): 0.15, ("d",): 0.04, ("e",): 0.01}
    draws = rng.choice(5, size=4000, p=list(probs.values()))
    keys = list(probs)
    counts = Counter(keys[d] for d in draws)
    stat, dof, outside = pooled_chi_square(counts, probs)
    assert outside == 0 and dof == 4
    assert stats.chi2.sf(stat, dof) > 0.001
    wrong = Counter(keys[d] for d in rng.choice(5, size=4000, p=[0.45, 0.35, 0.15, 0.04, 0.01]))
    stat, dof, _ = pooled_chi_square(wrong, probs)
    assert stats.chi2.sf(stat, dof) < 0.001
