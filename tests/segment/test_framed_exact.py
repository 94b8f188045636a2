"""Skills with reference frames: the sampler's long-run frequencies against the exact posterior.

The tiny model of ``_exact_frames.py`` (written without the sampler's code): two scalar demos of
4 rows, AR order 1 with an intercept, two candidate frames (the recording frame and one with a
different origin in each demo), at most 3 skills, fixed hyperparameters. A class is the
canonical form of (F, z) together with the frames of the used skills, so the test checks the
frame Gibbs step, the frame-aware births and deaths and the frame-preserving split-merge
together with the modes. Same protocol as ``test_exact_enumeration.py``: one chain at a fixed
seed, every second sweep after a burn-in, Pearson's chi-square with rare cells pooled and the
Rao-Scott correction for the chain's autocorrelation (``_exact.chain_chi_square``: a plain
Pearson statistic of correlated draws is inflated, which failed a correct split-merge chain
at one seed), p > 0.001.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from _exact import chain_chi_square, sampler_settings
from _exact_frames import FramedModel, exact_posterior, framed_key
from scipy import stats

from demoskill.segment.framed import framed_ar_data
from demoskill.segment.mniw import MNIWPrior
from demoskill.segment.sampler import SamplerSettings, init_state, sweep

ARRAYS = [np.array([0.0, 1.0, 0.6, 1.5]), np.array([0.5, -0.4, -1.2, -0.3])]
ORIGINS = np.array([[0.0, 0.0], [1.2, -0.9]])  # frame f's origin in demo i
FULL = ("shared_features", "unique_features", "modes", "split_merge", "eta", "theta")
P_MIN = 0.001
BURN, THIN = 100, 2


def _data():
    arrays = [a[:, None] for a in ARRAYS]
    return framed_ar_data(arrays, 1, ORIGINS[:, :, None], ["robot", "object"])


def _settings(model: FramedModel, moves, **overrides) -> SamplerSettings:
    prior = MNIWPrior([[0.0, 0.0]], model.K, model.nu0, [[model.S0]])
    return sampler_settings(model, prior, moves, **overrides)


def _sample(model, moves, n_sweeps, seed, **overrides) -> list:
    """The classes of the kept draws, in chain order."""
    data = _data()
    settings = _settings(model, moves, **overrides)
    rng = np.random.default_rng(seed)
    state = init_state(data, settings, rng)
    keys = []
    for it in range(n_sweeps):
        sweep(state, data, settings, rng)
        if it >= BURN and it % THIN == 0:
            keys.append(framed_key(state.features, state.modes, state.frames))
    return keys


def _check(keys: list, probs: dict) -> None:
    # cells of expected count >= 5 their own, the rest pooled; draws of probability 0 fail
    test = chain_chi_square(keys, probs, min_prob=5.0 / len(keys))
    assert test.dof >= 3
    print(
        f"chi2 = {test.statistic:.1f}, dof = {test.dof}, p = {test.p_value:.4f}, "
        f"n = {test.n}, n_eff = {test.n_effective:.0f}"
    )
    assert test.p_value > P_MIN


def test_helper_evidence_against_numerical_integration():
    """The helper's two-regressor evidence equals the likelihood integrated over the prior
    of (a, b, s2) on a grid."""
    from _exact_frames import log_evidence

    model = FramedModel()
    y = np.array([1.0, 0.6, 1.5])
    X = np.column_stack([[0.0, 1.0, 0.6], np.ones(3)])
    K = np.array(model.K)
    log_s2 = np.linspace(-7.0, 4.0, 241)
    coef = np.linspace(-5.0, 5.0, 241)
    ls, a, b = np.meshgrid(log_s2, coef, coef, indexing="ij")
    s2 = np.exp(ls)
    resid = y[None, None, None, :] - (a[..., None] * X[:, 0] + b[..., None] * X[:, 1])
    log_lik = -0.5 * np.sum(resid**2, axis=-1) / s2 - 0.5 * y.size * np.log(2 * np.pi * s2)
    quad = K[0, 0] * a**2 + 2 * K[0, 1] * a * b + K[1, 1] * b**2
    log_prior_ab = -0.5 * quad / s2 + 0.5 * np.log(np.linalg.det(K)) - np.log(2 * np.pi * s2)
    log_prior_s2 = stats.invgamma.logpdf(s2, model.nu0 / 2, scale=model.S0 / 2) + ls  # d log s2
    total = np.exp(log_lik + log_prior_ab + log_prior_s2)
    value = np.trapezoid(np.trapezoid(np.trapezoid(total, coef, axis=2), coef, axis=1), log_s2)
    assert np.log(value) == pytest.approx(log_evidence(y, X, model), abs=1e-3)


def test_full_sweep_with_frames_matches_exact_posterior():
    model = FramedModel()
    keys = _sample(model, FULL, 5000, seed=21)
    probs = exact_posterior(ARRAYS, ORIGINS, model)
    _check(keys, probs)
    counts = Counter(keys)
    # the frames of the used skills, the quantity the model adds
    n = sum(counts.values())
    for frames in {k[1] for k in probs}:
        expected = sum(p for key, p in probs.items() if key[1] == frames)
        observed = sum(c for key, c in counts.items() if key[1] == frames) / n
        assert abs(observed - expected) < 4 * np.sqrt(expected * (1 - expected) / n) + 0.01


@pytest.mark.slow
def test_full_sweep_with_frames_data_births():
    model = FramedModel(gamma=0.8, alpha=0.6, kappa=1.0)
    keys = _sample(model, FULL, 8000, seed=22, birth_proposal="data")
    _check(keys, exact_posterior(ARRAYS, ORIGINS, model))


@pytest.mark.slow
def test_split_merge_with_frames():
    model = FramedModel()
    moves = ("split_merge", "modes", "eta", "theta")
    keys = _sample(model, moves, 8000, seed=23, split_merge_trials=3)
    _check(keys, exact_posterior(ARRAYS, ORIGINS, model))


@pytest.mark.slow
def test_births_and_deaths_with_frames():
    model = FramedModel()
    moves = ("shared_features", "unique_features", "modes", "eta", "theta")
    keys = _sample(model, moves, 8000, seed=24)
    _check(keys, exact_posterior(ARRAYS, ORIGINS, model))
