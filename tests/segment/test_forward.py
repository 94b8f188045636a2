"""The forward passes and the backward draw agree with their NumPy references and brute force."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy import stats

from demoskill.segment import forward


def _random_hmm(rng: np.random.Generator, T: int, K: int, scale: float = 3.0):
    log_lik = scale * rng.standard_normal((T, K))
    eta = rng.gamma(1.0, size=(K + 2, K + 2))
    trans = eta[:K, :K] / eta[:K, :K].sum(axis=1, keepdims=True)
    return log_lik, eta, trans


def _no_messages() -> np.ndarray:
    return np.empty((0, 0))


def test_forward_filter_matches_numpy(rng: np.random.Generator) -> None:
    log_lik, _, trans = _random_hmm(rng, 30, 4)
    alpha, log_norm = forward.forward_filter(log_lik, trans)
    alpha_ref, log_norm_ref = forward.forward_filter_numpy(log_lik, trans)
    np.testing.assert_allclose(alpha, alpha_ref, atol=1e-10)
    np.testing.assert_allclose(log_norm, log_norm_ref, atol=1e-10)


def test_forward_total_equals_sum_over_all_paths(rng: np.random.Generator) -> None:
    T, K = 5, 3
    log_lik, _, trans = _random_hmm(rng, T, K)
    total = -np.inf
    for path in itertools.product(range(K), repeat=T):
        lp = -np.log(K) + log_lik[0, path[0]]
        for t in range(1, T):
            lp += np.log(trans[path[t - 1], path[t]]) + log_lik[t, path[t]]
        total = np.logaddexp(total, lp)
    _, log_norm = forward.forward_filter(log_lik, trans)
    assert log_norm.sum() == pytest.approx(total, abs=1e-10)


def test_forward_passes_on_an_active_subset(rng: np.random.Generator) -> None:
    # 3000 steps of small densities: the scaled pass folds its running product many times
    log_lik, eta, _ = _random_hmm(rng, 3000, 6)
    log_lik -= 5.0
    active = np.array([0, 2, 5], dtype=np.int64)
    ref = forward.forward_log_likelihood_numpy(log_lik, eta, active)
    assert forward.forward_log_likelihood(log_lik, eta, active) == pytest.approx(ref, abs=1e-8)
    lik, shift = forward.scaled_likelihoods(log_lik)
    messages = np.full((3000, 7), np.nan)
    scaled = forward.forward_scaled(lik, shift, log_lik, eta, active, messages)
    assert scaled == pytest.approx(ref, abs=1e-8)
    trans = forward.transition_matrix(eta, active)
    alpha, _ = forward.forward_filter(np.ascontiguousarray(log_lik[:, active]), trans)
    np.testing.assert_allclose(messages[:, :3], alpha, atol=1e-12)
    assert np.isnan(messages[:, 3:]).all()


def test_scaled_passes_survive_underflow(rng: np.random.Generator) -> None:
    # an unowned skill dominates by 2000 nats: exp(-2000) underflows; the fallback must not
    log_lik, eta, _ = _random_hmm(rng, 20, 4)
    log_lik[:, 3] = log_lik[:, :3].max() + 2000.0
    active = np.array([0, 1, 2], dtype=np.int64)
    lik, shift = forward.scaled_likelihoods(log_lik)
    scaled = forward.forward_scaled(lik, shift, log_lik, eta, active, _no_messages())
    ref = forward.forward_log_likelihood_numpy(log_lik, eta, active)
    assert np.isfinite(scaled)
    assert scaled == pytest.approx(ref, abs=1e-10)


def test_bounded_pass_stops_only_when_it_cannot_reach_the_threshold(
    rng: np.random.Generator,
) -> None:
    # 300 steps: several checks; thresholds on both sides of the true value
    stopped = finished = 0
    for _ in range(20):
        log_lik, eta, _ = _random_hmm(rng, 300, 6)
        owned = rng.random(6) < 0.6
        owned[0] = True
        active = np.flatnonzero(owned)
        lik, shift = forward.scaled_likelihoods(log_lik)
        exact = forward.forward_scaled(lik, shift, log_lik, eta, active, _no_messages())
        bound = log_lik[:, active].max(axis=1)
        assert exact <= bound.sum() + 1e-9  # equal up to rounding with one skill
        P = forward.transition_matrix(eta, active)
        for threshold in exact + np.array([-50.0, -1.0, -1e-3, 1e-3, 1.0, 50.0, 1e4]):
            value = forward.scaled_pass(
                lik, shift, log_lik, P, active, _no_messages(), bound, threshold
            )
            if value == -np.inf:
                assert exact < threshold
                stopped += 1
            else:
                assert value == exact  # the same operations: bit for bit
                finished += 1
        # without a bound: forward_scaled
        none = np.empty(0)
        assert forward.scaled_pass(lik, shift, log_lik, P, active, _no_messages(), none, 0.0) == (
            exact
        )
    assert stopped > 0 and finished > 0


@pytest.mark.parametrize("gaps", [[460.0] * 4, [573.5, 171.63], [300.0, 300.0, 100.0]])
def test_scaled_pass_keeps_steps_far_below_the_row_maximum(gaps) -> None:
    """Rows where the demo's skill lies 100-600 nats below another skill's density (its
    scaled likelihood between 1e-250 and 1e-280): the running product of normalisers must
    not drop into denormals. Reference: the log-space recursion; and a bounded pass with a
    threshold just below the true value must finish, not stop."""
    T = len(gaps)
    log_lik = np.zeros((T, 2))
    log_lik[:, 0] = -np.asarray(gaps)  # skill 0 owned, skill 1 (the row maximum) not
    eta = np.ones((3, 3))
    active = np.array([0])
    lik, shift = forward.scaled_likelihoods(log_lik)
    exact = forward.forward_log_likelihood(log_lik, eta, active)
    assert exact == pytest.approx(-sum(gaps), abs=1e-9)
    value = forward.forward_scaled(lik, shift, log_lik, eta, active, _no_messages())
    assert value == pytest.approx(exact, abs=1e-9)
    P = forward.transition_matrix(eta, active)
    bound = log_lik[:, active].max(axis=1)
    finished = forward.scaled_pass(lik, shift, log_lik, P, active, _no_messages(), bound,
                                   exact - 1e-6)  # fmt: skip
    assert finished == pytest.approx(exact, abs=1e-9)


@pytest.mark.parametrize("d", [1, 3])
@pytest.mark.parametrize("case", ["impossible rows", "a far better unowned skill", "large scale"])
def test_shared_flips_match_numpy_on_hard_likelihoods(
    rng: np.random.Generator, case: str, d: int
) -> None:
    """The bounded flips against the log-space reference where the bound and the scaled pass
    are most fragile: densities of -inf (a skill that cannot explain a row), an unowned skill
    3000 nats above the others (every owned density underflows against the row maximum: the
    redo path), log densities of scale 300 (long passes rejected by the bound; a third of the
    densities below 2^-900 of the row's best, the levelled path of ``d > 1``), and uniforms
    near 1 (decisions by a hair); with and without a minimum duration (``d = 3``: every
    candidate's pass from the demo's densities levelled once)."""
    accepted = 0
    for _ in range(8):
        N, K = 4, 7
        lengths = rng.integers(1, 150, size=N)
        offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        scale = 300.0 if case == "large scale" else 3.0
        log_lik = scale * rng.standard_normal((offsets[-1], K))
        if case == "impossible rows":
            log_lik[rng.random(log_lik.shape) < 0.05] = -np.inf
            log_lik[:, 0] = np.maximum(log_lik[:, 0], -50.0)  # skill 0 (kept) explains every row
        if case == "a far better unowned skill":
            log_lik[:, K - 1] += 3000.0
        eta = rng.gamma(1.0, size=(N, K, K))
        features = rng.random((N, K)) < 0.5
        features[:, 0] = True
        features[:, K - 1] = False
        features[0, K - 1] = case != "a far better unowned skill"
        order = rng.permutation(N)
        log_u = 1e-3 * np.log(rng.random((N, K)))
        lik, shift = forward.scaled_likelihoods(log_lik)
        fast_f, ref_f = features.copy(), features.copy()
        messages = np.empty((offsets[-1], forward.message_width(K, d)))
        with np.errstate(all="ignore"):
            fast = forward.shared_flips(
                lik, shift, log_lik, offsets, eta, fast_f, order, log_u, N + 0.5, 1, messages, d
            )
            ref = forward.shared_flips_numpy(
                log_lik, offsets, eta, ref_f, order, log_u, N + 0.5, 1, d
            )
        np.testing.assert_array_equal(fast_f, ref_f)
        np.testing.assert_allclose(fast, ref, rtol=1e-9, atol=1e-6)
        accepted += int((fast_f != features).sum())
    assert accepted > 0


def test_largest_log_density_is_the_row_maximum_over_the_columns(rng) -> None:
    log_lik = rng.standard_normal((40, 6))
    log_lik[::7, 2] = -np.inf
    for columns in ([0], [2, 5], [1, 2, 3, 4, 5]):
        cols = np.array(columns, dtype=np.int64)
        np.testing.assert_array_equal(
            forward.largest_log_density(log_lik, cols), log_lik[:, cols].max(axis=1)
        )


def test_flip_bounds_are_the_largest_owned_density(rng: np.random.Generator) -> None:
    log_lik = rng.standard_normal((50, 6))
    log_lik[:, 4] = log_lik[:, 1]  # ties
    owned = np.array([True, True, False, True, True, False])
    best, top, second = forward.top_two(log_lik, owned)
    out = np.empty(50)
    for k in range(6):
        trial = owned.copy()
        trial[k] = not owned[k]
        forward.flip_bound(log_lik, best, top, second, k, bool(owned[k]), out)
        np.testing.assert_array_equal(out, log_lik[:, trial].max(axis=1))


@pytest.mark.parametrize("d", [1, 2])
@pytest.mark.parametrize("scale", [1.0, 8.0])
def test_shared_flips_match_numpy(rng: np.random.Generator, scale: float, d: int) -> None:
    # log densities of scale 1 so that some flips are accepted and some rejected; of scale 8
    # so that most switch-offs are rejected by the bound before or during their pass; d = 2:
    # with a minimum duration (its stored states are checked in test_duration.py)
    accepted = rejected = 0
    for _ in range(10):
        N, K = 4, 7
        lengths = rng.integers(20, 40, size=N) if scale == 1.0 else rng.integers(60, 200, size=N)
        offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        log_lik = scale * rng.standard_normal((offsets[-1], K))
        eta = rng.gamma(1.0, size=(N, K, K))
        features = rng.random((N, K)) < 0.5
        features[:, 0] = True
        order = rng.permutation(N)
        log_u = np.log(rng.random((N, K)))
        lik, shift = forward.scaled_likelihoods(log_lik)
        fast_f, ref_f = features.copy(), features.copy()
        messages = np.empty((offsets[-1], forward.message_width(K, d)))
        fast = forward.shared_flips(
            lik, shift, log_lik, offsets, eta, fast_f, order, log_u, N + 0.5, 1, messages, d
        )
        ref = forward.shared_flips_numpy(log_lik, offsets, eta, ref_f, order, log_u, N + 0.5, 1, d)
        np.testing.assert_array_equal(fast_f, ref_f)
        np.testing.assert_allclose(fast, ref, atol=1e-9)
        assert fast_f.any(axis=1).all() and fast_f[:, 0].all()  # skill 0 below `first`
        for i in range(N if d == 1 else 0):
            rows = slice(offsets[i], offsets[i + 1])
            active = np.flatnonzero(fast_f[i])
            trans = forward.transition_matrix(eta[i], active)
            alpha, _ = forward.forward_filter(np.ascontiguousarray(log_lik[rows][:, active]), trans)
            np.testing.assert_allclose(messages[rows, : active.size], alpha, atol=1e-10)
        changed = fast_f != features
        accepted += int(changed[:, 1:].sum())
        rejected += int((~changed[:, 1:]).sum())
    assert accepted > 0 and rejected > 0


def test_backward_sample_matches_numpy(rng: np.random.Generator) -> None:
    log_lik, _, trans = _random_hmm(rng, 60, 4)
    alpha, _ = forward.forward_filter(log_lik, trans)
    wide = np.hstack([alpha, np.full((60, 2), np.nan)])  # columns beyond K are never read
    for _ in range(5):
        u = rng.random(60)
        expected = forward.backward_sample_numpy(alpha, trans, u)
        np.testing.assert_array_equal(forward.backward_sample(alpha, trans, u), expected)
        np.testing.assert_array_equal(forward.backward_sample(wide, trans, u), expected)


def test_backward_samples_of_all_demos_match_numpy(rng: np.random.Generator) -> None:
    N, K = 3, 5
    offsets = np.array([0, 40, 65, 120], dtype=np.int64)
    log_lik = 3.0 * rng.standard_normal((120, K))
    eta = rng.gamma(1.0, size=(N, K, K))
    features = np.array([[1, 0, 1, 1, 0], [0, 1, 0, 0, 0], [1, 1, 1, 1, 1]], dtype=bool)
    messages = np.full((120, K + 1), np.nan)
    u = rng.random(120)
    expected = []
    for i in range(N):
        rows = slice(offsets[i], offsets[i + 1])
        active = np.flatnonzero(features[i])
        trans = forward.transition_matrix(eta[i], active)
        alpha, _ = forward.forward_filter(np.ascontiguousarray(log_lik[rows][:, active]), trans)
        messages[rows, : active.size] = alpha
        expected.append(active[forward.backward_sample_numpy(alpha, trans, u[rows])])
    z = forward.backward_samples(messages, eta, features, offsets, u)
    np.testing.assert_array_equal(z, np.concatenate(expected))


def test_ffbs_frequencies_match_exact_posterior(rng: np.random.Generator) -> None:
    T, K = 4, 2
    log_lik, _, trans = _random_hmm(rng, T, K)
    log_lik *= 0.3
    paths = list(itertools.product(range(K), repeat=T))
    logp = []
    for path in paths:
        lp = -np.log(K) + log_lik[0, path[0]]
        for t in range(1, T):
            lp += np.log(trans[path[t - 1], path[t]]) + log_lik[t, path[t]]
        logp.append(lp)
    exact = np.exp(np.array(logp) - np.logaddexp.reduce(logp))
    alpha, _ = forward.forward_filter(log_lik, trans)
    n = 20000
    index = {p: i for i, p in enumerate(paths)}
    counts = np.zeros(len(paths))
    u = rng.random((n, T))
    for s in range(n):
        counts[index[tuple(forward.backward_sample(alpha, trans, u[s]))]] += 1
    chi2 = stats.chisquare(counts, n * exact)
    assert chi2.pvalue > 1e-3
