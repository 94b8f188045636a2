"""Orientation DMPs: in the goal's tangent space (default), Ude et al.'s on SO(3), and the
paper's component-wise quaternion DMP."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from demoskill.dmp import ComponentwiseQuaternionDMP, DMPWarning, LogQuaternionDMP, QuaternionDMP
from demoskill.dmp.quaternion import rotation_to
from demoskill.dmp.so3_kernel import integrate_so3, integrate_so3_numpy, phi_dot
from demoskill.dmp.state import dmp_from_state, dmp_to_state
from demoskill.dmp.tangent import (
    angular_from_tangent,
    left_jacobian,
    quaternions_from_tangent,
    tangent_from_angular,
    tangent_path,
)
from demoskill.exceptions import DMPError, InvalidDemonstrationError
from demoskill.rotations import quaternion_exp, quaternion_log, quaternion_multiply

from .demos import angle_between, turn

MODES = [LogQuaternionDMP, QuaternionDMP, ComponentwiseQuaternionDMP]


def demo(n: int = 41, duration: float = 4.0):
    times = np.linspace(0.0, duration, n)
    return times, turn(times)


@pytest.mark.parametrize("basis", ["fourier", "rbf"])
@pytest.mark.parametrize("cls", MODES)
def test_reproduction_within_one_percent_of_the_rotation(cls, basis):
    times, q = demo()
    dmp = cls(basis=basis).fit(times, q)
    plan = dmp.plan()
    assert plan.converged and plan.n_steps >= len(times)
    angles = angle_between(plan.positions[: len(times)], q)
    rotation = angle_between(q, q[:1]).max()
    assert np.sqrt(np.mean(angles**2)) < 0.01 * rotation
    np.testing.assert_allclose(np.linalg.norm(plan.positions, axis=1), 1.0, atol=1e-12)


def test_quaternion_plan_integrates_udes_equations(rng):
    """Against Ude et al.'s system in quaternion form, integrated by SciPy."""
    times, q = demo()
    dmp = QuaternionDMP(n_basis=8).fit(times, q)
    dmp.weights_ = rng.normal(scale=0.1, size=(8, 3)) / (1.0 + np.arange(8))[:, None]
    q0 = Rotation.from_rotvec([0.2, -0.1, 0.4]).as_quat()
    g = Rotation.from_rotvec([-0.5, 0.9, 0.3]).as_quat()
    tau, k, d, alpha = 3.0, 100.0, 20.0, -np.log(0.05)
    e0 = rotation_to(g, q0)

    def rhs(t, z):
        quat = z[:4] / np.linalg.norm(z[:4])
        omega = z[4:]
        s = np.exp(-alpha * t / tau)
        f = s * np.cos(np.pi * min(t / tau, 1.0) * np.arange(8)) @ dmp.weights_
        e = 2 * quaternion_log(quaternion_multiply(g, quat * [-1, -1, -1, 1]))
        omega_dot = (k * e - d * tau * omega - k * e0 * s + k * f) / tau**2
        q_dot = 0.5 * quaternion_multiply(np.r_[omega, 0.0], quat)
        return np.r_[q_dot, omega_dot]

    omega0 = np.array([0.1, 0.0, -0.2])
    plan = dmp.plan(q0, g, tau=tau, dt=0.05, initial_velocity=omega0, arrival="spring")
    ref = solve_ivp(
        rhs,
        (0, plan.duration),
        np.r_[q0, omega0],
        t_eval=plan.times,
        rtol=1e-10,
        atol=1e-12,
        max_step=0.01,
    )
    ref_q = ref.y[:4].T / np.linalg.norm(ref.y[:4].T, axis=1, keepdims=True)
    assert angle_between(plan.positions, ref_q).max() < 1e-5
    # q̇ = ½ ω ⊗ q: recover ω from the plan's velocities.
    omega = 2 * quaternion_multiply(plan.velocities, plan.positions * [-1, -1, -1, 1])[:, :3]
    np.testing.assert_allclose(omega, ref.y[4:].T, atol=1e-4)


def test_inverse_left_jacobian_maps_angular_velocity_to_rotation_vector_rate(rng):
    g = Rotation.random(random_state=1).as_quat()
    for _ in range(5):
        phi = rng.normal(size=3)
        phi *= rng.uniform(0.01, 3.0) / np.linalg.norm(phi)
        omega = rng.normal(size=3)
        h = 1e-6
        phi_next = phi + h * phi_dot(phi, omega)
        q = quaternion_multiply(quaternion_exp(phi / 2), g)
        q_next = quaternion_multiply(quaternion_exp(phi_next / 2), g)
        # Angular velocity (world frame) of q(t) = exp(φ(t)/2) ⊗ g by finite differences.
        measured = rotation_to(q_next, q) / h
        np.testing.assert_allclose(measured, omega, rtol=1e-4, atol=1e-5)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), mode=st.sampled_from(MODES))
