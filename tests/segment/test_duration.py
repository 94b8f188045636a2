"""The minimum duration: forward passes and backward draws over (skill, run length) states
against brute force over every mode sequence and against the plain HMM of the expanded chain
(NumPy, logarithms); the free transitions and the collapsed mode probability; the default
rule in seconds."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy import stats
from scipy.special import logsumexp

from demoskill.demo import Demonstration
from demoskill.exceptions import DemoskillError
from demoskill.segment import duration, forward, kernels
from demoskill.segment.densities import log_modes_collapsed
from demoskill.segment.estimator import BPARHMM


def _valid(z, d: int) -> bool:
    runs = [len(list(g)) for _, g in itertools.groupby(z)]
    return all(r >= d for r in runs[:-1])


def _path_log_prob(z, trans, d: int) -> float:
    """log p(z | pi) by the generative rule, written out: free steps only."""
    lp, run = -np.log(trans.shape[0]), 1
    for t in range(len(z) - 1):
        if run >= d:
            lp += np.log(trans[z[t], z[t + 1]])
        elif z[t + 1] != z[t]:
            return -np.inf
        run = run + 1 if z[t + 1] == z[t] else 1
    return lp


def _brute_force(log_lik, trans, d: int):
    T, K = log_lik.shape
    paths, logp = [], []
    for z in itertools.product(range(K), repeat=T):
        lp = _path_log_prob(z, trans, d)
        if np.isfinite(lp):
            paths.append(z)
            logp.append(lp + sum(log_lik[t, z[t]] for t in range(T)))
    return paths, np.array(logp)


def _log_filter(log_lik, trans, d: int) -> np.ndarray:
    """log p(y_1:t, s_t) over the expanded chain's states, never exponentiated."""
    Q, initial = forward.expanded_chain(trans, d)
    with np.errstate(divide="ignore"):
        log_Q = np.log(Q)
        out = np.empty((log_lik.shape[0], Q.shape[0]))
        out[0] = np.log(initial) + np.repeat(log_lik[0], d)
    for t in range(1, log_lik.shape[0]):
        out[t] = logsumexp(out[t - 1][:, None] + log_Q, axis=0) + np.repeat(log_lik[t], d)
    return out


def _random_case(rng, T, K, scale):
    log_lik = scale * rng.standard_normal((T, K))
    eta = rng.gamma(1.0, size=(K, K)) + np.eye(K) * rng.gamma(1.0) * 5.0
    return log_lik, eta, forward.transition_matrix(eta, np.arange(K))


@pytest.mark.parametrize("d", [2, 3, 4])
def test_forward_passes_equal_the_sum_over_all_valid_paths(rng, d) -> None:
    for _ in range(5):
        log_lik, eta, trans = _random_case(rng, 7, 3, 1.0)
        _, logp = _brute_force(log_lik, trans, d)
        exact = logsumexp(logp)
        active = np.arange(3)
        lik, shift = forward.scaled_likelihoods(log_lik)
        msg = np.empty((0, 0))
        assert forward.forward_scaled(lik, shift, log_lik, eta, active, msg, d) == pytest.approx(
            exact, abs=1e-10
        )
        assert forward.forward_log_likelihood(log_lik, eta, active, d) == pytest.approx(
            exact, abs=1e-10
        )
        assert forward.forward_log_likelihood_numpy(log_lik, eta, active, d) == pytest.approx(
            exact, abs=1e-10
        )


