"""The pure functions under the DMP: bases, derivatives, exact integration, least squares."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from scipy.signal import savgol_filter

from demoskill.dmp import DMP
from demoskill.dmp.bases import basis_matrix, fourier_basis, rbf_basis, rbf_centres_widths
from demoskill.dmp.derivatives import smoothed_derivatives, uniform_resample
from demoskill.dmp.dmp import _LeastSquares
from demoskill.dmp.linear import (
    expm_small,
    forcing_target,
    fourier_responses,
    free_response,
    integrate_linear,
    solve_weights,
    step_matrices,
)

from .demos import reach


def test_fourier_basis_is_the_cosine_series_clamped_to_the_movement():
    u = np.array([-0.5, 0.0, 0.25, 1.0, 1.7])
    got = fourier_basis(u, 4)
    clamped = np.array([0.0, 0.0, 0.25, 1.0, 1.0])
    expected = np.cos(np.pi * clamped[:, None] * np.arange(4))
    np.testing.assert_allclose(got, expected, atol=1e-15)
    assert got[2, 2] == pytest.approx(0.0, abs=1e-15)  # cos(2 π / 4)


def test_rbf_basis_is_normalised_and_peaks_at_its_centres():
    alpha = -np.log(0.05)
    centres, widths = rbf_centres_widths(6, alpha)
    np.testing.assert_allclose(centres, np.exp(-alpha * np.linspace(0, 1, 6)))
    assert np.all(widths > 0)
    u = np.linspace(0, 1, 6)  # the centres in scaled time
    values = rbf_basis(u, 6, alpha)
    np.testing.assert_allclose(values.sum(axis=1), 1.0)
    assert np.array_equal(np.argmax(values, axis=1), np.arange(6))
    np.testing.assert_allclose(basis_matrix("rbf", u, 6, alpha), values)


def test_savgol_derivatives_are_exact_for_cubics_including_the_ends():
    times = np.linspace(0.0, 2.0, 21)
    x = np.c_[1 + 2 * times - times**2 + 0.5 * times**3, -(times**3)]
    der = smoothed_derivatives(times, x, window=7)
    np.testing.assert_allclose(der.positions, x, atol=1e-12)
    np.testing.assert_allclose(der.velocities[:, 0], 2 - 2 * times + 1.5 * times**2, atol=1e-10)
    np.testing.assert_allclose(der.accelerations[:, 1], -6 * times, atol=1e-9)


def test_savgol_matches_scipy_interp_mode_on_noise(rng):
    times = np.arange(30) * 0.1
    x = rng.normal(size=(30, 3))
    der = smoothed_derivatives(times, x, window=9)
    for k, got in enumerate([der.positions, der.velocities, der.accelerations]):
        ref = savgol_filter(x, 9, 3, deriv=k, delta=0.1, axis=0, mode="interp")
        np.testing.assert_allclose(got, ref, atol=1e-9)


def test_non_uniform_times_are_resampled_to_a_uniform_grid():
    times = np.array([0.0, 0.1, 0.25, 0.3, 0.42, 0.5, 0.61, 0.7])
    x = np.sin(times)[:, None]
    grid, values = uniform_resample(times, x)
    np.testing.assert_allclose(np.diff(grid), (0.7 / 7))
    np.testing.assert_allclose(values[:, 0], np.sin(grid), atol=2e-4)
    same_t, same_x = uniform_resample(np.arange(5.0), np.ones((5, 1)))
    assert np.array_equal(same_t, np.arange(5.0)) and np.array_equal(same_x, np.ones((5, 1)))


def test_two_samples_fall_back_to_differences():
    der = smoothed_derivatives(np.array([0.0, 0.5]), np.array([[0.0], [1.0]]))
    np.testing.assert_allclose(der.velocities, 2.0)
    np.testing.assert_allclose(der.accelerations, 0.0)


@pytest.mark.parametrize("scale", [0.01, 1.0, 40.0])
def test_expm_small_matches_scipy(rng, scale):
    m = rng.normal(size=(4, 4)) * scale
    np.testing.assert_allclose(expm_small(m), expm(m), rtol=1e-10, atol=1e-12)


def test_exact_integration_matches_a_high_precision_ode_solver():
    k, d, tau, h = 100.0, 20.0, 2.0, 0.01
    t = np.arange(0.0, 3.0 + 1e-9, h)

    def drive(tt):
        return np.array([np.sin(3 * tt), 2 * np.cos(tt)])

    x, xd = integrate_linear(
        *step_matrices(k, d, tau, h),
        h,
        np.array([0.5, -1.0]),
        np.array([0.3, 0.0]),
        drive(t).T,
    )

    def rhs(tt, z):
        return np.r_[z[2:], -k / tau**2 * z[:2] - d / tau * z[2:] + drive(tt)]

    ref = solve_ivp(rhs, (0, 3), [0.5, -1, 0.3, 0], t_eval=t, rtol=1e-11, atol=1e-12)
    # First-order hold of a smooth input: error O(h²), far below anything a robot notices.
    np.testing.assert_allclose(x, ref.y[:2].T, atol=2e-5)
    np.testing.assert_allclose(xd, ref.y[2:].T, atol=5e-5)


def test_forcing_target_vanishes_for_a_movement_of_the_unforced_system():
    # Integrate the system with f = 0 finely; its own target must then be ~0 (eq. 4 inverts eq. 1).
    k, d, tau = 100.0, 20.0, 1.5
    alpha = -np.log(0.05)
    t = np.linspace(0, tau, 3001)
    s = np.exp(-alpha * t / tau)
    x0, g = 0.2, 1.0
    u = k / tau**2 * (g - (g - x0) * s)
    x, xd = integrate_linear(
        *step_matrices(k, d, tau, t[1]), t[1], np.array([x0]), np.array([0.0]), u[:, None]
    )
    xdd = -k / tau**2 * x - d / tau * xd + u[:, None]
    # g in eq. 4 is the demonstration's last sample, which the unforced system has not reached.
    target = forcing_target(tau, k, d, s, x, xd, xdd)
    np.testing.assert_allclose(target, (g - x[-1]) * (1 - s[:, None]), atol=1e-9)


def test_ridge_solution_recovers_exact_weights_and_shrinks_with_penalty(rng):
    design = rng.normal(size=(50, 6))
    weights = rng.normal(size=(6, 2))
    targets = design @ weights
    np.testing.assert_allclose(solve_weights(design, targets, 0.0), weights, atol=1e-10)
    shrunk = solve_weights(design, targets, 10.0)
    assert np.linalg.norm(shrunk) < 0.5 * np.linalg.norm(weights)
    assert np.all(solve_weights(np.zeros((5, 3)), np.ones((5, 2)), 1e-8) == 0.0)


def test_constrained_least_squares_equals_the_kkt_solution(rng):
    design = rng.normal(size=(30, 7))
    targets = rng.normal(size=(30, 2))
    b = rng.normal(size=7)
    a = np.array([0.4, -1.3])
    weights = solve_weights(design, targets, 0.0, constraint=(b, a))
    # Lagrange: [AᵀA b; bᵀ 0] [W; λ] = [AᵀF; a]
    kkt = np.block([[design.T @ design, b[:, None]], [b[None, :], np.zeros((1, 1))]])
    reference = np.linalg.solve(kkt, np.vstack([design.T @ targets, a[None]]))[:7]
    np.testing.assert_allclose(weights, reference, atol=1e-10)
    np.testing.assert_allclose(b @ weights, a, atol=1e-12)


def test_constrained_least_squares_interpolates_a_rank_deficient_design(rng):
    # More unknowns than rows (one basis function per sample): the constraint still holds
    # exactly and the rows are matched exactly (the former Gram-matrix update did neither).
    design = rng.normal(size=(6, 8))
    targets = rng.normal(size=(6, 3))
    b = np.cos(np.pi * np.arange(8))
    weights = solve_weights(design, targets, 0.0, constraint=(b, np.ones(3)))
    np.testing.assert_allclose(design @ weights, targets, atol=1e-9)
    np.testing.assert_allclose(b @ weights, 1.0, atol=1e-12)


def test_closed_form_responses_match_an_ode_solver():
    k, d, alpha = 100.0, 20.0, -np.log(0.05)
    u = np.linspace(0.0, 1.0, 21)
    responses = fourier_responses(u, 5, k, d, alpha)
    for i in (0, 4):

        def rhs(t, z, i=i):
            return [z[1], -k * z[0] - d * z[1] + k * np.exp(-alpha * t) * np.cos(i * np.pi * t)]

        ref = solve_ivp(rhs, (0, 1), [0.0, 0.0], t_eval=u, rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(responses[:, i], ref.y[0], atol=1e-9)
    x0, goal = np.array([0.2, -1.0]), np.array([1.0, 0.5])
    free = free_response(u, x0, goal, k, 12.0, alpha)  # under-damped: complex poles

    def rhs_free(t, z):
        x, v = z[:2], z[2:]
        return np.r_[v, k * (goal - (goal - x0) * np.exp(-alpha * t) - x) - 12.0 * v]

    ref = solve_ivp(rhs_free, (0, 1), np.r_[x0, 0, 0], t_eval=u, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(free, ref.y[:2].T, atol=1e-9)


def test_one_qr_gives_the_residual_of_every_basis_size():
    times, positions = reach()
    dmp = DMP(n_basis=8).fit(times, positions)
    der = dmp._derivatives(times, positions)
    problem = _LeastSquares(dmp, [der])
    nested = problem._nested_residuals(len(times))
    for n_basis in (1, 2, 5, 12, 30, 41):
        design, target, end = problem.rows(n_basis)
        np.testing.assert_allclose(end, np.cos(np.pi * np.arange(n_basis)), atol=1e-12)
        weights = solve_weights(design, target, 0.0, constraint=(end, problem.end_value))
        solved = np.sqrt(np.mean(np.sum((design @ weights - target) ** 2, axis=1)))
        assert nested(n_basis) == pytest.approx(solved, rel=1e-6, abs=1e-12)


def test_default_basis_is_the_smallest_within_the_fit_tolerance():
    times, positions = reach()
    dmp = DMP().fit(times, positions)
    der = dmp._derivatives(times, positions)
    problem = _LeastSquares(dmp, [der])
    residual = problem._nested_residuals(len(times))
    bound = dmp.fit_tolerance * np.linalg.norm(np.ptp(positions, axis=0))
    n = dmp.n_basis_
    assert residual(n) <= bound < residual(n - 1)
    # and the plan reproduces the samples within that bound (the plan's own integrator)
    plan = dmp.plan()
    error = plan.positions[: len(times)] - positions
    assert np.sqrt(np.mean(np.sum(error**2, axis=1))) <= 1.05 * bound
