"""Geweke's joint-distribution test of the full sweep ("Getting it right", JASA 2004).

Two ways to draw (state, data) from the joint distribution of the model:

- marginal-conditional: forward sampling, state from the prior (written here, independently
  of the sampler, with scipy's inverse-Wishart for D > 1), then data given
  the state;
- successive-conditional: alternate "data given state" (:func:`sample_data_given_state`) and
  one sweep of the sampler given the data.

If every move leaves the posterior invariant, both have the same marginals. The test compares

- first and second moments of the hyperparameters (gamma, alpha, kappa, c and their squares),
  of K+ and K+^2, of the AR parameters (mean A, mean A^2, mean A Sigma, mean A^2 / Sigma over
  skills and entries: mean A is zero by symmetry, the others are not or test the coupling of A
  and Sigma), of log Sigma and of the fraction of self transitions, with z-tests whose chain
  variance comes from 50 batch means;
- the whole K+ histogram with a chi-square on the difference of the two histograms (the
  chain's covariance again from batch means, the forward one multinomial).

The prior of the features is the sampler's: the two-parameter IBP restricted to matrices with
K+ <= max_skills and no empty row. The gamma (and c) updates use the unrestricted IBP
likelihood, so the joint the sweep leaves invariant is p(gamma, c) IBP(F | gamma, c) 1[F ok]:
forward sampling therefore rejects (gamma, c, F) *jointly* and redraws all three.

With a minimum duration d (``min_duration``) the forward simulator draws z by the run rule
(z_1 uniform; the step out of t is free once t's run has lasted d steps, and then
z_{t+1} ~ pi_{z_t}; before that the run goes on), the statistics add the mean length of a
demo's first run and the fraction of self transitions among the free steps, and every chain
state must have no short run but a demo's last.

The default run is short (D = 1 and D = 2, and d = 2 with D = 1); the long runs are ``slow``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _exact import free_transitions, ibp_draw
from scipy import stats

from demoskill.segment import noise
from demoskill.segment.ardata import make_ar_data
from demoskill.segment.mniw import MNIWPrior
from demoskill.segment.noise import NOISE_SCALE_PRIOR
from demoskill.segment.sampler import MOVES, SamplerSettings, sweep
from demoskill.segment.state import ChainState, compute_stats
from demoskill.segment.synthetic import sample_data_given_state

LENGTHS = (6, 6)  # rows per demo: 5 AR steps each after the conditioning row
LENGTHS_DURATION = (8, 8)  # 7 AR steps: with d = 2 up to 4 runs, the last possibly of 1 step
NU0_EXTRA, S0_SCALE, K_PRECISION = 8.0, 4.0, 4.0  # nu0 = D + 8; E[Sigma] = S0 / (nu0 - D - 1)
PRIORS = {
    "gamma_prior": (4.0, 2.0),
    "alpha_prior": (4.0, 2.0),
    "kappa_prior": (4.0, 1.0),
    "c_prior": (4.0, 4.0),
}
MAX_SKILLS = 4
N_BATCHES = 50
#: Family-wise level of all the checks of one run (Bonferroni).
LEVEL = 0.002


def _prior(D: int) -> MNIWPrior:
    return MNIWPrior(np.zeros((D, D)), K_PRECISION * np.eye(D), D + NU0_EXTRA, S0_SCALE * np.eye(D))


def _settings(D: int, birth_proposal: str = "data", min_duration: int = 1) -> SamplerSettings:
    extra = {"min_duration": min_duration} if min_duration != 1 else {}
    return SamplerSettings(
        prior=_prior(D),
        order=1,
        moves=MOVES,
        sample_hyper=("gamma", "alpha", "kappa", "c"),
        max_skills=MAX_SKILLS,
        split_merge_trials=2,
        birth_proposal=birth_proposal,
        **PRIORS,
        **extra,
    )


def _theta_from_prior(K: int, D: int, rng: np.random.Generator):
    """K draws of (A, Sigma): Sigma ~ IW(nu0, S0), A | Sigma ~ MN(0, Sigma, K^-1)."""
    nu0 = D + NU0_EXTRA
    A = np.empty((K, D, D))
    Sigma = np.empty((K, D, D))
    if D == 1:
        s2 = S0_SCALE / 2 / rng.gamma(nu0 / 2, size=K)  # InvGamma(nu0/2, S0/2)
        Sigma[:] = s2.reshape(K, 1, 1)
        A[:] = rng.normal(0.0, np.sqrt(s2 / K_PRECISION)).reshape(K, 1, 1)
    elif K:
        Sigma[:] = stats.invwishart.rvs(nu0, S0_SCALE * np.eye(D), size=K, random_state=rng)
        # matrix normal MN(0, Sigma, I / K_PRECISION): A = chol(Sigma) Z / sqrt(K_PRECISION)
        Z = rng.standard_normal((K, D, D))
        A[:] = np.linalg.cholesky(Sigma.reshape(K, D, D)) @ Z / np.sqrt(K_PRECISION)
    return A, Sigma


def forward_state(
    rng: np.random.Generator,
    lengths=LENGTHS,
    D: int = 1,
    min_duration: int = 1,
    noise_scales: bool = False,
) -> ChainState:
    """One draw of every variable from the prior (the marginal-conditional simulator); z by
    the run rule of ``min_duration`` (the module docstring); with ``noise_scales`` (two demos)
    the demos' relative noise scales from their prior (:func:`relative_scale_draw`)."""
    n_demos = len(lengths)
    while True:
        gamma = rng.gamma(PRIORS["gamma_prior"][0], 1 / PRIORS["gamma_prior"][1])
        c = rng.gamma(PRIORS["c_prior"][0], 1 / PRIORS["c_prior"][1])
        F = ibp_draw(gamma, c, n_demos, rng)
        if 1 <= F.shape[1] <= MAX_SKILLS and F.any(axis=1).all():
            break
    alpha = rng.gamma(PRIORS["alpha_prior"][0], 1 / PRIORS["alpha_prior"][1])
    kappa = rng.gamma(PRIORS["kappa_prior"][0], 1 / PRIORS["kappa_prior"][1])
    K = F.shape[1]
    A, Sigma = _theta_from_prior(K, D, rng)
    eta, modes = [], []
    for i, rows in enumerate(lengths):
        weights = rng.gamma(alpha + kappa * np.eye(K))
        active = np.flatnonzero(F[i])
        P = weights[np.ix_(active, active)]
        P = P / P.sum(axis=1, keepdims=True)
        z = [rng.integers(active.size)]
        run = 1  # steps of the current run up to and including the last of z
        for _ in range(rows - 2):
            free = run >= min_duration
            z.append(rng.choice(active.size, p=P[z[-1]]) if free else z[-1])
            run = run + 1 if z[-1] == z[-2] else 1
        eta.append(np.maximum(weights, np.finfo(float).tiny))
        modes.append(active[np.array(z)])
    return ChainState(
        features=F,
        modes=modes,
        A=A,
        Sigma=Sigma,
        eta=eta,
        gamma=float(gamma),
        alpha=float(alpha),
        kappa=float(kappa),
        c=float(c),
        noise_scales=relative_scale_draw(rng, n_demos) if noise_scales else None,
    )