@pytest.mark.parametrize("scale", [1.0, 30.0, 300.0, 3000.0])
def test_scaled_pass_keeps_every_path_however_far_the_densities_part(rng, scale) -> None:
    # scale 300: a state e^-700 below another can win a few steps later (an older run may
    # leave when a younger may not); a pass that lets it underflow is off by hundreds of nats
    worst = 0.0
    for _ in range(40):
        T, K, d = int(rng.integers(2, 40)), int(rng.integers(1, 5)), int(rng.integers(2, 7))
        log_lik, eta, trans = _random_case(rng, T, K, scale)
        active = np.arange(K)
        lik, shift = forward.scaled_likelihoods(log_lik)
        messages = np.zeros((T, forward.message_width(K, d)))
        got = forward.scaled_pass(
            lik, shift, log_lik, trans, active, messages, np.empty(0), -np.inf, d
        )
        ref = forward.forward_log_likelihood_numpy(log_lik, eta, active, d)
        worst = max(worst, abs(got - ref) / max(1.0, abs(ref)))
        # the states the backward draw reads, in logarithms, against the exact filtered
        # marginals, each row normalised over those states
        S = K * d
        with np.errstate(divide="ignore"):
            stored = np.log(messages[:, :S]) + messages[:, S:] * (forward._LEVEL * np.log(2.0))
            exact = _log_filter(log_lik, trans, d)
        read = np.zeros((T, S), bool)
        read[:, d - 1 :: d] = True  # every d-step state
        read[:, d - 2 :: d] = True  # and every d - 1-step one
        read[-1] = True  # all at the last step
        for t in range(T):
            if not np.isfinite(exact[t][read[t]]).any():  # early steps: no run that long
                assert not np.isfinite(stored[t][read[t]]).any()
                continue
            mine = stored[t][read[t]] - logsumexp(stored[t][read[t]])
            theirs = exact[t][read[t]] - logsumexp(exact[t][read[t]])
            big = theirs > -50.0
            np.testing.assert_allclose(mine[big], theirs[big], atol=1e-7)
    assert worst < 1e-12


def test_scaled_pass_with_impossible_steps(rng) -> None:
    log_lik, eta, _ = _random_case(rng, 30, 3, 2.0)
    log_lik[rng.random((30, 3)) < 0.3] = -np.inf
    log_lik[:, 0] = np.maximum(log_lik[:, 0], -1.0)  # the path in skill 0 is always possible
    for d in (2, 3, 5):
        ref = forward.forward_log_likelihood_numpy(log_lik, eta, np.arange(3), d)
        assert forward.forward_log_likelihood(log_lik, eta, np.arange(3), d) == pytest.approx(ref)
    log_lik[10, :] = -np.inf  # no path at all
    assert forward.forward_log_likelihood(log_lik, eta, np.arange(3), 3) == -np.inf
    for d in (1, 3):  # the reference too (it gave NaN: -inf minus -inf)
        assert forward.forward_log_likelihood_numpy(log_lik, eta, np.arange(3), d) == -np.inf
        alpha, _ = forward.forward_filter_numpy(
            log_lik, forward.transition_matrix(eta, np.arange(3)), d
        )
        assert np.isfinite(alpha).all()


def _eta2(p_stay: float) -> np.ndarray:
    return np.array([[p_stay, 1.0], [1.0, p_stay]])


@pytest.mark.parametrize(
    "case",
    ["far below its row", "a huge total", "long run, rare stay", "rare stay, far levels"],
)
def test_scaled_pass_at_the_edges_of_the_levels(case) -> None:
    # found by a review of the levelled pass: a density e^-1e300 below its row (its level
    # overflowed), a total of -4e13 nats (below the first zero level), and a skill whose own
    # d-step state is far above the others' (the mass entering it was summed at its level)
    if case == "far below its row":
        log_lik = np.full((8, 3), -200.0)
        log_lik[:, 2] = 0.0
        log_lik[3, 0] = -1e300
        eta, active, d = np.array([[3.0, 1, 1], [1, 3, 1], [1, 1, 3]]), [0, 1], 2
    elif case == "a huge total":
        log_lik, eta, active, d = np.array([[-4e13, 0.0]]), _eta2(3.0), [0], 2
    elif case == "long run, rare stay":
        log_lik = np.zeros((260, 2))
        log_lik[0, 1] = -800.0
        log_lik[130:, 1] = -3000.0
        eta, active, d = _eta2(1e-3), [0, 1], 130
    else:
        log_lik = np.array([[820, -774], [-1133, -340], [-411, -1935], [455, -2393]], float)
        eta, active, d = _eta2(1e-200), [0, 1], 2
    active = np.array(active)
    ref = forward.forward_log_likelihood_numpy(log_lik, eta, active, d)
    got = forward.forward_log_likelihood(log_lik, eta, active, d)
    assert got == pytest.approx(ref, rel=1e-12)