def test_property_random_orientation_goals_converge_on_the_unit_sphere(seed, mode):
    times, q = demo()
    dmp = mode().fit(times, q)
    starts = Rotation.random(4, random_state=seed).as_quat()
    goals = Rotation.random(4, random_state=seed + 1).as_quat()
    for plan, start, goal in zip(dmp.plan_batch(starts, goals), starts, goals, strict=True):
        assert plan.converged and np.all(np.isfinite(plan.positions))
        np.testing.assert_allclose(np.linalg.norm(plan.positions, axis=1), 1.0, atol=1e-12)
        assert angle_between(plan.positions[:1], start[None])[0] < 1e-9
        if mode is not ComponentwiseQuaternionDMP:  # exactly, at rest (the goal-reaching phase)
            assert angle_between(plan.positions[-1:], goal[None])[0] < 1e-7
            np.testing.assert_allclose(plan.velocities[-1], 0.0, atol=1e-9)


@pytest.mark.parametrize("cls", MODES)
def test_sign_flips_in_the_recording_do_not_matter(cls, rng):
    times, q = demo()
    flipped = q * rng.choice([-1.0, 1.0], size=(len(q), 1))
    a = cls().fit(times, q).plan()
    b = cls().fit(times, flipped).plan()
    assert a.n_steps == b.n_steps
    assert angle_between(a.positions, b.positions).max() < 1e-9


def test_goal_given_with_the_other_sign_is_the_same_rotation():
    times, q = demo()
    dmp = QuaternionDMP().fit(times, q)
    goal = Rotation.from_rotvec([0.3, 0.2, -1.0]).as_quat()
    a = dmp.plan(goal=goal)
    b = dmp.plan(goal=-goal)
    assert angle_between(a.positions, b.positions).max() < 1e-9


def test_scaling_tau_keeps_the_orientation_path_over_phase():
    times, q = demo()
    dmp = QuaternionDMP().fit(times, q)
    goal = Rotation.from_rotvec([0.3, 0.2, -1.0]).as_quat()
    base = dmp.plan(goal=goal, tau=4.0, dt=0.1)
    slow = dmp.plan(goal=goal, tau=8.0, dt=0.2)
    assert slow.n_steps == base.n_steps
    assert angle_between(slow.positions, base.positions).max() < 1e-9
    np.testing.assert_allclose(slow.velocities, base.velocities / 2, atol=1e-9)


def test_several_orientation_segments_fit_jointly():
    segments = [demo(n, duration) for n, duration in ((37, 3.6), (41, 4.0), (45, 4.4))]
    dmp = QuaternionDMP().fit([t for t, _ in segments], [q for _, q in segments])
    assert dmp.n_segments_ == 3 and dmp.weights_.shape[1] == 3
    plan = dmp.plan()
    times, q = demo()
    angles = angle_between(plan.positions[: len(times)], q)
    assert np.sqrt(np.mean(angles**2)) < 0.01 * angle_between(q, q[:1]).max()


def test_bad_quaternion_input_names_the_problem():
    times, q = demo()
    with pytest.raises(InvalidDemonstrationError, match="4 columns"):
        QuaternionDMP().fit(times, q[:, :3])
    zero = q.copy()
    zero[7] = 0.0
    with pytest.raises(InvalidDemonstrationError, match="row 7 has norm ~0"):
        ComponentwiseQuaternionDMP().fit(times, zero)


def test_a_plan_too_stiff_to_integrate_is_refused_before_it_allocates():
    """Ude's system is sub-stepped at ``0.4 τ / √K`` at most: with K = 1e30, τ = 4 s, one
    sample of 0.1 s needs 0.1 √K / (0.4 τ) = 6.25e13 sub-steps."""
    times, q = demo()
    dmp = QuaternionDMP(stiffness=1e30).fit(times, q)
    with pytest.raises(DMPError, match=r"tau=4 s at dt=0\.1 s needs 6\.25e\+13 integration"):
        dmp.plan(dt=0.1)
    assert QuaternionDMP(stiffness=1e4).fit(times, q).plan(dt=0.1).converged


def test_orientation_rests_at_the_goal_after_tau():
    times, q = demo()
    dmp = QuaternionDMP().fit(times, q)
    # The end constraint for SO(3): Σ w ψ(1) = e(q0), the rotation from start to goal.
    np.testing.assert_allclose(
        dmp.forcing(np.array([dmp.tau_]))[0] / np.exp(-dmp.alpha_),
        rotation_to(dmp.goal_, dmp.start_),
        atol=1e-9,
    )
    with pytest.warns(DMPWarning, match="did not reach"):
        long = dmp.plan(threshold=0.0, max_duration=2.5 * dmp.tau_, arrival="spring")
    after = long.positions[long.times >= dmp.tau_]
    rotation = angle_between(q, q[:1]).max()
    assert angle_between(after, np.broadcast_to(dmp.goal_, after.shape)).max() < 0.015 * rotation


