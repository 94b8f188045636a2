"""A DMP for an end-effector pose and gripper, in the layout x y z qx qy qz qw gripper.

Position, orientation and gripper are three DMPs on one phase and one clock (the same τ and
sample times), stopped together when all three are within their thresholds of the goal, which is
what task replay needs: one Cartesian trajectory plus a synchronised gripper command.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from demoskill.demo import CARTESIAN_CHANNELS, POSITION_CHANNELS, QUATERNION_CHANNELS
from demoskill.dmp._validate import (
    as_segments,
    broadcast_rows,
    channel_columns,
    positive,
    thresholds,
)
from demoskill.dmp.degenerate import warn_short_segments
from demoskill.dmp.dmp import (
    DMP,
    FIT_TOLERANCE,
    MAX_DURATION_FACTOR,
    THRESHOLD_FRACTION,
    check_arrival,
)
from demoskill.dmp.log_quaternion import LogQuaternionDMP
from demoskill.dmp.quaternion import (
    ComponentwiseQuaternionDMP,
    QuaternionDMP,
)
from demoskill.dmp.rollout import run_to_goal, run_until_converged
from demoskill.dmp.trajectory import Trajectory
from demoskill.exceptions import DMPError, NotFittedError
from demoskill.rotations import quaternion_conjugate, quaternion_multiply

ORIENTATIONS = ("log", "quaternion", "componentwise")
ORIENTATION_CLASSES: dict[str, type] = {
    "log": LogQuaternionDMP,
    "quaternion": QuaternionDMP,
    "componentwise": ComponentwiseQuaternionDMP,
}


class PoseDMP:
    """Position (:class:`DMP`), orientation and gripper DMPs sharing one phase and clock.

    Parameters
    ----------
    orientation : {"log", "quaternion", "componentwise"}
        ``"log"`` (default): :class:`~demoskill.dmp.log_quaternion.LogQuaternionDMP`, the
        paper's linear DMP on the rotation vector relative to the goal (fitted and ended like
        positions); ``"quaternion"``: :class:`~demoskill.dmp.quaternion.QuaternionDMP` on SO(3)
        (Ude et al. 2014, always fitted on its forcing target); ``"componentwise"``: the
        paper's per-component DMP with sign continuity and renormalisation.
    n_basis, basis, stiffness, damping, convergence, regularization, smoothing_window,
    fit_tolerance
        As in :class:`DMP`, shared by the three parts.
    fit_method : as in :class:`DMP`, for position, gripper and the ``"log"`` and
        ``"componentwise"`` orientations.
    position_extent : float, optional
        ``arrival="spring"`` only: smallest spatial extent (metres) the default position
        threshold is a fraction of, e.g. the task's workspace extent, so a segment in which the
        arm hardly moves (a grasp) is not held to a fraction of its own sub-millimetre motion.
        Default None: the segment's own extent only. The default ``arrival="blend"`` ends
        exactly at the goal and needs no threshold.

    The gripper is its own 1-D :class:`DMP`; its plan is clipped to the range spanned by the
    demonstrations, the start and the goal (an opening can't overshoot), with zero velocity
    and acceleration where it is clipped.

    Attributes
    ----------
    position_dmp_, orientation_dmp_, gripper_dmp_ (None without a gripper channel).
    gripper_range_ : (low, high) of the fitted gripper values; gripper_scale_ : float, the
        scale of the default gripper threshold (see :meth:`plan`).
    channels_ : the output layout, ``CARTESIAN_CHANNELS`` or the same without ``gripper``.
    start_, goal_ : (7,) or (8,) in that layout. tau_, duration_, dt_ : seconds.
    """

    def __init__(
        self,
        orientation: str = "log",
        n_basis: int | None = None,
        basis: str = "fourier",
        stiffness: float = 100.0,
        damping: float | None = None,
        convergence: float = 0.95,
        regularization: float = 1e-10,
        smoothing_window: int | None = None,
        fit_method: str = "trajectory",
        position_extent: float | None = None,
        fit_tolerance: float = FIT_TOLERANCE,
    ) -> None:
        self.position_extent = position_extent
        self.orientation = orientation
        self.n_basis = n_basis
        self.basis = basis
        self.stiffness = stiffness
        self.damping = damping
        self.convergence = convergence
        self.regularization = regularization
        self.smoothing_window = smoothing_window
        self.fit_method = fit_method
        self.fit_tolerance = fit_tolerance

    def _settings(self) -> dict[str, Any]:
        return {
            "n_basis": self.n_basis,
            "basis": self.basis,
            "stiffness": self.stiffness,
            "damping": self.damping,
            "convergence": self.convergence,
            "regularization": self.regularization,
            "smoothing_window": self.smoothing_window,
            "fit_tolerance": self.fit_tolerance,
        }

    def _linear_settings(self) -> dict[str, Any]:
        return {**self._settings(), "fit_method": self.fit_method}

    def fit(
        self,
        times: Any,
        values: Any,
        channels: Sequence[str] | None = None,
        name: str | None = None,
    ) -> PoseDMP:
        """Learn from one segment or several segments of one skill.

        Parameters
        ----------
        times : (n,) seconds, or a list of such arrays.
        values : (n, 8) x y z qx qy qz qw gripper, (n, 7) without the gripper, or lists of them.
        channels : names of the columns of ``values`` (e.g. a Demonstration's ``channels``),
            in any order; must contain x y z qx qy qz qw and may contain gripper. Default: the
            column count decides between the two layouts above.
        name : what the segment is called (e.g. ``"demo3 segment 4"``), for the one warning a
            fit may give (a segment shorter than
            :data:`~demoskill.dmp.degenerate.MIN_SEGMENT_ROWS` rows).

        Returns
        -------
        self
        """
        if self.position_extent is not None and not (
            np.isfinite(self.position_extent) and self.position_extent >= 0
        ):
            raise DMPError(
                f"PoseDMP: position_extent must be a finite number of metres >= 0 or None; "
                f"got {self.position_extent!r}"
            )
        if self.orientation not in ORIENTATIONS:
            raise DMPError(
                f"PoseDMP: orientation must be one of {ORIENTATIONS}; got {self.orientation!r}"
            )
        segments = as_segments(times, values, "PoseDMP")
        warn_short_segments([t for t, _ in segments], name, "PoseDMP", stacklevel=4)
        required = (*POSITION_CHANNELS, *QUATERNION_CHANNELS)
        cols, has_gripper = channel_columns(channels, segments[0][1].shape[1], required, "gripper")
        ts = [t for t, _ in segments]
        parts = [v[:, cols] for _, v in segments]
        settings = self._settings()
        linear_settings = self._linear_settings()
        orientation_cls = ORIENTATION_CLASSES[self.orientation]
        orientation_settings = settings if self.orientation == "quaternion" else linear_settings
        specs = [(DMP, linear_settings, [p[:, :3] for p in parts])]
        specs.append((orientation_cls, orientation_settings, [p[:, 3:7] for p in parts]))
        if has_gripper:
            specs.append((DMP, linear_settings, [p[:, 7:8] for p in parts]))
        fitted = [cls(**kw)._fit(ts, values, name, check_short=False) for cls, kw, values in specs]
        # One basis for the three parts (weights_ is one array): the largest any part needs.
        shared = max(d.n_basis_ for d in fitted)
        fitted = [
            d
            if d.n_basis_ == shared
            else cls(**{**kw, "n_basis": shared})._fit(ts, values, name, check_short=False)
            for d, (cls, kw, values) in zip(fitted, specs, strict=True)
        ]
        self.position_dmp_, self.orientation_dmp_ = fitted[0], fitted[1]
        self.gripper_dmp_ = fitted[2] if has_gripper else None
        if has_gripper:
            self.gripper_range_ = (
                min(float(p[:, 7].min()) for p in parts),
                max(float(p[:, 7].max()) for p in parts),
            )
            low, high = self.gripper_range_
            self.gripper_scale_ = max(high - low, abs(low), abs(high))
        self.channels_ = CARTESIAN_CHANNELS if has_gripper else CARTESIAN_CHANNELS[:7]
        self.tau_ = self.position_dmp_.tau_
        self.duration_ = self.position_dmp_.duration_
        self.dt_ = self.position_dmp_.dt_
        self.start_ = np.concatenate([d.start_ for d in self._parts()])
        self.goal_ = np.concatenate([d.goal_ for d in self._parts()])
        return self

    def _parts(self) -> list[DMP]:
        parts = [self.position_dmp_, self.orientation_dmp_]
        return parts if self.gripper_dmp_ is None else [*parts, self.gripper_dmp_]

    def _check_fitted(self) -> None:
        if not hasattr(self, "position_dmp_"):
            raise NotFittedError("this PoseDMP is not fitted yet: call fit first")

    @property
    def weights_(self) -> np.ndarray:
        """All forcing weights side by side, ``(n_basis, 3 + 3 | 4 + 1)`` (position,
        orientation: 3 for the quaternion DMP, 4 component-wise, gripper); settable."""
        self._check_fitted()
        return np.concatenate([d.weights_ for d in self._parts()], axis=1)

    @weights_.setter
    def weights_(self, value: Any) -> None:
        self._check_fitted()
        value = np.asarray(value, dtype=float)
        widths = [d.weights_.shape[1] for d in self._parts()]
        if value.ndim != 2 or value.shape[1] != sum(widths):
            raise DMPError(
                f"PoseDMP.weights_ needs {sum(widths)} columns {widths}; got shape {value.shape}"
            )
        edges = np.cumsum([0, *widths])
        for d, lo, hi in zip(self._parts(), edges[:-1], edges[1:], strict=True):
            d.weights_ = value[:, lo:hi]

    def plan(
        self,
        start: Any = None,
        goal: Any = None,
        tau: float | None = None,
        dt: float | None = None,
        max_duration: float | None = None,
        initial_velocity: Any = None,
        position_threshold: Any = None,
        orientation_threshold: Any = None,
        gripper_threshold: Any = None,
        arrival: str = "blend",
    ) -> Trajectory:
        """Plan a pose trajectory from ``start`` to ``goal``.

        Parameters
        ----------
        start, goal : (8,) or (7,) in :attr:`channels_` layout (quaternions x y z w, any
            norm); default the demonstration's.
        tau, dt, max_duration : seconds, as in :meth:`DMP.plan` (one clock for all parts;
            ``max_duration`` with ``arrival="spring"`` only).
        initial_velocity : (8,) or (7,) time derivatives in the same layout (``q̇`` for the
            quaternion); default at rest.
        position_threshold, orientation_threshold, gripper_threshold : ``arrival="spring"``
            only. Position: metres, scalar or (3,); default the same in x y z: 1 % of the
            segment's extent (norm of its x y z range, or the start-to-goal distance if larger,
            or ``position_extent`` if larger still). Orientation: radians for ``"log"`` and
            ``"quaternion"`` (scalar; default 1 % of the largest of the demonstrated rotation,
            the start-to-goal angle and 1 rad), per component for ``"componentwise"`` (1 % of
            the norm of the components' range). Gripper: scalar; default 1 % of the gripper's
            range in the data (its magnitude if it does not move there) or of ``|g - x0|`` if
            larger.
        arrival : ``"blend"`` (default) or ``"spring"``, as in :meth:`DMP.plan`; with
            ``"blend"`` all parts reach their goals together, at rest, after the same
            goal-reaching phase.

        Returns
        -------
        Trajectory
            positions ``(m, 8)`` (or 7) with unit quaternions.
        """
        for value, what in ((start, "start"), (goal, "goal"), (initial_velocity, "velocity")):
            if value is not None and np.ndim(value) != 1:
                raise DMPError(f"PoseDMP.plan: {what} must be one pose; use plan_batch")
        return self.plan_batch(
            start,
            goal,
            tau,
            dt,
            max_duration,
            initial_velocity,
            position_threshold,
            orientation_threshold,
            gripper_threshold,
            arrival,
        )[0]

    def plan_batch(
        self,
        starts: Any = None,
        goals: Any = None,
        tau: float | None = None,
        dt: float | None = None,
        max_duration: float | None = None,
        initial_velocities: Any = None,
        position_threshold: Any = None,
        orientation_threshold: Any = None,
        gripper_threshold: Any = None,
        arrival: str = "blend",
    ) -> list[Trajectory]:
        """:meth:`plan` for ``(B, 8)`` starts and/or goals at once."""
        self._check_fitted()
        check_arrival(
            arrival, max_duration, position_threshold, orientation_threshold, gripper_threshold
        )
        width = len(self.channels_)
        starts = self._poses(starts, self.start_, width, "start")
        goals = self._poses(goals, self.goal_, width, "goal")
        rates = self._poses(initial_velocities, np.zeros(width), width, "initial_velocity")
        starts, goals, rates = broadcast_rows(
            [starts, goals, rates], ["start", "goal", "initial_velocity"]
        )
        tau = positive(tau, self.tau_, "tau")
        dt = positive(dt, self.dt_, "dt")
        max_duration = positive(max_duration, MAX_DURATION_FACTOR * tau, "max_duration")
        q_rate = rates[:, 3:7]
        if self.orientation != "componentwise":  # the SO(3) DMPs take ω
            q0 = starts[:, 3:7] / np.linalg.norm(starts[:, 3:7], axis=1, keepdims=True)
            q_rate = 2.0 * quaternion_multiply(q_rate, quaternion_conjugate(q0))[:, :3]
        position = self.position_dmp_._prepare(
            starts[:, :3], goals[:, :3], tau, dt, position_threshold, max_duration, rates[:, :3]
        )[0]
        if position_threshold is None and self.position_extent is not None:
            position.thresholds = np.maximum(
                position.thresholds, THRESHOLD_FRACTION * float(self.position_extent)
            )
        rollouts = [
            position,
            self.orientation_dmp_._prepare(
                starts[:, 3:7],
                goals[:, 3:7],
                tau,
                dt,
                orientation_threshold,
                max_duration,
                q_rate,
            )[0],
        ]
        if self.gripper_dmp_ is not None:
            inner = self.gripper_dmp_._prepare(
                starts[:, 7:8],
                goals[:, 7:8],
                tau,
                dt,
                None,
                max_duration,
                rates[:, 7:8],
            )[0]
            inner.thresholds = thresholds(
                gripper_threshold,
                self._gripper_thresholds(starts[:, 7:8], goals[:, 7:8]),
                "gripper_threshold",
            )
            lo = np.minimum(np.minimum(starts[:, 7:8], goals[:, 7:8]), self.gripper_range_[0])
            hi = np.maximum(np.maximum(starts[:, 7:8], goals[:, 7:8]), self.gripper_range_[1])
            rollouts.append(ClippedRollout(inner, lo, hi))
        if arrival == "blend":
            return run_to_goal(rollouts, tau, dt, tuple(self.channels_))
        return run_until_converged(rollouts, tau, dt, max_duration, tuple(self.channels_))

    def _gripper_thresholds(self, starts: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """``c · max(gripper_scale_, |g - x0|)`` ``(B, 1)``, ``c`` = ``THRESHOLD_FRACTION``.

        ``gripper_scale_`` is the gripper's range in the fitted data or, if the gripper does
        not move there, its magnitude (a segment with a constant gripper has range 0).
        """
        scale = np.maximum(self.gripper_scale_, np.abs(goals - starts))
        return THRESHOLD_FRACTION * scale + 1e-9 * (1.0 + np.abs(goals))

    @staticmethod
    def _poses(value: Any, default: np.ndarray, width: int, what: str) -> np.ndarray:
        arr = np.asarray(default if value is None else value, dtype=float)
        arr = arr[None, :] if arr.ndim == 1 else arr
        if arr.ndim != 2 or arr.shape[1] != width:
            raise DMPError(
                f"PoseDMP.plan: {what} must have {width} values per pose "
                f"({' '.join(CARTESIAN_CHANNELS[:width])}); got shape {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise DMPError(f"PoseDMP.plan: {what} must be finite")
        return arr


class ClippedRollout:
    """A 1-D rollout whose positions are clipped to ``[lo, hi]`` per batch item."""

    def __init__(self, inner: Any, lo: np.ndarray, hi: np.ndarray) -> None:
        self.inner, self.lo, self.hi = inner, lo, hi
        self.thresholds = inner.thresholds

    def _clip(
        self, x: np.ndarray, xdot: np.ndarray, xddot: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        clipped = (x < self.lo) | (x > self.hi)
        return (
            np.clip(x, self.lo, self.hi),
            np.where(clipped, 0.0, xdot),
            np.where(clipped, 0.0, xddot),
        )

    def initial(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self._clip(*self.inner.initial())

    def advance(self, n_out: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self._clip(*self.inner.advance(n_out))

    def distances(self, positions: np.ndarray) -> np.ndarray:
        return self.inner.distances(positions)

    @property
    def peak_speed(self) -> np.ndarray:
        return self.inner.peak_speed

    @property
    def peak_acceleration(self) -> np.ndarray:
        return self.inner.peak_acceleration

    def error_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.inner.error_state()

    def from_error(
        self, e: np.ndarray, e_dot: np.ndarray, e_ddot: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self._clip(*self.inner.from_error(e, e_dot, e_ddot))