def test_bounded_pass_with_a_minimum_duration_decides_as_the_full_pass(rng) -> None:
    stopped = 0
    for _ in range(30):
        log_lik, _, trans = _random_case(rng, 150, 4, 5.0)
        lik, shift = forward.scaled_likelihoods(log_lik)
        active, none = np.arange(4), np.empty((0, 0))
        full = forward.scaled_pass(
            lik, shift, log_lik, trans, active, none, np.empty(0), -np.inf, 4
        )
        bound = forward.largest_log_density(log_lik, active)
        for threshold in (full - 1.0, full - 1e-6, full + 1e-6, full + 50.0):
            got = forward.scaled_pass(lik, shift, log_lik, trans, active, none, bound, threshold, 4)
            if full >= threshold:
                assert got == full  # never stopped when it can reach the threshold
            else:
                assert got == -np.inf or got == full
                stopped += got == -np.inf
    assert stopped > 0  # the bound does stop passes that cannot reach it


@pytest.mark.parametrize("d", [2, 3])
def test_backward_draws_follow_the_exact_posterior_over_valid_paths(rng, d) -> None:
    T, K = 6, 3
    log_lik, eta, trans = _random_case(rng, T, K, 0.7)
    paths, logp = _brute_force(log_lik, trans, d)
    exact = np.exp(logp - logsumexp(logp))
    lik, shift = forward.scaled_likelihoods(log_lik)
    messages = np.empty((T, forward.message_width(K, d)))
    forward.forward_scaled(lik, shift, log_lik, eta, np.arange(K), messages, d)
    index = {p: i for i, p in enumerate(paths)}
    counts = np.zeros(len(paths))
    n = 20000
    u = rng.random((n, T))
    for s in range(n):
        z = tuple(int(v) for v in forward.backward_sample(messages, trans, u[s], d))
        assert z in index, f"a draw with a run shorter than {d}: {z}"
        counts[index[z]] += 1
    assert stats.chisquare(counts, n * exact).pvalue > 1e-3


def test_backward_draw_matches_the_numpy_reference(rng) -> None:
    for d in (2, 4):
        log_lik, eta, trans = _random_case(rng, 80, 4, 3.0)
        lik, shift = forward.scaled_likelihoods(log_lik)
        messages = np.empty((80, forward.message_width(4, d)))
        forward.forward_scaled(lik, shift, log_lik, eta, np.arange(4), messages, d)
        alpha, _ = forward.forward_filter_numpy(log_lik, trans, d)
        full = np.hstack([alpha, np.zeros_like(alpha)])  # every state, level 0
        for _ in range(5):
            u = rng.random(80)
            z = forward.backward_sample(messages, trans, u, d)
            np.testing.assert_array_equal(z, forward.backward_sample_numpy(full, trans, u, d))
            assert _valid(z.tolist(), d)