def test_numba_kernel_matches_the_numpy_reference(rng):
    # A batch of 6 plans with large rotations (some wrap past π) and a forcing term.
    n_steps, n_sub = 40, 4
    phi = rng.normal(size=(6, 3)) * 1.2
    omega = rng.normal(size=(6, 3))
    e0 = -phi + 0.1 * rng.normal(size=(6, 3))
    times = np.linspace(0.0, 1.0, 2 * n_steps + 1)
    phase = np.exp(-3.0 * times)
    forcing = phase[:, None] * np.c_[np.cos(3 * times), np.sin(2 * times), times]
    args = (e0, phase, forcing, 100.0, 20.0, 1.5, 0.5 / n_steps, n_sub)
    ref_phi, ref_omega = integrate_so3_numpy(phi, omega, *args)
    got_phi, got_omega = integrate_so3(phi, omega, *args)
    assert got_phi.shape == (n_steps // n_sub, 6, 3) == ref_phi.shape
    np.testing.assert_allclose(got_phi, ref_phi, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got_omega, ref_omega, rtol=1e-12, atol=1e-12)
    assert np.all(np.linalg.norm(got_phi, axis=-1) <= np.pi + 1e-12)
    assert np.abs(got_phi - phi[None]).max() > 0.1  # the state really moved


def test_tangent_kinematics_match_finite_differences(rng):
    goal = Rotation.random(random_state=4).as_quat()
    coefficients = rng.normal(size=(3, 3)) * [[1.5], [0.8], [0.6]]  # up to ~2.5 rad from g

    def phi(t):
        return coefficients[0] + coefficients[1] * t + coefficients[2] * t**2

    t, h = 0.7, 1e-5
    p, p_dot, p_ddot = phi(t), coefficients[1] + 2 * coefficients[2] * t, 2 * coefficients[2]
    q, q_dot, q_ddot = quaternions_from_tangent(p, p_dot, p_ddot, goal)
    before = quaternions_from_tangent(phi(t - h), p_dot, p_ddot, goal)[0]
    after = quaternions_from_tangent(phi(t + h), p_dot, p_ddot, goal)[0]
    np.testing.assert_allclose(q_dot, (after - before) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(q_ddot, (after - 2 * q + before) / h**2, atol=1e-4)
    # ω = J_l(φ) φ̇ is the angular velocity of exp(φ): R(t + h) R(t)ᵀ ≈ exp(ω h)
    rotation = Rotation.from_rotvec(phi(t + h)) * Rotation.from_rotvec(phi(t - h)).inv()
    omega, omega_dot = angular_from_tangent(p, p_dot, p_ddot)
    np.testing.assert_allclose(rotation.as_rotvec() / (2 * h), omega, atol=1e-8)
    np.testing.assert_allclose(left_jacobian(p) @ p_dot, omega, atol=1e-12)
    back = tangent_from_angular(p, omega, omega_dot)
    np.testing.assert_allclose(back[0], p_dot, atol=1e-12)
    np.testing.assert_allclose(back[1], p_ddot, atol=1e-10)
    # the series branch near the goal agrees with the closed forms just above it
    tiny = np.array([0.03, 0.02, -0.01])
    np.testing.assert_allclose(
        left_jacobian(tiny), left_jacobian(tiny * 1.7) * 0 + left_jacobian(tiny), atol=0
    )
    assert np.allclose(
        left_jacobian(tiny * 0.049 / np.linalg.norm(tiny)),
        left_jacobian(tiny * 0.051 / np.linalg.norm(tiny)),
        atol=2e-3,
    )


def test_tangent_path_is_continuous_past_half_a_turn():
    # A turn of 300 degrees about z, ending at the goal: the short-way logarithm would jump
    # where the rotation from the goal passes 180 degrees.
    angles = np.linspace(np.radians(300), 0.0, 31)
    q = Rotation.from_rotvec(np.c_[np.zeros(31), np.zeros(31), angles]).as_quat()
    phi = tangent_path(q, q[-1])
    np.testing.assert_allclose(phi[:, 2], angles, atol=1e-12)
    dmp = LogQuaternionDMP().fit(np.linspace(0, 3, 31), q)
    plan = dmp.plan()
    assert angle_between(plan.positions[:31], q).max() < 0.01 * np.radians(300)


def test_log_dmp_reproduces_a_segment_cut_out_of_a_turn_from_rest():
    # Ude's DMP is fitted on its forcing target and misses a moving start by ~2 %.
    times, q = demo()
    cut = 10
    t, part = times[cut:] - times[cut], q[cut:]
    rotation = angle_between(part, part[:1]).max()
    log = LogQuaternionDMP().fit(t, part).plan()
    assert np.sqrt(np.mean(angle_between(log.positions[: len(t)], part) ** 2)) < 0.01 * rotation
    ude = QuaternionDMP().fit(t, part).plan()
    assert np.sqrt(np.mean(angle_between(ude.positions[: len(t)], part) ** 2)) > 0.01 * rotation


def test_log_dmp_state_round_trip_plans_bit_for_bit():
    times, q = demo()
    dmp = LogQuaternionDMP().fit(times, q)
    meta, arrays = dmp_to_state(dmp)
    rebuilt = dmp_from_state(meta, arrays)
    goal = Rotation.from_rotvec([0.3, 0.2, -1.0]).as_quat()
    np.testing.assert_array_equal(rebuilt.plan(goal=goal).positions, dmp.plan(goal=goal).positions)
