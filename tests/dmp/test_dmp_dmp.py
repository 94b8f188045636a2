"""The paper's DMP: reproduction, generalisation, time scaling, multi-segment fitting, errors."""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from demoskill.dmp import DMP, MIN_SEGMENT_ROWS, DMPWarning, Trajectory, min_segment_rows
from demoskill.exceptions import DMPError, InvalidDemonstrationError, NotFittedError

from .demos import reach, rest_to_rest


def relative_rmse(plan: Trajectory, positions: np.ndarray) -> np.ndarray:
    """RMSE per dimension over the demonstration's samples, as a fraction of its range."""
    n = len(positions)
    assert plan.n_steps >= n
    err = np.sqrt(np.mean((plan.positions[:n] - positions) ** 2, axis=0))
    return err / np.ptp(positions, axis=0)


@pytest.mark.parametrize("method", ["trajectory", "forcing"])
@pytest.mark.parametrize("basis", ["fourier", "rbf"])
def test_reproduction_within_one_percent_of_the_range(basis, method):
    times, positions = reach()
    dmp = DMP(basis=basis, fit_method=method).fit(times, positions)
    plan = dmp.plan()
    assert plan.converged
    np.testing.assert_allclose(plan.times[: len(times)], times, atol=1e-12)
    assert np.all(relative_rmse(plan, positions) < 0.01)
    assert dmp.tau_ == pytest.approx(4.0)
    assert dmp.dt_ == pytest.approx(0.1)
    # start_ and goal_ are the smoothed end samples: the raw ones up to the filter's error.
    np.testing.assert_allclose(dmp.start_, positions[0], atol=1e-5)
    np.testing.assert_allclose(dmp.goal_, positions[-1], atol=1e-5)


@pytest.mark.parametrize("basis", ["fourier", "rbf"])
def test_plan_integrates_the_papers_equations(basis, rng):
    """Against the paper's eqs. 1–3 in (x, v) form, integrated by SciPy with f written out."""
    times, positions = reach()
    dmp = DMP(basis=basis, n_basis=12, stiffness=150.0, damping=20.0).fit(times, positions)
    # Random weights, smaller for faster basis functions as in fitted DMPs.
    dmp.weights_ = rng.normal(scale=0.2, size=(12, 3)) / (1.0 + np.arange(12))[:, None]
    start, goal, tau = dmp.start_ + 0.05, dmp.goal_ - 0.1, 3.0
    xdot0 = np.array([0.1, -0.2, 0.05])
    k, d, alpha = 150.0, 20.0, -np.log(0.05)

    def forcing(t):
        s = np.exp(-alpha * t / tau)
        u = min(t / tau, 1.0)
        if basis == "fourier":
            psi = np.cos(np.pi * u * np.arange(12))
        else:
            c = np.exp(-alpha * np.linspace(0, 1, 12))
            h = 1.0 / np.append(np.diff(c), np.diff(c)[-1]) ** 2
            act = np.exp(-h * (np.exp(-alpha * u) - c) ** 2)
            psi = act / act.sum()
        return s * psi @ dmp.weights_

    def rhs(t, z):
        x, v = z[:3], z[3:]
        s = np.exp(-alpha * t / tau)
        v_dot = (k * (goal - x) - d * v - k * (goal - start) * s + k * forcing(t)) / tau
        return np.r_[v / tau, v_dot]

    # The paper's rule (no goal-reaching phase): eqs. 1-3 throughout the plan.
    plan = dmp.plan(start, goal, tau=tau, dt=0.05, initial_velocity=xdot0, arrival="spring")
    ref = solve_ivp(
        rhs,
        (0, plan.duration),
        np.r_[start, tau * xdot0],
        t_eval=plan.times,
        rtol=1e-10,
        atol=1e-12,
        max_step=0.005,
    )
    # Movements of ~0.3 m; the input's first-order hold is the only approximation.
    np.testing.assert_allclose(plan.positions, ref.y[:3].T, atol=2e-5)
    np.testing.assert_allclose(plan.velocities, ref.y[3:].T / tau, atol=2e-4)
    np.testing.assert_allclose(plan.velocities[0], xdot0)


