"""PoseDMP: position + orientation + gripper in the layout x y z qx qy qz qw gripper."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from demoskill.demo import CARTESIAN_CHANNELS
from demoskill.dmp import PoseDMP
from demoskill.exceptions import DMPError, InvalidDemonstrationError, NotFittedError

from .demos import angle_between, pose_demo


@pytest.mark.parametrize("orientation", ["log", "quaternion", "componentwise"])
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


@pytest.mark.parametrize("orientation", ["log", "quaternion", "componentwise"])
def test_new_poses_reach_every_part_of_the_goal(orientation, rng):
    times, values = pose_demo()
    dmp = PoseDMP(orientation=orientation).fit(times, values)
    goals = np.tile(dmp.goal_, (5, 1))
    goals[:, :3] += rng.uniform(-0.2, 0.2, size=(5, 3))
    goals[:, 3:7] = Rotation.random(5, random_state=3).as_quat()
    goals[:, 7] = rng.uniform(0.0, 0.08, size=5)
    for plan, goal in zip(dmp.plan_batch(goals=goals), goals, strict=True):
        assert plan.converged and dmp.tau_ <= plan.duration <= 2 * dmp.tau_
        # Every part ends exactly at its goal, at rest (the goal-reaching phase).
        np.testing.assert_allclose(plan.positions[-1, :3], goal[:3], atol=1e-12)
        assert angle_between(plan.positions[-1:, 3:7], goal[None, 3:7])[0] < 1e-7
        assert plan.positions[-1, 7] == pytest.approx(goal[7], abs=1e-12)
        np.testing.assert_allclose(plan.velocities[-1], 0.0, atol=1e-9)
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


def descent_demo(duration: float = 2.0, rate: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """A vertical descent: x, y, orientation and gripper constant, z down 10 cm; (n, 8)."""
    times = np.linspace(0.0, duration, round(duration * rate) + 1)
    u = times / duration
    z = 0.25 - 0.10 * (10 * u**3 - 15 * u**4 + 6 * u**5)
    n = len(times)
    hand_down = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    return times, np.c_[np.full(n, 0.5), np.full(n, 0.1), z, hand_down, np.zeros(n)]


def test_a_dimension_that_stays_constant_does_not_delay_the_plan():
    # Replay starts a segment where the previous one stopped: y must move 3 mm although it
    # never moved in the demonstration. The goal-reaching phase ends exactly at the goal, at
    # rest, soon after τ; the paper's stopping rule with a per-dimension 1 % of y's own
    # movement (30 µm) waits for the spring's exponential tail.
    times, values = descent_demo()
    dmp = PoseDMP().fit(times, values)
    start = dmp.start_ + np.r_[0.08, -0.05 + 0.003, 0.0, np.zeros(5)]
    goal = dmp.goal_ + np.r_[0.08, -0.05, 0.0, np.zeros(5)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        plan = dmp.plan(start=start, goal=goal)
    assert plan.converged
    assert dmp.tau_ - 1e-9 <= plan.duration <= 1.15 * dmp.tau_
    np.testing.assert_allclose(plan.positions[-1], goal, atol=1e-12)
    np.testing.assert_allclose(plan.velocities[-1], 0.0, atol=1e-12)
    old_rule = 0.01 * np.abs(goal[:3] - start[:3]) + 1e-9  # per dimension, the former default
    slow = dmp.plan(start=start, goal=goal, position_threshold=old_rule, arrival="spring")
    assert slow.duration > 1.5 * dmp.tau_


def test_spring_thresholds_are_isotropic_in_radians_and_gripper_scaled():
    times, values = descent_demo()
    values[:, 7] = 0.04  # a gripper held half open: range 0 in this segment
    dmp = PoseDMP().fit(times, values)
    assert dmp.gripper_scale_ == pytest.approx(0.04)
    start, goal = dmp.start_.copy(), dmp.goal_.copy()
    start[7] = 0.04 + 3e-4  # where the previous segment left the gripper, within its threshold
    plan = dmp.plan(start=start, goal=goal, arrival="spring")
    assert plan.converged and plan.duration <= 1.15 * dmp.tau_
    assert abs(plan.positions[-1, 7] - goal[7]) <= 0.01 * 0.04 + 1e-8
    slow = dmp.plan(start=start, goal=goal, gripper_threshold=0.01 * 3e-4, arrival="spring")
    assert slow.duration > 1.5 * dmp.tau_
    position = dmp.position_dmp_._prepare(start[None, :3], goal[None, :3], *[None] * 5)[0]
    np.testing.assert_allclose(position.thresholds, [[0.01 * 0.1] * 3], rtol=1e-3)
    turn = dmp.orientation_dmp_._prepare(start[None, 3:7], goal[None, 3:7], *[None] * 5)[0]
    np.testing.assert_allclose(turn.thresholds, [[0.01]], rtol=1e-9)  # 1 % of 1 rad
    with pytest.raises(DMPError, match="apply to arrival='spring'"):
        dmp.plan(gripper_threshold=0.01)


def test_a_standing_arm_arrives_without_a_tail_and_position_extent_floors_the_spring():
    # A grasp: the arm stands still (range 0) while the gripper closes; replay starts it 2 mm
    # off. The goal-reaching phase needs no threshold. For the paper's stopping rule: own
    # extent 2 mm → threshold 20 µm and a long tail; a 0.8 m workspace → 8 mm.
    times = np.linspace(0.0, 1.0, 11)
    u = times / times[-1]
    gripper = 10 * u**3 - 15 * u**4 + 6 * u**5
    n = len(times)
    values = np.c_[np.tile([0.5, 0.1, 0.15, 1.0, 0.0, 0.0, 0.0], (n, 1)), gripper]
    start = values[0] + np.r_[0.0, 0.002, 0.0, np.zeros(5)]
    blend = PoseDMP().fit(times, values).plan(start=start, goal=values[-1])
    assert blend.duration <= 1.3
    np.testing.assert_allclose(blend.positions[-1], values[-1], atol=1e-12)
    own = PoseDMP().fit(times, values).plan(start=start, goal=values[-1], arrival="spring")
    floored = PoseDMP(position_extent=0.8).fit(times, values)
    floored = floored.plan(start=start, goal=values[-1], arrival="spring")
    assert floored.converged and floored.duration <= 1.15
    assert own.duration > 1.4 * floored.duration
    assert np.all(np.abs(floored.positions[-1, :3] - values[-1, :3]) <= 0.008)
    with pytest.raises(DMPError, match="position_extent"):
        PoseDMP(position_extent=-1.0).fit(times, values)
