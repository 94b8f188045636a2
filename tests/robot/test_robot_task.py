"""Joint recordings of a real arm's model through ``learn`` and back to joint commands.

The synthetic pick-and-place task is performed by a UR5 (its URDF from example-robot-data):
the demonstrations are its joint angles and gripper. ``learn(..., robot=...)`` must turn them
into end-effector poses with the model's forward kinematics, and ``Task.joint_trajectory``
(and ``demoskill replay --robot ... --out plan.bag``) must give joint commands, within the
joint limits, whose forward kinematics follow the Cartesian plan.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from robotfiles import UR5, robot_file

import demoskill
from demoskill.demo import Demonstration
from demoskill.io import save_demonstration
from demoskill.preprocess import preprocess_auto
from synthetic_tasks import pick_place_task, random_scene


def _joint_demos(robot, demos):
    from demoskill.robot.trajectory import track_plan

    out = []
    for d in demos:
        v = d.values
        cartesian = SimpleNamespace(
            times=d.times, positions=v[:, :3], quaternions=v[:, 3:7], gripper=v[:, 7]
        )
        ik = track_plan(cartesian, robot)
        assert not ik.infeasible
        # what a joint-state recorder gives: joint angles (and the gripper) only
        out.append(
            Demonstration(
                d.times,
                np.column_stack([ik.knots, v[:, 7]]),
                (*robot.joint_names, "gripper"),
                joints=ik.knots,
                joint_names=robot.joint_names,
                scene=d.scene,
                name=d.name,
            )
        )
    return out


@pytest.fixture(scope="module")
def ur5_task():
    from demoskill.robot.model import RobotModel

    robot = RobotModel(robot_file(UR5), ee="tool0")
    demos, seg = pick_place_task(3, n_demos=3)
    joint_demos = _joint_demos(robot, demos)
    return robot, demos, seg, joint_demos


def test_learn_with_a_robot_turns_joints_into_poses(ur5_task) -> None:
    robot, demos, seg, joint_demos = ur5_task
    task = demoskill.learn(joint_demos, segmentation=seg, robot=robot)
    assert task.channels == demoskill.CARTESIAN_CHANNELS
    assert "tool0" in task.decisions["robot"]
    # the poses the joints were solved from, preprocessed as learn does (smoothed at 10 Hz)
    for learned, original in zip(task.demos, preprocess_auto(demos), strict=True):
        np.testing.assert_allclose(learned.values[:, :3], original.values[:, :3], atol=1e-4)
        assert learned.joint_names == robot.joint_names
    assert task.settings["robot"]["ee"] == "tool0"
    scene = random_scene(np.random.default_rng(4))
    plan = task.plan(scene)
    trajectory = task.joint_trajectory(plan, robot)
    low, high = robot.joint_limits
    assert np.all(trajectory.positions >= low - 1e-9) and np.all(
        trajectory.positions <= high + 1e-9
    )
    assert np.all(np.abs(trajectory.velocities) <= robot.velocity_limits + 1e-6)
    positions, _ = robot.forward_many(trajectory.positions)
    at_plan = np.searchsorted(trajectory.times, plan.times).clip(0, trajectory.n_steps - 1)
    assert np.abs(positions[at_plan] - plan.positions).max() < 1e-3


def test_joint_demos_without_a_robot_cannot_be_planned(ur5_task) -> None:
    _, _, seg, joint_demos = ur5_task
    task = demoskill.learn(joint_demos, segmentation=seg)
    with pytest.raises(demoskill.DemoskillError, match=r"--robot ARM\.urdf --ee LINK"):
        task.plan(joint_demos[0].scene)


@pytest.mark.filterwarnings("ignore::demoskill.dmp.DMPWarning")  # 20 sweeps: short segments
def test_cli_learns_joint_files_as_end_effector_poses(ur5_task, tmp_path) -> None:
    """``demoskill learn --robot`` stores the task with the end effector's poses (a short
    sampler: whether its segmentation can be replayed is not the point here)."""
    from demoskill.cli import main

    robot, demos, _, joint_demos = ur5_task
    for demo in joint_demos:
        save_demonstration(demo, tmp_path / f"{demo.name}.npz")
    files = [str(tmp_path / f"{d.name}.npz") for d in joint_demos]
    assert main(["learn", *files, "--library", str(tmp_path / "lib"), "--chains", "2",
                 "--iters", "20", "--quiet", "--robot", str(robot.path), "--ee",
                 "tool0"]) == 0  # fmt: skip
    task = demoskill.SkillLibrary.load(tmp_path / "lib").last_task()
    assert task.channels == demoskill.CARTESIAN_CHANNELS
    assert "tool0" in task.decisions["robot"] and task.settings["robot"]["ee"] == "tool0"
    for learned, original in zip(task.demos, preprocess_auto(demos), strict=True):
        np.testing.assert_allclose(learned.values[:, :3], original.values[:, :3], atol=1e-4)


def test_cli_replays_with_the_robot_into_a_joint_trajectory_bag(ur5_task, tmp_path) -> None:
    """``demoskill replay --robot --out plan.bag`` writes the joint commands
    ``Task.joint_trajectory`` gives for the plan it writes with ``--cartesian`` (a library
    task learned from the true segmentation, so that it can be replayed whatever a short
    sampler finds)."""
    from demoskill.cli import main
    from demoskill.io.joint_trajectory import load_joint_trajectory

    robot, _, seg, joint_demos = ur5_task
    demoskill.SkillLibrary.open(tmp_path / "lib").add(
        demoskill.learn(joint_demos, segmentation=seg, robot=robot)
    )
    scene = random_scene(np.random.default_rng(9))
    scene.save(tmp_path / "scene.json")
    model = ["--robot", str(robot.path), "--ee", "tool0"]
    assert main(["replay", "--library", str(tmp_path / "lib"), "--scene",
                 str(tmp_path / "scene.json"), "--out", str(tmp_path / "plan.bag"),
                 "--cartesian", str(tmp_path / "plan.npz"), "--quiet", *model]) == 0  # fmt: skip
    from_bag = load_joint_trajectory(tmp_path / "plan.bag")
    task = demoskill.SkillLibrary.load(tmp_path / "lib").last_task()
    plan = demoskill.Plan.load(tmp_path / "plan.npz")
    expected = task.joint_trajectory(plan, robot)
    assert from_bag.joint_names == robot.joint_names
    np.testing.assert_allclose(from_bag.positions, expected.positions, atol=1e-9)
    np.testing.assert_allclose(from_bag.times, expected.times, atol=1e-6)
    # a joint trajectory needs the robot; a plan is .npz
    assert main(["replay", "--library", str(tmp_path / "lib"), "--scene",
                 str(tmp_path / "scene.json"), "--out", str(tmp_path / "x.bag")]) == 2  # fmt: skip
