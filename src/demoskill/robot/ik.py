r"""Damped least-squares inverse kinematics with a null-space posture term and joint limits.

Each iteration solves for a joint step :math:`\Delta q` from the 6-D pose error
:math:`e = (p^* - p,\ \log(R^* R^\top))` (position in metres, rotation vector in radians, both
in the base frame) and the geometric Jacobian :math:`J` (6 × n):

.. math::

    \Delta q = J^\top (J J^\top + \lambda^2 I)^{-1} e
               + (I - J^{+}_{\lambda} J)\, k\, (q_{\text{posture}} - q)

(Wampler 1986; Nakamura & Hanafusa 1986; Buss 2004, "Introduction to inverse kinematics with
Jacobian transpose, pseudoinverse and damped least squares methods"). The second term pulls the
redundant degrees of freedom towards a preferred posture without disturbing the end effector.
Joints at a limit whose step would push them further out are frozen for that iteration (their
Jacobian columns removed), and every iterate is clipped into the limits.

The solver reports whether it reached the tolerances; it never returns an approximation as if
it were a solution.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from demoskill.exceptions import KinematicsError

#: ``pose_and_jacobian(q) -> (position (3,), rotation matrix (3, 3), jacobian (6, n))``; the
#: Jacobian's first three rows are linear, the last three angular velocity, base frame.
PoseJacobianFunction = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class IKSettings:
    """Settings of :func:`solve_damped_least_squares`.

    Parameters
    ----------
    position_tolerance : float
        Largest accepted position error, metres (default 1 mm).
    orientation_tolerance : float
        Largest accepted orientation error, radians (default 0.01 rad).
    damping : float
        :math:`\\lambda`, in the units of the Jacobian's singular values (m/rad); keeps steps
        bounded near singularities.
    posture_gain : float
        :math:`k`, fraction of the posture error corrected per iteration in the null space.
    max_step : float
        Largest change of any joint per iteration, radians.
    max_iterations : int
        Iterations before giving up.
    polish : float
        The solver keeps iterating until the errors are below ``polish`` times the tolerances
        (or it stalls), so accepted solutions have a margin.
    """

    position_tolerance: float = 1e-3
    orientation_tolerance: float = 1e-2
    damping: float = 1e-2
    posture_gain: float = 0.1
    max_step: float = 0.2
    max_iterations: int = 300
    polish: float = 0.01


@dataclass(frozen=True)
class IKResult:
    """Outcome of one inverse-kinematics solve.

    Attributes
    ----------
    q : (n,) the last iterate (the solution when ``converged``).
    position_error : metres, at ``q``.
    orientation_error : radians, at ``q``.
    iterations : iterations used.
    converged : whether both errors are within the tolerances.
    """

    q: np.ndarray
    position_error: float
    orientation_error: float
    iterations: int
    converged: bool


def rotation_vector(rotation: np.ndarray) -> np.ndarray:
    """Rotation vector (axis × angle, radians) of a rotation matrix (3, 3)."""
    cos_angle = (np.trace(rotation) - 1.0) / 2.0
    skew = np.array(
        [
            rotation[2, 1] - rotation[1, 2],
            rotation[0, 2] - rotation[2, 0],
            rotation[1, 0] - rotation[0, 1],
        ]
    )
    if cos_angle < -0.99:  # near a half turn the skew part vanishes; use the robust path
        return Rotation.from_matrix(rotation).as_rotvec()
    sin_angle = 0.5 * np.linalg.norm(skew)
    angle = np.arctan2(sin_angle, cos_angle)
    scale = 0.5 if sin_angle < 1e-12 else angle / (2.0 * sin_angle)
    return scale * skew


def pose_error(
    position: np.ndarray,
    rotation: np.ndarray,
    target_position: np.ndarray,
    target_rotation: np.ndarray,
) -> np.ndarray:
    """6-D error ``(p* - p, rotvec(R* Rᵀ))`` in the base frame (metres, radians)."""
    return np.concatenate(
        [target_position - position, rotation_vector(target_rotation @ rotation.T)]
    )


def _dls_step(
    jacobian: np.ndarray, error: np.ndarray, posture_step: np.ndarray, damping: float
) -> np.ndarray:
    """Damped least-squares task step plus the posture step projected on the exact null space.

    The projector uses the Jacobian's right singular vectors of non-negligible singular value,
    so the posture term cannot leak into the task (a damped projector ``I - J⁺_λ J`` would).
    """
    u, sigma, vt = np.linalg.svd(jacobian, full_matrices=False)
    task = vt.T @ ((sigma / (sigma**2 + damping**2)) * (u.T @ error))
    rank = int(np.sum(sigma > 1e-6 * max(float(sigma[0]), 1e-300)))
    row_space = vt[:rank]
    null_step = posture_step - row_space.T @ (row_space @ posture_step)
    return task + null_step


def solve_damped_least_squares(
    pose_and_jacobian: PoseJacobianFunction,
    target_position: np.ndarray,
    target_rotation: np.ndarray,
    q_init: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    posture: np.ndarray | None = None,
    settings: IKSettings | None = None,
    posture_weights: np.ndarray | None = None,
    continuous: np.ndarray | None = None,
) -> IKResult:
    """Iterate damped least-squares steps from ``q_init`` towards the target pose.

    Parameters
    ----------
    pose_and_jacobian : callable
        ``q -> (position (3,), rotation (3, 3), jacobian (6, n))``.
    target_position : (3,) metres.
    target_rotation : (3, 3) rotation matrix.
    q_init : (n,) starting joint vector (clipped into the limits).
    lower, upper : (n,) joint limits.
    posture : (n,), optional
        Preferred configuration for the null-space term; default ``q_init``.
    settings : IKSettings, optional
    posture_weights : (n,), optional
        Per-joint weight of the posture term (default all 1); 0 leaves a joint free, e.g. the
        base yaw, which the target direction decides anyway.
    continuous : (n,) bool, optional
        Joints without limits whose angle wraps (URDF ``continuous``): their posture error is
        taken the short way round, so a joint 2π away from the posture is already there.

    Returns
    -------
    IKResult
        ``converged`` is False when the tolerances were not met (unreachable pose, joint
        limits, or too few iterations); the caller decides how to report it.
    """
    settings = settings or IKSettings()
    q = np.clip(np.asarray(q_init, dtype=float), lower, upper)
    posture = q.copy() if posture is None else np.asarray(posture, dtype=float)
    weights = np.ones_like(q) if posture_weights is None else np.asarray(posture_weights, float)
    wraps = np.zeros(q.shape, bool) if continuous is None else np.asarray(continuous, bool)
    goal_p = settings.polish * settings.position_tolerance
    goal_r = settings.polish * settings.orientation_tolerance
    best = np.inf
    since_best = 0
    iterations = 0
    while True:
        position, rotation, jacobian = pose_and_jacobian(q)
        error = pose_error(position, rotation, target_position, target_rotation)
        err_p = float(np.linalg.norm(error[:3]))
        err_r = float(np.linalg.norm(error[3:]))
        if (err_p <= goal_p and err_r <= goal_r) or iterations >= settings.max_iterations:
            break
        # Stop early when the error no longer falls: an unreachable pose stalls here.
        score = err_p / settings.position_tolerance + err_r / settings.orientation_tolerance
        if score < best * (1.0 - 1e-6):
            best, since_best = score, 0
        else:
            since_best += 1
            if since_best >= 20:
                break
        iterations += 1
        q = _limited_step(q, jacobian, error, posture, weights, wraps, lower, upper, settings)
    converged = err_p <= settings.position_tolerance and err_r <= settings.orientation_tolerance
    return IKResult(q, err_p, err_r, iterations, bool(converged))


def _limited_step(
    q: np.ndarray,
    jacobian: np.ndarray,
    error: np.ndarray,
    posture: np.ndarray,
    weights: np.ndarray,
    wraps: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    settings: IKSettings,
) -> np.ndarray:
    to_posture = posture - q
    to_posture[wraps] = np.angle(np.exp(1j * to_posture[wraps]))  # the short way round
    posture_step = settings.posture_gain * weights * to_posture
    step = _dls_step(jacobian, error, posture_step, settings.damping)
    eps = 1e-9
    blocked = ((q <= lower + eps) & (step < 0)) | ((q >= upper - eps) & (step > 0))
    if np.any(blocked):
        free_jacobian = jacobian.copy()
        free_jacobian[:, blocked] = 0.0
        posture_step = np.where(blocked, 0.0, posture_step)
        step = _dls_step(free_jacobian, error, posture_step, settings.damping)
        step[blocked] = 0.0
    largest = float(np.max(np.abs(step)))
    if largest > settings.max_step:
        step *= settings.max_step / largest
    return np.clip(q + step, lower, upper)


def checked_joints(value: np.ndarray, size: int, what: str) -> np.ndarray:
    """``value`` as ``size`` finite floats, or a :class:`KinematicsError` naming ``what``."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        array = np.full(0, np.nan)
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise KinematicsError(f"{what} must be {size} finite numbers; got {value!r}")
    return array