def smooth_demos(min_samples: int) -> st.SearchStrategy:
    return st.tuples(
        st.integers(min_value=min_samples, max_value=80),  # samples
        st.floats(min_value=0.5, max_value=10.0),  # duration, s
        st.integers(min_value=1, max_value=3),  # dimensions
        st.integers(min_value=0, max_value=2**31 - 1),  # coefficients
    )


smooth_demo = smooth_demos(20)


def make_demo(spec):
    """A rest-to-rest movement with two bumps (up to 2 cycles per duration), ``n`` samples."""
    n, duration, dims, seed = spec
    rng = np.random.default_rng(seed)
    times = np.linspace(0.0, duration, n)
    amplitude = rng.choice([-1, 1], size=dims) * rng.uniform(0.05, 1.0, size=dims)
    bumps = rng.uniform(-0.3, 0.3, size=(2, dims))
    return times, rest_to_rest(times, rng.normal(size=dims), amplitude, bumps)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(spec=smooth_demo, basis=st.sampled_from(["fourier", "rbf"]))
def test_property_reproduction_of_random_smooth_demonstrations(spec, basis):
    times, positions = make_demo(spec)
    plan = DMP(basis=basis).fit(times, positions).plan()
    assert np.all(relative_rmse(plan, positions) < 0.01)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(spec=smooth_demos(40), basis=st.sampled_from(["fourier", "rbf"]))
def test_property_reproduction_with_the_papers_forcing_fit(spec, basis):
    """Eq. 4 needs accelerations of the data: here at least 20 samples per cycle."""
    times, positions = make_demo(spec)
    plan = DMP(basis=basis, fit_method="forcing").fit(times, positions).plan()
    assert np.all(relative_rmse(plan, positions) < 0.01)


@settings(max_examples=15, deadline=None)
@given(spec=smooth_demos(54))
def test_property_reproduction_from_a_moving_start(spec):
    """A segment cut out of a longer movement starts with a velocity."""
    times, positions = make_demo(spec)
    cut = len(times) // 4
    times, positions = times[cut:] - times[cut], positions[cut:]
    # The trajectory fit reproduces it from rest (how a robot starts a segment) ...
    assert np.all(relative_rmse(DMP().fit(times, positions).plan(), positions) < 0.01)
    # ... the paper's forcing fit when given the demonstrated initial velocity.
    dmp = DMP(fit_method="forcing").fit(times, positions)
    plan = dmp.plan(initial_velocity=dmp.initial_velocity_)
    assert np.all(relative_rmse(plan, positions) < 0.01)


@settings(max_examples=20, deadline=None)
@given(spec=smooth_demo, seed=st.integers(0, 2**31 - 1))
def test_property_random_goals_converge_without_diverging(spec, seed):
    times, positions = make_demo(spec)
    dmp = DMP().fit(times, positions)
    rng = np.random.default_rng(seed)
    span = np.ptp(positions, axis=0)
    starts = dmp.start_ + rng.uniform(-2, 2, size=(8, dmp.n_dims_)) * span
    goals = dmp.goal_ + rng.uniform(-2, 2, size=(8, dmp.n_dims_)) * span
    plans = dmp.plan_batch(starts, goals)
    bound = 3 * (np.abs(positions).max() + 4 * span.max()) + 1.0
    for plan, start, goal in zip(plans, starts, goals, strict=True):
        assert plan.converged
        assert plan.times[-1] >= dmp.tau_ - 1e-9
        extent = max(np.linalg.norm(span), np.linalg.norm(goal - start))
        threshold = 0.01 * extent + 1e-9 * (1 + np.abs(goal))  # the same in every dimension
        assert np.all(np.abs(plan.positions[-1] - goal) <= threshold)
        assert np.all(np.isfinite(plan.positions)) and np.abs(plan.positions).max() < bound


def test_batch_plans_equal_single_plans(rng):
    times, positions = reach()
    dmp = DMP().fit(times, positions)
    goals = dmp.goal_ + rng.normal(scale=0.1, size=(4, 3))
    batch = dmp.plan_batch(goals=goals)
    for plan, goal in zip(batch, goals, strict=True):
        single = dmp.plan(goal=goal)
        assert single.n_steps == plan.n_steps
        np.testing.assert_allclose(single.positions, plan.positions, atol=1e-12)


