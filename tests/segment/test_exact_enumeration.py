"""The sampler's long-run frequencies against the exact posterior, by enumeration.

Tiny model: two scalar demos of 4 rows (3 AR steps each), AR order 1, at most 3 skills. The
exact posterior over label-invariant classes of (F, z) comes from tests/segment/_exact.py,
written without the sampler's code (its docstring has the canonical form and the IBP
combinatorics); with the hyperparameters sampled, it integrates gamma, c, alpha and kappa out
(gamma in closed form, the others by Gauss-Legendre quadrature, checked in
test_exact_helper.py).

Each test runs one chain at a fixed seed and compares, after a burn-in, every sweep's state
with four Pearson chi-square tests, Rao-Scott corrected for the chain's autocorrelation (the
design effect from 50 batch means, ``_exact.chain_chi_square``): the classes of (F, z) (rare
ones pooled), the number of skills K+, the number of skills owned by one demo only (unique)
and the number owned but unused. Each check is at level 0.001.

*Power.* The alternative is a posterior wrong by a factor 0.9 per skill, q(F, z) ~ p(F, z)
0.9^K+ (for move sets that keep K+ fixed: 0.9 per owned feature, or per used skill when F is
fixed). The probability that the test fails under it is at least that of its best single
check, computed at the chain's effective sample size with a noncentral chi-square
(``ChainChiSquare.power``) and printed. The full sweeps assert it is >= 0.8 in the default run;
each move subset has a default-run size (its power printed, a check of correctness only) and a
``slow`` size that asserts >= 0.8. Measured at the fixed seeds (default run; the best check's
effective sample size):

==================================================  =======  =======  =================
test                                                 sweeps    n_eff  power vs 0.9^size
==================================================  =======  =======  =================
full sweep, fixed hyperparameters (K+)                 8000     4494  0.940
full sweep, sampled hyperparameters (K+)               8000     5256  0.980
modes, eta, theta; F fixed (used skills)               2000     1350  0.116
shared flips (owned features)                          2000     2000  0.466
births/deaths, prior proposal (K+)                     2000     1466  0.278
births/deaths, data proposal, whole demo (K+)          2000      999  0.137
births/deaths, data proposal, window 1-2 of 3 (K+)     2000     1366  0.245
split-merge alone (K+)                                 2000     1284  0.113
split-merge with modes (K+)                            2000      716  0.070
flips, births/deaths, FFBS (K+)                        2000      868  0.101
==================================================  =======  =======  =================

The hyperparameter means (and second moments) are z-tests against the quadrature moments;
their power against a 10 % error in the mean is 0.92-1.00 (gamma, c, alpha, kappa) in both
hyperparameter tests. The test before this version (1950 draws over 488 classes, classes only)
failed with probability 0.02 against the 0.9 tilt.

A move set that cannot reach the whole support is compared with the posterior restricted to
what it can reach from its start (e.g. modes only: F fixed; split-merge alone: no owned but
unused skill).

*Noise scales.* With two demos' relative noise scales (``TinyModel(noise_scales=True)``) the
exact posterior integrates ``u = log s_1`` out on a grid (``_exact.log_data_given_modes_noise``)
and the full sweep with ``noise_scales=True`` is compared with it (power asserted as above).

*Minimum duration.* With ``min_duration = 2`` the demos are longer (6 rows, 5 AR steps; 728
classes, enumerated in ~1.5 s; the plain model's posterior puts ~0.25 on mode sequences with a
short run): the full sweep with fixed and with sampled hyperparameters (power asserted, as
above), three move subsets (split-merge alone, births/deaths with the data proposal in short
windows, the moves without split-merge; power printed, ``slow`` sizes assert it) and, ``slow``,
``min_duration = 3`` with other hyperparameters. A sampled class with a short run fails the
classes check outright. Besides the 0.9 tilt, the full sweeps print the power against two
likely mistakes: the transitions of every step counted (not only the free ones), and a minimum
duration one step longer.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest
from _exact import (
    HyperIntegrals,
    HyperPriors,
    Key,
    TinyModel,
    canonical_key,
    cell_probabilities,
    chain_chi_square,
    exact_posterior,
    exact_posterior_hyper,
    free_transitions,
    log_modes_given_features,
    sampler_settings,
)
from scipy import stats

from demoskill.segment.ardata import make_ar_data
from demoskill.segment.mniw import MNIWPrior
from demoskill.segment.sampler import SamplerSettings, init_state, sweep

ARRAYS = [np.array([0.0, 1.0, -0.8, 1.5]), np.array([0.5, 0.4, -1.2, -0.3])]
FULL = ("shared_features", "unique_features", "modes", "split_merge", "eta", "theta")
HYPER = ("gamma", "alpha", "kappa", "c")
LEVEL = 0.001
TILT = 0.9
MIN_POWER = 0.8
BURN = 200


# -- statistics of a class ----------------------------------------------------------------------
def n_skills(key: Key) -> int:
    return len(key[0]) + len(key[1])


def n_unique(key: Key) -> int:
    return sum(1 for pattern in key[0] + key[1] if sum(pattern) == 1)


def n_unused(key: Key) -> int:
    return len(key[1])


def n_owned(key: Key) -> int:
    return sum(sum(pattern) for pattern in key[0] + key[1])


def n_used(key: Key) -> int:
    return len(key[0])


def n_shared(key: Key) -> int:
    return sum(1 for pattern in key[0] + key[1] if all(pattern))


def owners_use_their_skills(key: Key) -> bool:
    """Every demo uses every skill it owns (no owned-but-unused feature anywhere)."""
    used, unused, modes = key
    if unused:
        return False
    return all(
        bool(pattern[i]) == (j in modes[i]) for j, pattern in enumerate(used) for i in range(2)
    )


def feature_class(key: Key) -> tuple:
    return tuple(sorted(key[0] + key[1]))


# -- running the sampler ------------------------------------------------------------------------
def _settings(model: TinyModel, moves, **overrides) -> SamplerSettings:
    prior = MNIWPrior([[model.M]], [[model.K]], model.nu0, [[model.S0]])
    return sampler_settings(model, prior, moves, **overrides)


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


def sample_chain(model, moves, n_sweeps, seed, wanted=None, arrays=ARRAYS, **overrides):
    """Classes of (F, z) and hyperparameters (gamma, c, alpha, kappa) after each sweep past
    the burn-in, and the starting class."""
    data = make_ar_data([a[:, None] for a in arrays], 1)
    settings = _settings(model, moves, **overrides)
    rng = np.random.default_rng(seed)
    state = _start(data, settings, rng, wanted)
    start_key = canonical_key(state.features, state.modes)
    keys, hyper = [], []
    for it in range(BURN + n_sweeps):
        sweep(state, data, settings, rng)
        if it >= BURN:
            keys.append(canonical_key(state.features, state.modes))
            hyper.append((state.gamma, state.c, state.alpha, state.kappa))
    return keys, np.array(hyper), start_key


def check_against(
    keys,
    probs,
    size: Callable[[Key], int],
    min_power: float | None = None,
    alternatives: dict[str, dict[Key, float]] | None = None,
):
    """The four chi-square checks and the power of the best one against the 0.9 tilt in
    ``size`` (and, printed only, against each of ``alternatives``: other posteriors over the
    classes); returns the tilt's power."""
    n = len(keys)
    checks = {
        "classes": (lambda k: k, 5.0 / n),
        "K+": (n_skills, 0.005),
        "unique": (n_unique, 0.005),
        "unused": (n_unused, 0.005),
    }
    if size not in (n_skills, n_unique, n_unused):
        checks["tilted statistic"] = (size, 0.005)
    failures, powers = [], {}
    for name, (statistic, min_prob) in checks.items():
        exact = cell_probabilities(probs, statistic)
        if len(exact) < 2:
            continue
        test = chain_chi_square([statistic(k) for k in keys], exact, min_prob=min_prob)
        alternative = cell_probabilities(probs, statistic, TILT, size=size)
        powers[name] = test.power(alternative, LEVEL)
        print(
            f"{name:>16}: chi2 = {test.statistic:7.1f}, dof = {test.dof:3d}, p = "
            f"{test.p_value:.4f}, n = {n}, n_eff = {test.n_effective:7.0f}, power vs "
            f"{TILT}^size = {powers[name]:.3f}"
        )
        if test.p_value <= LEVEL:
            failures.append(f"{name} (p = {test.p_value:.2g})")
    assert not failures, "sampler frequencies differ from the exact posterior: " + ", ".join(
        failures
    )
    for alt_name, alt_probs in (alternatives or {}).items():
        best = 0.0
        for statistic, min_prob in checks.values():
            exact = cell_probabilities(probs, statistic)
            if len(exact) < 2:
                continue
            test = chain_chi_square([statistic(k) for k in keys], exact, min_prob=min_prob)
            best = max(best, test.power(cell_probabilities(alt_probs, statistic), LEVEL))
        print(f"power of the test against {alt_name}: >= {best:.3f}")
    power = max(powers.values())
    print(f"power of the test against the {TILT} tilt: >= {power:.3f}")
    if min_power is not None:
        assert power >= min_power, f"too few effective draws: power {power:.3f} < {min_power}"
    return power


