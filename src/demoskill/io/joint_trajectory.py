"""A plan the robot can run: :class:`~demoskill.robot.trajectory.JointTrajectory` files.

The format is chosen by the suffix:

``.bag``
    A ROS 1 bag holding one ``trajectory_msgs/JointTrajectory`` on ``/joint_trajectory``
    (joint names; one point per time step with positions, velocities and
    ``time_from_start``; header stamp 0, "start on receipt"), and the gripper as a
    one-joint ``JointTrajectory`` (joint ``gripper``) on ``/gripper_trajectory``.
no suffix
    The same two messages in a ROS 2 bag folder (``storage="sqlite3"``, the ``.db3`` of
    Humble, or ``storage="mcap"``).
``.csv``
    Header ``t, <joint>..., <joint>_velocity..., gripper``; one row per time step.
``.npz``
    Arrays ``times``, ``positions``, ``velocities``, ``gripper`` and ``joint_names``.

Bags are written and read with :mod:`rosbags`; every file is written atomically. Reading a
bag takes the first ``JointTrajectory`` topic that is not the gripper's (or ``topic``).
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path
from typing import Any

import numpy as np

from demoskill._archive import npz_bytes
from demoskill._atomic import write_bytes_atomic, write_text_atomic
from demoskill.exceptions import DemoFormatError
from demoskill.io._common import (
    check_names,
    check_plausible,
    check_times,
    fail,
    read_npz_arrays,
    read_text,
)
from demoskill.robot.trajectory import JointTrajectory

TRAJECTORY_TYPE = "trajectory_msgs/msg/JointTrajectory"
POINT_TYPE = "trajectory_msgs/msg/JointTrajectoryPoint"
#: Default topics of the arm's and the gripper's trajectory.
ARM_TOPIC = "/joint_trajectory"
GRIPPER_TOPIC = "/gripper_trajectory"
GRIPPER_JOINT = "gripper"
VELOCITY_SUFFIX = "_velocity"

PathLike = str | os.PathLike[str]


def _format(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix in (".bag", ".csv", ".npz"):
        return suffix[1:]
    if suffix == "" or (path.is_dir() and (path / "metadata.yaml").is_file()):
        return "ros2"
    raise fail(
        path,
        f"unknown joint trajectory format {suffix!r}; use .bag (ROS 1), .csv, .npz, or a "
        "folder name without suffix (ROS 2 bag)",
    )


def save_joint_trajectory(
    trajectory: JointTrajectory,
    path: PathLike,
    *,
    topic: str = ARM_TOPIC,
    gripper_topic: str | None = GRIPPER_TOPIC,
    storage: str = "sqlite3",
) -> Path:
    """Write ``trajectory`` to ``path`` atomically, in the format of its suffix.

    Parameters
    ----------
    trajectory : JointTrajectory
        Times (s, from 0 or any start; written relative to the first), joint positions
        (rad or m), velocities, gripper command and joint names.
    path : path-like
        ``.bag`` (ROS 1), no suffix (ROS 2 bag folder), ``.csv`` or ``.npz``.
    topic, gripper_topic : str
        Bag topics of the arm's and the gripper's ``JointTrajectory`` (``gripper_topic=None``
        leaves the gripper out of a bag).
    storage : ``"sqlite3"`` or ``"mcap"``
        The storage of a ROS 2 bag.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    kind = _format(path)
    names = _joint_names(path, trajectory)
    if kind == "npz":
        arrays = {
            "times": trajectory.times,
            "positions": trajectory.positions,
            "velocities": trajectory.velocities,
            "gripper": trajectory.gripper,
            "joint_names": np.array(names, dtype=str),
        }
        write_bytes_atomic(path, npz_bytes(arrays))
    elif kind == "csv":
        write_text_atomic(path, _csv_text(trajectory, names))
    else:
        _write_bag(trajectory, names, path, kind == "ros2", topic, gripper_topic, storage)
    return path


def _joint_names(path: Path, trajectory: JointTrajectory) -> tuple[str, ...]:
    names = trajectory.joint_names or tuple(f"joint{i + 1}" for i in range(trajectory.n_joints))
    if len(names) != trajectory.n_joints:
        raise fail(
            path, f"{len(names)} joint names for {trajectory.n_joints} joint columns: {names}"
        )
    return check_names(path, list(names), "joint names")


def _csv_text(trajectory: JointTrajectory, names: tuple[str, ...]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["t", *names, *(n + VELOCITY_SUFFIX for n in names), GRIPPER_JOINT])
    for row in np.column_stack(
        [trajectory.times, trajectory.positions, trajectory.velocities, trajectory.gripper]
    ):
        writer.writerow([repr(float(v)) for v in row])
    return buffer.getvalue()


