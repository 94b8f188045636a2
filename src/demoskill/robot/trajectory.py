"""From a Cartesian plan to smooth joint commands at a controller rate (paper section IV-D).

"Each plan is a Cartesian trajectory (plus a synchronized gripper state) that is converted into
smooth joint commands using inverse kinematics and spline interpolation" (Niekum et al. 2012).
IK is solved at every plan time, each solve warm-started from the previous solution, and the
joint knots are interpolated with a clamped cubic spline (zero velocity at both ends, since plans
start and end at rest). A pose the IK cannot reach raises instead of being approximated.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.interpolate import CubicSpline

from demoskill.exceptions import KinematicsError, ReplayError
from demoskill.robot.kinematics import Kinematics


class CartesianPlan(Protocol):
    """What :func:`plan_to_joint_trajectory` reads (the replay's ``Plan`` has these)."""

    times: np.ndarray  # (n,) seconds, strictly increasing
    positions: np.ndarray  # (n, 3) metres
    quaternions: np.ndarray  # (n, 4) x y z w
    gripper: np.ndarray  # (n,)


@dataclass(frozen=True)
class JointTrajectory:
    """Joint commands sampled at a fixed controller rate.

    Attributes
    ----------
    times : (n,) seconds, uniformly spaced at ``1 / rate`` (the last step may be shorter).
    positions : (n, n_joints) joint positions, radians.
    gripper : (n,) gripper command, in the plan's units (the simulator: 0 open, 1 closed).
    velocities : (n, n_joints) joint velocities, rad/s (spline derivative).
    joint_names : tuple of str, length n_joints.
    """

    times: np.ndarray
    positions: np.ndarray
    gripper: np.ndarray
    velocities: np.ndarray
    joint_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.times)
        if self.positions.shape[0] != n or self.velocities.shape != self.positions.shape:
            raise KinematicsError(
                f"joint trajectory arrays disagree: times {np.shape(self.times)}, positions "
                f"{np.shape(self.positions)}, velocities {np.shape(self.velocities)}"
            )
        if np.shape(self.gripper) != (n,):
            raise KinematicsError(f"gripper has shape {np.shape(self.gripper)}; expected ({n},)")

    @property
    def n_steps(self) -> int:
        return len(self.times)

    @property
    def n_joints(self) -> int:
        return int(self.positions.shape[1])

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    @property
    def rate(self) -> float:
        """Median command rate in Hz."""
        return float(1.0 / np.median(np.diff(self.times))) if self.n_steps > 1 else float("nan")


def _plan_arrays(plan: CartesianPlan) -> tuple[np.ndarray, ...]:
    fields = {}
    for name, shape in (("times", ()), ("positions", (3,)), ("quaternions", (4,)), ("gripper", ())):
        if not hasattr(plan, name):
            raise ReplayError(
                f"plan has no attribute {name!r}; expected times, positions, "
                "quaternions (x y z w) and gripper"
            )
        array = np.asarray(getattr(plan, name), dtype=float)
        if array.ndim != 1 + len(shape) or array.shape[1:] != shape:
            raise ReplayError(f"plan.{name} has shape {array.shape}; expected (n, *{shape})")
        if not np.all(np.isfinite(array)):
            raise ReplayError(f"plan.{name} contains NaN or inf")
        fields[name] = array
    times = fields["times"]
    n = len(times)
    if n < 2:
        raise ReplayError(f"plan has {n} step(s); need at least 2")
    for name, array in fields.items():
        if len(array) != n:
            raise ReplayError(f"plan.{name} has {len(array)} rows; plan.times has {n}")
    if np.any(np.diff(times) <= 0):
        row = int(np.flatnonzero(np.diff(times) <= 0)[0]) + 1
        raise ReplayError(f"plan.times must strictly increase; step {row} has t={times[row]!r}")
    return times, fields["positions"], fields["quaternions"], fields["gripper"]