def check_means(samples: np.ndarray, exact: dict[str, float], names, n_batches: int = 50):
    """z-tests of the chain means of ``names`` (and of their squares, ``name2``) against the
    exact posterior moments, standard errors from batch means; family level ~0.001. Returns
    the power of the best test against a 10 % error in that moment."""
    columns = {}
    for j, name in enumerate(names):
        columns[name] = samples[:, j]
        columns[name + "2"] = samples[:, j] ** 2
    z_crit = stats.norm.isf(LEVEL / (2 * len(columns)))
    bad, powers = [], []
    for name, x in columns.items():
        m = x.size // n_batches * n_batches
        batch = x[:m].reshape(n_batches, -1).mean(axis=1)
        se = batch.std(ddof=1) / np.sqrt(n_batches)
        z = (x.mean() - exact[name]) / se
        shift = 0.1 * abs(exact[name]) / se
        powers.append(stats.norm.sf(z_crit - shift) + stats.norm.cdf(-z_crit - shift))
        print(
            f"{name:>8}: chain {x.mean():8.4f}  exact {exact[name]:8.4f}  z = {z:6.2f}  "
            f"power vs 10 % = {powers[-1]:.3f}"
        )
        if abs(z) > z_crit:
            bad.append(f"{name} (z = {z:.2f})")
    assert not bad, "hyperparameter moments differ: " + ", ".join(bad)
    return max(powers)