def relative_scale_draw(rng: np.random.Generator, n_demos: int) -> np.ndarray:
    """Two demos' noise scales from iid InvGamma(a, b) restricted to s_1 s_2 = 1: with
    u = log s_1 the density on that line is exp(-a u - b e^-u) exp(a u - b e^u) =
    exp(-2 b cosh u), drawn here by inverting its CDF on a fine grid."""
    assert n_demos == 2, "the restricted prior is written out for two demos"
    b = NOISE_SCALE_PRIOR[1]
    grid = np.linspace(-6.0, 6.0, 24001)
    cdf = np.cumsum(np.exp(-2 * b * (np.cosh(grid) - 1)))
    u = float(np.interp(rng.random() * cdf[-1], cdf, grid))
    return np.exp([u, -u])


NAMES = (
    "gamma",
    "alpha",
    "kappa",
    "c",
    "gamma^2",
    "alpha^2",
    "kappa^2",
    "c^2",
    "K+",
    "K+^2",
    "mean A",
    "mean A^2",
    "mean A Sigma",
    "mean A^2/Sigma",
    "mean log Sigma",
    "self-transitions",
)
#: Added with a minimum duration.
DURATION_NAMES = ("first run length", "free self-transitions")
#: Added with noise scales: the first demo's log scale (the second is its negative).
NOISE_NAMES = ("log s_1", "(log s_1)^2")