def solve_plan_ik(
    plan: CartesianPlan,
    kinematics: Kinematics,
    q_init: np.ndarray | None = None,
    max_joint_speed: float | None = None,
) -> np.ndarray:
    """Joint knots ``(n, n_joints)`` reaching every pose of ``plan``, warm-started along it.

    Parameters
    ----------
    plan : object with ``times``, ``positions``, ``quaternions`` (x y z w), ``gripper``.
    kinematics : Kinematics
    q_init : (n_joints,), optional
        Start of the search for the first pose; default ``kinematics.home``.
    max_joint_speed : float, optional
        If given (rad/s), a jump between consecutive knots faster than this is reported: the IK
        switched to another solution branch, which the robot could not follow. Default: the
        kinematics' ``max_joint_speed`` attribute if it has one (the Panda: 5 rad/s), else
        no check.

    Raises
    ------
    KinematicsError
        Naming the plan step, its time and pose, and why.
    """
    times, positions, quaternions, _ = _plan_arrays(plan)
    if max_joint_speed is None:
        max_joint_speed = getattr(kinematics, "max_joint_speed", None)
    q = kinematics.home if q_init is None else np.asarray(q_init, dtype=float)
    knots = np.empty((len(times), kinematics.n_joints))
    for i, (t, position, quaternion) in enumerate(zip(times, positions, quaternions, strict=True)):
        try:
            q = kinematics.inverse(position, quaternion, q)
        except KinematicsError as exc:
            raise KinematicsError(f"IK failed at t={t:.3f} s (plan step {i}): {exc}") from None
        if max_joint_speed is not None and i > 0:
            speed = float(np.max(np.abs(q - knots[i - 1]))) / (t - times[i - 1])
            if speed > max_joint_speed:
                raise KinematicsError(
                    f"IK solution jumps at t={t:.3f} s (plan step {i}, position "
                    f"{np.round(position, 4).tolist()}): {speed:.3g} rad/s exceeds "
                    f"max_joint_speed={max_joint_speed:g}"
                )
        knots[i] = q
    return knots


def plan_to_joint_trajectory(
    plan: CartesianPlan,
    kinematics: Kinematics,
    rate: float = 100.0,
    *,
    q_init: np.ndarray | None = None,
    max_joint_speed: float | None = None,
) -> JointTrajectory:
    """Smooth joint commands at ``rate`` Hz for a Cartesian plan.

    Parameters
    ----------
    plan : object with ``times`` (n,), ``positions`` (n, 3), ``quaternions`` (n, 4) x y z w
        and ``gripper`` (n,).
    kinematics : Kinematics
    rate : float
        Controller rate in Hz (default 100).
    q_init, max_joint_speed : see :func:`solve_plan_ik`.

    Returns
    -------
    JointTrajectory
        Clamped cubic spline through the IK knots (clipped into the joint limits), sampled at
        ``rate`` from the plan's first to last time; the gripper linearly interpolated.

    Raises
    ------
    KinematicsError
        When a pose is unreachable (message names the time and pose).
    ReplayError
        When the plan is malformed.
    """
    if not np.isfinite(rate) or rate <= 0:
        raise KinematicsError(f"rate must be a positive number of Hz; got {rate!r}")
    times, _, _, gripper = _plan_arrays(plan)
    knots = solve_plan_ik(plan, kinematics, q_init=q_init, max_joint_speed=max_joint_speed)
    spline = CubicSpline(times, knots, axis=0, bc_type="clamped")
    n_steps = int(np.floor((times[-1] - times[0]) * rate + 1e-9)) + 1
    new_times = times[0] + np.arange(n_steps) / rate
    if times[-1] - new_times[-1] > 1e-9:
        new_times = np.r_[new_times, times[-1]]
    lower, upper = kinematics.joint_limits
    positions = np.clip(spline(new_times), lower, upper)
    velocities = spline(new_times, 1)
    return JointTrajectory(
        times=new_times,
        positions=positions,
        gripper=np.interp(new_times, times, gripper),
        velocities=velocities,
        joint_names=tuple(kinematics.joint_names),
    )
