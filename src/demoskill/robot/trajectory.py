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


@dataclass(frozen=True)
class InfeasiblePoint:
    """A plan step the robot cannot follow.

    Attributes
    ----------
    step : index of the plan step.
    time : its time, seconds.
    reason : ``"unreachable"`` (the IK did not reach the pose) or ``"jump"`` (the solution
        moved a joint faster than its speed limit since the previous step: another IK branch).
    message : the full text, naming the time, the pose or joint and the numbers.
    """

    step: int
    time: float
    reason: str
    message: str


@dataclass(frozen=True)
class PlanIK:
    """Joint knots for every plan step, and the steps the robot cannot follow.

    Attributes
    ----------
    times : (n,) the plan's times, seconds.
    knots : (n, n_joints) the IK solution at each step (at an unreachable step, the previous
        step's solution, from which the next step is searched).
    infeasible : the steps that failed, in time order.
    """

    times: np.ndarray
    knots: np.ndarray
    infeasible: tuple[InfeasiblePoint, ...] = ()

    @property
    def feasible(self) -> bool:
        return not self.infeasible

    def raise_if_infeasible(self) -> np.ndarray:
        """The knots, or a :class:`KinematicsError` naming the first infeasible step (and how
        many more there are, with their times)."""
        if not self.infeasible:
            return self.knots
        first, rest = self.infeasible[0], self.infeasible[1:]
        more = ""
        if rest:
            shown = ", ".join(f"t={p.time:.3f} s" for p in rest[:5])
            more = f" (and {len(rest)} more step(s): {shown}{', ...' if len(rest) > 5 else ''})"
        raise KinematicsError(first.message + more)


def _speed_limits(kinematics: Kinematics, max_joint_speed: float | None) -> np.ndarray | None:
    """Per-joint speed limits: the model's ``velocity_limits`` and/or ``max_joint_speed``."""
    limits = np.full(kinematics.n_joints, np.inf)
    own = getattr(kinematics, "velocity_limits", None)
    if own is not None:
        limits = np.minimum(limits, np.asarray(own, dtype=float))
    if max_joint_speed is None:
        max_joint_speed = getattr(kinematics, "max_joint_speed", None)
    if max_joint_speed is not None:
        limits = np.minimum(limits, float(max_joint_speed))
    return limits if np.any(np.isfinite(limits)) else None


def track_plan(
    plan: CartesianPlan,
    kinematics: Kinematics,
    q_init: np.ndarray | None = None,
    max_joint_speed: float | None = None,
    *,
    slow_down: float = 1.0,
) -> PlanIK:
    """Solve the IK at every plan step, warm-started from the previous one; report, not raise.

    Parameters
    ----------
    plan : object with ``times``, ``positions``, ``quaternions`` (x y z w), ``gripper``.
    kinematics : Kinematics
        E.g. a :class:`~demoskill.robot.model.RobotModel`.
    q_init : (n_joints,), optional
        Start of the search for the first pose; default ``kinematics.home``.
    max_joint_speed : float, optional
        A speed (rad/s) no joint may exceed between consecutive steps, on top of the model's
        ``velocity_limits`` (if it has them) and its ``max_joint_speed`` attribute (the Panda's
        5 rad/s). A faster change means the IK switched to another solution branch.
    slow_down : float
        The time stretch the caller will apply if needed (see
        :func:`plan_to_joint_trajectory`): steps up to this many times faster than the limits
        are not jumps.

    Returns
    -------
    PlanIK
        Knots for every step and the infeasible steps with their times.
    """
    times, positions, quaternions, _ = _plan_arrays(plan)
    limits = _speed_limits(kinematics, max_joint_speed)
    if limits is not None:
        limits = limits * _checked_slow_down(slow_down)
    names = tuple(kinematics.joint_names)
    q = kinematics.home if q_init is None else np.asarray(q_init, dtype=float)
    knots = np.empty((len(times), kinematics.n_joints))
    problems: list[InfeasiblePoint] = []
    for i, (t, position, quaternion) in enumerate(zip(times, positions, quaternions, strict=True)):
        try:
            solution = kinematics.inverse(position, quaternion, q)
        except KinematicsError as exc:
            text = f"IK failed at t={t:.3f} s (plan step {i}): {exc}"
            problems.append(InfeasiblePoint(i, float(t), "unreachable", text))
            knots[i] = q
            continue
        if limits is not None and i > 0:
            speed = np.abs(solution - knots[i - 1]) / (t - times[i - 1])
            ratio = speed / limits
            j = int(np.argmax(ratio))
            if ratio[j] > 1.0:
                text = (
                    f"IK solution jumps at t={t:.3f} s (plan step {i}, position "
                    f"{np.round(position, 4).tolist()}): joint {names[j]} moves at "
                    f"{speed[j]:.3g} rad/s, above its limit {limits[j]:g}: another IK branch, "
                    f"or a plan at least {ratio[j] * slow_down:.3g}x too fast for the robot "
                    "(slow_down stretches it)"
                )
                problems.append(InfeasiblePoint(i, float(t), "jump", text))
        knots[i] = q = solution
    return PlanIK(times, knots, tuple(problems))


