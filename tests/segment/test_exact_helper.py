"""Checks of the enumeration helper itself (tests/segment/_exact.py), independent of the sampler."""

from __future__ import annotations

import itertools
import math
from collections import Counter

import numpy as np
import pytest
from _exact import (
    HyperIntegrals,
    HyperPriors,
    TinyModel,
    ar1_design,
    canonical_key,
    class_log_weight,
    exact_posterior,
    exact_posterior_hyper,
    free_transitions,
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


# -- the minimum duration ------------------------------------------------------------------------
def test_free_transitions_of_a_minimum_duration():
    z = [0, 0, 1, 1, 1]  # run lengths 1 2 1 2 3: the steps out of t = 1 and t = 3 are free
    assert free_transitions(z, 1) == [(0, 0), (0, 1), (1, 1), (1, 1)]
    assert free_transitions(z, 2) == [(0, 1), (1, 1)]
    assert free_transitions(z, 3) is None  # the first run (2 steps) is not the last
    assert free_transitions([0, 0, 1], 2) == [(0, 1)]  # the last run may be short
    assert free_transitions([0, 0, 0, 0], 2) == [(0, 0), (0, 0)]
    assert free_transitions([0, 1, 1, 1], 2) is None
    assert free_transitions([0, 0, 0, 1, 0], 2) is None  # a run of 1 that is not the last
    assert free_transitions([0, 0, 0, 1, 1, 0], 2) == [(0, 0), (0, 1), (1, 0)]
    assert free_transitions([2], 3) == []


def test_short_runs_have_probability_zero():
    model = TinyModel(min_duration=2)
    F = np.array([[1, 1], [1, 1]], bool)
    ok = [np.array([0, 0, 1, 1]), np.array([1, 1, 1, 0])]
    assert np.isfinite(log_modes_given_features(ok, F, model))
    for short in ([0, 1, 1, 1], [0, 0, 1, 0], [1, 0, 0, 0]):
        z = [np.array(short), ok[1]]
        assert log_modes_given_features(z, F, model) == -math.inf
        assert np.isfinite(log_modes_given_features(z, F, TinyModel()))
        log_z, moments = HyperIntegrals(HyperPriors(), 2, 16, min_duration=2).log_modes(z, F)
        assert log_z == -math.inf and not moments
    # with d = 2 the steps that are not free drop out: one run of 4 has 2 free self transitions
    one_run = [np.array([0, 0, 0, 0]), np.array([1, 1, 1, 1])]
    a, k = model.alpha, model.kappa
    per_demo = -math.log(2) + math.log((a + k) * (a + k + 1) / ((2 * a + k) * (2 * a + k + 1)))
    assert log_modes_given_features(one_run, F, model) == pytest.approx(2 * per_demo)


@pytest.mark.parametrize("min_duration", [2, 3])
def test_modes_probability_with_a_minimum_duration_sums_to_one(min_duration):
    """For a fixed F, p(z | F) is a distribution over z (the short-run z have probability 0),
    with (alpha, kappa) fixed and with them integrated out."""
    model = TinyModel(alpha=0.8, kappa=3.0, min_duration=min_duration)
    F = np.array([[1, 0, 1], [1, 1, 1]], bool)
    hyper = HyperIntegrals(HyperPriors(), 2, 24, min_duration=min_duration)
    fixed, integrated, n_valid = [], [], 0
    for z0 in itertools.product((0, 2), repeat=6):
        for z1 in itertools.product((0, 1, 2), repeat=5):
            z = [np.array(z0), np.array(z1)]
            lz = log_modes_given_features(z, F, model)
            if np.isfinite(lz):
                n_valid += 1
                fixed.append(lz)
                integrated.append(hyper.log_modes(z, F)[0])
    assert math.exp(logsumexp(fixed)) == pytest.approx(1.0, abs=1e-12)
    # integrated: the quadrature's total weight of the prior of (alpha, kappa)
    prior_mass = logsumexp(hyper.log_wak)
    assert math.exp(logsumexp(integrated) - prior_mass) == pytest.approx(1.0, abs=1e-12)
    # valid z by their run lengths: K (K - 1)^(m - 1) labellings of m runs; demo 0 (K = 2, 6
    # steps) with d = 2 has runs 6 | 2+4 3+3 4+2 5+1 | 2+2+2 2+3+1 3+2+1, demo 1 (K = 3, 5
    # steps) 5 | 2+3 3+2 4+1 | 2+2+1; with d = 3: 6 | 3+3 4+2 5+1 and 5 | 3+2 4+1
    expected = {
        2: (2 * 1 + 2 * 4 + 2 * 3) * (3 * 1 + 6 * 3 + 12 * 1),
        3: (2 * 1 + 2 * 3) * (3 * 1 + 6 * 2),
    }
    assert n_valid == expected[min_duration]


@pytest.mark.parametrize("min_duration", [2, 3])
def test_modes_probability_matches_the_generative_rule(min_duration):
    """Draw pi from its Dirichlet prior and z by the run rule (z_1 uniform; a step is free once
    its run has lasted min_duration steps, and then z_{t+1} ~ pi_{z_t}; otherwise the run goes
    on): the frequencies of z must be the collapsed p(z | F)."""
    rng = np.random.default_rng(3 + min_duration)
    model = TinyModel(alpha=0.7, kappa=1.5, min_duration=min_duration)
    n_steps, K, n = 6, 2, 40000
    F = np.ones((1, K), bool)
    weights = rng.gamma(model.alpha + model.kappa * np.eye(K), size=(n, K, K))
    pi = weights / weights.sum(axis=2, keepdims=True)  # n draws of the K rows
    z = [rng.integers(K, size=n)]
    run = np.ones(n, dtype=int)
    for _ in range(n_steps - 1):
        cumulative = np.cumsum(pi[np.arange(n), z[-1]], axis=1)
        drawn = (rng.random(n)[:, None] > cumulative[:, :-1]).sum(axis=1)
        nxt = np.where(run >= min_duration, drawn, z[-1])
        run = np.where(nxt == z[-1], run + 1, 1)
        z.append(nxt)
    counts = Counter(map(tuple, np.array(z).T.tolist()))
    probs = {}
    for z in itertools.product(range(K), repeat=n_steps):
        lz = log_modes_given_features([np.array(z)], F, model)
        if np.isfinite(lz):
            probs[z] = math.exp(lz)
    assert sum(probs.values()) == pytest.approx(1.0, abs=1e-12)
    stat, dof, outside = pooled_chi_square(counts, probs)
    assert outside == 0
    assert stats.chi2.sf(stat, dof) > 0.001, (stat, dof)


def test_minimum_duration_posterior_support():
    """The enumerated posterior with d = 2 holds exactly the classes whose runs (all but each
    demo's last) last 2 steps or more (3 steps: runs 3 or 2 + 1), and its closed-form class
    weights agree."""
    data = DATA
    model = TinyModel(min_duration=2)
    probs = exact_posterior(data, model)
    plain = exact_posterior(data, TinyModel())
    valid = {k for k in plain if all(free_transitions(m, 2) is not None for m in k[2])}
    assert set(probs) == valid and len(valid) < len(plain)
    assert sum(probs.values()) == pytest.approx(1.0)
    ys, xs = ar1_design(data)
    keys = list(probs)
    lw = np.array([class_log_weight(k, ys, xs, model) for k in keys])
    np.testing.assert_allclose(
        np.exp(lw - logsumexp(lw)), [probs[k] for k in keys], rtol=1e-10, atol=1e-15
    )
    with_hyper, _ = exact_posterior_hyper(data, model, HyperPriors(), n_nodes=16)
    assert set(with_hyper) == valid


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