def restricted(probs: dict, allowed: Callable[[Key], bool]) -> dict:
    """The posterior restricted to the classes ``allowed`` (what a move set can reach)."""
    kept = {k: p for k, p in probs.items() if allowed(k)}
    total = sum(kept.values())
    return {k: p / total for k, p in kept.items()}


def _sizes(fast: int, powered: int):
    """A default-run length (power printed) and a slow one that must reach MIN_POWER."""
    return pytest.mark.parametrize(
        ("n_sweeps", "min_power"),
        [(fast, None), pytest.param(powered, MIN_POWER, marks=pytest.mark.slow)],
        ids=["fast", "powered"],
    )


# -- the tests ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def posterior():
    return exact_posterior(ARRAYS, TinyModel())


def test_full_sweep_matches_exact_posterior(posterior):
    keys, _, _ = sample_chain(TinyModel(), FULL, 8000, seed=11)
    check_against(keys, posterior, n_skills, min_power=MIN_POWER)


@pytest.fixture(scope="module")
def noise_posterior():
    return exact_posterior(ARRAYS, TinyModel(noise_scales=True))


def test_full_sweep_with_noise_scales(noise_posterior, posterior):
    """Per-demo relative noise scales (demoskill.segment.noise), integrated out of the exact
    posterior on a grid; the model without them is printed as an alternative (total variation
    0.02 from this one, too close for this chain length to tell apart)."""
    model = TinyModel(noise_scales=True)
    keys, _, _ = sample_chain(
        model, FULL, 8000, seed=13, noise_scales=True, noise_scale_prior=(3.0, model.noise_b)
    )
    check_against(
        keys, noise_posterior, n_skills, min_power=MIN_POWER,
        alternatives={"the posterior without noise scales": posterior},
    )  # fmt: skip


