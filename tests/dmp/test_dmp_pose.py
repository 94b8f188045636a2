"""PoseDMP: position + orientation + gripper in the layout x y z qx qy qz qw gripper."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from demoskill.demo import CARTESIAN_CHANNELS
from demoskill.dmp import PoseDMP
from demoskill.exceptions import DMPError, InvalidDemonstrationError, NotFittedError

from .demos import angle_between, pose_demo


@pytest.mark.parametrize("orientation", ["quaternion", "componentwise"])
def test_pose_reproduction_and_layout(orientation):
    times, values = pose_demo()
    dmp = PoseDMP(orientation=orientation).fit(times, values)
    plan = dmp.plan()
    assert plan.channels == CARTESIAN_CHANNELS and plan.positions.shape[1] == 8
    n = len(times)
    err = np.sqrt(np.mean((plan.positions[:n] - values) ** 2, axis=0))
    span = np.ptp(values, axis=0)
    assert np.all(err[[0, 1, 2, 7]] < 0.01 * span[[0, 1, 2, 7]])
    angles = angle_between(plan.positions[:n, 3:7], values[:, 3:7])
    assert np.sqrt(np.mean(angles**2)) < 0.01 * angle_between(values[:, 3:7], values[:1, 3:7]).max()
    np.testing.assert_allclose(np.linalg.norm(plan.positions[:, 3:7], axis=1), 1.0, atol=1e-12)


@pytest.mark.parametrize("orientation", ["quaternion", "componentwise"])
def test_new_poses_reach_every_part_of_the_goal(orientation, rng):
    times, values = pose_demo()
    dmp = PoseDMP(orientation=orientation).fit(times, values)
    goals = np.tile(dmp.goal_, (5, 1))
    goals[:, :3] += rng.uniform(-0.2, 0.2, size=(5, 3))
    goals[:, 3:7] = Rotation.random(5, random_state=3).as_quat()
    goals[:, 7] = rng.uniform(0.0, 0.08, size=5)
    for plan, goal in zip(dmp.plan_batch(goals=goals), goals, strict=True):
        assert plan.converged and plan.duration >= dmp.tau_
        span = np.maximum(np.ptp(values[:, :3], axis=0), np.abs(goal[:3] - dmp.start_[:3]))
        assert np.all(np.abs(plan.positions[-1, :3] - goal[:3]) <= 0.01 * span + 1e-8)
        assert angle_between(plan.positions[-1:, 3:7], goal[None, 3:7])[0] < 0.05
        np.testing.assert_allclose(np.linalg.norm(plan.positions[:, 3:7], axis=1), 1.0)
        lo = min(values[:, 7].min(), goal[7])
        hi = max(values[:, 7].max(), dmp.start_[7], goal[7])
        assert lo - 1e-12 <= plan.positions[:, 7].min() and plan.positions[:, 7].max() <= hi + 1e-12


def test_channel_order_and_gripperless_poses():
    times, values = pose_demo()
    order = [7, 3, 4, 5, 6, 0, 1, 2]
    shuffled = values[:, order]
    names = [CARTESIAN_CHANNELS[i] for i in order]
    a = PoseDMP().fit(times, values).plan()
    b = PoseDMP().fit(times, shuffled, channels=names).plan()
    np.testing.assert_allclose(a.positions, b.positions, atol=1e-12)
    seven = PoseDMP().fit(times, values[:, :7])
    assert seven.channels_ == CARTESIAN_CHANNELS[:7] and seven.gripper_dmp_ is None
    plan = seven.plan()
    assert plan.positions.shape[1] == 7
    np.testing.assert_allclose(plan.positions, a.positions[: plan.n_steps, :7], atol=1e-9)


def test_gripper_stays_within_its_demonstrated_range():
    times, values = pose_demo()
    values = values.copy()
    values[:, 7] = np.where(times < 2.0, 0.08, 0.0)  # a step: a DMP alone would overshoot it
    plan = PoseDMP().fit(times, values).plan()
    assert plan.positions[:, 7].min() >= 0.0 and plan.positions[:, 7].max() <= 0.08
    clipped = (plan.positions[:, 7] == 0.0) | (plan.positions[:, 7] == 0.08)
    assert clipped.sum() > 5  # the unclipped DMP overshoots both ends of the step
    assert np.all(plan.velocities[clipped, 7] == 0.0)


def test_weights_round_trip_and_initial_velocity_layout():
    times, values = pose_demo()
    dmp = PoseDMP(n_basis=10).fit(times, values)
    weights = dmp.weights_
    assert weights.shape == (10, 3 + 3 + 1)
    dmp.weights_ = weights * 0.5
    np.testing.assert_allclose(dmp.position_dmp_.weights_, weights[:, :3] * 0.5)
    with pytest.raises(DMPError, match="7 columns"):
        dmp.weights_ = np.zeros((10, 8))
    q0 = dmp.start_[3:7]
    omega = np.array([0.0, 0.0, 0.5])
    q_dot = 0.5 * np.r_[np.cross(omega, q0[:3]) + q0[3] * omega, -omega @ q0[:3]]
    rate = np.r_[0.1, -0.05, 0.0, q_dot, 0.01]
    plan = dmp.plan(initial_velocity=rate)
    np.testing.assert_allclose(plan.velocities[0], rate, atol=1e-12)


def test_pose_errors_name_the_problem():
    times, values = pose_demo()
    with pytest.raises(NotFittedError):
        PoseDMP().plan()
    with pytest.raises(DMPError, match="orientation must be one of"):
        PoseDMP(orientation="euler").fit(times, values)
    with pytest.raises(InvalidDemonstrationError, match="expected 8"):
        PoseDMP().fit(times, values[:, :5])
    with pytest.raises(InvalidDemonstrationError, match=r"lack \['qw'\]"):
        PoseDMP().fit(times, values[:, :7], channels=["x", "y", "z", "qx", "qy", "qz", "w"])
    dmp = PoseDMP().fit(times, values)
    with pytest.raises(DMPError, match="8 values per pose"):
        dmp.plan(goal=np.zeros(7))


def test_several_pose_segments_fit_jointly():
    segments = [pose_demo(duration) for duration in (3.6, 4.0, 4.4)]
    dmp = PoseDMP().fit([t for t, _ in segments], [v for _, v in segments])
    assert dmp.position_dmp_.n_segments_ == 3 and dmp.tau_ == pytest.approx(4.0)
    times, values = pose_demo(4.0)
    plan = dmp.plan()
    err = np.sqrt(np.mean((plan.positions[: len(times), :3] - values[:, :3]) ** 2, axis=0))
    assert np.all(err < 0.01 * np.ptp(values[:, :3], axis=0))
