"""The ROS bag mapping: which topics and message fields become which channels.

A mapping is a JSON or YAML object (a file, or a dict in Python)::

    channels:                       # channel groups, in the order of the output columns
      - topic: /panda/ee_pose       # geometry_msgs/PoseStamped
        field: pose                 # dotted path in the message: Pose -> x y z qx qy qz qw
      - topic: /gripper/state       # e.g. control_msgs/JointControllerState
        field: process_value
        names: [gripper]
    joints:                         # optional: the raw joint trajectory
      topic: /joint_states          # sensor_msgs/JointState
      field: position
      select: [panda_joint1, panda_joint2]   # pick array entries by the message's names
    objects:                        # optional: the scene at the start
      topic: /world_model           # a custom message with an array of objects
      field: objects                # the array
      name: name                    # field of an entry holding its name, or ...
      # id: id                      # ... a field holding its integer id, and
      # ids: {0: leg, 3: table}     # the names of the ids wanted (others are skipped)
      # visible: visible            # optional boolean field: false entries are skipped
      pose: pose                    # field of an entry holding a Pose (or a Point)
    time_base: /panda/ee_pose       # topic whose stamps are the time base (default: the
                                    # first channel group's topic) ...
    rate: 10                        # ... or a uniform time base at this rate (Hz)
    stamps: header                  # header (message header stamp when set) or receive
    msg_files: [msg/WorldModel.msg] # ROS 2: definitions of custom types (pkg/msg/Name.msg)
    typestore: ros2_humble          # ROS 2: standard types when the bag embeds none

A field that is a number gives one channel; a numeric array gives one per entry; a message
gives its numeric leaves in definition order (a ``Quaternion`` is named ``qx qy qz qw`` and
interpolated by slerp). ``names`` overrides the channel names; ``select`` (with
``names_field``, default ``name``) picks entries of an array by the names in a parallel
array, as ``sensor_msgs/JointState`` has. Objects may also be given one topic each:
``objects: {block: {topic: /block/pose, field: pose}}``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from demoskill.io._common import check_names, check_rate, fail, load_yaml

MAPPING_KEYS = frozenset(
    {"channels", "joints", "objects", "time_base", "rate", "stamps", "msg_files", "typestore"}
)
GROUP_KEYS = frozenset({"topic", "field", "names", "select", "names_field"})
OBJECT_LIST_KEYS = frozenset({"topic", "field", "name", "pose", "id", "ids", "visible"})


@dataclass(frozen=True)
class FieldSource:
    """One channel group: a field of the messages on a topic."""

    topic: str
    field: str = ""
    names: tuple[str, ...] | None = None
    select: tuple[str, ...] | None = None
    names_field: str = "name"


@dataclass(frozen=True)
class ObjectList:
    """Objects listed in the array ``field`` of a message on ``topic``.

    Each entry is named by its ``name_field`` (a string), or by its integer ``id_field``
    through ``ids`` (id → name; entries with other ids are skipped; without ``ids`` an entry
    with id 3 is named ``object_3``). With ``visible_field`` (a boolean field of the entry),
    entries whose flag is false are skipped.
    """

    topic: str
    field: str
    name_field: str = "name"
    pose_field: str = "pose"
    id_field: str | None = None
    ids: tuple[tuple[int, str], ...] | None = None
    visible_field: str | None = None

    def object_name(self, entry_id: int) -> str | None:
        """The scene name of the entry with ``entry_id`` (None: not wanted)."""
        if self.ids is None:
            return f"object_{entry_id}"
        return dict(self.ids).get(entry_id)


@dataclass(frozen=True)
class ObjectTopic:
    """One object whose pose is the ``field`` of the messages on ``topic``."""

    name: str
    topic: str
    field: str = ""


@dataclass(frozen=True)
class BagMapping:
    """A parsed mapping (see the module docstring)."""

    channels: tuple[FieldSource, ...]
    joints: FieldSource | None = None
    objects: tuple[ObjectList | ObjectTopic, ...] = ()
    time_base: str | None = None
    rate: float | None = None
    stamps: str = "header"
    msg_files: tuple[Path, ...] = ()
    typestore: str | None = None


def _read_mapping_file(path: Path) -> Any:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise fail(path, f"cannot read mapping file: {exc}") from None
    if path.suffix.lower() == ".json":
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise fail(path, f"mapping is not valid JSON (line {exc.lineno}): {exc.msg}") from None
    return load_yaml(text, path)


def _string(where: Any, value: Any, what: str, default: str | None = None) -> str:
    if value is None and default is not None:
        return default
    if not isinstance(value, str):
        raise fail(where, f"{what} must be a string; got {value!r}")
    return value


def _group(where: Any, data: Any, what: str) -> FieldSource:
    if isinstance(data, str):  # "topic" or "topic:field"
        topic, _, field = data.partition(":")
        data = {"topic": topic, "field": field}
    if not isinstance(data, Mapping):
        raise fail(where, f"{what} must be an object with 'topic' and 'field'; got {data!r}")
    unknown = sorted(set(data) - GROUP_KEYS)
    if unknown:
        raise fail(
            where, f"{what}: unknown key {unknown[0]!r} (known: {', '.join(sorted(GROUP_KEYS))})"
        )
    if "topic" not in data:
        raise fail(where, f"{what} needs a 'topic'")
    names = data.get("names")
    select = data.get("select")
    return FieldSource(
        topic=_string(where, data["topic"], f"{what} topic"),
        field=_string(where, data.get("field"), f"{what} field", ""),
        names=check_names(where, names, f"{what} names") if names is not None else None,
        select=check_names(where, select, f"{what} select") if select is not None else None,
        names_field=_string(where, data.get("names_field"), f"{what} names_field", "name"),
    )


def _ids(where: Any, data: Any) -> tuple[tuple[int, str], ...] | None:
    """``ids: {0: leg, 3: table}`` (JSON keys may be strings of integers)."""
    if data is None:
        return None
    if not isinstance(data, Mapping) or not data:
        raise fail(where, f"objects ids must be an object of id: name pairs; got {data!r}")
    out: list[tuple[int, str]] = []
    for key, name in data.items():
        try:
            number = int(key)
            if isinstance(key, float | bool) or str(number) != str(key).strip():
                raise ValueError
        except (TypeError, ValueError):
            raise fail(where, f"objects ids: {key!r} is not an integer id") from None
        if not isinstance(name, str) or not name.strip():
            raise fail(where, f"objects ids: id {number} needs a non-empty name; got {name!r}")
        out.append((number, name))
    names = [n for _, n in out]
    for name in names:
        if names.count(name) > 1:
            raise fail(where, f"objects ids: name {name!r} is given to two ids")
    return tuple(out)


def _object_list(where: Any, data: Mapping[str, Any]) -> ObjectList:
    unknown = sorted(set(data) - OBJECT_LIST_KEYS)
    if unknown:
        raise fail(
            where,
            f"objects: unknown key {unknown[0]!r} (known: {', '.join(sorted(OBJECT_LIST_KEYS))})",
        )
    if "name" in data and "id" in data:
        raise fail(where, "objects: give either 'name' (a name field) or 'id' (an id field)")
    if "ids" in data and "id" not in data:
        raise fail(where, "objects: 'ids' names the values of an id field; give 'id' too")
    return ObjectList(
        topic=_string(where, data["topic"], "objects topic"),
        field=_string(where, data.get("field"), "objects field"),
        name_field=_string(where, data.get("name"), "objects name", "name"),
        pose_field=_string(where, data.get("pose"), "objects pose", "pose"),
        id_field=_string(where, data["id"], "objects id") if "id" in data else None,
        ids=_ids(where, data.get("ids")),
        visible_field=(
            _string(where, data["visible"], "objects visible") if "visible" in data else None
        ),
    )


def _objects(where: Any, data: Any) -> tuple[ObjectList | ObjectTopic, ...]:
    if data is None:
        return ()
    if not isinstance(data, Mapping):
        raise fail(where, f"objects must be an object; got {data!r}")
    if "topic" in data:
        return (_object_list(where, data),)
    out = []
    for name, spec in data.items():
        group = _group(where, spec, f"objects[{name!r}]")
        out.append(ObjectTopic(str(name), group.topic, group.field))
    return tuple(out)


def parse_mapping(data: Any, where: Any = "mapping", base: Path | None = None) -> BagMapping:
    """Check and parse a mapping object; ``where`` names it in errors, ``base`` resolves
    relative ``msg_files``."""
    if not isinstance(data, Mapping):
        raise fail(where, f"a mapping must be an object with 'channels'; got {type(data).__name__}")
    unknown = sorted(set(data) - MAPPING_KEYS)
    if unknown:
        raise fail(
            where, f"unknown mapping key {unknown[0]!r} (known: {', '.join(sorted(MAPPING_KEYS))})"
        )
    groups = data.get("channels")
    if not isinstance(groups, Sequence) or isinstance(groups, str) or not groups:
        raise fail(where, "mapping 'channels' must be a non-empty list of channel groups")
    channels = tuple(_group(where, g, f"channels[{i}]") for i, g in enumerate(groups))
    stamps = _string(where, data.get("stamps"), "stamps", "header")
    if stamps not in ("header", "receive"):
        raise fail(where, f"stamps must be 'header' or 'receive'; got {stamps!r}")
    files = data.get("msg_files") or []
    if isinstance(files, str) or not isinstance(files, Sequence):
        raise fail(where, "msg_files must be a list of .msg file paths")
    base = base or Path()
    return BagMapping(
        channels=channels,
        joints=_group(where, data["joints"], "joints") if data.get("joints") else None,
        objects=_objects(where, data.get("objects")),
        time_base=_string(where, data["time_base"], "time_base") if data.get("time_base") else None,
        rate=check_rate(where, data["rate"]) if data.get("rate") is not None else None,
        stamps=stamps,
        msg_files=tuple(base / str(f) for f in files),
        typestore=_string(where, data["typestore"], "typestore") if data.get("typestore") else None,
    )


def load_mapping(source: str | Path | Mapping[str, Any] | BagMapping) -> BagMapping:
    """A :class:`BagMapping` from a JSON/YAML file, a dict or a mapping already parsed."""
    if isinstance(source, BagMapping):
        return source
    if isinstance(source, Mapping):
        return parse_mapping(source)
    path = Path(source)
    return parse_mapping(_read_mapping_file(path), where=path, base=path.parent)
