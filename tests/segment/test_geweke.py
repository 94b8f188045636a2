"""Geweke's joint-distribution test of the full sweep ("Getting it right", JASA 2004).

Two ways to draw (state, data) from the joint distribution of the model:

- marginal-conditional: forward sampling, state from the prior (written here, independently
  of the sampler), then data given the state;
- successive-conditional: alternate "data given state" (:func:`sample_data_given_state`) and
  one sweep of the sampler given the data.

If every move leaves the posterior invariant, both have the same marginals; the test compares
the means of a few statistics (gamma, alpha, kappa, c, K+, the mean AR coefficient, the mean
log innovation variance, the fraction of self transitions) with z-tests, the sampler's variance
from batch means.

The prior of the features is the sampler's: the two-parameter IBP restricted to matrices with
K+ <= max_skills and no empty row. The gamma (and c) updates use the unrestricted IBP
likelihood, so the joint the sweep leaves invariant is p(gamma, c) IBP(F | gamma, c) 1[F ok]:
forward sampling therefore rejects (gamma, c, F) *jointly* and redraws all three.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from demoskill.segment.ardata import make_ar_data
from demoskill.segment.mniw import MNIWPrior
from demoskill.segment.sampler import MOVES, SamplerSettings, sweep
from demoskill.segment.state import ChainState, compute_stats
from demoskill.segment.synthetic import sample_data_given_state

LENGTHS = (6, 6)  # rows per demo: 5 AR steps each after the conditioning row
INITIAL = [np.array([[1.0]]), np.array([[-0.5]])]
NU0, S0, KAPPA_A = 10.0, 4.0, 4.0  # E[sigma^2] = S0 / (nu0 - 2) = 0.5; a ~ N(0, sigma^2 / 4)
PRIORS = {
    "gamma_prior": (4.0, 2.0),
    "alpha_prior": (4.0, 2.0),
    "kappa_prior": (4.0, 1.0),
    "c_prior": (4.0, 4.0),
}
MAX_SKILLS = 4


def _settings() -> SamplerSettings:
    return SamplerSettings(
        prior=MNIWPrior([[0.0]], [[KAPPA_A]], NU0, [[S0]]),
        order=1,
        moves=MOVES,
        sample_hyper=("gamma", "alpha", "kappa", "c"),
        max_skills=MAX_SKILLS,
        split_merge_trials=2,
        birth_proposal="data",
        **PRIORS,
    )


def _ibp(gamma: float, c: float, n_demos: int, rng: np.random.Generator) -> np.ndarray:
    """Two-parameter IBP by its sequential construction (Ghahramani et al. 2007)."""
    columns: list[list[bool]] = []
    for i in range(n_demos):
        for col in columns:
            m = sum(col)
            col.append(bool(rng.random() < m / (c + i)))
        for _ in range(rng.poisson(gamma * c / (c + i))):
            columns.append([False] * i + [True])
    return np.array(columns, dtype=bool).T.reshape(n_demos, len(columns))


def forward_state(rng: np.random.Generator, lengths=LENGTHS) -> ChainState:
    """One draw of every variable from the prior (the marginal-conditional simulator)."""
    n_demos = len(lengths)
    while True:
        gamma = rng.gamma(PRIORS["gamma_prior"][0], 1 / PRIORS["gamma_prior"][1])
        c = rng.gamma(PRIORS["c_prior"][0], 1 / PRIORS["c_prior"][1])
        F = _ibp(gamma, c, n_demos, rng)
        if 1 <= F.shape[1] <= MAX_SKILLS and F.any(axis=1).all():
            break
    alpha = rng.gamma(PRIORS["alpha_prior"][0], 1 / PRIORS["alpha_prior"][1])
    kappa = rng.gamma(PRIORS["kappa_prior"][0], 1 / PRIORS["kappa_prior"][1])
    K = F.shape[1]
    sigma2 = S0 / 2 / rng.gamma(NU0 / 2, size=K)  # InvGamma(nu0/2, S0/2)
    a = rng.normal(0.0, np.sqrt(sigma2 / KAPPA_A))
    eta, modes = [], []
    for i, rows in enumerate(lengths):
        weights = rng.gamma(alpha + kappa * np.eye(K))
        active = np.flatnonzero(F[i])
        P = weights[np.ix_(active, active)]
        P = P / P.sum(axis=1, keepdims=True)
        z = [rng.integers(active.size)]
        for _ in range(rows - 2):
            z.append(rng.choice(active.size, p=P[z[-1]]))
        eta.append(np.maximum(weights, np.finfo(float).tiny))
        modes.append(active[np.array(z)])
    return ChainState(
        features=F,
        modes=modes,
        A=a.reshape(K, 1, 1),
        Sigma=sigma2.reshape(K, 1, 1),
        eta=eta,
        gamma=float(gamma),
        alpha=float(alpha),
        kappa=float(kappa),
        c=float(c),
    )


def statistics(state: ChainState) -> np.ndarray:
    z = np.concatenate([np.r_[np.diff(m) == 0] for m in state.modes])
    return np.array(
        [
            state.gamma,
            state.alpha,
            state.kappa,
            state.c,
            state.n_skills,
            float(np.mean(state.A)),
            float(np.mean(np.log(state.Sigma[:, 0, 0]))),
            float(np.mean(z)),
        ]
    )


NAMES = ("gamma", "alpha", "kappa", "c", "K+", "mean A", "mean log Sigma", "self-transitions")


def _attach_data(state: ChainState, rng: np.random.Generator, lengths):
    arrays = sample_data_given_state(state, lengths, rng, initial=INITIAL)
    data = make_ar_data(arrays, 1)
    state.stats = compute_stats(state, data.Y, data.X)
    return data


def _batch_means_se(x: np.ndarray, n_batches: int = 10) -> np.ndarray:
    usable = x[: x.shape[0] // n_batches * n_batches]
    batches = usable.reshape(n_batches, -1, x.shape[1]).mean(axis=1)
    return batches.std(axis=0, ddof=1) / np.sqrt(n_batches)


def geweke_z(n_forward: int, n_sweeps: int, seed: int, lengths=LENGTHS) -> np.ndarray:
    rng = np.random.default_rng(seed)
    settings = _settings()
    forward = np.array([statistics(forward_state(rng, lengths)) for _ in range(n_forward)])
    state = forward_state(rng, lengths)
    chain = np.empty((n_sweeps, len(NAMES)))
    for it in range(n_sweeps):
        data = _attach_data(state, rng, lengths)
        state = sweep(state, data, settings, rng)
        chain[it] = statistics(state)
    se_forward = forward.std(axis=0, ddof=1) / np.sqrt(n_forward)
    se_chain = _batch_means_se(chain)
    z = (chain.mean(axis=0) - forward.mean(axis=0)) / np.sqrt(se_forward**2 + se_chain**2)
    for name, f, s, zi in zip(NAMES, forward.mean(axis=0), chain.mean(axis=0), z, strict=True):
        print(f"{name:>18}: forward {f:8.4f}  sampler {s:8.4f}  z = {zi:6.2f}")
    return z


def _assert_all_close(z: np.ndarray) -> None:
    # 8 statistics: |z| < 3.5 for each is a family-wise level of about 0.004
    bad = [f"{n} (z = {v:.2f})" for n, v in zip(NAMES, z, strict=True) if abs(v) >= 3.5]
    assert not bad, "Geweke test failed for " + ", ".join(bad)


def test_forward_ibp_matches_its_rate():
    # E[K+] of the unrestricted two-parameter IBP is gamma * sum_i c / (c + i - 1)
    rng = np.random.default_rng(5)
    draws = [_ibp(2.0, 1.5, 2, rng).shape[1] for _ in range(20000)]
    expected = 2.0 * (1 + 1.5 / 2.5)
    assert np.mean(draws) == pytest.approx(expected, abs=4 * np.sqrt(expected / 20000))
    assert stats.poisson(expected).pmf(0) == pytest.approx(np.mean(np.equal(draws, 0)), abs=0.01)


def test_geweke_full_sweep():
    _assert_all_close(geweke_z(n_forward=20000, n_sweeps=5000, seed=2024))


@pytest.mark.slow
def test_geweke_full_sweep_long():
    _assert_all_close(geweke_z(n_forward=20000, n_sweeps=40000, seed=7))


@pytest.mark.slow
def test_geweke_windowed_data_births():
    """Demos longer than the 15-step minimum window, so the data-driven birth proposal uses
    random windows (the tiny default demos always use the whole demo)."""
    _assert_all_close(geweke_z(n_forward=4000, n_sweeps=6000, seed=8, lengths=(31, 26)))
