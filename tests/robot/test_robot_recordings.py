"""A PR2's joint recording, written as the robot writes it (every joint, shuffled, split into
parts), read back and turned into Cartesian demonstrations through the robot's URDF:
end-effector poses in the torso frame, the recorded joints kept, continuous joints unwrapped,
joints the recording lacks held at the neutral."""

from __future__ import annotations

import numpy as np
import pytest
from robotfiles import PR2, robot_file

pytest.importorskip("pinocchio")

from demoskill.demo import CARTESIAN_CHANNELS
from demoskill.exceptions import InvalidDemonstrationError
from demoskill.io import load_demonstrations
from demoskill.io.robot_recording import robot_recording_mapping, write_robot_recording
from demoskill.preprocess import cartesian_from_joints, unwrap_continuous_joints
from demoskill.robot.model import RobotModel


@pytest.fixture(scope="module")
def pr2() -> RobotModel:
    return RobotModel(robot_file(PR2), ee="l_gripper_tool_frame", base="torso_lift_link")


def _pr2_recording(pr2: RobotModel, tmp_path, parts: int = 2) -> tuple[list, np.ndarray]:
    """2 s at 100 Hz of the left arm (its wrist roll turning through -17 rad, recorded wrapped
    into (-π, π] as some drivers do), the torso and the right shoulder pan."""
    t = np.arange(200) / 100.0
    arm = pr2.home + 0.3 * np.sin(np.outer(t, np.arange(1, 8)) / 2)
    roll = pr2.joint_names.index("l_wrist_roll_joint")
    arm[:, roll] = -15.0 - 1.0 * t  # two and a half turns down to -17 rad
    recorded = arm.copy()
    recorded[:, roll] = np.angle(np.exp(1j * arm[:, roll]))
    names = [*pr2.joint_names, "torso_lift_joint", "r_shoulder_pan_joint"]
    positions = np.column_stack([recorded, 0.1 + 0 * t, -0.5 + 0 * t])
    paths = write_robot_recording(
        tmp_path / "demo.bag", t, names, positions, 0.08 * (t > 1), parts=parts, part_gap=0.3
    )
    return paths, arm


def test_joint_recording_becomes_cartesian_in_the_torso_frame(pr2, tmp_path):
    paths, truth = _pr2_recording(pr2, tmp_path)
    (raw,) = load_demonstrations(paths, mapping=robot_recording_mapping(), join=True)
    assert raw.name == "demo" and len(raw.joint_names) == 9
    demo = cartesian_from_joints(raw, pr2)
    assert demo.channels == CARTESIAN_CHANNELS
    assert demo.joint_names == pr2.joint_names
    rows = np.round(demo.times * 100).astype(int)
    # the wrapped wrist roll is unwrapped: continuous, and the truth up to whole turns
    roll = demo.joints[:, pr2.joint_names.index("l_wrist_roll_joint")]
    assert np.max(np.abs(np.diff(roll))) < 0.5  # 1 rad/s, across the 0.31 s gap too
    turns = (truth[rows, 6] - roll) / (2 * np.pi)
    np.testing.assert_allclose(turns, np.round(turns[0]), atol=1e-9)
    # poses are the model's FK of the recorded joints, row by row
    positions, quaternions = pr2.forward_many(truth[rows])
    np.testing.assert_allclose(demo.select(["x", "y", "z"]), positions, atol=1e-12)
    same = np.abs(np.sum(demo.select(["qx", "qy", "qz", "qw"]) * quaternions, axis=1))
    np.testing.assert_allclose(same, 1.0, atol=1e-12)
    np.testing.assert_allclose(demo.channel("gripper"), 0.08 * (rows >= 100))
    assert demo.metadata["robot"] == {
        "model": str(pr2.path),
        "ee": "l_gripper_tool_frame",
        "base": "torso_lift_link",
        "joints": list(pr2.joint_names),
        "continuous": ["l_forearm_roll_joint", "l_wrist_roll_joint"],
        "held": {},
    }
    assert demo.metadata["join_gaps_s"] == raw.metadata["join_gaps_s"]


def test_joints_the_recording_lacks_are_held_at_neutral(tmp_path):
    whole = RobotModel(robot_file(PR2), ee="l_gripper_tool_frame")  # torso lift on the chain
    paths, _ = _pr2_recording(
        RobotModel(robot_file(PR2), ee="l_gripper_tool_frame", base="torso_lift_link"),
        tmp_path,
        parts=1,
    )
    mapping = robot_recording_mapping(joint_names=whole.joint_names[1:])  # no torso
    (raw,) = load_demonstrations(paths, mapping=mapping)
    demo = cartesian_from_joints(raw, whole)
    assert demo.metadata["robot"]["held"] == {"torso_lift_joint": 0.0}
    assert demo.joint_names == whole.joint_names[1:]
    expected, _ = whole.forward(np.r_[0.0, demo.joints[0]])
    np.testing.assert_allclose(demo.select(["x", "y", "z"])[0], expected, atol=1e-12)


def test_a_recording_without_the_arm_is_refused(pr2, tmp_path):
    paths, _ = _pr2_recording(pr2, tmp_path, parts=1)
    (raw,) = load_demonstrations(
        paths, mapping=robot_recording_mapping(joint_names=["r_shoulder_pan_joint"])
    )
    with pytest.raises(Exception, match="the recording has none of the joints that move"):
        cartesian_from_joints(raw, pr2)
    odd = raw.replace(joints=None, joint_names=None)
    with pytest.raises(InvalidDemonstrationError, match="has no channel 'l_shoulder_pan_joint'"):
        cartesian_from_joints(odd, pr2, joint_channels=list(pr2.joint_names))


def test_unwrap_continuous_joints_of_a_joint_space_demo(pr2, tmp_path):
    paths, _ = _pr2_recording(pr2, tmp_path, parts=1)
    mapping = robot_recording_mapping(joint_names=pr2.joint_names)
    (raw,) = load_demonstrations(paths, mapping=mapping)
    unwrapped = unwrap_continuous_joints(raw, pr2)
    roll = unwrapped.joints[:, 6]
    assert np.max(np.abs(np.diff(roll))) < 0.1 and np.max(np.abs(np.diff(raw.joints[:, 6]))) > 6
    np.testing.assert_array_equal(unwrapped.joints[:, :6], raw.joints[:, :6])
