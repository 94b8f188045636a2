"""The data model: :class:`Demonstration` and :class:`Scene`.

Conventions, once for the whole package: times in seconds, positions in metres, arrays shaped
``(n_steps, n_dims)``, quaternions in **x y z w** order (ROS and SciPy order) at every interface.
Both classes are immutable and validated when they are created; every processing stage returns
a new object.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from demoskill.exceptions import DemoskillError, InvalidDemonstrationError

#: Channel names of a Cartesian demonstration as the paper records it: end-effector position,
#: orientation quaternion (x y z w) and gripper state.
CARTESIAN_CHANNELS: tuple[str, ...] = ("x", "y", "z", "qx", "qy", "qz", "qw", "gripper")
POSITION_CHANNELS: tuple[str, ...] = ("x", "y", "z")
QUATERNION_CHANNELS: tuple[str, ...] = ("qx", "qy", "qz", "qw")

#: Largest deviation of a quaternion's norm from 1 that is silently renormalised.
QUATERNION_NORM_TOLERANCE = 1e-3


def _frozen_array(value: Any, what: str, ndim: int) -> np.ndarray:
    try:
        array = np.array(value, dtype=float, copy=True)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidDemonstrationError(f"{what} is not numeric: {exc}") from None
    if array.ndim != ndim:
        raise InvalidDemonstrationError(
            f"{what} must have {ndim} dimension(s); got shape {array.shape}"
        )
    array.flags.writeable = False
    return array


def _first_bad_row(array: np.ndarray) -> int:
    bad = ~np.isfinite(array)
    if array.ndim > 1:
        bad = bad.any(axis=tuple(range(1, array.ndim)))
    return int(np.flatnonzero(bad)[0])


def normalized_quaternion(q: Any, what: str) -> np.ndarray:
    """Return the unit quaternion ``q`` (x y z w), raising if it is far from unit norm.

    A norm within :data:`QUATERNION_NORM_TOLERANCE` of 1 is renormalised; anything else is a
    recording error and raises :class:`InvalidDemonstrationError` naming ``what``.
    """
    try:
        q = np.asarray(q, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InvalidDemonstrationError(
            f"{what} must be 4 finite numbers (x y z w); got {q!r:.60}"
        ) from None
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise InvalidDemonstrationError(f"{what} must be 4 finite numbers (x y z w); got {q}")
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise InvalidDemonstrationError(
            f"{what} is not a unit quaternion: norm {norm:.6g} (x y z w = {q.tolist()})"
        )
    return q / norm


@dataclass(frozen=True, eq=False)
class ObjectPose:
    """Pose of one object in the robot base ("torso") frame.

    Parameters
    ----------
    position : array-like, shape (3,)
        Position in metres.
    orientation : array-like, shape (4,), optional
        Unit quaternion, x y z w order. ``None`` when only the position is known.
    """

    position: np.ndarray
    orientation: np.ndarray | None = None

    def __post_init__(self) -> None:
        position = _frozen_array(self.position, "object position", 1)
        if position.shape != (3,) or not np.all(np.isfinite(position)):
            raise InvalidDemonstrationError(
                f"object position must be 3 finite numbers; got {position.tolist()}"
            )
        object.__setattr__(self, "position", position)
        if self.orientation is not None:
            q = normalized_quaternion(self.orientation, "object orientation")
            q.flags.writeable = False
            object.__setattr__(self, "orientation", q)

    def __reduce__(self) -> tuple[Any, ...]:
        return (ObjectPose, (self.position, self.orientation))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"position": self.position.tolist()}
        if self.orientation is not None:
            out["orientation"] = self.orientation.tolist()
        return out

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ObjectPose):
            return NotImplemented
        if (self.orientation is None) != (other.orientation is None):
            return False
        same_q = self.orientation is None or np.array_equal(self.orientation, other.orientation)
        return bool(np.array_equal(self.position, other.position) and same_q)


@dataclass(frozen=True, eq=False)
class Scene:
    """Named objects and their poses in the robot base frame at one instant.

    Parameters
    ----------
    objects : mapping of str to ObjectPose (or to a position, or to a dict with ``position``
        and optional ``orientation``)
        The objects of the scene. Names must be non-empty strings.
    """

    objects: Mapping[str, ObjectPose] = field(default_factory=dict)

    def __post_init__(self) -> None:
        parsed: dict[str, ObjectPose] = {}
        for name, pose in dict(self.objects).items():
            if not isinstance(name, str) or not name:
                raise InvalidDemonstrationError(f"object names must be non-empty strings: {name!r}")
            try:
                parsed[name] = _as_object_pose(pose)
            except InvalidDemonstrationError as exc:
                raise InvalidDemonstrationError(f"scene object {name!r}: {exc}") from None
        object.__setattr__(self, "objects", MappingProxyType(parsed))

    def __reduce__(self) -> tuple[Any, ...]:
        return (Scene, (dict(self.objects),))

    @property
    def names(self) -> tuple[str, ...]:
        """Object names, in the order given."""
        return tuple(self.objects)

    def position(self, name: str) -> np.ndarray:
        """Position (3,) of object ``name``; raises :class:`KeyError` naming known objects."""
        return self[name].position

    def __getitem__(self, name: str) -> ObjectPose:
        try:
            return self.objects[name]
        except KeyError:
            known = ", ".join(self.names) or "none"
            raise KeyError(f"scene has no object {name!r} (objects: {known})") from None

    def __contains__(self, name: object) -> bool:
        return name in self.objects

    def __len__(self) -> int:
        return len(self.objects)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scene):
            return NotImplemented
        return dict(self.objects) == dict(other.objects)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: ``{"objects": {name: {"position": [...], "orientation": [...]}}}``."""
        return {"objects": {name: pose.to_dict() for name, pose in self.objects.items()}}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Scene:
        """Inverse of :meth:`to_dict`; also accepts a bare ``{name: pose}`` mapping."""
        if not isinstance(data, Mapping):
            raise InvalidDemonstrationError(f"a scene must be a JSON object; got {type(data)}")
        objects = data.get("objects", data)
        if not isinstance(objects, Mapping):
            raise InvalidDemonstrationError("scene 'objects' must be a JSON object")
        return cls(objects)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Scene:
        """The scene in JSON file ``path`` (the form of :meth:`to_dict`); errors name the file."""
        path = Path(path)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except UnicodeDecodeError:
            raise InvalidDemonstrationError(f"{path}: not a text file; a scene is JSON") from None
        except OSError as exc:
            raise InvalidDemonstrationError(
                f"{path}: cannot read the scene ({exc.strerror or exc})"
            ) from None
        except json.JSONDecodeError as exc:
            raise InvalidDemonstrationError(f"{path}: not valid JSON ({exc})") from None
        try:
            return cls.from_dict(data)
        except (DemoskillError, TypeError, ValueError) as exc:
            raise InvalidDemonstrationError(f"{path}: {exc}") from None

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the scene as JSON to ``path`` atomically."""
        from demoskill._atomic import write_text_atomic

        write_text_atomic(path, json.dumps(self.to_dict(), indent=1) + "\n")


def _as_object_pose(pose: Any) -> ObjectPose:
    if isinstance(pose, ObjectPose):
        return pose
    if isinstance(pose, Mapping):
        if "position" not in pose:
            raise InvalidDemonstrationError("object pose needs a 'position'")
        return ObjectPose(pose["position"], pose.get("orientation"))
    return ObjectPose(pose)


@dataclass(frozen=True, eq=False)
class Demonstration:
    """One continuous, unsegmented demonstration of a task.

    Parameters
    ----------
    times : array-like, shape (n_steps,)
        Time stamps in seconds, finite and strictly increasing.
    values : array-like, shape (n_steps, n_dims)
        The recorded channels, e.g. :data:`CARTESIAN_CHANNELS` (x y z qx qy qz qw gripper).
    channels : sequence of str, length n_dims
        Unique channel names. Default ``c0, c1, ...``.
    joints : array-like, shape (n_steps, n_joints), optional
        The raw joint trajectory the values were computed from, if any.
    joint_names : sequence of str, optional
        Names of the joint columns.
    scene : Scene, optional
        Object poses at the start of the demonstration.
    name : str
        A name for messages and outputs (usually the file stem).
    metadata : mapping, optional
        Free-form, JSON-serialisable information (source file, rate, ...).
    """

    times: np.ndarray
    values: np.ndarray
    channels: tuple[str, ...] = ()
    joints: np.ndarray | None = None
    joint_names: tuple[str, ...] | None = None
    scene: Scene = field(default_factory=Scene)
    name: str = ""
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        who = f"demonstration {self.name!r}" if self.name else "demonstration"
        times = _frozen_array(self.times, f"{who}: times", 1)
        values = _frozen_array(self.values, f"{who}: values", 2)
        n_steps = values.shape[0]
        if n_steps == 0 or values.shape[1] == 0:
            raise InvalidDemonstrationError(f"{who} is empty: values have shape {values.shape}")
        if times.shape[0] != n_steps:
            raise InvalidDemonstrationError(
                f"{who} has {times.shape[0]} time stamps for {n_steps} rows of values"
            )
        if not np.all(np.isfinite(times)):
            raise InvalidDemonstrationError(
                f"{who}: time at row {_first_bad_row(times)} is not finite"
            )
        if not np.all(np.isfinite(values)):
            raise InvalidDemonstrationError(
                f"{who}: values at row {_first_bad_row(values)} are not finite (NaN or inf)"
            )
        steps = np.diff(times)
        if np.any(steps <= 0):
            row = int(np.flatnonzero(steps <= 0)[0]) + 1
            raise InvalidDemonstrationError(
                f"{who}: times must strictly increase; row {row} has t={float(times[row])!r} after "
                f"t={float(times[row - 1])!r}"
            )
        channels = tuple(self.channels) or tuple(f"c{j}" for j in range(values.shape[1]))
        if len(channels) != values.shape[1]:
            raise InvalidDemonstrationError(
                f"{who} has {values.shape[1]} value columns but {len(channels)} channel names"
            )
        if len(set(channels)) != len(channels) or not all(isinstance(c, str) for c in channels):
            raise InvalidDemonstrationError(f"{who}: channel names must be unique strings")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "channels", channels)
        if self.joints is not None:
            joints = _frozen_array(self.joints, f"{who}: joints", 2)
            if joints.shape[0] != n_steps:
                raise InvalidDemonstrationError(
                    f"{who} has {joints.shape[0]} joint rows for {n_steps} rows of values"
                )
            if not np.all(np.isfinite(joints)):
                raise InvalidDemonstrationError(
                    f"{who}: joints at row {_first_bad_row(joints)} are not finite"
                )
            object.__setattr__(self, "joints", joints)
            names = tuple(self.joint_names or (f"j{j}" for j in range(joints.shape[1])))
            if len(names) != joints.shape[1]:
                raise InvalidDemonstrationError(
                    f"{who} has {joints.shape[1]} joint columns but {len(names)} joint names"
                )
            object.__setattr__(self, "joint_names", names)
        elif self.joint_names is not None:
            raise InvalidDemonstrationError(f"{who}: joint_names given without joints")
        if not isinstance(self.scene, Scene):
            object.__setattr__(self, "scene", Scene.from_dict(self.scene))
        object.__setattr__(self, "metadata", MappingProxyType(dict(self.metadata)))

    def __reduce__(self) -> tuple[Any, ...]:
        # picklable (for worker processes) although the metadata is a read-only mapping proxy
        fields = (self.times, self.values, self.channels, self.joints, self.joint_names)
        return (Demonstration, (*fields, self.scene, self.name, dict(self.metadata)))

    # -- shape ---------------------------------------------------------------------------
    @property
    def n_steps(self) -> int:
        """Number of time steps (rows)."""
        return int(self.values.shape[0])

    @property
    def n_dims(self) -> int:
        """Number of channels (columns)."""
        return int(self.values.shape[1])

    @property
    def duration(self) -> float:
        """Time from the first to the last sample, in seconds."""
        return float(self.times[-1] - self.times[0])

    @property
    def rate(self) -> float:
        """Median sampling rate in Hz (``nan`` for a single sample)."""
        if self.n_steps < 2:
            return float("nan")
        return float(1.0 / np.median(np.diff(self.times)))

    # -- access --------------------------------------------------------------------------
    def channel_index(self, names: str | Sequence[str]) -> list[int]:
        """Column indices of ``names``; raises naming the missing channel and those present."""
        names = [names] if isinstance(names, str) else list(names)
        index = []
        for name in names:
            if name not in self.channels:
                raise InvalidDemonstrationError(
                    f"demonstration {self.name!r} has no channel {name!r} "
                    f"(channels: {' '.join(self.channels)})"
                )
            index.append(self.channels.index(name))
        return index

    def channel(self, name: str) -> np.ndarray:
        """The column of channel ``name``, shape (n_steps,)."""
        return self.values[:, self.channel_index(name)[0]]

    def select(self, names: Sequence[str]) -> np.ndarray:
        """The columns of ``names`` in that order, shape (n_steps, len(names))."""
        return self.values[:, self.channel_index(names)]

    def replace(self, **changes: Any) -> Demonstration:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def __repr__(self) -> str:
        return (
            f"Demonstration(name={self.name!r}, n_steps={self.n_steps}, "
            f"duration={self.duration:.3g} s, channels={' '.join(self.channels)!r}, "
            f"objects={list(self.scene.names)})"
        )


def check_same_channels(demos: Sequence[Demonstration]) -> tuple[str, ...]:
    """Return the channels shared by ``demos``, raising if any demonstration differs.

    Raises
    ------
    InvalidDemonstrationError
        With a message such as ``demos[3] has 6 channels; expected 8 to match demos[0]
        (x y z qx qy qz qw gripper)``.
    """
    if len(demos) == 0:
        raise InvalidDemonstrationError("no demonstrations given")
    first = demos[0].channels
    for i, demo in enumerate(demos[1:], start=1):
        if demo.channels != first:
            if len(demo.channels) != len(first):
                what = f"has {len(demo.channels)} channels; expected {len(first)}"
            else:
                what = f"has channels ({' '.join(demo.channels)}); expected the same"
            raise InvalidDemonstrationError(
                f"demos[{i}] ({demo.name!r}) {what} to match demos[0] ({' '.join(first)})"
            )
    return first