def statistics(state: ChainState, min_duration: int = 1) -> np.ndarray:
    """The statistics of NAMES (and DURATION_NAMES when ``min_duration`` > 1); matrices enter
    entry by entry (A_ij with Sigma_ii)."""
    hyper = np.array([state.gamma, state.alpha, state.kappa, state.c])
    A = state.A
    sigma_rows = np.diagonal(state.Sigma, axis1=1, axis2=2)[:, :, None]  # Sigma_ii for row i
    z = np.concatenate([np.r_[np.diff(m) == 0] for m in state.modes])
    K = state.n_skills
    extra = []
    if min_duration > 1:
        first_runs, free_self, n_free = [], 0, 0
        for m in state.modes:
            changes = np.flatnonzero(np.diff(m) != 0)
            first_runs.append(changes[0] + 1 if changes.size else m.size)
            pairs = free_transitions(m, min_duration)
            if pairs is None:
                raise AssertionError(f"a run shorter than {min_duration} steps: {m.tolist()}")
            free_self += sum(a == b for a, b in pairs)
            n_free += len(pairs)
        extra = [float(np.mean(first_runs)), free_self / n_free]
    if state.noise_scales is not None:
        u = float(np.log(state.noise_scales[0]))
        extra = [*extra, u, u * u]
    return np.concatenate(
        [
            hyper,
            hyper**2,
            [K, K**2],
            [
                float(np.mean(A)),
                float(np.mean(A**2)),
                float(np.mean(A * sigma_rows)),
                float(np.mean(A**2 / sigma_rows)),
                float(np.mean(np.log(sigma_rows))),
                float(np.mean(z)),
            ],
            extra,
        ]
    )


def _attach_data(state: ChainState, rng: np.random.Generator, lengths, D: int):
    initial = [np.ones((1, D)), -0.5 * np.ones((1, D))]
    arrays = sample_data_given_state(state, lengths, rng, initial=initial)
    data = make_ar_data(arrays, 1)
    state.stats = compute_stats(state, noise.working_data(state, data))
    return data


