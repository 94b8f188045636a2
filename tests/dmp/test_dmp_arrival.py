"""The goal-reaching phase: a quintic from the state at τ to rest exactly at the goal."""

from __future__ import annotations

import numpy as np
import pytest

from demoskill.dmp import DMP
from demoskill.dmp.arrival import arrival_steps, quintic_samples
from demoskill.exceptions import DMPError

from .demos import reach


def test_quintic_meets_both_ends_and_holds_the_goal_after(rng):
    e0, v0, a0 = rng.normal(size=(3, 4, 2))
    duration = np.array([0.3, 0.5, 1.0, 2.0])
    t = np.array([0.0, *duration, 5.0])
    e, rate, curvature = quintic_samples(e0, v0, a0, duration, t)
    np.testing.assert_allclose(e[0], e0)
    np.testing.assert_allclose(rate[0], v0)
    np.testing.assert_allclose(curvature[0], a0)
    for b in range(4):
        end = 1 + b
        np.testing.assert_allclose(e[end, b], 0.0, atol=1e-12)
        np.testing.assert_allclose(rate[end, b], 0.0, atol=1e-12)
        np.testing.assert_allclose(curvature[end, b], 0.0, atol=1e-10)
    assert np.all(e[-1] == 0.0) and np.all(rate[-1] == 0.0)


def test_quintic_from_rest_is_the_minimum_jerk_profile():
    # From (1, 0, 0): e(t) = 1 - (10 r³ - 15 r⁴ + 6 r⁵), r = t / D (Flash and Hogan 1985).
    t = np.linspace(0.0, 2.0, 9)
    e, rate, _ = quintic_samples(np.ones((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), [2.0], t)
    r = t / 2.0
    np.testing.assert_allclose(e[:, 0, 0], 1 - (10 * r**3 - 15 * r**4 + 6 * r**5), atol=1e-12)
    np.testing.assert_allclose(rate[:, 0, 0], -(30 * r**2 - 60 * r**3 + 30 * r**4) / 2.0)


def test_arrival_steps_are_the_fewest_within_the_peaks(rng):
    e0, v0, a0 = rng.normal(size=(3, 8, 3))
    # As in a plan: its peaks include the state the phase starts from.
    peak_speed = np.linalg.norm(v0, axis=1) * rng.uniform(1.0, 4.0, size=8)
    peak_accel = np.linalg.norm(a0, axis=1) * rng.uniform(1.0, 4.0, size=8)
    dt, cap = 0.1, 100
    steps = arrival_steps(e0, v0, a0, peak_speed, peak_accel, dt, cap)
    fine = np.linspace(0.0, 1.0, 401)

    def excess(b, m):
        d = np.array([m * dt])
        _, rate, curv = quintic_samples(e0[b : b + 1], v0[b : b + 1], a0[b : b + 1], d, fine * d)
        return max(
            np.linalg.norm(rate[:, 0], axis=1).max() / peak_speed[b],
            np.linalg.norm(curv[:, 0], axis=1).max() / peak_accel[b],
        )

    n_feasible = 0
    for b, m in enumerate(steps):
        first = next((k for k in range(1, cap + 1) if excess(b, k) <= 1 + 1e-3), None)
        if first is not None:
            n_feasible += 1
            assert excess(b, m) <= 1 + 1e-3
            # Every count up to 16 is a candidate; above, a geometric grid of them.
            assert m == first if first <= 16 else first <= m <= 1.2 * first
    assert n_feasible >= 6


def test_a_plan_at_rest_at_its_goal_needs_one_step_and_a_still_one_none():
    zero = np.zeros((2, 3))
    assert list(arrival_steps(zero, zero, zero, np.array([1.0, 0.0]), np.ones(2), 0.1, 50)) == [
        1,
        1,
    ]


def test_plan_is_twice_differentiable_through_the_switch_and_ends_at_rest():
    times, positions = reach()
    dmp = DMP().fit(times, positions)
    goal = dmp.goal_ + np.array([0.1, -0.1, 0.05])
    plan = dmp.plan(goal=goal, dt=0.01)
    k = int(np.ceil(dmp.tau_ / 0.01 - 1e-9))  # the switch sample
    spring = dmp.plan(goal=goal, dt=0.01, arrival="spring")
    # Identical up to τ; continuous velocity and acceleration across it: sampled every
    # millisecond, neither jumps by more than its bounded rate allows.
    np.testing.assert_allclose(plan.positions[: k + 1], spring.positions[: k + 1], atol=1e-15)
    fine = dmp.plan(goal=goal, dt=0.001)
    peak_accel = np.linalg.norm(fine.accelerations, axis=1).max()
    assert np.abs(np.diff(fine.velocities, axis=0)).max() <= 1.01 * peak_accel * 0.001
    assert np.abs(np.diff(fine.accelerations, axis=0)).max() <= 0.02 * peak_accel
    np.testing.assert_allclose(plan.positions[-1], goal, atol=1e-15)
    np.testing.assert_allclose(plan.velocities[-1], 0.0, atol=1e-15)
    np.testing.assert_allclose(plan.accelerations[-1], 0.0, atol=1e-12)
    # The quintic stays within the plan's own peak speed and acceleration.
    speed = np.linalg.norm(plan.velocities, axis=1)
    accel = np.linalg.norm(plan.accelerations, axis=1)
    assert speed[k:].max() <= speed[: k + 1].max() * (1 + 1e-6)
    assert accel[k:].max() <= accel[: k + 1].max() * (1 + 1e-3)
    assert plan.duration < 1.3 * dmp.tau_


def test_arrival_does_not_depend_on_units():
    times, positions = reach()
    goal_shift = np.array([0.1, -0.1, 0.05])
    metres = DMP().fit(times, positions)
    millimetres = DMP().fit(times, 1e3 * positions)
    a = metres.plan(goal=metres.goal_ + goal_shift)
    b = millimetres.plan(goal=millimetres.goal_ + 1e3 * goal_shift)
    assert a.n_steps == b.n_steps
    np.testing.assert_allclose(1e3 * a.positions, b.positions, rtol=1e-9, atol=1e-9)


def test_blend_refuses_spring_only_arguments():
    times, positions = reach()
    dmp = DMP().fit(times, positions)
    with pytest.raises(DMPError, match="apply to arrival='spring'"):
        dmp.plan(threshold=0.01)
    with pytest.raises(DMPError, match="apply to arrival='spring'"):
        dmp.plan(max_duration=10.0)
    with pytest.raises(DMPError, match="arrival must be one of"):
        dmp.plan(arrival="teleport")
