"""Damped least-squares IK on the planar toy arm, against closed-form kinematics."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from demoskill.exceptions import KinematicsError
from demoskill.robot.ik import IKSettings, rotation_vector, solve_damped_least_squares
from demoskill.robot.kinematics import Kinematics
from demoskill.robot.planar import PlanarArm


def _yaw_quaternion(yaw: float) -> np.ndarray:
    return np.array([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)])


def test_planar_arm_is_a_kinematics():
    arm = PlanarArm()
    assert isinstance(arm, Kinematics)
    assert arm.n_joints == 3
    assert arm.joint_names == ("joint1", "joint2", "joint3")
    lower, upper = arm.joint_limits
    np.testing.assert_array_equal(lower, -2.8)
    np.testing.assert_array_equal(upper, 2.8)


def test_forward_reference_values():
    arm = PlanarArm(link_lengths=(1.0, 1.0))
    position, quaternion = arm.forward(np.array([0.0, np.pi / 2]))
    np.testing.assert_allclose(position, [1.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(quaternion, _yaw_quaternion(np.pi / 2), atol=1e-12)
    position, _ = PlanarArm(link_lengths=(0.4, 0.3, 0.2)).forward(np.array([np.pi / 2, 0, 0]))
    np.testing.assert_allclose(position, [0.0, 0.9, 0.0], atol=1e-12)


def _closed_form(arm: PlanarArm, x: float, y: float, yaw: float, elbow: float) -> np.ndarray:
    """Textbook 3-link planar IK: wrist point, then the 2-link law of cosines."""
    l1, l2, l3 = arm.link_lengths
    wx, wy = x - l3 * np.cos(yaw), y - l3 * np.sin(yaw)
    c2 = (wx**2 + wy**2 - l1**2 - l2**2) / (2 * l1 * l2)
    q2 = elbow * np.arccos(np.clip(c2, -1, 1))
    q1 = np.arctan2(wy, wx) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    return np.array([q1, q2, yaw - q1 - q2])


def test_inverse_matches_closed_form(rng):
    arm = PlanarArm()
    for _ in range(50):
        q_true = rng.uniform(-1.5, 1.5, size=3)
        q_true[1] = rng.uniform(0.3, 2.0) * rng.choice([-1, 1])
        position, quaternion = arm.forward(q_true)
        q_init = q_true + rng.normal(0, 0.2, size=3)
        q = arm.inverse(position, quaternion, q_init)
        yaw = float(np.sum(q_true))
        expected = _closed_form(arm, position[0], position[1], yaw, np.sign(q_true[1]))
        np.testing.assert_allclose(np.angle(np.exp(1j * (q - expected))), 0, atol=1e-3)
        got_p, got_q = arm.forward(q)
        assert np.linalg.norm(got_p - position) <= 1e-3
        assert abs(np.dot(got_q, quaternion)) >= np.cos(0.005)


@pytest.mark.parametrize(
    ("position", "quaternion"),
    [
        ([0.5, 0.2, 0.1], _yaw_quaternion(0.3)),  # off the plane
        ([1.5, 0.0, 0.0], _yaw_quaternion(0.0)),  # beyond reach (0.9 m)
        ([0.5, 0.2, 0.0], Rotation.from_rotvec([0.3, 0, 0]).as_quat()),  # tilted out of plane
    ],
)
def test_unreachable_pose_raises(position, quaternion):
    arm = PlanarArm()
    with pytest.raises(KinematicsError, match="not reached"):
        arm.inverse(np.array(position), np.array(quaternion), arm.home)


def test_joint_limits_are_respected():
    q_target = np.array([0.9, 0.3, 0.3])
    position, quaternion = PlanarArm().forward(q_target)
    PlanarArm().inverse(position, quaternion, np.zeros(3))  # reachable without the limits
    tight = PlanarArm(limit=0.5)
    with pytest.raises(KinematicsError, match="joint limits"):
        tight.inverse(position, quaternion, np.zeros(3))
    lower, upper = tight.joint_limits
    result = solve_damped_least_squares(
        tight._pose_and_jacobian,
        position,
        Rotation.from_quat(quaternion).as_matrix(),
        np.zeros(3),
        lower,
        upper,
    )
    assert not result.converged
    assert np.all(result.q >= lower) and np.all(result.q <= upper)


def test_null_space_posture_does_not_move_the_end_effector(rng):
    """A redundant 4-link arm for a 3-D planar task: the posture picks among exact solutions.

    The posture acts while the solver converges (it stops once the pose is reached), so start
    away from the solution.
    """
    arm = PlanarArm(link_lengths=(0.3, 0.3, 0.2, 0.1), home=[0.0, 0.4, 0.4, 0.4])
    q_true = np.array([0.2, 0.8, -0.5, 0.6])
    position, quaternion = arm.forward(q_true)
    lower, upper = arm.joint_limits
    rotation = Rotation.from_quat(quaternion).as_matrix()
    results = [
        solve_damped_least_squares(
            arm._pose_and_jacobian,
            position,
            rotation,
            q_true + 0.1,
            lower,
            upper,
            posture=posture,
            settings=IKSettings(posture_gain=0.5),
        )
        for posture in (np.array([0.0, 1.0, 1.0, 1.0]), np.array([0.0, -1.0, -1.0, -1.0]))
    ]
    for result in results:
        assert result.converged
        assert result.position_error <= 1e-5
    # Different postures give different (both exact) solutions.
    assert np.max(np.abs(results[0].q - results[1].q)) > 0.1


def test_rotation_vector_matches_scipy(rng):
    for _ in range(100):
        rotvec = Rotation.random(random_state=rng).as_rotvec()
        np.testing.assert_allclose(
            rotation_vector(Rotation.from_rotvec(rotvec).as_matrix()), rotvec, atol=1e-9
        )


def test_bad_targets_raise():
    arm = PlanarArm()
    with pytest.raises(KinematicsError, match="position"):
        arm.inverse(np.array([0.1, 0.2]), _yaw_quaternion(0), arm.home)
    with pytest.raises(KinematicsError, match="norm"):
        arm.inverse(np.array([0.5, 0.2, 0.0]), np.array([0, 0, 0, 2.0]), arm.home)
    with pytest.raises(KinematicsError, match="q_init"):
        arm.inverse(np.array([0.5, 0.2, 0.0]), _yaw_quaternion(0), np.zeros(5))