def test_scaling_tau_changes_speed_but_not_the_path_over_phase():
    times, positions = reach()
    dmp = DMP().fit(times, positions)
    goal = dmp.goal_ + np.array([0.1, -0.05, 0.02])
    base = dmp.plan(goal=goal, tau=4.0, dt=0.1)
    slow = dmp.plan(goal=goal, tau=8.0, dt=0.2)  # same phase at every sample
    fast = dmp.plan(goal=goal, tau=2.0, dt=0.05)
    for other, factor in ((slow, 2.0), (fast, 0.5)):
        assert other.n_steps == base.n_steps
        np.testing.assert_allclose(other.times, factor * base.times, atol=1e-12)
        np.testing.assert_allclose(other.positions, base.positions, atol=1e-9)
        np.testing.assert_allclose(other.velocities, base.velocities / factor, atol=1e-8)
        np.testing.assert_allclose(other.accelerations, base.accelerations / factor**2, atol=1e-6)


def test_translating_start_and_goal_translates_the_plan():
    times, positions = reach()
    dmp = DMP().fit(times, positions)
    start, goal = dmp.start_ + np.array([0.0, 0.1, 0.0]), dmp.goal_ + np.array([0.2, 0.0, -0.1])
    shift = np.array([1.5, -0.7, 0.3])
    a = dmp.plan(start, goal)
    b = dmp.plan(start + shift, goal + shift)
    assert a.n_steps == b.n_steps
    np.testing.assert_allclose(b.positions, a.positions + shift, atol=1e-9)
    np.testing.assert_allclose(b.velocities, a.velocities, atol=1e-9)


@pytest.mark.parametrize("method", ["trajectory", "forcing"])
def test_three_noisy_demonstrations_beat_any_single_one(seed, method):
    rng = np.random.default_rng(seed)
    bumps = np.array([[0.0, 0.03, 0.08], [0.02, -0.01, 0.0]])
    start, amplitude = np.array([0.4, -0.1, 0.2]), np.array([0.2, 0.3, -0.1])

    def movement(duration):
        t = np.linspace(0.0, duration, round(duration * 10) + 1)
        return t, rest_to_rest(t, start, amplitude, bumps)

    true_t, true_x = movement(4.0)
    demos = []
    for duration in (3.6, 4.0, 4.4):  # different speeds: fitted time-normalised
        t, x = movement(duration)
        demos.append((t, x + rng.normal(scale=0.003, size=x.shape)))

    def error(dmp):
        plan = dmp.plan(true_x[0], true_x[-1], tau=4.0, dt=0.1)
        return float(np.sqrt(np.mean((plan.positions[: len(true_t)] - true_x) ** 2)))

    def fitted(*data):
        return DMP(n_basis=15, fit_method=method).fit(*data)

    joint_dmp = fitted([t for t, _ in demos], [x for _, x in demos])
    joint = error(joint_dmp)
    singles = [error(fitted(t, x)) for t, x in demos]
    assert joint < min(singles)
    assert joint_dmp.n_segments_ == 3 and joint_dmp.tau_ == pytest.approx(4.0)


def test_spring_arrival_stops_at_the_threshold_after_tau_and_respects_the_cap():
    times, positions = reach()
    dmp = DMP().fit(times, positions)
    far = dmp.plan(goal=dmp.goal_ + 1.0, arrival="spring")
    assert far.converged and far.duration >= dmp.tau_
    with pytest.warns(DMPWarning, match="did not reach the goal"):
        capped = dmp.plan(goal=dmp.goal_ + 1.0, max_duration=2.0, arrival="spring")
    assert not capped.converged and capped.duration == pytest.approx(2.0)
    # Near the end the distance to the goal decays with the phase s, not with the spring.
    tight = dmp.plan(
        goal=dmp.goal_ + 1.0, threshold=1e-5, max_duration=8 * dmp.tau_, arrival="spring"
    )
    assert tight.converged and tight.duration > far.duration
    assert np.all(np.abs(tight.positions[-1] - (dmp.goal_ + 1.0)) <= 1e-5)
    assert np.any(np.abs(tight.positions[-2] - (dmp.goal_ + 1.0)) > 1e-5)  # the first such


