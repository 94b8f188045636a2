"""Plan → IK → spline joint trajectory, on the planar arm (exact reference paths)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from demoskill.exceptions import KinematicsError, ReplayError
from demoskill.robot.planar import PlanarArm
from demoskill.robot.trajectory import plan_to_joint_trajectory, solve_plan_ik


@dataclass
class Plan:
    times: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray
    gripper: np.ndarray


def _smoothstep_joint_path(t: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """A cubic in t with zero end velocities: exactly representable by a clamped cubic spline."""
    s = (t - t[0]) / (t[-1] - t[0])
    return q0 + (3 * s**2 - 2 * s**3)[:, None] * (q1 - q0)


def _plan_from_joints(arm: PlanarArm, times: np.ndarray, joints: np.ndarray) -> Plan:
    poses = [arm.forward(q) for q in joints]
    return Plan(
        times=times,
        positions=np.array([p for p, _ in poses]),
        quaternions=np.array([q for _, q in poses]),
        gripper=np.linspace(0.0, 1.0, len(times)),
    )


def test_spline_reproduces_a_cubic_joint_path():
    arm = PlanarArm()
    times = np.linspace(0.0, 2.0, 21)  # 10 Hz plan
    q0, q1 = arm.home, np.array([0.8, 1.2, -0.4])  # elbow stays bent (q2 > 0)
    plan = _plan_from_joints(arm, times, _smoothstep_joint_path(times, q0, q1))
    trajectory = plan_to_joint_trajectory(plan, arm, rate=100.0)
    assert trajectory.n_steps == 201
    np.testing.assert_allclose(np.diff(trajectory.times), 0.01, atol=1e-12)
    assert trajectory.times[0] == 0.0 and trajectory.times[-1] == pytest.approx(2.0)
    expected = _smoothstep_joint_path(trajectory.times, q0, q1)
    np.testing.assert_allclose(trajectory.positions, expected, atol=1e-4)
    s = trajectory.times / 2.0
    expected_velocity = ((6 * s - 6 * s**2) / 2.0)[:, None] * (q1 - q0)
    np.testing.assert_allclose(trajectory.velocities, expected_velocity, atol=1e-3)
    np.testing.assert_allclose(trajectory.velocities[[0, -1]], 0.0, atol=1e-9)
    np.testing.assert_allclose(trajectory.gripper, trajectory.times / 2.0, atol=1e-12)
    assert trajectory.joint_names == arm.joint_names
    assert trajectory.rate == pytest.approx(100.0)


def test_last_step_lands_on_the_plan_end():
    arm = PlanarArm()
    times = np.linspace(0.0, 1.234, 13)
    plan = _plan_from_joints(arm, times, _smoothstep_joint_path(times, arm.home, arm.home + 0.3))
    trajectory = plan_to_joint_trajectory(plan, arm, rate=50.0)
    assert trajectory.times[-1] == pytest.approx(1.234)
    assert np.all(np.diff(trajectory.times) <= 0.02 + 1e-12)
    np.testing.assert_allclose(trajectory.positions[-1], arm.home + 0.3, atol=1e-4)


def test_unreachable_step_is_reported_with_time_and_pose():
    arm = PlanarArm()
    times = np.linspace(0.0, 1.0, 11)
    plan = _plan_from_joints(arm, times, _smoothstep_joint_path(times, arm.home, arm.home + 0.3))
    plan.positions[7] = [2.0, 0.0, 0.0]  # beyond the 0.9 m reach
    with pytest.raises(KinematicsError, match=r"t=0\.700 s \(plan step 7\).*\[2\.0, 0\.0, 0\.0\]"):
        plan_to_joint_trajectory(plan, arm)


def test_branch_jump_is_reported():
    arm = PlanarArm()
    times = np.array([0.0, 0.1])
    joints = np.array([arm.home, arm.home + np.array([0.0, 0.0, 0.0])])
    plan = _plan_from_joints(arm, times, joints)
    # The second pose mirrored through the first link: reachable only by flipping the elbow.
    q_flip = np.array([0.5, -0.5, 0.5])
    plan.positions[1], plan.quaternions[1] = arm.forward(q_flip)
    knots = solve_plan_ik(plan, arm)
    assert np.max(np.abs(knots[1] - knots[0])) > 0.3
    with pytest.raises(KinematicsError, match="jumps"):
        solve_plan_ik(plan, arm, max_joint_speed=1.0)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("positions", np.zeros((5, 2)), r"plan.positions has shape \(5, 2\)"),
        ("quaternions", np.zeros((4, 4)), "plan.quaternions has 4 rows"),
        ("times", np.array([0.0, 0.1, 0.1, 0.3, 0.4]), "strictly increase"),
        ("gripper", np.full(5, np.nan), "NaN"),
    ],
)
def test_malformed_plan_raises(field, value, message):
    arm = PlanarArm()
    times = np.linspace(0.0, 0.4, 5)
    plan = _plan_from_joints(arm, times, np.tile(arm.home, (5, 1)))
    setattr(plan, field, value)
    with pytest.raises(ReplayError, match=message):
        plan_to_joint_trajectory(plan, arm)