def _sampled_hyper(priors: HyperPriors) -> dict:
    """Sampler settings that sample every hyperparameter under ``priors``."""
    return {
        "sample_hyper": HYPER,
        "gamma_prior": priors.gamma,
        "c_prior": priors.c,
        "alpha_prior": priors.alpha,
        "kappa_prior": priors.kappa,
    }


def test_full_sweep_with_sampled_hyperparameters():
    model = TinyModel()
    priors = HyperPriors()
    probs, moments = exact_posterior_hyper(ARRAYS, model, priors)
    overrides = _sampled_hyper(priors)
    keys, hyper, _ = sample_chain(model, (*FULL, "hyper"), 8000, seed=21, **overrides)
    check_against(keys, probs, n_skills, min_power=MIN_POWER)
    check_means(hyper, moments, ("gamma", "c", "alpha", "kappa"))


def test_hyperparameter_updates_given_features_and_modes():
    """eta and hyper alone: (F, z) stay fixed and the chain's (gamma, c, alpha, kappa) must
    follow p(gamma, c | F) p(alpha, kappa | z, F), integrated by quadrature."""
    model = TinyModel()
    priors = HyperPriors()
    data = make_ar_data([a[:, None] for a in ARRAYS], 1)
    settings = _settings(
        model,
        ("eta", "hyper"),
        init="unique_blocks",
        sample_hyper=HYPER,
        gamma_prior=priors.gamma,
        c_prior=priors.c,
        alpha_prior=priors.alpha,
        kappa_prior=priors.kappa,
    )
    rng = np.random.default_rng(31)
    state = init_state(data, settings, rng)
    state.features[0, 1] = True  # demo 0 owns a skill it does not use: K_i differ
    integrals = HyperIntegrals(priors, 2)
    exact = {**integrals.log_features(state.features)[1]}
    exact.update(integrals.log_modes(state.modes, state.features)[1])
    samples = []
    for it in range(BURN + 6000):
        sweep(state, data, settings, rng)
        if it >= BURN:
            samples.append((state.gamma, state.c, state.alpha, state.kappa))
    power = check_means(np.array(samples), exact, ("gamma", "c", "alpha", "kappa"))
    assert power >= MIN_POWER


@_sizes(2000, 20000)
def test_modes_eta_theta_with_features_fixed(posterior, n_sweeps, min_power):
    def wanted(key):  # three skills, both demos owning two or more
        cols = key[0] + key[1]
        return len(cols) == 3 and all(sum(c[i] for c in cols) >= 2 for i in (0, 1))

    moves = ("modes", "eta", "theta")
    keys, _, start = sample_chain(TinyModel(), moves, n_sweeps, seed=12, wanted=wanted)
    probs = restricted(posterior, lambda k: feature_class(k) == feature_class(start))
    check_against(keys, probs, n_used, min_power)


@_sizes(2000, 30000)
def test_shared_feature_flips(posterior, n_sweeps, min_power):
    moves = ("shared_features", "modes", "eta", "theta")
    keys, _, start = sample_chain(TinyModel(), moves, n_sweeps, seed=14, init="unique_blocks")
    assert n_skills(start) == 3
    probs = restricted(posterior, lambda k: n_skills(k) == n_skills(start))
    check_against(keys, probs, n_owned, min_power)


