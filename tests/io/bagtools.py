"""Bags written by the tests with rosbags' writers: a robot recording with standard and custom
message types at three different rates (imported by the tests of this folder)."""

from __future__ import annotations

import sqlite3
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

#: Custom message types of an imaginary robot ("pkg/msg/Name": definition).
CUSTOM_MSGS = {
    "my_msgs/msg/ObjectState": "string name\ngeometry_msgs/Pose pose\n",
    "my_msgs/msg/WorldModel": "std_msgs/Header header\nmy_msgs/ObjectState[] objects\n",
    "my_msgs/msg/TrajectoryPoint": "float64[] positions\n",
    "my_msgs/msg/ControllerState": (
        "std_msgs/Header header\nmy_msgs/TrajectoryPoint actual\nfloat64 process_value\n"
    ),
}

START_S = 1000  # header stamps start here (seconds)
JOINT_ORDER = ("j3", "j1", "j2")  # recorded order; the mapping selects j1 j2 j3


def pose_at(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """End-effector position (n, 3) and quaternion (n, 4) at t seconds after the start."""
    position = np.column_stack([t, 2 * t, 0.5 + 0 * t])
    angle = 0.3 * t
    zeros = np.zeros_like(t)
    return position, np.column_stack([zeros, zeros, np.sin(angle / 2), np.cos(angle / 2)])


def joints_at(t: np.ndarray) -> np.ndarray:
    """j1 j2 j3 (n, 3) at t seconds: linear in time, so interpolation is exact."""
    return np.column_stack([0.1 * t, -0.2 * t, 0.3 + 0.05 * t])


def gripper_at(t: np.ndarray) -> np.ndarray:
    return np.where(t >= 1.0, 0.04, 0.0)


ROBOT_MAPPING: dict[str, Any] = {
    "channels": [
        {"topic": "/ee_pose", "field": "pose"},
        {"topic": "/gripper", "field": "process_value", "names": ["gripper"]},
        {"topic": "/gripper", "field": "actual.positions", "names": ["a1", "a2"]},
    ],
    "joints": {"topic": "/joint_states", "field": "position", "select": ["j1", "j2", "j3"]},
    "objects": {"topic": "/world", "field": "objects", "name": "name", "pose": "pose"},
}


def _typestore(ros2: bool) -> Any:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE if ros2 else Stores.ROS1_NOETIC)
    types: dict = {}
    for name, text in CUSTOM_MSGS.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def write_robot_bag(
    path: Path,
    ros2: bool,
    duration: float = 2.0,
    edit: Callable[[str, int, Any], Any] | None = None,
    skip: tuple[str, ...] = (),
) -> Path:
    """A recording: /ee_pose PoseStamped 30 Hz, /joint_states JointState 100 Hz, /gripper
    custom ControllerState 10 Hz, /world custom WorldModel once. ``edit(topic, index, msg)``
    may return a changed message (to inject faults)."""
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import Writer as Writer2

    store = _typestore(ros2)
    T = store.types
    serialize = store.serialize_cdr if ros2 else store.serialize_ros1

    def header(ns: int) -> Any:
        stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
        if ros2:
            return T["std_msgs/msg/Header"](stamp=stamp, frame_id="base")
        return T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id="base")

    def pose(p: np.ndarray, q: np.ndarray) -> Any:
        return T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
            orientation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
        )

    def stamps(rate: float) -> list[int]:
        n = round(duration * rate)
        return [START_S * 10**9 + round(k * 10**9 / rate) for k in range(n)]

    streams: dict[str, tuple[str, list]] = {}
    pose_msgs = []
    for ns in stamps(30):
        t = np.array([(ns - START_S * 10**9) / 1e9])
        p, q = pose_at(t)
        pose_msgs.append(
            (ns, T["geometry_msgs/msg/PoseStamped"](header=header(ns), pose=pose(p[0], q[0])))
        )
    streams["/ee_pose"] = ("geometry_msgs/msg/PoseStamped", pose_msgs)
    joint_msgs = []
    for ns in stamps(100):
        t = np.array([(ns - START_S * 10**9) / 1e9])
        q = dict(zip(("j1", "j2", "j3"), joints_at(t)[0], strict=True))
        joint_msgs.append(
            (
                ns,
                T["sensor_msgs/msg/JointState"](
                    header=header(ns),
                    name=list(JOINT_ORDER),
                    position=np.array([q[j] for j in JOINT_ORDER]),
                    velocity=np.zeros(3),
                    effort=np.zeros(0),
                ),
            )
        )
    streams["/joint_states"] = ("sensor_msgs/msg/JointState", joint_msgs)
    grip_msgs = []
    for ns in stamps(10):
        t = (ns - START_S * 10**9) / 1e9
        grip_msgs.append(
            (
                ns,
                T["my_msgs/msg/ControllerState"](
                    header=header(ns),
                    actual=T["my_msgs/msg/TrajectoryPoint"](positions=np.array([t, -t])),
                    process_value=float(gripper_at(np.array([t]))[0]),
                ),
            )
        )
    streams["/gripper"] = ("my_msgs/msg/ControllerState", grip_msgs)
    objects = [
        T["my_msgs/msg/ObjectState"](
            name="block", pose=pose(np.array([0.5, 0.1, 0.02]), np.array([0, 0, 0, 1.0]))
        ),
        T["my_msgs/msg/ObjectState"](
            name="cup", pose=pose(np.array([0.4, -0.2, 0.05]), np.array([0, 0, 1.0, 0]))
        ),
    ]
    first = START_S * 10**9
    streams["/world"] = (
        "my_msgs/msg/WorldModel",
        [(first, T["my_msgs/msg/WorldModel"](header=header(first), objects=objects))],
    )

    writer = Writer2(path, version=9) if ros2 else Writer1(path)
    with writer:
        for topic, (kind, messages) in streams.items():
            if topic in skip:
                continue
            conn = writer.add_connection(topic, kind, typestore=store)
            for index, (ns, message) in enumerate(messages):
                if edit is not None:
                    message = edit(topic, index, message)
                writer.write(conn, ns, serialize(message, kind))
    return path


def strip_definitions(bag: Path) -> None:
    """Make a ROS 2 bag look recorded before Iron: no embedded message definitions."""
    (db,) = bag.glob("*.db3")
    with sqlite3.connect(db) as connection:
        connection.execute("DELETE FROM message_definitions")


def write_msg_files(folder: Path) -> list[Path]:
    """The custom types as ``my_msgs/msg/<Type>.msg`` files under ``folder``."""
    files = []
    for name, text in CUSTOM_MSGS.items():
        file = folder / (name + ".msg")
        file.parent.mkdir(parents=True, exist_ok=True)
        file.write_text(text)
        files.append(file)
    return files