def test_weights_are_settable_and_change_the_plan(rng):
    times, positions = reach()
    dmp = DMP(n_basis=10).fit(times, positions)
    assert dmp.weights_.shape == (10, 3)
    before = dmp.plan()
    dmp.weights_ = np.zeros((10, 3))
    after = dmp.plan()
    assert not np.allclose(before.positions[:10], after.positions[:10])
    np.testing.assert_allclose(dmp.forcing(np.linspace(0, 4, 5)), 0.0)
    with pytest.raises(DMPError, match=r"shape \(10, 3\)"):
        dmp.weights_ = np.zeros((9, 3))


def test_same_input_gives_the_same_plan():
    times, positions = reach()
    a = DMP(basis="rbf").fit(times, positions).plan(goal=[0.5, 0.3, 0.1])
    b = DMP(basis="rbf").fit(times, positions).plan(goal=[0.5, 0.3, 0.1])
    assert np.array_equal(a.positions, b.positions)


def test_settings_are_stored_unchanged_and_checked_in_fit():
    dmp = DMP(n_basis=-3, basis="wavelet")
    assert dmp.n_basis == -3 and dmp.basis == "wavelet"
    times, positions = reach()
    with pytest.raises(DMPError, match="n_basis"):
        dmp.fit(times, positions)
    for kwargs, name in (
        ({"basis": "wavelet"}, "basis"),
        ({"stiffness": -1.0}, "stiffness"),
        ({"convergence": 1.0}, "convergence"),
        ({"damping": float("nan")}, "damping"),
        ({"regularization": -1.0}, "regularization"),
        ({"fit_method": "magic"}, "fit_method"),
    ):
        with pytest.raises(DMPError, match=name):
            DMP(**kwargs).fit(times, positions)


def test_bad_demonstrations_and_plan_arguments_raise_clear_errors():
    times, positions = reach()
    with pytest.raises(NotFittedError):
        DMP().plan()
    with pytest.raises(InvalidDemonstrationError, match="41 time stamps for 40 rows"):
        DMP().fit(times, positions[:-1])
    bad = times.copy()
    bad[5] = bad[4]
    with pytest.raises(InvalidDemonstrationError, match="strictly increase; row 5"):
        DMP().fit(bad, positions)
    with pytest.raises(InvalidDemonstrationError, match="segment 1"):
        DMP().fit([times, times], [positions, positions[:, :2]])
    with pytest.raises(InvalidDemonstrationError, match="finite"):
        DMP().fit(times, np.where(times[:, None] > 2, np.nan, positions))
    dmp = DMP().fit(times, positions)
    with pytest.raises(DMPError, match="3 values per point"):
        dmp.plan(goal=[1.0, 2.0])
    with pytest.raises(DMPError, match="tau"):
        dmp.plan(tau=-1.0)
    with pytest.raises(DMPError, match="threshold"):
        dmp.plan(threshold=[0.1, 0.1])
    with pytest.raises(DMPError, match="batch sizes differ"):
        dmp.plan_batch(np.zeros((2, 3)), np.zeros((3, 3)))
    with pytest.raises(DMPError, match=r"dt=1e-09 s is too small for tau=4 s"):
        dmp.plan(dt=1e-9)  # would need 4e9 samples: refused, not allocated
    # sub-steps of one sample, too: 32 per period of the fastest basis function (substeps)
    n_sub = math.ceil(0.1 / (1e-6 / (16 * max(dmp.n_basis_, 4))))
    with pytest.raises(DMPError, match=re.escape(f"tau=1e-06 s at dt=0.1 s needs {n_sub:.3g} in")):
        dmp.plan_batch(np.zeros((2, 3)), tau=1e-6, dt=0.1)
    quick = dmp.plan(tau=1e-3, dt=0.1)  # a thousand times fewer: planned, to the goal
    np.testing.assert_allclose(quick.positions[-1], dmp.goal_, atol=1e-12)


