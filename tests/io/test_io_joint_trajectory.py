"""Joint trajectories (a plan the robot can run) in ROS 1/2 bags, CSV and NPZ: exact round
trips, a trajectory_msgs/JointTrajectory any ROS tool can read, and named faults."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from demoskill import limits
from demoskill.exceptions import DemoFormatError
from demoskill.io import load_joint_trajectory, save_joint_trajectory
from demoskill.io.joint_trajectory import ARM_TOPIC, GRIPPER_TOPIC, TRAJECTORY_TYPE
from demoskill.robot.trajectory import JointTrajectory


def _trajectory(n: int = 120) -> JointTrajectory:
    t = np.arange(n) / 100.0
    positions = np.column_stack([np.sin(t), np.cos(2 * t) - 1.0, -17.0 + 0.5 * t])
    velocities = np.column_stack([np.cos(t), -2 * np.sin(2 * t), 0.5 + 0 * t])
    return JointTrajectory(
        times=t,
        positions=positions,
        gripper=(t > 0.6).astype(float),
        velocities=velocities,
        joint_names=("l_shoulder_pan_joint", "l_elbow_flex_joint", "l_wrist_roll_joint"),
    )


@pytest.mark.parametrize("name", ["plan.bag", "plan", "plan.csv", "plan.npz"])
def test_round_trip(tmp_path, name):
    trajectory = _trajectory()
    assert save_joint_trajectory(trajectory, tmp_path / name) == tmp_path / name
    back = load_joint_trajectory(tmp_path / name)
    assert back.joint_names == trajectory.joint_names
    np.testing.assert_array_equal(back.positions, trajectory.positions)
    np.testing.assert_array_equal(back.velocities, trajectory.velocities)
    np.testing.assert_array_equal(back.gripper, trajectory.gripper)
    # bags keep time_from_start in whole nanoseconds
    np.testing.assert_allclose(back.times, trajectory.times, atol=0.5e-9, rtol=0)
    assert [p.name for p in tmp_path.iterdir()] == [name]  # nothing temporary left


def test_ros2_mcap_storage(tmp_path):
    save_joint_trajectory(_trajectory(), tmp_path / "plan", storage="mcap")
    assert sorted(p.suffix for p in (tmp_path / "plan").iterdir()) == [".mcap", ".yaml"]
    assert load_joint_trajectory(tmp_path / "plan").n_steps == 120
    with pytest.raises(DemoFormatError, match="unknown ROS 2 storage 'zip'"):
        save_joint_trajectory(_trajectory(), tmp_path / "other", storage="zip")


@pytest.mark.parametrize("ros2", [False, True])
def test_the_bag_holds_a_standard_joint_trajectory(tmp_path, ros2):
    """What a ROS tool sees: one JointTrajectory per topic, stamps 0, time_from_start."""
    from rosbags.highlevel import AnyReader

    path = tmp_path / ("plan" if ros2 else "plan.bag")
    trajectory = _trajectory()
    save_joint_trajectory(trajectory, path)
    with AnyReader([path]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {
            ARM_TOPIC: TRAJECTORY_TYPE,
            GRIPPER_TOPIC: TRAJECTORY_TYPE,
        }
        messages = {c.topic: reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()}
    arm = messages[ARM_TOPIC]
    assert list(arm.joint_names) == list(trajectory.joint_names)
    assert len(arm.points) == 120 and arm.header.stamp.sec == 0
    point = arm.points[37]
    assert (point.time_from_start.sec, point.time_from_start.nanosec) == (0, 370_000_000)
    np.testing.assert_array_equal(point.positions, trajectory.positions[37])
    np.testing.assert_array_equal(point.velocities, trajectory.velocities[37])
    assert list(messages[GRIPPER_TOPIC].joint_names) == ["gripper"]


def test_a_bag_without_velocities_or_gripper_is_read(tmp_path):
    """A JointTrajectory written by another tool: velocities from finite differences."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    T = store.types
    points = [
        T["trajectory_msgs/msg/JointTrajectoryPoint"](
            positions=np.array([0.5 * k]),
            velocities=np.zeros(0),
            accelerations=np.zeros(0),
            effort=np.zeros(0),
            time_from_start=T["builtin_interfaces/msg/Duration"](sec=k, nanosec=0),
        )
        for k in range(4)
    ]
    stamp = T["builtin_interfaces/msg/Time"](sec=0, nanosec=0)
    message = T[TRAJECTORY_TYPE](
        header=T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=""),
        joint_names=["j"],
        points=points,
    )
    path = tmp_path / "other.bag"
    with Writer(path) as writer:
        connection = writer.add_connection("/arm/command", TRAJECTORY_TYPE, typestore=store)
        writer.write(connection, 1, store.serialize_ros1(message, TRAJECTORY_TYPE))
    back = load_joint_trajectory(path)
    np.testing.assert_array_equal(back.times, [0, 1, 2, 3])
    np.testing.assert_allclose(back.velocities[:, 0], 0.5)
    np.testing.assert_array_equal(back.gripper, 0.0)
    with pytest.raises(DemoFormatError, match=r"topic /nope holds no trajectory_msgs"):
        load_joint_trajectory(path, topic="/nope")