def solve_plan_ik(
    plan: CartesianPlan,
    kinematics: Kinematics,
    q_init: np.ndarray | None = None,
    max_joint_speed: float | None = None,
) -> np.ndarray:
    """Joint knots ``(n, n_joints)`` reaching every pose of ``plan``, warm-started along it.

    :func:`track_plan`, raising for the first infeasible step.

    Raises
    ------
    KinematicsError
        Naming the plan step, its time and pose, and why (and the times of any further
        infeasible steps).
    """
    return track_plan(plan, kinematics, q_init, max_joint_speed).raise_if_infeasible()


def plan_to_joint_trajectory(
    plan: CartesianPlan,
    kinematics: Kinematics,
    rate: float = 100.0,
    *,
    q_init: np.ndarray | None = None,
    max_joint_speed: float | None = None,
    slow_down: float = 1.0,
) -> JointTrajectory:
    """Smooth joint commands at ``rate`` Hz for a Cartesian plan.

    Parameters
    ----------
    plan : object with ``times`` (n,), ``positions`` (n, 3), ``quaternions`` (n, 4) x y z w
        and ``gripper`` (n,).
    kinematics : Kinematics
        E.g. a :class:`~demoskill.robot.model.RobotModel` (its joint position and velocity
        limits are respected), the Panda, or the planar test arm.
    rate : float
        Controller rate in Hz (default 100).
    q_init, max_joint_speed : see :func:`track_plan`.
    slow_down : float
        The largest factor by which the plan's time may be stretched (uniformly) when the
        spline would exceed a joint's speed limit (the model's ``velocity_limits``, e.g. a
        URDF's ``<limit velocity=...>``); the smallest stretch that keeps every joint within
        its limit is applied. Default 1: never stretch, raise instead.

    Returns
    -------
    JointTrajectory
        Clamped cubic spline through the IK knots (clipped into the joint limits), sampled at
        ``rate`` from the plan's first to last time; the gripper linearly interpolated.

    Raises
    ------
    KinematicsError
        When a pose is unreachable (message names the time and pose), or a joint would exceed
        its speed limit (names the joint, the time and the factor to slow down by).
    ReplayError
        When the plan is malformed.
    """
    if not np.isfinite(rate) or rate <= 0:
        raise KinematicsError(f"rate must be a positive number of Hz; got {rate!r}")
    times, _, _, gripper = _plan_arrays(plan)
    slow_down = _checked_slow_down(slow_down)
    knots = track_plan(
        plan, kinematics, q_init, max_joint_speed, slow_down=slow_down
    ).raise_if_infeasible()
    # The spline is held to the robot's own limits; max_joint_speed only detects branch jumps.
    own = getattr(kinematics, "velocity_limits", None)
    limits = None if own is None else np.asarray(own, dtype=float)
    new_times, positions, velocities = _spline(times, knots, rate)
    factor = _speed_excess(new_times, velocities, limits, kinematics, slow_down)
    if factor > 1.0:
        times = times[0] + (times - times[0]) * factor
        new_times, positions, velocities = _spline(times, knots, rate)
    lower, upper = kinematics.joint_limits
    return JointTrajectory(
        times=new_times,
        positions=np.clip(positions, lower, upper),
        gripper=np.interp(new_times, times, gripper),
        velocities=velocities,
        joint_names=tuple(kinematics.joint_names),
    )


def _spline(
    times: np.ndarray, knots: np.ndarray, rate: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    spline = CubicSpline(times, knots, axis=0, bc_type="clamped")
    n_steps = int(np.floor((times[-1] - times[0]) * rate + 1e-9)) + 1
    new_times = times[0] + np.arange(n_steps) / rate
    if times[-1] - new_times[-1] > 1e-9:
        new_times = np.r_[new_times, times[-1]]
    return new_times, spline(new_times), spline(new_times, 1)


def _speed_excess(
    times: np.ndarray,
    velocities: np.ndarray,
    limits: np.ndarray | None,
    kinematics: Kinematics,
    slow_down: float,
) -> float:
    """1 if every joint is within its speed limit, else the time stretch that makes it so
    (raising when it is more than ``slow_down``)."""
    if limits is None or not np.any(np.isfinite(limits)):
        return 1.0
    ratio = np.abs(velocities) / limits
    row, joint = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    factor = float(ratio[row, joint])
    if factor <= 1.0:
        return 1.0
    factor *= 1.0 + 1e-6
    if factor > slow_down:
        name = tuple(kinematics.joint_names)[joint]
        raise KinematicsError(
            f"the joint trajectory moves {name} at {abs(velocities[row, joint]):.3g} rad/s at "
            f"t={times[row]:.3f} s, above its limit {limits[joint]:g}; slow the plan down by "
            f"{factor:.3g}x (slow_down={factor:.3g} or more stretches its time)"
        )
    return factor


def _checked_slow_down(slow_down: float) -> float:
    if isinstance(slow_down, bool) or not isinstance(slow_down, int | float | np.floating):
        raise KinematicsError(f"slow_down must be a number >= 1; got {slow_down!r}")
    if not np.isfinite(slow_down) or slow_down < 1.0:
        raise KinematicsError(f"slow_down must be a number >= 1; got {slow_down!r}")
    return float(slow_down)