def test_a_short_segment_warns_once_at_fit_by_name_and_never_at_plan():
    times, positions = reach()
    rows = MIN_SEGMENT_ROWS - 1
    with pytest.warns(DMPWarning) as caught:
        short = DMP().fit(times[:rows], positions[:rows], name="demo3 segment 4")
    assert len(caught) == 1
    message = str(caught[0].message)
    assert message.startswith(f"demo3 segment 4: {rows} rows ({(rows - 1) / 10:.3g} s)")
    assert "merge it into a neighbouring segment, or record faster" in message
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        DMP().fit(times[:MIN_SEGMENT_ROWS], positions[:MIN_SEGMENT_ROWS])  # long enough
        for _ in range(3):
            short.plan(goal=short.goal_ + 0.01)  # the plans of a short segment are silent
        DMP().fit(times, positions).plan(tau=0.2)  # and so is a fast plan of a long one
    with pytest.warns(DMPWarning, match=r"1 of 2 segments have too few rows \(1: 3\)"):
        DMP().fit([times, times[:3]], [positions, positions[:3]])
    assert min_segment_rows() == MIN_SEGMENT_ROWS


def test_goal_equal_to_start_is_harmless_in_the_papers_form_and_warned_with_scaling():
    times = np.linspace(0, 3, 31)
    u = times / 3
    positions = np.c_[np.sin(np.pi * u) ** 2 * 0.2, 0.3 * (10 * u**3 - 15 * u**4 + 6 * u**5)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        plain = DMP().fit(times, positions)
        # The lift in dimension 0 (which ends where it starts) is kept and translates.
        moved = plain.plan(goal=plain.goal_ + np.array([0.1, 0.0]))
    assert moved.positions[:, 0].max() > 0.15
    with pytest.warns(DMPWarning, match=r"dimensions \[0\] end where they start"):
        scaled = DMP(amplitude_scaling=True).fit(times, positions)
    assert scaled.scaled_.tolist() == [False, True]
    stretched = scaled.plan(goal=scaled.start_ + np.array([0.0, 0.6]))
    plain_stretched = plain.plan(goal=plain.start_ + np.array([0.0, 0.6]))
    # Amplitude scaling doubles the forcing of the moving dimension; dimension 0 is unscaled.
    assert not np.allclose(stretched.positions[:31, 1], plain_stretched.positions[:31, 1])
    np.testing.assert_allclose(
        stretched.positions[:31, 0], plain_stretched.positions[:31, 0], atol=1e-9
    )
    with pytest.warns(DMPWarning, match="mirrors"):
        scaled.plan(goal=scaled.start_ + np.array([0.0, -0.3]))


def test_amplitude_scaling_scales_the_shape_exactly():
    times, positions = reach()
    dmp = DMP(amplitude_scaling=True).fit(times, positions)
    start = dmp.start_
    goal = start + 2.0 * (dmp.goal_ - start)
    plan = dmp.plan(start, goal)
    # x - x0 doubles at every time: the whole system is linear in (x - x0, g - x0, f), and so
    # is the goal-reaching phase (same number of steps: the plan's peaks double too).
    reference = dmp.plan()
    assert plan.n_steps == reference.n_steps
    n = plan.n_steps
    np.testing.assert_allclose(
        plan.positions[:n] - start, 2.0 * (reference.positions[:n] - start), atol=1e-12
    )


def test_trajectory_round_trips_through_a_dict():
    times, positions = reach()
    plan = DMP().fit(times, positions).plan()
    back = Trajectory.from_dict(plan.to_dict())
    assert np.array_equal(back.positions, plan.positions)
    assert back.converged == plan.converged and back.n_steps == plan.n_steps


@pytest.mark.parametrize("method", ["trajectory", "forcing"])
def test_no_drift_away_from_the_goal_after_tau(method):
    """The end constraint Σ w ψ(1) = g - x0 leaves the system at rest at the goal after τ."""
    times, positions = reach()
    dmp = DMP(fit_method=method).fit(times, positions)
    np.testing.assert_allclose(
        dmp.forcing(np.array([dmp.tau_])) / np.exp(-dmp.alpha_),
        dmp.goal_ - dmp.start_[None],
        atol=1e-9,
    )
    with pytest.warns(DMPWarning, match="did not reach"):
        long = dmp.plan(threshold=0.0, max_duration=2.5 * dmp.tau_, arrival="spring")
    after = long.positions[long.times >= dmp.tau_]
    # About 1 % of the range at most (without the constraint: 4-5 % for this demonstration).
    assert np.max(np.abs(after - dmp.goal_) / np.ptp(positions, axis=0)) < 0.015
