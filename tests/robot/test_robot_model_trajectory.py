"""A Cartesian plan to a joint trajectory on real arms (UR5, PR2 left arm): warm-started IK
row to row, within position and velocity limits, continuous joints followed through several
turns, infeasible steps reported with their times, and the result written as a bag."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from robotfiles import PR2, UR5, robot_file

pytest.importorskip("pinocchio")

from demoskill.exceptions import KinematicsError
from demoskill.io import load_joint_trajectory, save_joint_trajectory
from demoskill.robot.model import RobotModel
from demoskill.robot.trajectory import plan_to_joint_trajectory, track_plan


@dataclass
class Plan:
    times: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray
    gripper: np.ndarray


def _angle(q1: np.ndarray, q2: np.ndarray) -> float:
    return float(2 * np.arccos(min(1.0, abs(float(np.dot(q1, q2))))))


def _plan(robot: RobotModel, q0: np.ndarray, q1: np.ndarray, duration: float) -> Plan:
    """A 10 Hz plan: FK of a smoothstep joint path from q0 to q1."""
    times = np.linspace(0.0, duration, round(duration * 10) + 1)
    s = (times / duration) ** 2 * (3 - 2 * times / duration)
    joints = q0 + s[:, None] * (q1 - q0)
    positions, quaternions = robot.forward_many(joints)
    return Plan(times, positions, quaternions, (s > 0.5).astype(float))


@pytest.fixture(scope="module")
def pr2() -> RobotModel:
    return RobotModel(robot_file(PR2), ee="l_gripper_tool_frame", base="torso_lift_link")


@pytest.fixture(scope="module")
def ur5() -> RobotModel:
    return RobotModel(robot_file(UR5), ee="tool0", home=[0.0, -1.2, 1.5, -1.8, -1.57, 0.0])


def _check_tracked(robot: RobotModel, plan: Plan, trajectory) -> None:
    lower, upper = robot.joint_limits
    assert np.all(trajectory.positions >= lower) and np.all(trajectory.positions <= upper)
    assert np.all(np.abs(trajectory.velocities) <= robot.velocity_limits * (1 + 1e-9))
    rows = np.searchsorted(trajectory.times, plan.times - 1e-9)
    for i, row in enumerate(rows):
        position, quaternion = robot.forward(trajectory.positions[row])
        assert np.linalg.norm(position - plan.positions[i]) <= 1e-3
        assert _angle(quaternion, plan.quaternions[i]) <= 1e-2


def test_ur5_plan_is_tracked_within_limits(ur5, tmp_path):
    q0 = ur5.home
    plan = _plan(ur5, q0, q0 + np.array([0.8, -0.3, 0.4, 0.5, -0.6, 1.0]), 3.0)
    trajectory = plan_to_joint_trajectory(plan, ur5, rate=100.0, q_init=q0)
    assert trajectory.n_steps == 301 and trajectory.joint_names == ur5.joint_names
    _check_tracked(ur5, plan, trajectory)
    save_joint_trajectory(trajectory, tmp_path / "plan.bag")
    back = load_joint_trajectory(tmp_path / "plan.bag")
    np.testing.assert_array_equal(back.positions, trajectory.positions)


def test_pr2_wrist_roll_turns_continuously(pr2):
    """Three half turns of the continuous wrist roll: followed without a wrap or a jump."""
    q0 = pr2.home
    turn = np.where(np.array(pr2.joint_names) == "l_wrist_roll_joint", 3 * np.pi, 0.0)
    plan = _plan(pr2, q0, q0 + turn + 0.2 * ~pr2.continuous, 6.0)
    trajectory = plan_to_joint_trajectory(plan, pr2, q_init=q0)
    _check_tracked(pr2, plan, trajectory)
    # the redundant arm shares the turn between forearm and wrist roll, never wrapping back
    rolls = trajectory.positions[:, pr2.continuous]
    assert np.max(np.abs(np.diff(rolls, axis=0))) < 0.1
    assert abs(rolls[-1, 1] - rolls[0, 1]) > 2 * np.pi


def test_too_fast_a_plan_is_refused_or_slowed_down(ur5):
    q0 = ur5.home
    plan = _plan(ur5, q0, q0 + np.array([1.5, 0.0, 0.0, 0.0, 0.0, 0.0]), 0.5)
    # a smoothstep of 1.5 rad in 0.5 s peaks at 4.5 rad/s; the UR5's limit is 3.15 rad/s
    # between the 10 Hz knots already: 0.37 rad in 0.1 s
    with pytest.raises(
        KinematicsError,
        match=r"t=0\.200 s .* shoulder_pan_joint moves at 3\.72 rad/s, above its limit 3\.15: "
        r"another IK branch, or a plan at least 1\.18x too fast for the robot",
    ):
        plan_to_joint_trajectory(plan, ur5, q_init=q0)
    # the fastest knot step is 1.410x too fast, the spline through the knots 1.429x
    with pytest.raises(
        KinematicsError,
        match=r"moves shoulder_pan_joint at 4\.5 rad/s at t=0\.250 s, above its limit "
        r"3\.15; slow the plan down by 1\.43x \(slow_down=1\.43 or more",
    ):
        plan_to_joint_trajectory(plan, ur5, q_init=q0, slow_down=1.42)
    trajectory = plan_to_joint_trajectory(plan, ur5, q_init=q0, slow_down=2.0)
    assert 0.5 * 1.4 < trajectory.duration < 0.5 * 1.5
    assert np.max(np.abs(trajectory.velocities)) <= 3.15
    with pytest.raises(KinematicsError, match="slow_down must be a number >= 1; got True"):
        plan_to_joint_trajectory(plan, ur5, slow_down=True)


def test_every_infeasible_step_is_reported_with_its_time(ur5):
    q0 = ur5.home
    plan = _plan(ur5, q0, q0 + 0.3, 2.0)
    for step in (5, 6, 14):
        plan.positions[step] = [2.0, 0.0, 0.5]  # beyond the UR5's 0.85 m reach
    fast = RobotModel(robot_file(UR5), ee="tool0", home=q0, ik_restarts=0)
    result = track_plan(plan, fast, q_init=q0)
    assert not result.feasible
    assert [(p.step, round(p.time, 9), p.reason) for p in result.infeasible] == [
        (5, 0.5, "unreachable"),
        (6, 0.6, "unreachable"),
        (14, 1.4, "unreachable"),
    ]
    # the steps after an unreachable one are solved from the last reached configuration
    good = [i for i in range(len(plan.times)) if i not in (5, 6, 14)]
    for i in good:
        assert np.linalg.norm(fast.forward(result.knots[i])[0] - plan.positions[i]) <= 1e-3
    with pytest.raises(
        KinematicsError,
        match=r"IK failed at t=0\.500 s \(plan step 5\): tool0: pose position \[2\.0, 0\.0, "
        r"0\.5\].*\(and 2 more step\(s\): t=0\.600 s, t=1\.400 s\)",
    ):
        result.raise_if_infeasible()