def checked_target(
    position: np.ndarray, quaternion_xyzw: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An IK target checked: ``(position (3,), unit quaternion x y z w (4,), rotation (3, 3))``.

    Raises
    ------
    KinematicsError
        For a non-finite position or a quaternion whose norm is not within 1e-3 of 1.
    """
    position = checked_joints(position, 3, "IK target position")
    quaternion = checked_joints(quaternion_xyzw, 4, "IK target quaternion (x y z w)")
    norm = float(np.linalg.norm(quaternion))
    if abs(norm - 1.0) > 1e-3:
        raise KinematicsError(f"IK target quaternion {quaternion.tolist()} has norm {norm:.6g}")
    quaternion = quaternion / norm
    return position, quaternion, Rotation.from_quat(quaternion).as_matrix()


def inverse_or_raise(
    pose_and_jacobian: PoseJacobianFunction,
    position: np.ndarray,
    quaternion_xyzw: np.ndarray,
    q_init: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    posture: np.ndarray | None = None,
    settings: IKSettings | None = None,
    posture_weights: np.ndarray | None = None,
    continuous: np.ndarray | None = None,
) -> np.ndarray:
    """Solve with :func:`solve_damped_least_squares`; raise if the pose is not reached.

    Parameters
    ----------
    position : (3,) metres; quaternion_xyzw : (4,) unit quaternion, x y z w.
    q_init, lower, upper, posture, settings, posture_weights, continuous : as in
        :func:`solve_damped_least_squares`.

    Raises
    ------
    KinematicsError
        Naming the pose and the residual errors against the tolerances.
    """
    settings = settings or IKSettings()
    position, quaternion, rotation = checked_target(position, quaternion_xyzw)
    q_init = checked_joints(q_init, len(lower), "IK initial joint vector q_init")
    result = solve_damped_least_squares(
        pose_and_jacobian,
        position,
        rotation,
        q_init,
        lower,
        upper,
        posture,
        settings,
        posture_weights,
        continuous,
    )
    if not result.converged:
        raise KinematicsError(unreached_message(position, quaternion, result, settings))
    return result.q


def unreached_message(
    position: np.ndarray, quaternion_xyzw: np.ndarray, result: IKResult, settings: IKSettings
) -> str:
    """The error text for a pose the solver did not reach: the pose, residuals, tolerances."""
    return (
        f"pose position {np.round(position, 4).tolist()} m, quaternion "
        f"{np.round(quaternion_xyzw, 4).tolist()} (x y z w) not reached: residual "
        f"{result.position_error * 1e3:.2f} mm and {result.orientation_error:.4f} rad after "
        f"{result.iterations} iterations (tolerances {settings.position_tolerance * 1e3:g} mm, "
        f"{settings.orientation_tolerance:g} rad); unreachable or outside the joint limits"
    )
