"""Franka Panda kinematics on the MuJoCo model: published DH parameters, IK along plans."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

pytest.importorskip("mujoco")

from demoskill.exceptions import KinematicsError
from demoskill.robot.kinematics import Kinematics
from demoskill.robot.panda import PandaKinematics
from demoskill.robot.trajectory import plan_to_joint_trajectory

pytestmark = pytest.mark.sim

#: Franka Emika's published (modified, Craig) DH parameters of the Panda: a, d, alpha.
DH_A = (0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088)
DH_D = (0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0)
DH_ALPHA = (0.0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2)
FLANGE = 0.107  # link 7 to flange, along z
SITE_BEYOND_FLANGE = 0.103  # the model's end-effector site sits 0.210 m beyond link 7


def _craig(a: float, d: float, alpha: float, theta: float) -> np.ndarray:
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array(
        [
            [ct, -st, 0, a],
            [st * ca, ct * ca, -sa, -d * sa],
            [st * sa, ct * sa, ca, d * ca],
            [0, 0, 0, 1],
        ]
    )


def _dh_site_position(q: np.ndarray) -> np.ndarray:
    theta = np.array(q, dtype=float)
    theta[5] += np.pi / 2  # the kitchen model's joint 6 is offset by a quarter turn
    transform = np.eye(4)
    for i in range(7):
        transform = transform @ _craig(DH_A[i], DH_D[i], DH_ALPHA[i], theta[i])
    transform = transform @ _craig(0.0, FLANGE + SITE_BEYOND_FLANGE, 0.0, 0.0)
    return transform[:3, 3]


@pytest.fixture(scope="module")
def panda() -> PandaKinematics:
    return PandaKinematics()


def test_panda_is_a_kinematics(panda):
    assert isinstance(panda, Kinematics)
    assert panda.n_joints == 7
    assert panda.joint_names[0] == "robot:panda0_joint1"
    lower, upper = panda.joint_limits
    np.testing.assert_allclose(lower[[0, 3]], [-2.8973, -3.0718])
    np.testing.assert_allclose(upper[[1, 3]], [1.7628, -0.4])
    assert np.all((panda.home > lower) & (panda.home < upper))


def test_forward_matches_published_dh_parameters(panda, rng):
    lower, upper = panda.joint_limits
    for _ in range(50):
        q = rng.uniform(lower, upper)
        position, quaternion = panda.forward(q)
        assert np.linalg.norm(position - _dh_site_position(q)) < 1e-3
        assert np.linalg.norm(quaternion) == pytest.approx(1.0)


def test_home_points_the_hand_down(panda):
    position, quaternion = panda.forward(panda.home)
    from scipy.spatial.transform import Rotation

    z_axis = Rotation.from_quat(quaternion).apply([0.0, 0.0, 1.0])
    np.testing.assert_allclose(z_axis, [0, 0, -1], atol=0.01)
    assert position[2] > 0.3 and position[1] < -0.3  # high and beside the table region


@dataclass
class Plan:
    times: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray
    gripper: np.ndarray


def random_reachable_plan(panda: PandaKinematics, rng: np.random.Generator) -> Plan:
    """A plan that is reachable by construction: FK of a smooth random joint path from home.

    Three random waypoints, each a random step of up to ±0.6 rad per joint from the previous
    one (inside the limits with a margin), joined by a clamped cubic spline over 4–8 s and
    sampled at 10 Hz like a DMP plan.
    """
    lower, upper = panda.joint_limits
    margin = 0.1 * (upper - lower)
    waypoints = [panda.home]
    for _ in range(3):
        waypoints.append(
            np.clip(waypoints[-1] + rng.uniform(-0.6, 0.6, 7), lower + margin, upper - margin)
        )
    duration = rng.uniform(4.0, 8.0)
    spline = CubicSpline(np.linspace(0, duration, 4), np.array(waypoints), bc_type="clamped")
    times = np.arange(0.0, duration + 1e-9, 0.1)
    poses = [panda.forward(q) for q in spline(times)]
    return Plan(
        times,
        np.array([p for p, _ in poses]),
        np.array([q for _, q in poses]),
        np.zeros(len(times)),
    )


def _check_plan_tracked(panda: PandaKinematics, plan: Plan) -> None:
    trajectory = plan_to_joint_trajectory(plan, panda, rate=100.0)
    lower, upper = panda.joint_limits
    assert np.all(trajectory.positions >= lower) and np.all(trajectory.positions <= upper)
    at_plan_times = np.searchsorted(trajectory.times, plan.times - 1e-9)
    np.testing.assert_allclose(trajectory.times[at_plan_times], plan.times, atol=1e-9)
    for i, k in enumerate(at_plan_times):
        position, quaternion = panda.forward(trajectory.positions[k])
        assert np.linalg.norm(position - plan.positions[i]) <= 1e-3
        angle = 2 * np.arccos(min(1.0, abs(float(np.dot(quaternion, plan.quaternions[i])))))
        assert angle <= 0.01


def test_ik_tracks_100_random_plans(panda, seed):
    """Fast enough (~10 s) for the default run."""
    rng = np.random.default_rng(seed)
    for _ in range(100):
        _check_plan_tracked(panda, random_reachable_plan(panda, rng))


def test_unreachable_pose_is_reported(panda):
    _, quaternion = panda.forward(panda.home)
    with pytest.raises(KinematicsError, match="not reached"):
        panda.inverse(np.array([1.5, 0.0, 0.3]), quaternion, panda.home)  # reach is ~0.85 m
    with pytest.raises(KinematicsError, match="not reached"):
        panda.inverse(np.array([0.0, 0.0, 0.1]), quaternion, panda.home)  # inside the base


def test_unreachable_step_in_a_plan_names_its_time(panda, rng):
    plan = random_reachable_plan(panda, rng)
    plan.positions[12] = [1.5, 0.0, 0.3]
    with pytest.raises(KinematicsError, match=r"t=1\.200 s \(plan step 12\)"):
        plan_to_joint_trajectory(plan, panda)


def test_branch_jump_between_knots_is_reported(panda):
    q_far = panda.home + np.array([0.8, 0, 0, 0, 0, 0, 0])
    poses = [panda.forward(panda.home), panda.forward(q_far)]
    plan = Plan(
        np.array([0.0, 0.1]),
        np.array([p for p, _ in poses]),
        np.array([q for _, q in poses]),
        np.zeros(2),
    )
    with pytest.raises(KinematicsError, match=r"jumps at t=0\.100 s"):
        plan_to_joint_trajectory(plan, panda)
    plan.times = np.array([0.0, 1.0])  # the same move over a second is fine
    trajectory = plan_to_joint_trajectory(plan, panda)
    position, _ = panda.forward(trajectory.positions[-1])
    assert np.linalg.norm(position - poses[1][0]) <= 1e-3