def _duration(store: Any, seconds: float) -> Any:
    ns = round(seconds * 1e9)
    return store.types["builtin_interfaces/msg/Duration"](sec=ns // 10**9, nanosec=ns % 10**9)


def _trajectory_message(
    store: Any, ros2: bool, names: tuple[str, ...], times: np.ndarray, positions, velocities
) -> Any:
    types = store.types
    stamp = types["builtin_interfaces/msg/Time"](sec=0, nanosec=0)
    header = (
        types["std_msgs/msg/Header"](stamp=stamp, frame_id="")
        if ros2
        else types["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id="")
    )
    points = [
        types[POINT_TYPE](
            positions=np.asarray(p, dtype=float),
            velocities=np.asarray(v, dtype=float),
            accelerations=np.zeros(0),
            effort=np.zeros(0),
            time_from_start=_duration(store, float(t)),
        )
        for t, p, v in zip(times, positions, velocities, strict=True)
    ]
    return types[TRAJECTORY_TYPE](header=header, joint_names=list(names), points=points)


def _write_bag(
    trajectory: JointTrajectory,
    names: tuple[str, ...],
    path: Path,
    ros2: bool,
    topic: str,
    gripper_topic: str | None,
    storage: str,
) -> None:
    from rosbags.typesys import Stores, get_typestore

    from demoskill.io.rosbag import atomic_bag

    store = get_typestore(Stores.ROS2_HUMBLE if ros2 else Stores.ROS1_NOETIC)
    serialize = store.serialize_cdr if ros2 else store.serialize_ros1
    times = trajectory.times - trajectory.times[0]
    if np.any(np.diff(times) <= 0) or not np.all(np.isfinite(times)):
        raise fail(path, "joint trajectory times must be finite and strictly increasing")
    messages = [
        (
            topic,
            _trajectory_message(
                store, ros2, names, times, trajectory.positions, trajectory.velocities
            ),
        ),
    ]
    if gripper_topic is not None:
        gripper_velocity = np.gradient(trajectory.gripper, times) if len(times) > 1 else [0.0]
        messages.append(
            (
                gripper_topic,
                _trajectory_message(
                    store,
                    ros2,
                    (GRIPPER_JOINT,),
                    times,
                    trajectory.gripper[:, None],
                    np.asarray(gripper_velocity, dtype=float)[:, None],
                ),
            )
        )
    with atomic_bag(path, ros2, storage) as writer:
        for name, message in messages:
            connection = writer.add_connection(name, TRAJECTORY_TYPE, typestore=store)
            writer.write(connection, 0, serialize(message, TRAJECTORY_TYPE))


def load_joint_trajectory(path: PathLike, *, topic: str | None = None) -> JointTrajectory:
    """Read a joint trajectory written by :func:`save_joint_trajectory` (or any bag with a
    ``trajectory_msgs/JointTrajectory``).

    Parameters
    ----------
    path : path-like
        ``.bag``, a ROS 2 bag folder, ``.csv`` or ``.npz``.
    topic : str, optional
        The bag topic of the arm's trajectory; default the first ``JointTrajectory`` topic
        that is not named like the gripper's. Points without velocities get the positions'
        finite differences; a bag without a gripper trajectory gets a gripper of zeros.

    Raises
    ------
    DemoFormatError
        Naming the file and what is wrong (missing topic, ragged points, times not
        increasing, implausible values).
    """
    path = Path(path)
    if not path.exists():
        raise fail(path, "no such file or folder")
    kind = _format(path)
    if kind == "npz":
        trajectory = _read_npz(path)
    elif kind == "csv":
        trajectory = _read_csv(path)
    else:
        trajectory = _read_bag(path, topic)
    where = [f"point {i}" for i in range(trajectory.n_steps)]
    check_times(path, trajectory.times, where)
    kinds = ["joint"] * trajectory.n_joints
    check_plausible(path, trajectory.positions, trajectory.joint_names, kinds, where)
    check_plausible(
        path, trajectory.velocities, trajectory.joint_names, ["value"] * len(kinds), where
    )
    return trajectory


def _build(path: Path, **fields: Any) -> JointTrajectory:
    try:
        return JointTrajectory(**fields)
    except Exception as exc:  # KinematicsError for shape mismatches
        raise fail(path, f"not a joint trajectory: {exc}") from None


def _read_npz(path: Path) -> JointTrajectory:
    arrays = read_npz_arrays(path)  # no pickles, at most DEMOSKILL_MAX_ARCHIVE_BYTES unpacked
    needed = ("times", "positions", "velocities", "gripper", "joint_names")
    missing = [k for k in needed if k not in arrays]
    if missing:
        raise fail(
            path,
            f"missing array {missing[0]!r}: a joint trajectory archive has {' '.join(needed)}",
        )
    try:
        numbers = {k: arrays[k].astype(float) for k in needed[:4]}
    except (TypeError, ValueError) as exc:
        raise fail(path, f"joint trajectory arrays must be numbers: {exc}") from None
    return _build(
        path,
        **numbers,
        joint_names=tuple(str(n) for n in arrays["joint_names"].reshape(-1)),
    )


def _read_csv(path: Path) -> JointTrajectory:
    rows = [r for r in csv.reader(read_text(path).splitlines()) if r and not r[0].startswith("#")]
    if len(rows) < 2:
        raise fail(path, "a joint trajectory CSV needs a header row and at least one row")
    header = [h.strip() for h in rows[0]]
    if header[0] != "t" or header[-1] != GRIPPER_JOINT or (len(header) - 2) % 2:
        raise fail(
            path,
            f"header must be t, <joints>, <joints>{VELOCITY_SUFFIX}, gripper; got {header}",
        )
    n = (len(header) - 2) // 2
    names = header[1 : 1 + n]
    if header[1 + n : 1 + 2 * n] != [j + VELOCITY_SUFFIX for j in names]:
        raise fail(path, f"velocity columns must be {[j + VELOCITY_SUFFIX for j in names]}")
    try:
        table = np.array([[float(x) for x in r] for r in rows[1:]])
    except ValueError as exc:
        raise fail(path, f"not a number: {exc}") from None
    if table.ndim != 2 or table.shape[1] != len(header):
        raise fail(path, f"every row needs {len(header)} values")
    return _build(
        path,
        times=table[:, 0],
        positions=table[:, 1 : 1 + n],
        velocities=table[:, 1 + n : 1 + 2 * n],
        gripper=table[:, -1],
        joint_names=tuple(names),
    )


def _points(path: Path, topic: str, message: Any) -> tuple[np.ndarray, ...]:
    names = tuple(str(n) for n in message.joint_names)
    if not message.points:
        raise fail(path, f"topic {topic}: the JointTrajectory has no points")
    times, positions, velocities = [], [], []
    for i, point in enumerate(message.points):
        p = np.asarray(point.positions, dtype=float)
        if p.shape != (len(names),):
            raise fail(
                path,
                f"topic {topic}: point {i} has {p.size} positions for {len(names)} joints",
            )
        v = np.asarray(point.velocities, dtype=float)
        if v.size not in (0, len(names)):
            raise fail(path, f"topic {topic}: point {i} has {v.size} velocities")
        stamp = point.time_from_start
        times.append(int(stamp.sec) + int(stamp.nanosec) / 1e9)
        positions.append(p)
        velocities.append(v if v.size else None)
    t = np.array(times)
    q = np.array(positions)
    if any(v is None for v in velocities):
        dq = np.gradient(q, t, axis=0) if len(t) > 1 else np.zeros_like(q)
    else:
        dq = np.array(velocities)
    return np.asarray(names, dtype=object), t, q, dq


def _read_bag(path: Path, topic: str | None) -> JointTrajectory:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from demoskill.io.rosbag import one_line

    store = get_typestore(Stores.ROS2_HUMBLE if path.is_dir() else Stores.ROS1_NOETIC)
    found: dict[str, Any] = {}
    try:
        with AnyReader([path], default_typestore=store) as reader:
            trajectories = [c for c in reader.connections if c.msgtype == TRAJECTORY_TYPE]
            for connection, _, raw in reader.messages(connections=trajectories):
                found.setdefault(connection.topic, reader.deserialize(raw, connection.msgtype))
            listing = ", ".join(f"{t} ({i.msgtype})" for t, i in reader.topics.items()) or "none"
    except DemoFormatError:
        raise
    except Exception as exc:  # rosbags' reader errors, damaged files
        raise fail(path, f"not a readable ROS bag: {one_line(exc)}") from None
    if topic is None:
        arms = [t for t in found if "gripper" not in t]
        if not arms:
            raise fail(path, f"no {TRAJECTORY_TYPE} in the bag (topics: {listing})")
        topic = arms[0]
    if topic not in found:
        raise fail(path, f"topic {topic} holds no {TRAJECTORY_TYPE} (topics: {listing})")
    names, times, positions, velocities = _points(path, topic, found[topic])
    gripper = np.zeros(len(times))
    if GRIPPER_TOPIC in found and topic != GRIPPER_TOPIC:
        _, g_times, g_positions, _ = _points(path, GRIPPER_TOPIC, found[GRIPPER_TOPIC])
        gripper = np.interp(times, g_times, g_positions[:, 0])
    return _build(
        path,
        times=times,
        positions=positions,
        velocities=velocities,
        gripper=gripper,
        joint_names=tuple(names),
    )
