"""Sampler moves: densities against brute force, invariants after every move, determinism."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.special import gammaln

from demoskill.exceptions import DemoskillError, SegmentationError
from demoskill.segment import forward, kernels
from demoskill.segment.ardata import make_ar_data
from demoskill.segment.densities import (
    log_dirichlet_rows,
    log_gamma_density,
    log_ibp,
    log_modes_collapsed,
)
from demoskill.segment.hyper import log_target_alpha_kappa
from demoskill.segment.metrics import hamming_distance
from demoskill.segment.mniw import MNIWPrior
from demoskill.segment.params import hyper_priors, update_parameters
from demoskill.segment.sampler import (
    MOVES,
    REQUIRED_MOVES,
    SamplerSettings,
    init_state,
    log_likelihood,
    run_chain,
    sweep,
)
from demoskill.segment.state import compute_stats, transition_counts


def _two_skill_data(rng: np.random.Generator, n_demos: int = 3, T: int = 80) -> list[np.ndarray]:
    """Demos switching between two AR(1) dynamics with very different noise levels."""
    out = []
    for i in range(n_demos):
        y = np.zeros((T, 2))
        for t in range(1, T):
            fast = (t // 20 + i) % 2 == 0
            a, s = (0.9, 0.1) if fast else (-0.5, 1.0)
            y[t] = a * y[t - 1] + s * rng.standard_normal(2)
        out.append(y)
    return out


def _settings(arrays: list[np.ndarray], **kw: object) -> SamplerSettings:
    return SamplerSettings(prior=MNIWPrior.from_data(arrays, 1), **kw)  # type: ignore[arg-type]


def _check_invariants(state, data, settings) -> None:
    F = state.features
    K = state.n_skills
    assert F.shape == (data.n_demos, K)
    assert F.any(axis=0).all(), "every skill is owned"
    assert F.any(axis=1).all(), "every demo owns a skill"
    for i, z in enumerate(state.modes):
        assert z.shape == (data.lengths[i],)
        assert F[i, z].all(), "modes use owned skills only"
        assert state.eta[i].shape == (K, K)
        assert np.all(state.eta[i] > 0)
    assert state.A.shape == (K, data.n_dims, data.n_regressors)
    np.testing.assert_allclose(state.L_sigma @ state.L_sigma.transpose(0, 2, 1), state.Sigma,
                               atol=1e-8)  # fmt: skip
    for mine, fresh in zip(state.stats, compute_stats(state, data), strict=True):
        np.testing.assert_allclose(mine, fresh, atol=1e-8)
    if settings.max_skills is not None:
        assert K <= settings.max_skills


# -- densities --------------------------------------------------------------------------------
def test_labelled_ibp_of_one_demo_is_poisson_times_orderings() -> None:
    # N = 1: p(F) = Poisson(K; gamma) * K!  (the K! orderings of distinct labelled atoms)
    for K in range(4):
        F = np.ones((1, K), dtype=bool)
        expected = K * math.log(2.5) - 2.5
        assert log_ibp(F, 2.5, 1.3) == pytest.approx(expected, abs=1e-12)


def test_labelled_ibp_sums_to_one() -> None:
    # N = 2: the labelled matrices with K columns, weighted 1/K! (unordered sets of labelled
    # atoms), sum to 1 over K. Enumerate K <= 5; the term has the closed form
    # (gamma c sum_cols B(m, N - m + c))^K exp(-gamma H) / K!, summed to convergence.
    gamma, c = 0.8, 1.7
    beta = {1: math.exp(gammaln(1) + gammaln(1 + c) - gammaln(2 + c)),
            2: math.exp(gammaln(2) + gammaln(c) - gammaln(2 + c))}  # fmt: skip
    per_col = gamma * c * (2 * beta[1] + beta[2])
    harmonic = 1 + c / (c + 1)
    for K in range(6):
        s = 0.0
        for cols in itertools.product([(1, 0), (0, 1), (1, 1)], repeat=K):
            F = np.array(cols, dtype=bool).reshape(K, 2).T if K else np.zeros((2, 0), bool)
            s += math.exp(log_ibp(F, gamma, c))
        assert s == pytest.approx(per_col**K * math.exp(-gamma * harmonic), rel=1e-10)
    total = sum(per_col**K / math.factorial(K) for K in range(60)) * math.exp(-gamma * harmonic)
    assert total == pytest.approx(1.0, abs=1e-12)


def test_compiled_dirichlet_target_matches_rowwise(rng: np.random.Generator) -> None:
    arrays = _two_skill_data(rng)
    data = make_ar_data(arrays, 1)
    settings = _settings(arrays, init="unique_blocks")
    state = init_state(data, settings, rng)
    state.features[:, :3] = True
    update_parameters(state, settings, rng, theta=False, hyper=False)
    alpha, kappa = 0.7, 4.0
    rowwise = log_gamma_density(alpha, *settings.alpha_prior)
    rowwise += log_gamma_density(kappa, *settings.kappa_prior)
    summaries = np.zeros((state.n_demos, 3))
    for i in range(state.n_demos):
        a = state.active(i)
        block = state.eta[i][np.ix_(a, a)]
        directions = block / block.sum(axis=1, keepdims=True)
        rowwise += log_dirichlet_rows(directions, alpha, kappa)
        summaries[i] = a.size, np.log(directions).sum(), np.trace(np.log(directions))
    target = log_target_alpha_kappa(summaries, alpha, kappa, hyper_priors(settings))
    assert target == pytest.approx(rowwise, abs=1e-9)


# -- moves -------------------------------------------------------------------------------------
def _minimal_moves(move: str) -> tuple[str, ...]:
    """``move`` with the moves it needs (``REQUIRED_MOVES``), in the canonical order."""
    needed = {move, *REQUIRED_MOVES.get(move, ())}
    return tuple(m for m in MOVES if m in needed)


@pytest.mark.parametrize("move", MOVES)
def test_each_move_keeps_the_state_consistent(move: str, rng: np.random.Generator) -> None:
    arrays = _two_skill_data(rng)
    data = make_ar_data(arrays, 1)
    settings = _settings(arrays, moves=_minimal_moves(move), init="unique_blocks", init_blocks=3)
    state = init_state(data, settings, rng)
    for _ in range(15):
        sweep(state, data, settings, rng)
        _check_invariants(state, data, settings)


@pytest.mark.parametrize(
    ("moves", "missing"),
    [
        (("split_merge",), "'eta', 'theta'"),
        (("split_merge", "modes", "eta"), "'theta'"),
        (("split_merge", "theta"), "'eta'"),
        (("shared_features", "eta", "theta"), "'modes'"),
        (("unique_features",), "'modes'"),
    ],
)
def test_move_sets_that_leave_stale_variables_are_refused(moves, missing, rng) -> None:
    arrays = _two_skill_data(rng)
    data = make_ar_data(arrays, 1)
    with pytest.raises(DemoskillError, match=f"without {missing}"):
        init_state(data, _settings(arrays, moves=moves), rng)
    for bad in ((), ("modes", "modes")):
        with pytest.raises(DemoskillError, match="at most once and at least one"):
            _settings(arrays, moves=bad).validate()
    # every minimal set passes
    for move in MOVES:
        _settings(arrays, moves=_minimal_moves(move)).validate()


def test_modes_outside_the_active_skills_are_an_error() -> None:
    # skill 2 is not among demo's active skills [0, 1]; it used to count as the last row
    z = np.array([0, 2, 1, 1])
    active = np.array([0, 1])
    with pytest.raises(SegmentationError, match="active skills"):
        kernels.log_modes_collapsed(z, active, 3, 1.0, 2.0)
    with pytest.raises(SegmentationError, match="skill 2 at step 1"):
        transition_counts(z, active, 3)
    with pytest.raises(SegmentationError, match="skill 3"):
        transition_counts(np.array([0, 3]), active, 3)
    with pytest.raises(SegmentationError):
        log_modes_collapsed(z, active, 3, 1.0, 2.0)
    # inside the active set both agree with each other
    ok = np.array([0, 1, 1, 0])
    assert kernels.log_modes_collapsed(ok, active, 3, 1.0, 2.0) == pytest.approx(
        log_modes_collapsed(ok, active, 3, 1.0, 2.0), abs=1e-12
    )


def test_full_sweep_keeps_state_consistent_and_respects_max_skills(
    rng: np.random.Generator,
) -> None:
    arrays = _two_skill_data(rng)
    data = make_ar_data(arrays, 1)
    settings = _settings(arrays, max_skills=4)
    seen = set()

    def check(_: int, state) -> None:
        _check_invariants(state, data, settings)
        seen.add(state.n_skills)

    run_chain(data, settings, 3, 40, callback=check)
    assert max(seen) <= 4 and len(seen) > 1


def test_sampler_finds_two_skills(rng: np.random.Generator) -> None:
    arrays = _two_skill_data(rng, n_demos=3, T=120)
    data = make_ar_data(arrays, 1)
    settings = _settings(arrays)
    result = run_chain(data, settings, 11, 60)
    truth = [np.array([(t // 20 + i) % 2 for t in range(1, 120)]) for i in range(3)]
    assert hamming_distance(truth, result.state.modes) < 0.1
    # recorded every trace_every = 10 sweeps; the chain's start (same seed) fits worse
    assert result.log_likelihood_trace.shape == (6,)
    assert result.log_likelihood_trace[-1] == pytest.approx(log_likelihood(result.state, data))
    start = init_state(data, settings, np.random.default_rng(11))
    assert result.log_likelihood_trace[-1] > log_likelihood(start, data) + 10


def test_log_likelihood_is_the_forward_sum(rng: np.random.Generator) -> None:
    arrays = _two_skill_data(rng)
    data = make_ar_data(arrays, 1)
    settings = _settings(arrays, init="unique_blocks", init_blocks=2)
    state = init_state(data, settings, rng)
    ll = kernels.ar_log_likelihoods_numpy(data.Y, data.X, state.A, state.L_sigma)
    expected = sum(
        forward.forward_log_likelihood_numpy(ll[data.demo_slice(i)], state.eta[i], state.active(i))
        for i in range(data.n_demos)
    )
    assert log_likelihood(state, data) == pytest.approx(expected, abs=1e-8)


def test_same_seed_same_chain(rng: np.random.Generator) -> None:
    arrays = _two_skill_data(rng)
    data = make_ar_data(arrays, 1)
    settings = _settings(arrays)
    a = run_chain(data, settings, 5, 10)
    b = run_chain(data, settings, 5, 10)
    np.testing.assert_array_equal(a.log_likelihood_trace, b.log_likelihood_trace)
    for za, zb in zip(a.state.modes, b.state.modes, strict=True):
        np.testing.assert_array_equal(za, zb)
    c = run_chain(data, settings, 6, 10)
    assert not np.array_equal(a.log_likelihood_trace, c.log_likelihood_trace)


def test_bad_settings_are_clear_errors(rng: np.random.Generator) -> None:
    arrays = _two_skill_data(rng)
    data = make_ar_data(arrays, 1)
    for kw, match in (
        ({"moves": ("teleport",)}, "unknown moves"),
        ({"birth_proposal": "magic"}, "birth_proposal"),
        ({"alpha": -1.0}, "alpha"),
        ({"order": 2}, "regressors"),
        ({"kappa_prior": (1.0,)}, "kappa_prior"),
    ):
        with pytest.raises(DemoskillError, match=match):
            init_state(data, _settings(arrays, **kw), rng)
    with pytest.raises(DemoskillError, match="more than 3"):
        make_ar_data([np.zeros((3, 2))], 3)
