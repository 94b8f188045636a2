"""Recordings written as a real robot's would be: test data without a real robot.

:func:`write_robot_recording` takes plain arrays (times, joint names and positions, a gripper
opening, object poses per time) and writes what a PR2-like robot records during a kinesthetic
demonstration, as a ROS 1 bag or a ROS 2 bag folder:

- ``sensor_msgs/JointState`` on ``/joint_states`` at the rate of ``times`` (100 Hz in the
  tests), every joint in every message, in an order shuffled message by message (or once);
- the gripper controller's state, ``pr2_controllers_msgs/JointControllerState`` (the gripper
  opening in ``process_value``, the command in ``set_point``) on ``/gripper_controller/state``,
  at ``gripper_rate``;
- a world model, ``demoskill_msgs/WorldModel`` (a header and an array of
  ``demoskill_msgs/WorldObject``: integer ``id``, ``visible`` flag, ``geometry_msgs/PoseStamped``
  ``pose``), on ``/world_model`` at ``world_rate``: the entries in a shuffled order, invisible
  markers flagged (``visible`` false) or missing from the message.

The recording can be split into consecutive parts (``parts``), ``part_gap`` seconds apart, as
``rosbag record --split`` or a paused recorder leaves them. :func:`robot_recording_mapping`
gives the mapping (``docs/formats.md``) that reads them back.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from demoskill._random import SeedLike, as_generator
from demoskill.exceptions import DemoFormatError

JOINT_TOPIC = "/joint_states"
GRIPPER_TOPIC = "/gripper_controller/state"
WORLD_TOPIC = "/world_model"

#: Message definitions of the robot's own types (``<package>/msg/<Type>``: text).
MESSAGE_DEFINITIONS = {
    "pr2_controllers_msgs/msg/JointControllerState": (
        "std_msgs/Header header\nfloat64 set_point\nfloat64 process_value\n"
        "float64 process_value_dot\nfloat64 error\nfloat64 time_step\nfloat64 command\n"
        "float64 p\nfloat64 i\nfloat64 d\nfloat64 i_clamp\n"
    ),
    "demoskill_msgs/msg/WorldObject": "int32 id\nbool visible\ngeometry_msgs/PoseStamped pose\n",
    "demoskill_msgs/msg/WorldModel": (
        "std_msgs/Header header\ndemoskill_msgs/WorldObject[] objects\n"
    ),
}
GRIPPER_TYPE = "pr2_controllers_msgs/msg/JointControllerState"
WORLD_TYPE = "demoskill_msgs/msg/WorldModel"
JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"


def robot_recording_mapping(
    object_names: Mapping[int, str] | None = None,
    joint_names: Sequence[str] | None = None,
    gripper_field: str = "process_value",
) -> dict[str, Any]:
    """The mapping that reads a :func:`write_robot_recording` bag.

    Channel ``gripper`` (the controller's ``gripper_field``: ``process_value``, the measured
    opening, or ``set_point``, the command), the joint trajectory from
    ``/joint_states`` (``joint_names`` selected, default all by their recorded names), the
    time base of the joint states, and the scene from the world model by id and visibility.
    """
    joints: dict[str, Any] = {"topic": JOINT_TOPIC, "field": "position"}
    if joint_names is not None:
        joints["select"] = list(joint_names)
    mapping: dict[str, Any] = {
        "channels": [{"topic": GRIPPER_TOPIC, "field": gripper_field, "names": ["gripper"]}],
        "joints": joints,
        "time_base": JOINT_TOPIC,
    }
    if object_names:
        mapping["objects"] = {
            "topic": WORLD_TOPIC,
            "field": "objects",
            "id": "id",
            "ids": {int(k): v for k, v in object_names.items()},
            "visible": "visible",
            "pose": "pose.pose",
        }
    return mapping


def _typestore(ros2: bool) -> Any:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE if ros2 else Stores.ROS1_NOETIC)
    types: dict[str, Any] = {}
    for name, text in MESSAGE_DEFINITIONS.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def _checked_arrays(
    times: Any,
    joint_names: Sequence[str],
    joint_positions: Any,
    gripper: Any,
    gripper_set_point: Any,
    object_ids: Sequence[int],
    object_positions: Any,
    object_orientations: Any,
    object_visible: Any,
    object_present: Any,
) -> dict[str, np.ndarray]:
    t = np.asarray(times, dtype=float)
    n = len(t)
    if t.ndim != 1 or n < 2 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
        raise DemoFormatError("times must be at least 2 finite, strictly increasing seconds")
    q = np.asarray(joint_positions, dtype=float)
    if q.shape != (n, len(joint_names)):
        raise DemoFormatError(
            f"joint_positions has shape {q.shape}; expected ({n}, {len(joint_names)})"
        )
    g = np.asarray(gripper, dtype=float)
    if g.shape != (n,):
        raise DemoFormatError(f"gripper has shape {g.shape}; expected ({n},)")
    s = g if gripper_set_point is None else np.asarray(gripper_set_point, dtype=float)
    if s.shape != (n,):
        raise DemoFormatError(f"gripper_set_point has shape {s.shape}; expected ({n},)")
    k = len(object_ids)
    p = np.zeros((n, k, 3)) if object_positions is None else np.asarray(object_positions, float)
    if p.shape != (n, k, 3):
        raise DemoFormatError(f"object_positions has shape {p.shape}; expected ({n}, {k}, 3)")
    if object_orientations is None:
        o = np.tile([0.0, 0.0, 0.0, 1.0], (n, k, 1))
    else:
        o = np.asarray(object_orientations, dtype=float)
    if o.shape != (n, k, 4):
        raise DemoFormatError(f"object_orientations has shape {o.shape}; expected ({n}, {k}, 4)")
    flags = []
    for name, value in (("object_visible", object_visible), ("object_present", object_present)):
        array = np.ones((n, k), bool) if value is None else np.asarray(value, dtype=bool)
        if array.shape != (n, k):
            raise DemoFormatError(f"{name} has shape {array.shape}; expected ({n}, {k})")
        flags.append(array)
    visible, present = flags
    return {"t": t, "q": q, "g": g, "s": s, "p": p, "o": o, "visible": visible, "present": present}


def _part_ranges(t: np.ndarray, parts: int, gap: float) -> list[np.ndarray]:
    """Row indices of each part: equal spans of time with ``gap`` seconds dropped between."""
    if parts < 1:
        raise DemoFormatError(f"parts must be at least 1; got {parts}")
    length = (t[-1] - t[0] - (parts - 1) * gap) / parts
    out = []
    for k in range(parts):
        lo = t[0] + k * (length + gap)
        hi = lo + length
        rows = np.flatnonzero((t >= lo - 1e-12) & (t <= hi + 1e-12))
        if len(rows) < 2:
            raise DemoFormatError(
                f"part {k + 1} of {parts} would hold {len(rows)} samples; use fewer parts or a "
                "shorter part_gap"
            )
        out.append(rows)
    return out


def _every(t: np.ndarray, rows: np.ndarray, rate: float) -> np.ndarray:
    """The rows of ``rows`` closest to a ``rate`` Hz grid (at least the first)."""
    grid = np.arange(t[rows[0]], t[rows[-1]] + 1e-9, 1.0 / rate)
    picked = rows[np.clip(np.searchsorted(t[rows], grid - 1e-9), 0, len(rows) - 1)]
    return np.unique(picked)


def _part_paths(path: Path, parts: int, ros2: bool) -> list[Path]:
    if parts == 1:
        return [path]
    stem = path.name if ros2 else path.stem
    suffix = "" if ros2 else path.suffix
    return [path.parent / f"{stem}_part{k + 1}{suffix}" for k in range(parts)]


def write_robot_recording(
    path: str | os.PathLike[str],
    times: Any,
    joint_names: Sequence[str],
    joint_positions: Any,
    gripper: Any,
    *,
    gripper_set_point: Any = None,
    object_ids: Sequence[int] = (),
    object_positions: Any = None,
    object_orientations: Any = None,
    object_visible: Any = None,
    object_present: Any = None,
    ros2: bool = False,
    parts: int = 1,
    part_gap: float = 0.7,
    gripper_rate: float = 50.0,
    world_rate: float = 10.0,
    start_time: float = 1_700_000_000.0,
    frame_id: str = "torso_lift_link",
    shuffle_every_message: bool = True,
    seed: SeedLike = 0,
) -> list[Path]:
    """Write a robot recording (see the module docstring); returns the bag paths written.

    Parameters
    ----------
    path : path-like
        ``run.bag`` (ROS 1) or a folder name (ROS 2, ``ros2=True``). With ``parts > 1`` the
        parts are ``run_part1.bag``, ``run_part2.bag``, ... beside it.
    times : (n,) seconds, strictly increasing: the joint states' stamps (from 0).
    joint_names : (j,) every joint of the robot, in the model's order.
    joint_positions : (n, j) radians (metres for prismatic joints).
    gripper : (n,) the gripper opening (``process_value`` of its controller).
    gripper_set_point : (n,), optional
        The gripper command (``set_point``); default ``gripper``.
    object_ids : (k,) integer marker ids.
    object_positions, object_orientations : (n, k, 3), (n, k, 4) poses (x y z w) per time,
        in ``frame_id`` (default all at the origin, identity).
    object_visible : (n, k) bool, optional
        False: the entry is in the message with ``visible`` false.
    object_present : (n, k) bool, optional
        False: the marker is missing from the message.
    ros2 : bool
        A ROS 2 bag folder (sqlite3) instead of a ROS 1 bag.
    parts, part_gap : int, float
        Split into ``parts`` consecutive recordings with ``part_gap`` seconds not recorded
        between them.
    gripper_rate, world_rate : float
        Rates (Hz) of the gripper state and the world model (sampled from ``times``).
    start_time : float
        Absolute time (s since the epoch) of ``times[0]``, for the header stamps.
    frame_id : str
        The object poses' frame.
    shuffle_every_message : bool
        Shuffle the joint (and marker) order in every message (default, the hardest case for
        a reader); False: one shuffled order for the whole recording, as a driver sends.
    seed : int or Generator
        The shuffling of joint and object orders.
    """
    from demoskill.io.rosbag import atomic_bag

    arrays = _checked_arrays(
        times,
        joint_names,
        joint_positions,
        gripper,
        gripper_set_point,
        object_ids,
        object_positions,
        object_orientations,
        object_visible,
        object_present,
    )
    rng = as_generator(seed)
    store = _typestore(ros2)
    serialize = store.serialize_cdr if ros2 else store.serialize_ros1
    writer_parts = _part_ranges(arrays["t"], int(parts), float(part_gap))
    paths = _part_paths(Path(path), len(writer_parts), ros2)
    messages = _MessageMaker(store, ros2, start_time, frame_id, tuple(joint_names), object_ids)
    if not shuffle_every_message:
        messages.fixed_order = rng.permutation(len(joint_names))
    for rows, part_path in zip(writer_parts, paths, strict=True):
        streams = [
            (JOINT_TOPIC, JOINT_STATE_TYPE, [messages.joint_state(arrays, i, rng) for i in rows]),
            (
                GRIPPER_TOPIC,
                GRIPPER_TYPE,
                [messages.gripper(arrays, i) for i in _every(arrays["t"], rows, gripper_rate)],
            ),
        ]
        if len(object_ids):
            world_rows = _every(arrays["t"], rows, world_rate)
            streams.append(
                (WORLD_TOPIC, WORLD_TYPE, [messages.world(arrays, i, rng) for i in world_rows])
            )
        with atomic_bag(part_path, ros2) as writer:
            for topic, kind, items in streams:
                connection = writer.add_connection(topic, kind, typestore=store)
                for ns, message in items:
                    writer.write(connection, ns, serialize(message, kind))
    return paths


class _MessageMaker:
    """Builds the messages of one recording (stamps from ``start_time``)."""

    def __init__(
        self,
        store: Any,
        ros2: bool,
        start_time: float,
        frame_id: str,
        joint_names: tuple[str, ...],
        object_ids: Sequence[int],
    ) -> None:
        self.types = store.types
        self.ros2 = ros2
        self.start_ns = round(start_time * 1e9)
        self.frame_id = frame_id
        self.joint_names = joint_names
        self.object_ids = [int(i) for i in object_ids]
        self.fixed_order: np.ndarray | None = None

    def _header(self, ns: int) -> Any:
        stamp = self.types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
        if self.ros2:
            return self.types["std_msgs/msg/Header"](stamp=stamp, frame_id=self.frame_id)
        return self.types["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=self.frame_id)

    def _ns(self, arrays: dict, i: int) -> int:
        return self.start_ns + round(float(arrays["t"][i]) * 1e9)

    def joint_state(self, arrays: dict, i: int, rng: np.random.Generator) -> tuple[int, Any]:
        ns = self._ns(arrays, i)
        order = self.fixed_order
        if order is None:
            order = rng.permutation(len(self.joint_names))
        message = self.types[JOINT_STATE_TYPE](
            header=self._header(ns),
            name=[self.joint_names[j] for j in order],
            position=np.asarray(arrays["q"][i][order], dtype=float),
            velocity=np.zeros(0),
            effort=np.zeros(0),
        )
        return ns, message

    def gripper(self, arrays: dict, i: int) -> tuple[int, Any]:
        ns = self._ns(arrays, i)
        value = float(arrays["g"][i])
        message = self.types[GRIPPER_TYPE](
            header=self._header(ns),
            set_point=float(arrays["s"][i]),
            process_value=value,
            process_value_dot=0.0,
            error=0.0,
            time_step=0.0,
            command=0.0,
            p=0.0,
            i=0.0,
            d=0.0,
            i_clamp=0.0,
        )
        return ns, message

    def world(self, arrays: dict, i: int, rng: np.random.Generator) -> tuple[int, Any]:
        ns = self._ns(arrays, i)
        T = self.types
        entries = []
        for k in rng.permutation(len(self.object_ids)):
            if not arrays["present"][i, k]:
                continue
            p, o = arrays["p"][i, k], arrays["o"][i, k]
            pose = T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
                orientation=T["geometry_msgs/msg/Quaternion"](x=o[0], y=o[1], z=o[2], w=o[3]),
            )
            entries.append(
                T["demoskill_msgs/msg/WorldObject"](
                    id=self.object_ids[k],
                    visible=bool(arrays["visible"][i, k]),
                    pose=T["geometry_msgs/msg/PoseStamped"](header=self._header(ns), pose=pose),
                )
            )
        return ns, T[WORLD_TYPE](header=self._header(ns), objects=entries)
