"""The sampler's long-run frequencies over (F, z) against the exact posterior.

Tiny model: two scalar demos of 4 rows (3 AR steps each), AR order 1, at most 3 skills, fixed
gamma, alpha, kappa, c. The exact posterior over label-invariant classes of (F, z) comes from
tests/segment/_exact.py, written without the sampler's code (see its docstring for the
canonical form and the IBP combinatorics). Each test runs one chain at a fixed seed, keeps every
second sweep after a burn-in (lag-2 autocorrelations of the cell indicators are below ~0.1
here) and applies Pearson's chi-square with rare cells pooled; the tolerance is p > 0.001.

A move set that cannot reach the whole support is compared with the posterior restricted to
what it can reach from its start (e.g. modes only: F fixed).
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Callable

import numpy as np
import pytest
from _exact import Key, TinyModel, canonical_key, exact_posterior, pooled_chi_square
from scipy import stats

from demoskill.segment.ardata import make_ar_data
from demoskill.segment.mniw import MNIWPrior
from demoskill.segment.sampler import SamplerSettings, init_state, sweep

ARRAYS = [np.array([0.0, 1.0, -0.8, 1.5]), np.array([0.5, 0.4, -1.2, -0.3])]
FULL = ("shared_features", "unique_features", "modes", "split_merge", "eta", "theta")
P_MIN = 0.001
BURN, THIN = 100, 2


def _settings(model: TinyModel, moves, **overrides) -> SamplerSettings:
    prior = MNIWPrior([[model.M]], [[model.K]], model.nu0, [[model.S0]])
    options = dict(
        prior=prior,
        order=1,
        gamma=model.gamma,
        alpha=model.alpha,
        kappa=model.kappa,
        c=model.c,
        moves=tuple(moves),
        max_skills=model.max_skills,
        birth_proposal="prior",
        split_merge_trials=2,
        init="one_shared",
    )
    options.update(overrides)
    return SamplerSettings(**options)


def _n_skills(key: Key) -> int:
    return len(key[0]) + len(key[1])


def _feature_class(key: Key) -> tuple:
    return tuple(sorted(key[0] + key[1]))


def _n_shared(key: Key) -> int:
    return sum(1 for pattern in key[0] + key[1] if all(pattern))


def _start(data, settings, rng, wanted: Callable[[Key], bool] | None):
    """The initial state, or (to start a restricted move set somewhere interesting) the first
    state of a full-sweep chain whose class satisfies ``wanted``."""
    state = init_state(data, settings, rng)
    if wanted is None:
        return state
    full = dataclasses.replace(settings, moves=FULL)
    for _ in range(2000):
        if wanted(canonical_key(state.features, state.modes)):
            return state
        sweep(state, data, full, rng)
    raise AssertionError("the full sweep never reached the wanted starting class")


def _sample_keys(model, moves, n_sweeps, seed, wanted=None, **overrides):
    data = make_ar_data([a[:, None] for a in ARRAYS], 1)
    settings = _settings(model, moves, **overrides)
    rng = np.random.default_rng(seed)
    state = _start(data, settings, rng, wanted)
    start_key = canonical_key(state.features, state.modes)
    counts: Counter = Counter()
    for it in range(n_sweeps):
        sweep(state, data, settings, rng)
        if it >= BURN and it % THIN == 0:
            counts[canonical_key(state.features, state.modes)] += 1
    return counts, start_key


def _check(counts: Counter, probs: dict) -> float:
    statistic, dof, outside = pooled_chi_square(counts, probs)
    assert outside == 0, f"{outside} samples in classes of probability 0"
    assert dof >= 3, "too few cells for a meaningful test"
    p_value = float(stats.chi2.sf(statistic, dof))
    print(f"chi2 = {statistic:.1f}, dof = {dof}, p = {p_value:.4f}")
    assert p_value > P_MIN
    return p_value


def test_full_sweep_matches_exact_posterior():
    model = TinyModel()
    counts, _ = _sample_keys(model, FULL, 4000, seed=11)
    probs = exact_posterior(ARRAYS, model)
    _check(counts, probs)
    # and the number of skills, the quantity a user sees
    n = sum(counts.values())
    for k in (1, 2, 3):
        expected = sum(p for key, p in probs.items() if _n_skills(key) == k)
        observed = sum(c for key, c in counts.items() if _n_skills(key) == k) / n
        assert abs(observed - expected) < 4 * np.sqrt(expected * (1 - expected) / n) + 0.01


def test_modes_eta_theta_with_features_fixed():
    model = TinyModel()

    def wanted(key):  # three skills, both demos owning two or more
        cols = key[0] + key[1]
        return len(cols) == 3 and all(sum(c[i] for c in cols) >= 2 for i in (0, 1))

    counts, start = _sample_keys(model, ("modes", "eta", "theta"), 2500, seed=12, wanted=wanted)
    probs = exact_posterior(ARRAYS, model, lambda k: _feature_class(k) == _feature_class(start))
    _check(counts, probs)


@pytest.mark.slow
def test_full_sweep_other_hyperparameters():
    model = TinyModel(gamma=0.8, c=2.0, alpha=0.6, kappa=1.0)
    counts, _ = _sample_keys(model, FULL, 8000, seed=13)
    _check(counts, exact_posterior(ARRAYS, model))


def test_shared_feature_flips():
    model = TinyModel()
    moves = ("shared_features", "modes", "eta", "theta")
    counts, start = _sample_keys(model, moves, 4000, seed=14, init="unique_blocks")
    assert _n_skills(start) == 3
    probs = exact_posterior(ARRAYS, model, lambda k: _n_skills(k) == _n_skills(start))
    _check(counts, probs)


@pytest.mark.parametrize("proposal", ["prior", pytest.param("data", marks=pytest.mark.slow)])
def test_unique_births_and_deaths(proposal):
    model = TinyModel()
    moves = ("unique_features", "modes", "eta", "theta")
    counts, start = _sample_keys(
        model, moves, 4000 if proposal == "prior" else 6000, seed=15, birth_proposal=proposal
    )
    probs = exact_posterior(ARRAYS, model, lambda k: _n_shared(k) == _n_shared(start))
    _check(counts, probs)


@pytest.mark.slow
def test_split_merge_with_modes():
    model = TinyModel()
    moves = ("split_merge", "modes", "eta", "theta")
    counts, _ = _sample_keys(model, moves, 8000, seed=16, split_merge_trials=3)
    _check(counts, exact_posterior(ARRAYS, model))


@pytest.mark.slow
def test_features_without_split_merge():
    """Fox et al.'s original sampler (flips, births/deaths, FFBS) alone."""
    model = TinyModel()
    moves = ("shared_features", "unique_features", "modes", "eta", "theta")
    counts, _ = _sample_keys(model, moves, 6000, seed=17)
    _check(counts, exact_posterior(ARRAYS, model))