def test_faults_are_named(tmp_path: Path):
    with pytest.raises(DemoFormatError, match=r"unknown joint trajectory format '\.txt'"):
        save_joint_trajectory(_trajectory(), tmp_path / "plan.txt")
    with pytest.raises(DemoFormatError, match="no such file"):
        load_joint_trajectory(tmp_path / "missing.bag")
    (tmp_path / "bad.csv").write_text("t,a,b\n0,1,2\n")
    with pytest.raises(DemoFormatError, match="header must be t, <joints>"):
        load_joint_trajectory(tmp_path / "bad.csv")
    (tmp_path / "back.csv").write_text("t,a,a_velocity,gripper\n0,1,0,0\n0,2,0,0\n")
    with pytest.raises(DemoFormatError, match="point 1: times must strictly increase"):
        load_joint_trajectory(tmp_path / "back.csv")
    np.savez(tmp_path / "demo.npz", times=np.arange(3.0), values=np.ones((3, 1)))
    with pytest.raises(DemoFormatError, match="missing array 'positions'"):
        load_joint_trajectory(tmp_path / "demo.npz")
    wild = _trajectory()
    positions = wild.positions.copy()
    positions[5, 1] = 1e80
    save_joint_trajectory(
        JointTrajectory(wild.times, positions, wild.gripper, wild.velocities, wild.joint_names),
        tmp_path / "wild.npz",
    )
    with pytest.raises(DemoFormatError, match="point 5: l_elbow_flex_joint = 1e"):
        load_joint_trajectory(tmp_path / "wild.npz")


def test_an_npz_over_the_archive_limit_is_refused_in_one_line(tmp_path, monkeypatch):
    """The .npz reader is bounded like every archive reader (DEMOSKILL_MAX_ARCHIVE_BYTES)."""
    path = save_joint_trajectory(_trajectory(), tmp_path / "plan.npz")
    with zipfile.ZipFile(path) as archive:
        unpacked = sum(info.file_size for info in archive.infolist())
    monkeypatch.setenv(limits.ARCHIVE_BYTES_VARIABLE, str(unpacked - 1))
    with pytest.raises(DemoFormatError) as caught:
        load_joint_trajectory(path)
    assert str(caught.value) == (
        f"{path}: unpacks to {limits.format_bytes(unpacked)} (by its directory), more than the "
        f"limit of {limits.format_bytes(unpacked - 1)}; if the file is genuine, raise the limit "
        f"with the environment variable {limits.ARCHIVE_BYTES_VARIABLE} (bytes; "
        "docs/reliability.md)"
    )
    monkeypatch.setenv(limits.ARCHIVE_BYTES_VARIABLE, str(unpacked))
    assert load_joint_trajectory(path).n_steps == 120
    np.savez(tmp_path / "pickled.npz", times=np.array([object()], dtype=object))
    with pytest.raises(DemoFormatError, match=r"pickled\.npz: array 'times': holds Python objects"):
        load_joint_trajectory(tmp_path / "pickled.npz")