@pytest.mark.parametrize(
    ("proposal", "window"),
    [("prior", (15, 100)), ("data", (15, 100)), ("data", (1, 2))],
    ids=["prior", "data-whole-demo", "data-window-shorter-than-demo"],
)
@_sizes(2000, 30000)
def test_unique_births_and_deaths(posterior, proposal, window, n_sweeps, min_power):
    """Births and deaths without flips. With ``birth_window = (1, 2)`` the data-driven
    proposal's window (1 or 2 of the demo's 3 steps) is shorter than the demo, so the random
    window's start and length enter the proposal."""
    moves = ("unique_features", "modes", "eta", "theta")
    keys, _, start = sample_chain(
        TinyModel(), moves, n_sweeps, seed=15, birth_proposal=proposal, birth_window=window
    )
    probs = restricted(posterior, lambda k: n_shared(k) == n_shared(start))
    check_against(keys, probs, n_skills, min_power)


@_sizes(2000, 30000)
def test_split_merge_alone(posterior, n_sweeps, min_power):
    """Split-merge with only the eta and theta redraws it needs: from one shared skill every
    demo uses every skill it owns, and splits (a demo owns the halves it uses) and merges keep
    it so."""
    moves = ("split_merge", "eta", "theta")
    keys, _, start = sample_chain(TinyModel(), moves, n_sweeps, seed=16)
    assert owners_use_their_skills(start)
    check_against(keys, restricted(posterior, owners_use_their_skills), n_skills, min_power)


@_sizes(2000, 30000)
def test_split_merge_with_modes(posterior, n_sweeps, min_power):
    moves = ("split_merge", "modes", "eta", "theta")
    keys, _, _ = sample_chain(TinyModel(), moves, n_sweeps, seed=17, split_merge_trials=3)
    check_against(keys, posterior, n_skills, min_power)


@_sizes(2000, 30000)
def test_features_without_split_merge(posterior, n_sweeps, min_power):
    """Fox et al.'s original sampler (flips, births/deaths, FFBS) alone."""
    moves = ("shared_features", "unique_features", "modes", "eta", "theta")
    keys, _, _ = sample_chain(TinyModel(), moves, n_sweeps, seed=18)
    check_against(keys, posterior, n_skills, min_power)


@pytest.mark.slow
def test_full_sweep_other_hyperparameters():
    model = TinyModel(gamma=0.8, c=2.0, alpha=0.6, kappa=1.0)
    keys, _, _ = sample_chain(model, FULL, 20000, seed=13)
    check_against(keys, exact_posterior(ARRAYS, model), n_skills, min_power=0.99)


# -- a minimum duration of the skills -----------------------------------------------------------
#: Two demos of 6 rows (5 AR steps): with d = 2 a demo's runs are 5 | 2+3 3+2 4+1 | 2+2+1;
#: the plain model's posterior of 5-step demos puts ~0.25 on z with a short run.
ARRAYS_LONG = [
    np.array([0.0, 1.0, -0.8, 1.5, 0.9, -1.1]),
    np.array([0.5, 0.4, -1.2, -0.3, 0.6, 0.2]),
]
DURATION = TinyModel(min_duration=2)


def has_short_run(key: Key, d: int) -> bool:
    """A demo's z has a run shorter than d that is not its last."""
    return any(free_transitions(m, d) is None for m in key[2])