def test_free_steps_and_run_check(rng) -> None:
    z = np.array([0, 0, 0, 1, 1, 2, 2, 2, 2, 0], dtype=np.int64)
    offsets = np.array([0, 4, 10], dtype=np.int64)
    # demo 0: 0 0 0 1 (d = 2: free at runs >= 2); demo 1: 1 2 2 2 2 0
    expected = [False, True, True, False, False, False, True, True, True, False]
    np.testing.assert_array_equal(duration.free_steps(z, offsets, 2), expected)
    for _ in range(20):
        zz = rng.integers(0, 3, size=30).astype(np.int64)
        zz = np.repeat(zz, rng.integers(1, 4, size=30))[:40]
        cut = np.sort(rng.choice(np.arange(1, zz.size), 2, replace=False))
        off = np.array([0, *cut, zz.size], dtype=np.int64)
        for d in (1, 2, 3):
            np.testing.assert_array_equal(
                duration.free_steps(zz, off, d), duration.free_steps_numpy(zz, off, d)
            )
            for r0, r1 in itertools.pairwise(off):
                part = zz[r0:r1]
                assert duration.runs_long_enough(part, d) == _valid(part.tolist(), d)


def test_collapsed_modes_probability_with_a_minimum_duration(rng) -> None:
    # the kernel and the NumPy reference agree, -inf for short runs, and over every z of a
    # demo the probabilities sum to one (alpha, kappa fixed)
    active = np.array([0, 2, 3], dtype=np.int64)
    for d in (1, 2, 3):
        total = -np.inf
        for z in itertools.product(active.tolist(), repeat=6):
            z = np.array(z, dtype=np.int64)
            a = kernels.log_modes_collapsed(z, active, 4, 0.7, 3.0, d)
            b = log_modes_collapsed(z, active, 4, 0.7, 3.0, d)
            assert a == pytest.approx(b, abs=1e-12) or a == b == -np.inf
            assert np.isfinite(a) == _valid(z.tolist(), d)
            total = np.logaddexp(total, a)
        assert total == pytest.approx(0.0, abs=1e-10)


def _demo(rate: float, seconds: float = 4.0) -> Demonstration:
    t = np.arange(0.0, seconds, 1.0 / rate)
    return Demonstration(t, np.c_[np.sin(t), np.cos(t)], ("a", "b"), name=f"{rate} Hz")


def test_default_minimum_duration_is_the_smoothing_window_in_any_rate() -> None:
    for rate, steps in ((10.0, 5), (30.0, 15), (100.0, 50), (4.0, 2)):
        assert duration.min_duration_steps([_demo(rate), _demo(rate)]) == steps
        assert duration.steps_of_duration(duration.MIN_DURATION_S, rate) == steps
    assert duration.min_duration_steps([np.zeros((20, 2))]) == 1  # arrays carry no times
    assert duration.min_duration_steps([_demo(10.0)], 0.0) == 1
    assert duration.min_duration_steps([_demo(10.0), _demo(10.0), _demo(30.0)]) == 5  # median
    assert duration.steps_of_duration(0.25, 10.0) == 3  # halves round up, not to even
    assert duration.steps_of_duration(0.5, 15.0) == 8


def test_estimator_uses_and_records_the_minimum_duration(rng) -> None:
    demos = [_demo(10.0, 6.0), _demo(10.0, 5.0)]
    model = BPARHMM(n_chains=1, n_iter=3, random_state=0, n_jobs=1).fit(demos)
    assert model.min_duration_ == 5 and model.settings_.min_duration == 5
    assert model.segmentation_.settings["min_duration"] == 5
    for seg in model.segmentation_.demos:
        assert _valid(seg.labels.tolist(), 5)
    arrays = [rng.standard_normal((40, 2)).cumsum(axis=0) for _ in range(2)]
    assert BPARHMM(n_chains=1, n_iter=2, random_state=0, n_jobs=1).fit(arrays).min_duration_ == 1
    assert BPARHMM.paper().min_duration == 1
    for bad in (0, -2, 2.5, True, "3"):
        with pytest.raises(DemoskillError, match="min_duration"):
            BPARHMM(min_duration=bad).check_settings()
        with pytest.raises(DemoskillError, match="min_duration"):  # fit refuses it as well
            BPARHMM(n_chains=1, n_iter=1, n_jobs=1, min_duration=bad).fit(demos)