def _batch_means(x: np.ndarray, n_batches: int = N_BATCHES) -> np.ndarray:
    usable = x[: x.shape[0] // n_batches * n_batches]
    return usable.reshape(n_batches, -1, *x.shape[1:]).mean(axis=1)


def k_histogram_test(forward_k: np.ndarray, chain_k: np.ndarray) -> tuple[float, int, float]:
    """Chi-square of the difference of the K+ histograms: forward draws are independent
    (multinomial covariance), the chain's covariance comes from batch means."""
    values = np.arange(1, MAX_SKILLS + 1)
    fwd = (forward_k[:, None] == values).astype(float)
    chain = (chain_k[:, None] == values).astype(float)
    p_fwd, p_chain = fwd.mean(axis=0), chain.mean(axis=0)
    keep = (p_fwd > 0.005)[:-1]  # drop the last cell (the rows sum to one) and empty ones
    d = (p_chain - p_fwd)[:-1][keep]
    cov_fwd = (np.diag(p_fwd) - np.outer(p_fwd, p_fwd))[:-1, :-1][np.ix_(keep, keep)]
    batches = _batch_means(chain)[:, :-1][:, keep]
    cov_chain = np.atleast_2d(np.cov(batches, rowvar=False, ddof=1)) / N_BATCHES
    total = cov_fwd / forward_k.size + cov_chain
    statistic = float(d @ np.linalg.solve(total, d))
    dof = int(keep.sum())
    print(f"K+ histogram: forward {np.round(p_fwd, 4)} sampler {np.round(p_chain, 4)}")
    return statistic, dof, float(stats.chi2.sf(statistic, dof))


def geweke(
    n_forward: int,
    n_sweeps: int,
    seed: int,
    lengths=LENGTHS,
    D: int = 1,
    min_duration: int = 1,
    noise_scales: bool = False,
) -> None:
    """The z-tests and the K+ histogram test; with ``min_duration`` > 1, ``statistics`` also
    fails outright on a chain state with a short run."""
    rng = np.random.default_rng(seed)
    settings = dataclasses.replace(
        _settings(D, min_duration=min_duration), noise_scales=noise_scales
    )
    d = min_duration
    names = NAMES + (DURATION_NAMES if d > 1 else ()) + (NOISE_NAMES if noise_scales else ())
    forward = np.array(
        [statistics(forward_state(rng, lengths, D, d, noise_scales), d) for _ in range(n_forward)]
    )
    state = forward_state(rng, lengths, D, d, noise_scales)
    chain = np.empty((n_sweeps, len(names)))
    for it in range(n_sweeps):
        data = _attach_data(state, rng, lengths, D)
        state = sweep(state, data, settings, rng)
        chain[it] = statistics(state, d)
    se_forward = forward.std(axis=0, ddof=1) / np.sqrt(n_forward)
    se_chain = _batch_means(chain).std(axis=0, ddof=1) / np.sqrt(N_BATCHES)
    z = (chain.mean(axis=0) - forward.mean(axis=0)) / np.sqrt(se_forward**2 + se_chain**2)
    for name, f, s, zi in zip(names, forward.mean(axis=0), chain.mean(axis=0), z, strict=True):
        print(f"{name:>18}: forward {f:9.4f}  sampler {s:9.4f}  z = {zi:6.2f}")
    k = NAMES.index("K+")
    statistic, dof, p_value = k_histogram_test(forward[:, k], chain[:, k])
    print(f"K+ histogram: chi2 = {statistic:.2f}, dof = {dof}, p = {p_value:.4f}")
    n_checks = len(names) + 1
    z_crit = stats.norm.isf(LEVEL / (2 * n_checks))
    bad = [f"{n} (z = {v:.2f})" for n, v in zip(names, z, strict=True) if abs(v) >= z_crit]
    if p_value < LEVEL / n_checks:
        bad.append(f"K+ histogram (p = {p_value:.2g})")
    assert not bad, "Geweke test failed for " + ", ".join(bad)


def test_forward_ibp_matches_its_rate():
    # E[K+] of the unrestricted two-parameter IBP is gamma * sum_i c / (c + i - 1)
    rng = np.random.default_rng(5)
    draws = [ibp_draw(2.0, 1.5, 2, rng).shape[1] for _ in range(20000)]
    expected = 2.0 * (1 + 1.5 / 2.5)
    assert np.mean(draws) == pytest.approx(expected, abs=4 * np.sqrt(expected / 20000))
    assert stats.poisson(expected).pmf(0) == pytest.approx(np.mean(np.equal(draws, 0)), abs=0.01)


def test_forward_theta_has_the_prior_moments():
    # E[Sigma] = S0 / (nu0 - D - 1); E[A_ij^2 | Sigma] = Sigma_ii / K_PRECISION
    rng = np.random.default_rng(6)
    for D in (1, 2):
        n = 20000
        A, Sigma = _theta_from_prior(n, D, rng)
        mean_sigma = S0_SCALE / (NU0_EXTRA - 1.0)
        np.testing.assert_allclose(Sigma.mean(axis=0), mean_sigma * np.eye(D), atol=0.02)
        # A_ij^2 / Sigma_ii is chi-square(1) / K_PRECISION: mean 1/K, sd sqrt(2)/K
        ratio = A**2 / np.diagonal(Sigma, axis1=1, axis2=2)[:, :, None]
        se = np.sqrt(2) / K_PRECISION / np.sqrt(n)
        assert ratio.mean() == pytest.approx(1 / K_PRECISION, abs=4 * se)


def test_geweke_full_sweep():
    geweke(n_forward=6000, n_sweeps=2500, seed=2024)


def test_geweke_full_sweep_two_dimensions():
    geweke(n_forward=3000, n_sweeps=1500, seed=2025, D=2)


def test_geweke_noise_scales():
    """Per-demo noise scales (relative, s_1 s_2 = 1): their Metropolis step and every other
    move on the rescaled data leave the joint invariant."""
    geweke(n_forward=4000, n_sweeps=3000, seed=2031, lengths=(12, 20), noise_scales=True)


def test_forward_relative_scales_have_the_restricted_prior():
    # exp(-2 b cosh u) with b = 2 is close to N(0, 1 / (2 b)) near 0; E[u] = 0 by symmetry
    rng = np.random.default_rng(12)
    u = np.log([relative_scale_draw(rng, 2)[0] for _ in range(20000)])
    grid = np.linspace(-6, 6, 24001)
    w = np.exp(-2 * NOISE_SCALE_PRIOR[1] * (np.cosh(grid) - 1))
    var = float(np.sum(w * grid**2) / np.sum(w))
    assert abs(u.mean()) < 4 * np.sqrt(var / u.size)
    assert u.var() == pytest.approx(var, rel=0.05)


def test_forward_modes_follow_the_minimum_duration():
    """The forward z: no short run but the last, and a run ends at its first free step with
    probability 1 - E[pi_jj] = (K - 1) alpha / (K alpha + kappa) given K (here per draw)."""
    rng = np.random.default_rng(10)
    ends, expected = [], []
    for _ in range(3000):
        state = forward_state(rng, (9, 9), min_duration=3)
        for i, m in enumerate(state.modes):
            assert free_transitions(m, 3) is not None, m
            K = int(state.features[i].sum())
            ends.append(m[3] != m[2])  # the first free step: out of the first run's 3rd step
            expected.append((K - 1) * state.alpha / (K * state.alpha + state.kappa))
    se = np.sqrt(np.sum(np.multiply(expected, np.subtract(1, expected)))) / len(ends)
    assert np.mean(ends) == pytest.approx(np.mean(expected), abs=4 * se)


def test_geweke_full_sweep_minimum_duration():
    geweke(n_forward=6000, n_sweeps=2500, seed=2026, lengths=LENGTHS_DURATION, min_duration=2)


@pytest.mark.slow
def test_geweke_minimum_duration_long():
    geweke(n_forward=40000, n_sweeps=40000, seed=10, lengths=(10, 9), min_duration=3)


@pytest.mark.slow
def test_geweke_full_sweep_long():
    geweke(n_forward=40000, n_sweeps=40000, seed=7)


@pytest.mark.slow
def test_geweke_two_dimensions_long():
    geweke(n_forward=20000, n_sweeps=20000, seed=9, D=2)


@pytest.mark.slow
def test_geweke_windowed_data_births():
    """Demos longer than the 15-step minimum window, so the data-driven birth proposal uses
    random windows (the tiny default demos always use the whole demo)."""
    geweke(n_forward=4000, n_sweeps=6000, seed=8, lengths=(31, 26))
