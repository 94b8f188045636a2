"""The paper's discrete DMP over several dimensions with one shared phase.

Niekum et al. (2012), section II-B:

.. math::

    \\tau \\dot v = K (g - x) - D v - K (g - x_0) s + K f(s), \\qquad \\tau \\dot x = v, \\qquad
    \\tau \\dot s = -\\alpha s, \\qquad f(s) = s \\sum_i w_i \\psi_i

``α = -ln(1 - convergence)`` and ``τ`` is the demonstration's duration ``T``, so the phase has
decayed to ``1 - convergence`` (5 % by default, "95 % convergence") at ``t = T``. The weights
solve a regularised linear least-squares problem: the paper's ``f(s(t_k)) ≈ f_target(t_k)``
(eq. 4), or the plan's positions against the demonstration's (``fit_method="trajectory"``), with
the exact constraint ``Σ w ψ(1) = g - x0`` that keeps the plan at the goal after ``τ``; by default
with the fewest Fourier functions that reproduce the demonstration within ``fit_tolerance``.
A plan integrates the system up to ``τ`` and then arrives at rest exactly at its goal
(:mod:`demoskill.dmp.arrival`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from demoskill.dmp import linear
from demoskill.dmp._validate import (
    as_points,
    as_segments,
    broadcast_rows,
    check_settings,
    positive,
    thresholds,
)
from demoskill.dmp.bases import basis_matrix
from demoskill.dmp.degenerate import degenerate_amplitudes, warn, warn_short_segments
from demoskill.dmp.derivatives import Derivatives, smoothed_derivatives, uniform_resample
from demoskill.dmp.linear import single_threaded
from demoskill.dmp.rollout import ARRIVALS, check_substeps, run_to_goal, run_until_converged
from demoskill.dmp.trajectory import Trajectory
from demoskill.exceptions import DMPError, NotFittedError

#: Relative goal threshold: a plan has arrived when every dimension is within this fraction of
#: the movement's extent (the norm over dimensions of the demonstration's range, or the
#: start-to-goal distance if larger) of its goal; see :meth:`DMP._default_thresholds`.
THRESHOLD_FRACTION = 0.01
#: Default ``fit_tolerance``: the basis is the smallest that reproduces the demonstration within
#: this fraction of its range (RMS); measured in ``docs/dmp.md``.
FIT_TOLERANCE = 0.002
#: How the weights are fitted (see :class:`DMP`).
FIT_METHODS = ("forcing", "trajectory")
#: Default hard cap on a plan's length, in multiples of τ.
MAX_DURATION_FACTOR = 3.0


def alpha_from_convergence(convergence: float) -> float:
    """``α`` such that ``s(T) = 1 - convergence`` when ``τ = T``."""
    return -math.log(1.0 - convergence)


class DMP:
    """A discrete Dynamic Movement Primitive (Niekum et al. 2012) for ``d`` dimensions.

    Parameters
    ----------
    n_basis : int, optional
        Number of basis functions per dimension. Default: the fewest that reproduce the
        demonstration within ``fit_tolerance`` (at most one per sample of the longest segment;
        ``docs/dmp.md``, "Defaults").
    basis : {"fourier", "rbf"}
        The univariate Fourier basis ``cos(i π t/τ)`` (the paper) or normalised Gaussian radial
        basis functions in the phase.
    stiffness : float
        K. Default 100 (Niekum's PR2 value).
    damping : float, optional
        D; default critical damping ``2 √K``.
    convergence : float
        Phase decay reached at the end of the demonstration, ``s(T) = 1 - convergence``; 0.95 in
        the paper, 0.99 in Niekum's ROS code.
    regularization : float
        Ridge penalty relative to the largest squared singular value of the design matrix
        (only for the conditioning: 1e-6 already costs mocap6 segments up to 2 % of their
        range).
    smoothing_window : int, optional
        Savitzky–Golay window (samples) for the derivatives; default about 1/15 of the segment.
    amplitude_scaling : bool
        False (the paper's form): the forcing term is added unscaled, so a new start and goal
        translate and stretch the attractor but keep the demonstrated shape. True: the forcing
        term of each dimension is also multiplied by ``(g - x0) / (g_demo - x0_demo)``
        (Ijspeert et al. 2013 style), which collapses where the demonstration's goal equals its
        start; such dimensions are left unscaled with a :class:`DMPWarning`.
    fit_method : {"trajectory", "forcing"}
        ``"forcing"`` (the paper): regress ``f`` on ``f_target`` of eq. 4, computed from smoothed
        derivatives; reproduces best when planned with ``initial_velocity=initial_velocity_``.
        ``"trajectory"`` (default): the plan from rest is linear in the weights, so regress the
        recorded samples themselves on the integrated responses of the basis functions. Same
        model, same linear least squares, but no second derivatives of the data: segments cut
        out of a moving demonstration are reproduced from rest (on mocap6: 0.2 % of the range
        at worst, against 37 % for the forcing fit; see ``docs/dmp.md``).
    fit_tolerance : float
        The default basis reproduces the demonstration within this fraction of its extent (RMS
        of the error's norm over the samples, relative to the norm of the per-dimension ranges);
        default :data:`FIT_TOLERANCE` (0.2 %), chosen in ``docs/dmp.md``.

    Attributes
    ----------
    weights_ : (n_basis_, n_dims_) forcing-term weights; settable (e.g. for policy improvement).
    start_, goal_ : (n_dims_,) mean start and goal of the demonstrations.
    tau_ : float, seconds (mean demonstration duration).
    duration_ : float, seconds; equals ``tau_`` because ``α`` absorbs the convergence level.
    alpha_ : float. damping_ : float (the D used). n_basis_ : int. n_dims_ : int.
    dt_ : float, median sample period of the demonstrations.
    range_ : (n_dims_,) largest peak-to-peak range over the demonstrations.
    initial_velocity_ : (n_dims_,) mean demonstrated velocity at the start (units/s).
    n_samples_ : int, samples in the longest segment. n_segments_ : int.
    amplitude_ : (n_dims_,) ``goal_ - start_``; scaled_ : (n_dims_,) bool, dimensions whose
        forcing term is amplitude-scaled (all False unless ``amplitude_scaling``).
    fit_residual_ : (n_dims_,) RMS residual of the least-squares fit (forcing units for
        ``"forcing"``, position units for ``"trajectory"``).

    Notes
    -----
    For the trajectory fit ``start_`` and ``goal_`` are the first and last recorded samples;
    for the forcing fit their Savitzky–Golay smoothed values (consistent with the derivatives).
    After ``τ`` the basis holds its end value (see :mod:`demoskill.dmp.bases`) and the weights
    satisfy ``Σ w ψ(1) = g - x0`` exactly, so the attractor is the goal itself; ``plan`` then
    ends with the goal-reaching phase of :mod:`demoskill.dmp.arrival` (or, with
    ``arrival="spring"``, the paper's stopping rule).
    """

    def __init__(
        self,
        n_basis: int | None = None,
        basis: str = "fourier",
        stiffness: float = 100.0,
        damping: float | None = None,
        convergence: float = 0.95,
        regularization: float = 1e-10,
        smoothing_window: int | None = None,
        amplitude_scaling: bool = False,
        fit_method: str = "trajectory",
        fit_tolerance: float = FIT_TOLERANCE,
    ) -> None:
        self.n_basis = n_basis
        self.basis = basis
        self.stiffness = stiffness
        self.damping = damping
        self.convergence = convergence
        self.regularization = regularization
        self.smoothing_window = smoothing_window
        self.amplitude_scaling = amplitude_scaling
        self.fit_method = fit_method
        self.fit_tolerance = fit_tolerance

    # ------------------------------------------------------------------ fitting

    def fit(self, times: Any, positions: Any, name: str | None = None) -> DMP:
        """Learn the weights from one segment or from several segments of one skill.

        Parameters
        ----------
        times : (n,) seconds, or a list of such arrays (one per segment).
        positions : (n, d), or a list of such arrays. Several segments are time-normalised
            (each by its own duration, start and goal) and solved as one least-squares problem.
        name : what the segment is called (e.g. ``"demo3 segment 4"``), for the one warning a
            fit may give (a segment shorter than :data:`MIN_SEGMENT_ROWS` rows).

        Returns
        -------
        self
        """
        return self._fit(times, positions, name, check_short=True)

    def _fit(self, times: Any, positions: Any, name: str | None, check_short: bool) -> DMP:
        owner = type(self).__name__
        self._check_settings()
        segments = as_segments(times, positions, owner)
        if check_short:
            warn_short_segments([t for t, _ in segments], name, owner)
        self._fit_derivatives([self._derivatives(t, x) for t, x in segments], name)
        return self

    def _check_settings(self) -> None:
        owner = type(self).__name__
        check_settings(
            owner,
            self.n_basis,
            self.basis,
            self.stiffness,
            self.damping,
            self.convergence,
            self.regularization,
        )
        if not (np.isfinite(self.fit_tolerance) and self.fit_tolerance > 0):
            raise DMPError(
                f"{owner}: fit_tolerance must be a finite number > 0; got {self.fit_tolerance!r}"
            )
        self._fit_method()

    def _derivatives(self, times: np.ndarray, positions: np.ndarray) -> Derivatives:
        """Smoothed derivatives; for the trajectory fit with the samples themselves as positions.

        The trajectory fit needs no derivatives of the data (only the initial velocity), so it
        reproduces the recorded samples, not a smoothed copy of them; the paper's forcing fit
        needs positions consistent with its derivatives.
        """
        der = smoothed_derivatives(times, positions, self.smoothing_window)
        if self._fit_method() == "trajectory":
            _, samples = uniform_resample(np.asarray(times, float), np.asarray(positions, float))
            der = der._replace(positions=samples)
        return der

    def _fit_derivatives(self, segments: list[Derivatives], name: str | None = None) -> None:
        """Fit from prepared segments (shared with the orientation DMPs through ``_targets``)."""
        self.alpha_ = alpha_from_convergence(self.convergence)
        self.damping_ = (
            2.0 * math.sqrt(self.stiffness) if self.damping is None else float(self.damping)
        )
        self.n_samples_ = max(len(d.times) for d in segments)
        self.n_segments_ = len(segments)
        durations = np.array([d.times[-1] for d in segments])
        self.tau_ = float(np.mean(durations))
        self.duration_ = self.tau_
        self.dt_ = float(np.median(np.concatenate([np.diff(d.times) for d in segments])))
        self._set_endpoints(segments, name)
        problem = _LeastSquares(self, segments)
        self.n_basis_ = int(self.n_basis) if self.n_basis is not None else problem.smallest()
        self._weights, residual = problem.solve(self.n_basis_)
        self.fit_residual_ = np.sqrt(np.mean(residual**2, axis=0))

    def _fit_scale(self) -> float:
        """The length the fit tolerance is a fraction of: the norm of the demonstrated range."""
        return float(np.linalg.norm(self.range_))

    def _fit_method(self) -> str:
        if self.fit_method not in FIT_METHODS:
            raise DMPError(
                f"{type(self).__name__}: fit_method must be one of {FIT_METHODS}; "
                f"got {self.fit_method!r}"
            )
        return self.fit_method

    def _forcing_rows(self, der: Derivatives, n_basis: int) -> tuple[np.ndarray, np.ndarray]:
        """Design ``s ψ(u)`` and targets ``f_target`` (eq. 4) at the samples of one segment."""
        tau = der.times[-1]
        u = der.times / tau
        s = np.exp(-self.alpha_ * u)
        design = s[:, None] * basis_matrix(self.basis, u, n_basis, self.alpha_)
        return design, self._targets(tau, s, der)

    def _trajectory_rows(self, der: Derivatives, n_basis: int) -> tuple[np.ndarray, np.ndarray]:
        """Responses of the plan from rest to each basis function, and the residual positions.

        With start and goal fixed, the plan is ``x(t) = x_free(t) + Σ_i R_i(t) w_i`` where
        ``x_free`` is the plan with ``f = 0`` and ``R_i`` the response to ``K/τ² s ψ_i``. For
        the Fourier basis both are closed forms (:func:`linear.fourier_responses`,
        :func:`linear.free_response`: exact, where the plan's integrator is exact to O(h²),
        about 1e-4 of a response); for RBFs they come from the plan's own integrator.
        """
        if self.basis == "fourier":
            u = der.times / der.times[-1]
            constants = (self.stiffness, self.damping_, self.alpha_)
            free = linear.free_response(u, der.positions[0], der.positions[-1], *constants)
            return linear.fourier_responses(u, n_basis, *constants), der.positions - free
        tau = der.times[-1]
        step = der.times[1]
        n_sub = substeps(step, tau, n_basis)
        h = step / n_sub
        fine = h * np.arange((len(der.times) - 1) * n_sub + 1)
        s = np.exp(-self.alpha_ * fine / tau)
        psi = basis_matrix(self.basis, fine / tau, n_basis, self.alpha_)
        gain = self.stiffness / tau**2
        matrices = linear.step_matrices(self.stiffness, self.damping_, tau, h)
        x0, goal = der.positions[0], der.positions[-1]
        # One filter run: the N basis responses (from rest at 0) and the f = 0 plan (from x0).
        inputs = np.concatenate(
            [gain * s[:, None] * psi, gain * (goal - (goal - x0) * s[:, None])], 1
        )
        start = np.concatenate([np.zeros(n_basis), x0])
        x, _ = linear.integrate_linear(
            *matrices, h, start, np.zeros_like(start), inputs, velocities=False
        )
        x = x[::n_sub]
        return x[:, :n_basis], der.positions - x[:, n_basis:]

    def _set_endpoints(self, segments: list[Derivatives], name: str | None = None) -> None:
        self.start_ = np.mean([d.positions[0] for d in segments], axis=0)
        self.goal_ = np.mean([d.positions[-1] for d in segments], axis=0)
        self.n_dims_ = int(self.start_.shape[0])
        self.range_ = np.max([np.ptp(d.positions, axis=0) for d in segments], axis=0)
        self.initial_velocity_ = np.mean([d.velocities[0] for d in segments], axis=0)
        self.amplitude_ = self.goal_ - self.start_
        self.scaled_ = np.zeros(self.n_dims_, dtype=bool)
        if self.amplitude_scaling:
            flat = degenerate_amplitudes(self.amplitude_, self.range_)
            if np.any(flat):
                warn(
                    f"{name or 'a segment'}: dimensions {np.flatnonzero(flat).tolist()} end "
                    f"where they start "
                    f"(|g - x0| = {np.abs(self.amplitude_[flat]).tolist()}): (g - x0) amplitude "
                    f"scaling would collapse them, so their forcing term is used unscaled"
                )
            self.scaled_ = ~flat

    def _segment_amplitudes(self, segments: list[Derivatives]) -> list[np.ndarray]:
        return [d.positions[-1] - d.positions[0] for d in segments]

    def _end_forcing(self, segments: list[Derivatives]) -> np.ndarray:
        """``Σ w ψ(1)`` that keeps the plan at rest at the goal after τ: ``g - x0``."""
        return self.amplitude_.copy()

    def _scale(self, amplitude: np.ndarray) -> np.ndarray:
        """Factor mapping a movement of ``amplitude`` to the reference amplitude (fit side)."""
        ratio = np.ones(self.n_dims_)
        ok = self.scaled_ & ~degenerate_amplitudes(amplitude, self.range_)
        ok &= np.sign(amplitude) == np.sign(self.amplitude_)
        ratio[ok] = self.amplitude_[ok] / amplitude[ok]
        return ratio

    def _targets(self, tau: float, phase: np.ndarray, der: Derivatives) -> np.ndarray:
        return linear.forcing_target(
            tau,
            self.stiffness,
            self.damping_,
            phase,
            der.positions,
            der.velocities,
            der.accelerations,
        )

    @property
    def weights_(self) -> np.ndarray:
        """Forcing-term weights ``(n_basis_, n_dims_)``."""
        self._check_fitted()
        return self._weights

    @weights_.setter
    def weights_(self, value: Any) -> None:
        self._check_fitted()
        value = np.array(value, dtype=float)
        if value.shape != self._weights.shape or not np.all(np.isfinite(value)):
            raise DMPError(
                f"{type(self).__name__}.weights_ must be finite with shape "
                f"{self._weights.shape}; got shape {value.shape}"
            )
        self._weights = value

    def _check_fitted(self) -> None:
        if not hasattr(self, "_weights"):
            raise NotFittedError(f"this {type(self).__name__} is not fitted yet: call fit first")

    # ------------------------------------------------------------------ planning

    def forcing(self, times: np.ndarray, tau: float | None = None) -> np.ndarray:
        """The learned forcing term ``f(s(t))`` ``(m, n_dims_)`` at ``times`` (seconds)."""
        self._check_fitted()
        tau = self.tau_ if tau is None else float(tau)
        u = np.asarray(times, dtype=float) / tau
        s = np.exp(-self.alpha_ * u)
        return s[:, None] * (
            basis_matrix(self.basis, u, self.n_basis_, self.alpha_) @ self._weights
        )

    def plan(
        self,
        start: Any = None,
        goal: Any = None,
        tau: float | None = None,
        dt: float | None = None,
        threshold: Any = None,
        max_duration: float | None = None,
        initial_velocity: Any = None,
        arrival: str = "blend",
    ) -> Trajectory:
        """Integrate the DMP from ``start`` to ``goal``.

        Parameters
        ----------
        start, goal : (n_dims_,), default the demonstration's.
        tau : seconds, default ``tau_``; a smaller τ runs faster along the same path.
        dt : output sample period (seconds), default the demonstration's ``dt_``; the
            integration sub-steps internally and is exact for the linear system.
        threshold : ``arrival="spring"`` only: scalar or (n_dims_,) allowed final distance to
            the goal per dimension; default 1 % of the movement's extent (see
            :meth:`_default_thresholds`).
        max_duration : ``arrival="spring"`` only: hard cap in seconds, default ``3 τ``.
        initial_velocity : (n_dims_,) ``ẋ(0)`` in units per second, default zero (at rest);
            internally ``v0 = τ ẋ0``.
        arrival : ``"blend"`` (default): from the first sample with ``t >= τ`` a quintic
            takes the plan to rest exactly at the goal, in the fewest steps that keep its speed
            and acceleration within the plan's own (:mod:`demoskill.dmp.arrival`).
            ``"spring"``: the paper's rule, integrate until every dimension is within
            ``threshold`` of the goal after ``τ``.

        Returns
        -------
        Trajectory
            Samples from ``t = 0``; with ``"blend"`` the last one is the goal with zero velocity
            and acceleration.
        """
        for value, what in ((start, "start"), (goal, "goal"), (initial_velocity, "velocity")):
            if value is not None and np.ndim(value) != 1:
                raise DMPError(f"plan: {what} must be one point (n_dims,); use plan_batch")
        return self.plan_batch(
            start, goal, tau, dt, threshold, max_duration, initial_velocity, arrival
        )[0]

    def plan_batch(
        self,
        starts: Any = None,
        goals: Any = None,
        tau: float | None = None,
        dt: float | None = None,
        threshold: Any = None,
        max_duration: float | None = None,
        initial_velocities: Any = None,
        arrival: str = "blend",
    ) -> list[Trajectory]:
        """:meth:`plan` for many starts and/or goals at once, integrated as one array.

        ``starts`` and ``goals`` are ``(B, n_dims_)`` (or one point, broadcast); returns B
        trajectories, each ending at its own goal.
        """
        check_arrival(arrival, threshold, max_duration)
        rollout, tau, dt, max_duration = self._prepare(
            starts, goals, tau, dt, threshold, max_duration, initial_velocities
        )
        if arrival == "blend":
            return run_to_goal([rollout], tau, dt)
        return run_until_converged([rollout], tau, dt, max_duration)

    def _prepare(
        self,
        starts: Any,
        goals: Any,
        tau: Any,
        dt: Any,
        threshold: Any,
        max_duration: Any,
        initial_velocities: Any,
    ) -> tuple[Any, float, float, float]:
        self._check_fitted()
        x0, g, xd0 = broadcast_rows(
            [
                as_points(starts, self.start_, None, "start"),
                as_points(goals, self.goal_, None, "goal"),
                as_points(initial_velocities, np.zeros(self.n_dims_), None, "initial_velocity"),
            ],
            ["start", "goal", "initial_velocity"],
        )
        tau = positive(tau, self.tau_, "tau")
        dt = positive(dt, self.dt_, "dt")
        max_duration = positive(max_duration, MAX_DURATION_FACTOR * tau, "max_duration")
        rollout = self._rollout(x0, g, xd0, tau, dt)
        # The rollout's own start and goal (the component-wise quaternion DMP flips signs).
        rollout.thresholds = thresholds(
            threshold, self._default_thresholds(rollout.x0, rollout.goal)
        )
        return rollout, tau, dt, max_duration

    def _default_thresholds(self, x0: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Isotropic default: ``c · max(‖range_‖, ‖g - x0‖)`` in every dimension, ``(B, d)``.

        ``c`` is :data:`THRESHOLD_FRACTION`; ``‖range_‖`` the norm over the dimensions of the
        demonstrations' ranges (the segment's extent). A dimension that barely moves shares the
        others' scale, so the plan does not wait for the spring's exponential tail in it.
        """
        extent = movement_extent(self.range_, x0, g)
        return THRESHOLD_FRACTION * extent[:, None] + 1e-9 * (1.0 + np.abs(g))

    def _plan_scale(self, x0: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Per-plan amplitude factor ``(B, d)`` of the forcing term (ones in the paper's form)."""
        ratio = np.ones_like(x0)
        if not np.any(self.scaled_):
            return ratio
        cols = self.scaled_
        ratio[:, cols] = (g - x0)[:, cols] / self.amplitude_[cols]
        if np.any(ratio[:, cols] < 0):
            warn(
                "a planned goal lies on the other side of the start than in the demonstration; "
                "amplitude scaling mirrors the demonstrated shape there"
            )
        return ratio

    def _rollout(
        self, x0: np.ndarray, g: np.ndarray, xd0: np.ndarray, tau: float, dt: float
    ) -> LinearRollout:
        return LinearRollout(self, x0, g, xd0, tau, dt, self._plan_scale(x0, g))


def check_arrival(arrival: str, *spring_only: Any) -> None:
    """An error for an unknown ``arrival`` or for spring-only arguments with ``"blend"``."""
    if arrival not in ARRIVALS:
        raise DMPError(f"plan: arrival must be one of {ARRIVALS}; got {arrival!r}")
    if arrival == "blend" and any(value is not None for value in spring_only):
        raise DMPError(
            "plan: thresholds and max_duration apply to arrival='spring' (the paper's stopping "
            "rule); arrival='blend' ends exactly at the goal"
        )


class _LeastSquares:
    """The weights' least-squares problem of one fit, for any number of basis functions.

    The rows of every segment (basis responses for the trajectory fit, ``s ψ`` for the forcing
    fit) and their targets, scaled to the reference amplitude, with the exact end constraint
    ``Σ w ψ(1) = g - x0``: after ``τ`` the forcing term then cancels the ``-(g - x0) s`` term,
    so the attractor is the goal itself (the plan does not drift away from it while the phase
    fades, and the goal-reaching phase starts from a state at rest there when the
    demonstration ended at rest).
    """

    def __init__(self, dmp: DMP, segments: list[Derivatives]) -> None:
        self.dmp, self.segments = dmp, segments
        self.amplitudes = dmp._segment_amplitudes(segments)
        self.end_value = dmp._end_forcing(segments)
        self.trajectory = dmp._fit_method() == "trajectory"
        self.largest = max(len(d.times) for d in segments)

    def rows(self, n_basis: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Design ``(m, n_basis)``, targets ``(m, d)`` and end-constraint row ``(n_basis,)``."""
        dmp = self.dmp
        rows, targets = [], []
        for der, amplitude in zip(self.segments, self.amplitudes, strict=True):
            if self.trajectory:
                design, target = dmp._trajectory_rows(der, n_basis)
            else:
                design, target = dmp._forcing_rows(der, n_basis)
            rows.append(design)
            targets.append(target * dmp._scale(amplitude)[None, :])
        end = basis_matrix(dmp.basis, np.ones(1), n_basis, dmp.alpha_)[0]
        return np.concatenate(rows), np.concatenate(targets), end

    def solve(self, n_basis: int) -> tuple[np.ndarray, np.ndarray]:
        """Weights ``(n_basis, d)`` and residuals ``(m, d)`` of the fit with ``n_basis``."""
        design, target, end = self.rows(n_basis)
        with single_threaded():
            weights = linear.solve_weights(
                design, target, self.dmp.regularization, constraint=(end, self.end_value)
            )
        return weights, design @ weights - target

    def smallest(self) -> int:
        """The fewest basis functions whose fit is within ``fit_tolerance`` of the data.

        Within tolerance means a residual (RMS of its norm over the samples) of at most
        ``fit_tolerance`` times the norm of the demonstrated range, in excess of what the most
        basis functions (one per sample of the longest segment) leave: for one segment that is
        nothing (they interpolate it), for several segments their disagreement. Through the
        forcing term's unit gain at rest this bounds the reproduction error of both fits.
        """
        n_max = self.largest
        scale = self.dmp._fit_scale()
        bound = self.dmp.fit_tolerance * scale + 1e-12 * (1.0 + scale)
        residuals = self._nested_residuals(n_max) if self.dmp.basis == "fourier" else self._residual
        floor = 0.0 if len(self.segments) == 1 else residuals(n_max)

        def good(n: int) -> bool:
            return math.sqrt(max(residuals(n) ** 2 - floor**2, 0.0)) <= bound

        # Doubling from 4, then bisection: the residual falls as functions are added.
        low, high = 0, min(4, n_max)  # low: not good (or 0), high: good
        while not good(high):
            if high >= n_max:
                return n_max
            low, high = high, min(2 * high, n_max)
        while high - low > 1:
            middle = (low + high) // 2
            if good(middle):
                high = middle
            else:
                low = middle
        return high

    def _residual(self, n_basis: int) -> float:
        """RMS over the rows of the residual's Euclidean norm, by solving with ``n_basis``."""
        _, r = self.solve(n_basis)
        return float(np.sqrt(np.mean(np.sum(r**2, axis=1))))

    def _nested_residuals(self, n_max: int) -> Any:
        """Residuals of every leading subset of the Fourier basis from one QR decomposition.

        The Fourier functions are nested (``N`` of them are the first ``N`` of ``n_max``) and
        ``ψ_0(1) = 1``, so the end constraint eliminates ``w_0``: the columns
        ``A_i - A_0 ψ_i(1)`` for ``i >= 1`` are nested too, and the least-squares residual of
        the first ``N - 1`` of them is what the QR factorisation leaves of the target outside
        the span of its first ``N - 1`` orthonormal columns (columns that add no rank add
        nothing). Without regularisation, which only matters for the conditioning.
        """
        design, target, end = self.rows(n_max)
        reduced = design[:, 1:] - design[:, :1] * (end[1:] / end[0])[None, :]
        rest = target - design[:, :1] * (self.end_value / end[0])[None, :]
        with single_threaded():
            q, r = np.linalg.qr(reduced)
        diagonal = np.abs(np.diag(r))
        coefficients = q.T @ rest
        coefficients[diagonal <= 1e-10 * max(float(diagonal.max(initial=0.0)), 1e-300)] = 0.0
        outside = float(np.sum((rest - q @ coefficients) ** 2))
        # What the first j columns leave: what no column explains plus what columns j.. do
        # (sums of positive terms from the end: no cancellation).
        tail = np.cumsum(np.sum(coefficients**2, axis=1)[::-1])[::-1]
        remaining = outside + np.concatenate([tail, [0.0]])
        rms = np.sqrt(remaining / rest.shape[0])

        def residual(n_basis: int) -> float:
            return float(rms[min(n_basis, n_max) - 1])

        return residual


def movement_extent(range_: np.ndarray, x0: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Spatial extent ``(B,)`` of a plan: ``max(‖range_‖, ‖g - x0‖)`` (norms over dimensions).

    Parameters
    ----------
    range_ : (d,) peak-to-peak range of the demonstrations per dimension.
    x0, g : (B, d) starts and goals of the plans.
    """
    return np.maximum(np.linalg.norm(range_), np.linalg.norm(g - x0, axis=1))


def substeps(dt: float, tau: float, n_basis: int) -> int:
    """Sub-steps per output step: about 32 per period of the fastest Fourier basis function.

    The homogeneous system is integrated exactly; only the first-order hold of the input is
    approximate, with an error O(h²).
    """
    return max(1, math.ceil(dt / (tau / (16.0 * max(n_basis, 4))) - 1e-9))


class LinearRollout:
    """A batch of plans of one :class:`DMP`, integrated exactly (see :mod:`.linear`)."""

    def __init__(
        self,
        dmp: DMP,
        x0: np.ndarray,
        goal: np.ndarray,
        xdot0: np.ndarray,
        tau: float,
        dt: float,
        scale: np.ndarray,
    ) -> None:
        self.dmp, self.x0, self.goal, self.tau, self.dt, self.scale = dmp, x0, goal, tau, dt, scale
        self.n_sub = substeps(dt, tau, dmp.n_basis_)
        check_substeps(self.n_sub, x0.shape[0], tau, dt)
        self.step = dt / self.n_sub
        self.matrices = linear.step_matrices(dmp.stiffness, dmp.damping_, tau, self.step)
        self.x, self.xdot, self.k = x0.copy(), xdot0.copy(), 0
        self.xddot = np.zeros_like(x0)
        self.thresholds = np.zeros_like(x0)
        self.peak_speed = np.zeros(x0.shape[0])
        self.peak_acceleration = np.zeros(x0.shape[0])

    def _track(self, xdot: np.ndarray, xddot: np.ndarray) -> None:
        """Running maxima of ``‖ẋ‖`` and ``‖ẍ‖`` over samples ``(..., B, d)``."""
        speed = np.linalg.norm(xdot, axis=-1).reshape(-1, xdot.shape[-2]).max(axis=0)
        accel = np.linalg.norm(xddot, axis=-1).reshape(-1, xddot.shape[-2]).max(axis=0)
        self.peak_speed = np.maximum(self.peak_speed, speed)
        self.peak_acceleration = np.maximum(self.peak_acceleration, accel)

    def _inputs(self, times: np.ndarray) -> np.ndarray:
        """``u(t)`` ``(m, B, d)``: the input of the linear system at ``times``."""
        dmp, tau = self.dmp, self.tau
        s = np.exp(-dmp.alpha_ * times / tau)[:, None, None]
        f = dmp.forcing(times, tau)[:, None, :] * self.scale[None]
        return dmp.stiffness / tau**2 * (self.goal - (self.goal - self.x0) * s + f)

    def _acceleration(self, x: np.ndarray, xdot: np.ndarray, u: np.ndarray) -> np.ndarray:
        dmp, tau = self.dmp, self.tau
        return -dmp.stiffness / tau**2 * x - dmp.damping_ / tau * xdot + u

    def initial(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        u = self._inputs(np.zeros(1))[0]
        self.xddot = self._acceleration(self.x, self.xdot, u)
        self._track(self.xdot, self.xddot)
        return self.x.copy(), self.xdot.copy(), self.xddot.copy()

    def advance(self, n_out: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t0 = self.k * self.dt
        times = t0 + self.step * np.arange(n_out * self.n_sub + 1)
        u = self._inputs(times)
        x, xdot = linear.integrate_linear(
            *self.matrices[:1], *self.matrices[1:], self.step, self.x, self.xdot, u
        )
        pick = slice(self.n_sub, None, self.n_sub)
        x, xdot, u = x[pick], xdot[pick], u[pick]
        xddot = self._acceleration(x, xdot, u)
        self.x, self.xdot, self.xddot, self.k = x[-1], xdot[-1], xddot[-1], self.k + n_out
        self._track(xdot, xddot)
        return x, xdot, xddot

    def distances(self, positions: np.ndarray) -> np.ndarray:
        return np.abs(positions - self.goal[None])

    def error_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.x - self.goal, self.xdot.copy(), self.xddot.copy()

    def from_error(
        self, e: np.ndarray, e_dot: np.ndarray, e_ddot: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.goal[None] + e, e_dot, e_ddot