def duration_alternatives(
    probs: dict[Key, float], arrays, model: TinyModel
) -> dict[str, dict[Key, float]]:
    """Posteriors of likely mistakes (for the printed power), beside the exact ``probs`` of
    ``model``: every step's transition counted, not only the free ones (the plain model's
    posterior restricted to the classes without a short run: ``probs`` reweighted by the ratio
    of the two p(z | F)), and a minimum duration one step longer (the first free step one
    step late)."""
    plain = dataclasses.replace(model, min_duration=1)
    longer = dataclasses.replace(model, min_duration=model.min_duration + 1)
    log_ratio = {}
    for key in probs:
        F = np.array(key[0] + key[1], dtype=bool).T
        z = [np.array(m, dtype=np.int64) for m in key[2]]
        log_ratio[key] = log_modes_given_features(z, F, plain) - log_modes_given_features(
            z, F, model
        )
    top = max(log_ratio.values())
    every_step = {k: p * np.exp(log_ratio[k] - top) for k, p in probs.items()}
    total = sum(every_step.values())
    return {
        "every step counted": {k: p / total for k, p in every_step.items()},
        f"min_duration {longer.min_duration}": exact_posterior(arrays, longer),
    }


@pytest.fixture(scope="module")
def duration_posterior():
    return exact_posterior(ARRAYS_LONG, DURATION)


def test_full_sweep_with_minimum_duration(duration_posterior):
    keys, _, _ = sample_chain(DURATION, FULL, 8000, seed=41, arrays=ARRAYS_LONG)
    assert not any(has_short_run(k, DURATION.min_duration) for k in keys)
    alternatives = duration_alternatives(duration_posterior, ARRAYS_LONG, DURATION)
    check_against(keys, duration_posterior, n_skills, MIN_POWER, alternatives)


def test_full_sweep_with_minimum_duration_and_sampled_hyperparameters():
    """alpha and kappa see the free transitions only (their update and the exact moments)."""
    priors = HyperPriors()
    probs, moments = exact_posterior_hyper(ARRAYS_LONG, DURATION, priors)
    overrides = _sampled_hyper(priors)
    keys, hyper, _ = sample_chain(
        DURATION, (*FULL, "hyper"), 8000, seed=42, arrays=ARRAYS_LONG, **overrides
    )
    check_against(keys, probs, n_skills, min_power=MIN_POWER)
    check_means(hyper, moments, ("gamma", "c", "alpha", "kappa"))


@pytest.mark.parametrize(
    ("moves", "overrides", "reach"),
    [
        (("split_merge", "eta", "theta"), {}, "owners use"),
        (
            ("unique_features", "modes", "eta", "theta"),
            {"birth_proposal": "data", "birth_window": (1, 2)},
            "shared fixed",
        ),
        (("shared_features", "unique_features", "modes", "eta", "theta"), {}, "all"),
    ],
    ids=["split-merge-alone", "births-deaths-data-window", "without-split-merge"],
)
@_sizes(2000, 30000)
def test_moves_with_minimum_duration(
    duration_posterior, moves, overrides, reach, n_sweeps, min_power
):
    """Move subsets with d = 2: split-merge alone (a split that makes a short run must be
    rejected), births and deaths with the data-driven proposal in windows of 1-2 of the 5
    steps, and Fox et al.'s moves without split-merge."""
    keys, _, start = sample_chain(
        DURATION, moves, n_sweeps, seed=43, arrays=ARRAYS_LONG, **overrides
    )
    if reach == "owners use":
        assert owners_use_their_skills(start)
        probs = restricted(duration_posterior, owners_use_their_skills)
    elif reach == "shared fixed":
        probs = restricted(duration_posterior, lambda k: n_shared(k) == n_shared(start))
    else:
        probs = duration_posterior
    check_against(keys, probs, n_skills, min_power)


@pytest.mark.slow
def test_full_sweep_with_minimum_duration_three():
    model = TinyModel(gamma=0.8, c=2.0, alpha=0.6, kappa=1.0, min_duration=3)
    keys, _, _ = sample_chain(model, FULL, 20000, seed=44, arrays=ARRAYS_LONG)
    probs = exact_posterior(ARRAYS_LONG, model)
    alternatives = duration_alternatives(probs, ARRAYS_LONG, model)
    check_against(keys, probs, n_skills, min_power=0.99, alternatives=alternatives)
