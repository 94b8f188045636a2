"""ROS 1 ``.bag`` files and ROS 2 bag folders, read and written with :mod:`rosbags`.

Reading follows a :class:`~demoskill.io.mapping.BagMapping` (topics and dotted message fields
to channels, joints and scene objects; ``docs/formats.md``). ROS 1 bags carry the definitions
of their message types, so custom types read without extra files; ROS 2 bags recorded before
Iron carry none, so the standard types come from a rosbags type store and custom ones from
``.msg`` files. Streams recorded at different rates are aligned on one time base by linear
interpolation (slerp for quaternions). Without a mapping, a bag written by :func:`write_bag`
reads back exactly (its values and exact float times sit in ``std_msgs/Float64MultiArray``
messages on ``/demoskill/values``; the rest is JSON on ``/demoskill/info``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from demoskill.demo import QUATERNION_NORM_TOLERANCE, Demonstration
from demoskill.exceptions import DemoFormatError, OutputError
from demoskill.io._common import (
    build_demonstration,
    check_plausible,
    check_quaternion_channels,
    check_times,
    fail,
    load_yaml,
    metadata_json,
    reader_metadata,
    stored_metadata,
)
from demoskill.io.mapping import BagMapping, FieldSource, ObjectList, ObjectTopic, load_mapping
from demoskill.preprocess import interpolate_values, uniform_times

INFO_TOPIC = "/demoskill/info"
VALUES_TOPIC = "/demoskill/values"
JOINTS_TOPIC = "/demoskill/joints"
ARRAY_TYPE = "std_msgs/msg/Float64MultiArray"
STRING_TYPE = "std_msgs/msg/String"

#: Message types whose numeric fields are never channels.
_SKIPPED_TYPES = (
    "std_msgs/msg/Header",
    "builtin_interfaces/msg/Time",
    "builtin_interfaces/msg/Duration",
)


@dataclass(frozen=True)
class Stream:
    """Samples of one channel group: ``times`` (n,) ns, ``values`` (n, k), names, quaternions."""

    topic: str
    times: np.ndarray
    values: np.ndarray
    names: tuple[str, ...]
    quaternion_blocks: tuple[tuple[int, int, int, int], ...]


# -- opening and reading -----------------------------------------------------------------------
def _typestore(
    path: Path, mapping: BagMapping | None, msg_files: Sequence[Path]
) -> tuple[Any, dict]:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    is2 = path.is_dir()
    name = (mapping.typestore if mapping else None) or ("ros2_humble" if is2 else "ros1_noetic")
    try:
        store = get_typestore(Stores[name.upper()])
    except KeyError:
        known = ", ".join(s.name.lower() for s in Stores)
        raise fail(path, f"unknown typestore {name!r} (known: {known})") from None
    extra: dict = {}
    for file in [*(mapping.msg_files if mapping else ()), *map(Path, msg_files)]:
        parts = file.with_suffix("").parts
        if file.suffix != ".msg" or len(parts) < 3 or parts[-2] != "msg":
            raise fail(file, "a message definition file must be named <package>/msg/<Type>.msg")
        try:
            extra.update(get_types_from_msg(file.read_text(encoding="utf-8"), "/".join(parts[-3:])))
        except Exception as exc:  # rosbags' parser raises its own and generic errors
            raise fail(file, f"not a valid .msg definition: {exc}") from None
    try:
        store.register(extra)
    except Exception as exc:
        raise fail(path, f"cannot register the .msg types: {exc}") from None
    return store, extra


def _collect(
    path: Path, mapping: BagMapping | None, msg_files: Sequence[Path]
) -> tuple[dict[str, str], dict[str, list]]:
    """Open the bag; return ``{topic: msgtype}`` and ``{topic: [(log ns, message), ...]}``."""
    from rosbags.highlevel import AnyReader

    store, extra = _typestore(path, mapping, msg_files)
    wanted = _wanted_topics(mapping)
    if path.is_dir():
        _check_ros2_metadata(path)
    try:
        reader = AnyReader([path], default_typestore=store)
        reader.open()
    except Exception as exc:
        raise fail(
            path, f"not a readable ROS {'2 bag' if path.is_dir() else '1 bag'}: {one_line(exc)}"
        ) from None
    messages: dict[str, list] = {}
    try:
        missing = {k: v for k, v in extra.items() if k not in reader.typestore.fielddefs}
        if missing:
            reader.typestore.register(missing)
        topics = {name: info.msgtype for name, info in reader.topics.items()}
        if wanted is None:
            wanted = {INFO_TOPIC, VALUES_TOPIC, JOINTS_TOPIC} if INFO_TOPIC in topics else set()
        connections = [c for c in reader.connections if c.topic in wanted]
        for connection in connections:
            if connection.msgtype not in reader.typestore.fielddefs:
                raise fail(
                    path,
                    f"topic {connection.topic}: message type {connection.msgtype} is not defined "
                    "in the bag nor in the type store; give its .msg file (msg_files)",
                )
        counts: dict[str, int] = {}
        for connection, stamp, raw in (
            reader.messages(connections=connections) if connections else ()
        ):
            index = counts.get(connection.topic, 0)
            counts[connection.topic] = index + 1
            try:
                message = reader.deserialize(raw, connection.msgtype)
            except Exception as exc:
                raise fail(
                    path,
                    f"topic {connection.topic}: message {index} ({connection.msgtype}) cannot "
                    f"be decoded: {exc}",
                ) from None
            messages.setdefault(connection.topic, []).append((int(stamp), message))
    except DemoFormatError:
        raise
    except Exception as exc:
        raise fail(path, f"damaged ROS bag: {type(exc).__name__}: {one_line(exc)}") from None
    finally:
        try:
            reader.close()
        except Exception:  # closing a damaged bag must not hide the real error
            pass
    return topics, messages


#: Largest ``metadata.yaml`` read (a real one is a few kilobytes, even for split bags).
MAX_METADATA_BYTES = 1 << 20


def _check_ros2_metadata(path: Path) -> None:
    """A ROS 2 bag's ``metadata.yaml`` parses (no aliases, bounded size) and is a mapping with
    ``rosbag2_bagfile_information``; its faults are one line naming the file and the line."""
    file = path / "metadata.yaml"
    try:
        size = file.stat().st_size
        if size > MAX_METADATA_BYTES:
            raise fail(
                file, f"{size} bytes; a ROS 2 bag's metadata is at most {MAX_METADATA_BYTES}"
            )
        text = file.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise fail(file, "not UTF-8 text: not a ROS 2 bag's metadata") from None
    except OSError as exc:
        raise fail(file, f"cannot read: {exc.strerror or exc}") from None
    data = load_yaml(text, file)
    if not isinstance(data, dict) or not isinstance(data.get("rosbag2_bagfile_information"), dict):
        raise fail(
            file, "not a ROS 2 bag's metadata: expected a 'rosbag2_bagfile_information' mapping"
        )


def one_line(exc: BaseException) -> str:
    """An exception's text on one line (third-party messages span several)."""
    text = " ".join(str(exc).split())
    return text if len(text) <= 300 else text[:297] + "..."


def _wanted_topics(mapping: BagMapping | None) -> set[str] | None:
    if mapping is None:
        return None
    groups = [*mapping.channels, *([mapping.joints] if mapping.joints else [])]
    topics = {g.topic for g in groups} | {o.topic for o in mapping.objects}
    if mapping.time_base:
        topics.add(mapping.time_base)
    return topics


# -- message fields ----------------------------------------------------------------------------
def _field_names(value: Any) -> tuple[str, ...]:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _message_fields(type(value))
    return ()


@functools.cache
def _message_fields(cls: type) -> tuple[str, ...]:
    """A message class's field names (cached: every message of a topic asks)."""
    return tuple(f.name for f in dataclasses.fields(cls) if not f.name.startswith("__"))


def _resolve(path: Path, topic: str, index: int, message: Any, dotted: str) -> Any:
    """``message.<dotted>``; numeric parts index arrays."""
    value = message
    done: list[str] = []
    for part in [p for p in dotted.split(".") if p]:
        if isinstance(value, list | tuple | np.ndarray) and part.isdigit():
            if int(part) >= len(value):
                raise fail(
                    path,
                    f"topic {topic}: message {index}: field {'.'.join([*done, part])!r} "
                    f"is past the end of an array of {len(value)}",
                )
            value = value[int(part)]
        elif dataclasses.is_dataclass(value) and part in _field_names(value):
            value = getattr(value, part)
        else:
            here = ".".join(done) or "the message"
            fields = ", ".join(_field_names(value)) or "none (not a message)"
            raise fail(
                path,
                f"topic {topic}: message {index}: no field {part!r} in {here} (fields: {fields})",
            )
        done.append(part)
    return value


def _msgtype(value: Any) -> str:
    return str(getattr(value, "__msgtype__", ""))


def _flatten(value: Any, label: str, dotted: str, kind: str = "value") -> tuple[list, ...]:
    """Numeric leaves of ``value``: (short names, dotted names, numbers, quaternion starts,
    kinds). A leaf's kind is ``position`` inside a ``Point``/``Vector3`` field of a pose or
    ``value`` elsewhere; it decides the plausibility bound its numbers are checked against."""
    if isinstance(value, bool | int | float | np.number | np.bool_):
        return [label], [dotted or label], [float(value)], [], [kind]
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        flat = value.reshape(-1).astype(float).tolist()
        return (
            [f"{label}_{i}" for i in range(len(flat))],
            [f"{dotted or label}_{i}" for i in range(len(flat))],
            flat,
            [],
            [kind] * len(flat),
        )
    out: tuple[list, ...] = ([], [], [], [], [])
    if isinstance(value, list | tuple | np.ndarray):
        for i, item in enumerate(value):
            _extend(out, _flatten(item, f"{label}_{i}", f"{dotted or label}_{i}", kind))
        return out
    if dataclasses.is_dataclass(value):
        msgtype = _msgtype(value)
        if msgtype.endswith("/Quaternion"):
            numbers = [float(value.x), float(value.y), float(value.z), float(value.w)]
            full = [f"{dotted}.{c}" if dotted else c for c in "xyzw"]
            return ["qx", "qy", "qz", "qw"], full, numbers, [0], ["quaternion"] * 4
        if msgtype in _SKIPPED_TYPES:
            return out
        if msgtype.endswith("/Point"):
            kind = "position"
        for name in _field_names(value):
            _extend(
                out,
                _flatten(getattr(value, name), name, f"{dotted}.{name}" if dotted else name, kind),
            )
    return out  # strings and other non-numeric fields give nothing


def _extend(out: tuple[list, ...], part: tuple[list, ...]) -> None:
    offset = len(out[2])
    for i in (0, 1, 2, 4):
        out[i].extend(part[i])
    out[3].extend(offset + s for s in part[3])


def _stamp_ns(messages: list[tuple[int, Any]], stamps: str) -> np.ndarray:
    """Header stamps (ns) when every message has one and they are not all zero; else log time."""
    log = np.array([t for t, _ in messages], dtype=np.int64)
    if stamps == "receive":
        return log
    header = []
    for _, message in messages:
        stamp = getattr(getattr(message, "header", None), "stamp", None)
        if stamp is None:
            return log
        header.append(int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec))
    header_ns = np.array(header, dtype=np.int64)
    return header_ns if np.any(header_ns != 0) else log


def _read_stream(
    path: Path, source: FieldSource, messages: list, stamps: str, joints: bool = False
) -> Stream:
    """One channel group's rows. ``joints``: the joint trajectory (its values are checked
    against the joint bound, and without ``select`` its entries are taken by the message's
    parallel names, so that a publisher's changing order cannot swap joints)."""
    topic = source.topic
    if joints and source.select is None:
        source = _joint_names_as_select(path, source, messages)
    rows: list[Any] = []  # lists of numbers, or arrays
    kept: list[tuple[int, Any]] = []
    names: tuple[str, ...] = ()
    blocks: list[int] = []
    kinds: list[str] = []
    label = source.field.split(".")[-1] if source.field else topic.strip("/").split("/")[-1]
    orders: dict[tuple, Any] = {}
    for index, (stamp, message) in enumerate(messages):
        value = _resolve(path, topic, index, message, source.field)
        if source.select is not None:
            value = _select(path, source, index, message, value, orders)
            if value is None:  # another publisher's message on the same topic
                continue
        if rows and isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
            numbers = value.reshape(-1)  # an array again: its names are the first message's
        else:
            short, dotted, numbers, starts, leaf_kinds = _flatten(value, label, source.field)
            if not rows:
                if not numbers:
                    raise fail(path, f"{_where(topic, index, source)} holds no numbers")
                names = tuple(short) if len(set(short)) == len(short) else tuple(dotted)
                blocks, kinds = starts, ["joint" if joints else k for k in leaf_kinds]
        if rows and len(numbers) != len(rows[0]):
            raise fail(
                path,
                f"{_where(topic, index, source)} has {len(numbers)} values; expected "
                f"{len(rows[0])} as in the first",
            )
        rows.append(numbers)
        kept.append((stamp, message))
    if not rows:
        raise fail(
            path,
            f"topic {topic} has no messages" + (" with the selected names" if messages else ""),
        )
    if source.names is not None:
        if len(source.names) != len(rows[0]):
            raise fail(
                path,
                f"topic {topic}: field {source.field!r} has {len(rows[0])} values "
                f"but the mapping names {len(source.names)}: {' '.join(source.names)}",
            )
        names = source.names
    elif source.select is not None:
        names = source.select
    values = np.array(rows, dtype=float)
    times = _stamp_ns(kept, stamps)
    where = _message_labels(topic, messages, kept, times)
    field = f": field {source.field or '(message)'!r}"
    check_plausible(path, values, names, kinds, [w + field for w in where])
    check_times(path, times / 1e9, where)  # seconds in the message
    quaternions = [tuple(range(s, s + 4)) for s in blocks]
    for s, block in zip(blocks, quaternions, strict=True):
        norms = np.linalg.norm(values[:, list(block)], axis=1)
        bad = np.flatnonzero(np.abs(norms - 1.0) > QUATERNION_NORM_TOLERANCE)
        if bad.size:
            raise fail(
                path,
                f"{where[bad[0]]}: quaternion {names[s]}..{names[s + 3]} = "
                f"{values[bad[0], list(block)].tolist()} is not unit (norm {norms[bad[0]]:.6g})",
            )
    return Stream(topic, times, values, names, tuple(quaternions))


def _where(topic: str, index: int, source: FieldSource) -> str:
    return f"topic {topic}: message {index}: field {source.field or '(message)'!r}"


def _message_labels(topic: str, messages: list, kept: list, times: np.ndarray) -> list[str]:
    """``topic T: message i (t=... s)`` for each kept message, ``i`` its index on the topic."""
    if len(kept) == len(messages):
        indices: Sequence[int] = range(len(messages))
    else:
        position = {id(m): i for i, (_, m) in enumerate(messages)}
        indices = [position[id(m)] for _, m in kept]
    return [
        f"topic {topic}: message {i} (t={t / 1e9:.3f} s)"
        for i, t in zip(indices, times, strict=True)
    ]


def _joint_names_as_select(path: Path, source: FieldSource, messages: list) -> FieldSource:
    """The joints group without ``select``: the names of the first message, when it has a
    parallel names array (as ``sensor_msgs/JointState`` has)."""
    if not messages:
        return source
    message = messages[0][1]
    try:
        labels = _resolve(path, source.topic, 0, message, source.names_field)
        values = _resolve(path, source.topic, 0, message, source.field)
    except DemoFormatError:
        return source
    if not isinstance(labels, list | tuple) or len(labels) != len(np.atleast_1d(values)):
        return source
    names = tuple(str(x) for x in labels)
    if not names or len(set(names)) != len(names) or not all(names):
        return source
    return dataclasses.replace(source, select=names)


def _select(
    path: Path,
    source: FieldSource,
    index: int,
    message: Any,
    value: Any,
    cache: dict[tuple, Any] | None = None,
) -> np.ndarray | None:
    """Entries of array ``value`` whose parallel ``names_field`` entries are ``select``;
    ``None`` for a message holding none of them (another publisher on the same topic, as
    when a gripper and an arm both publish ``/joint_states``). ``cache`` keeps the columns of
    each order of names seen (a driver usually sends one)."""
    raw = _resolve(path, source.topic, index, message, source.names_field)
    array = np.asarray(value, dtype=float).reshape(-1)
    key = tuple(raw) if isinstance(raw, list | tuple) else None
    if cache is not None and key in cache and len(key) == len(array):
        columns = cache[key]
        return None if columns is None else array[columns]
    labels = [str(x) for x in raw]
    if len(labels) != len(array):
        raise fail(
            path,
            f"topic {source.topic}: message {index}: {len(labels)} names in "
            f"{source.names_field!r} for {len(array)} values in {source.field!r}",
        )
    wanted = source.select or ()
    position = {label: i for i, label in enumerate(labels)}
    if not any(w in position for w in wanted):
        if cache is not None and key is not None:
            cache[key] = None
        return None
    missing = [w for w in wanted if w not in position]
    if missing:
        raise fail(
            path,
            f"topic {source.topic}: message {index}: no {missing[0]!r} in "
            f"{source.names_field!r} (names: {' '.join(labels)})",
        )
    columns = np.array([position[w] for w in wanted])
    if cache is not None and key is not None:
        cache[key] = columns
    return array[columns]


# -- the scene ---------------------------------------------------------------------------------
def _pose(path: Path, where: str, value: Any, field: str) -> dict[str, Any]:
    """``{"position": [...], "orientation": [...]}`` of a Pose (or a Point) ``value``."""
    fields = _field_names(value)
    if "pose" in fields and "header" in fields:
        raise fail(
            path,
            f"{where}: expected a Pose or a Point, found {_msgtype(value) or 'a stamped pose'}; "
            f"use '{field}.pose' (the Pose inside it) in the mapping",
        )
    if "position" in fields:
        position = value.position
        orientation = getattr(value, "orientation", None)
    else:
        position, orientation = value, None
    if {"x", "y", "z"} <= set(_field_names(position)):
        xyz = [float(position.x), float(position.y), float(position.z)]
    else:
        raise fail(
            path,
            f"{where}: expected a Pose or a Point, found {_msgtype(value) or type(value).__name__}",
        )
    pose: dict[str, Any] = {"position": xyz}
    check_plausible(
        path, np.array([xyz]), ["x", "y", "z"], ["position"] * 3, [f"{where}: position"]
    )
    if orientation is not None:
        q = np.array([orientation.x, orientation.y, orientation.z, orientation.w], dtype=float)
        norm = float(np.linalg.norm(q))
        if not np.isfinite(norm) or abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
            raise fail(
                path,
                f"{where}: orientation {q.tolist()} is not a unit quaternion (norm {norm:.6g})",
            )
        pose["orientation"] = q.tolist()
    return pose


def _scene_order(messages: list, start_ns: int, stamps: str) -> list[int]:
    """Message indices from the scene at the start outwards: the latest at or before
    ``start_ns`` first, then the earlier ones (latest first), then the later ones in order."""
    times = _stamp_ns(messages, stamps)
    before = np.flatnonzero(times <= start_ns)
    after = np.flatnonzero(times > start_ns)
    return [*before[::-1].tolist(), *after.tolist()]


def _flag(path: Path, where: str, value: Any) -> bool:
    if isinstance(value, bool | np.bool_) or (
        isinstance(value, int | np.integer) and int(value) in (0, 1)
    ):
        return bool(value)
    raise fail(path, f"{where} is not a visibility flag (true/false or 0/1): {value!r}")


def _entry_id(path: Path, where: str, value: Any) -> int:
    if isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_):
        return int(value)
    raise fail(path, f"{where} is not an integer id: {value!r}")


def _list_entries(path: Path, spec: ObjectList, index: int, message: Any) -> list[tuple]:
    """``(name, where, entry)`` of the wanted, visible entries of one message."""
    entries = _resolve(path, spec.topic, index, message, spec.field)
    if not isinstance(entries, list | tuple):
        raise fail(path, f"topic {spec.topic}: field {spec.field!r} is not an array of objects")
    out = []
    for k, entry in enumerate(entries):
        where = f"topic {spec.topic}: message {index}: {spec.field}[{k}]"
        if spec.visible_field is not None:
            flag = _resolve(path, spec.topic, index, entry, spec.visible_field)
            if not _flag(path, f"{where}.{spec.visible_field}", flag):
                continue
        if spec.id_field is not None:
            number = _entry_id(
                path,
                f"{where}.{spec.id_field}",
                _resolve(path, spec.topic, index, entry, spec.id_field),
            )
            name = spec.object_name(number)
            if name is None:
                continue
        else:
            name = _resolve(path, spec.topic, index, entry, spec.name_field)
            if not isinstance(name, str) or not name:
                raise fail(path, f"{where}.{spec.name_field} is not a non-empty name: {name!r}")
        out.append((name, where, entry))
    return out


def _list_scene(
    path: Path,
    spec: ObjectList,
    messages: list,
    start_ns: int,
    stamps: str,
    missing_ok: dict[str, str] | None = None,
) -> dict[str, Any]:
    """Each object's pose in the message nearest the start in which it is listed (and
    visible): the latest at or before the start, else the first after it. An object never
    listed is an error, or (with ``missing_ok``, a dict) left out and its error kept there."""
    wanted = [name for _, name in spec.ids] if spec.ids is not None else None
    found: dict[str, Any] = {}
    for index in _scene_order(messages, start_ns, stamps):
        for name, where, entry in _list_entries(path, spec, index, messages[index][1]):
            if name not in found:
                value = _resolve(path, spec.topic, index, entry, spec.pose_field)
                found[name] = _pose(path, f"{where}.{spec.pose_field}", value, spec.pose_field)
        if wanted is not None and len(found) == len(wanted):
            break
    if wanted is None:
        return found
    for name in (name for name in wanted if name not in found):
        number = next(i for i, n in spec.ids or () if n == name)
        visible = f" with {spec.visible_field} true" if spec.visible_field else ""
        error = fail(
            path,
            f"topic {spec.topic}: object {name!r} ({spec.id_field} {number}) is in none "
            f"of its {len(messages)} messages{visible}; remove it from objects.ids or check "
            "the id",
        )
        if missing_ok is None:
            raise error
        missing_ok[name] = str(error)
    return {name: found[name] for name in wanted if name in found}


def _scene(
    path: Path,
    mapping: BagMapping,
    messages: dict,
    start_ns: int,
    missing_ok: dict[str, str] | None = None,
) -> dict[str, Any]:
    objects: dict[str, Any] = {}
    for spec in mapping.objects:
        if spec.topic not in messages:
            raise fail(path, f"objects topic {spec.topic} has no messages in the bag")
        if isinstance(spec, ObjectTopic):
            index = _scene_order(messages[spec.topic], start_ns, mapping.stamps)[0]
            value = _resolve(path, spec.topic, index, messages[spec.topic][index][1], spec.field)
            where = f"topic {spec.topic}: message {index}"
            objects[spec.name] = _pose(path, where, value, spec.field or "(message)")
            continue
        listed = _list_scene(path, spec, messages[spec.topic], start_ns, mapping.stamps, missing_ok)
        for name, pose in listed.items():
            objects.setdefault(name, pose)
    return {"objects": objects}


# -- alignment ---------------------------------------------------------------------------------
def _rows_at(stream: Stream, base_ns: np.ndarray) -> np.ndarray:
    """``stream`` at the times ``base_ns``: its own rows where it has them, else interpolated."""
    index = np.searchsorted(stream.times, base_ns)
    index = np.clip(index, 0, len(stream.times) - 1)
    if np.array_equal(stream.times[index], base_ns):
        return stream.values[index]
    origin = base_ns[0]
    own = (stream.times - origin) / 1e9
    return interpolate_values(
        own, stream.values, (base_ns - origin) / 1e9, stream.quaternion_blocks
    )


def _time_base(
    path: Path, mapping: BagMapping, streams: list[Stream], messages: dict, rate: float | None
) -> np.ndarray:
    lo = max(int(s.times[0]) for s in streams)
    hi = min(int(s.times[-1]) for s in streams)
    if lo > hi:
        spans = ", ".join(
            f"{s.topic} [{s.times[0] / 1e9:.9g}, {s.times[-1] / 1e9:.9g}] s" for s in streams
        )
        raise fail(path, f"the mapped topics do not overlap in time: {spans}")
    if rate is not None:
        seconds = uniform_times(0.0, (hi - lo) / 1e9, rate)
        return lo + np.round(seconds * 1e9).astype(np.int64)
    topic = mapping.time_base or mapping.channels[0].topic
    if topic not in messages:
        raise fail(path, f"time_base topic {topic} has no messages in the bag")
    times = next((s.times for s in streams if s.topic == topic), None)
    if times is None:
        times = _stamp_ns(messages[topic], mapping.stamps)
    return times[(times >= lo) & (times <= hi)]


def _missing_topics(path: Path, mapping: BagMapping, topics: dict[str, str]) -> None:
    wanted = _wanted_topics(mapping) or set()
    missing = sorted(wanted - set(topics))
    if missing:
        listing = ", ".join(f"{t} ({k})" for t, k in sorted(topics.items())) or "none"
        raise fail(path, f"topic {missing[0]} is not in the bag (topics: {listing})")


def read_bag(
    path: Path,
    *,
    mapping: Any = None,
    rate: float | None = None,
    msg_files: Sequence[str | os.PathLike[str]] = (),
    partial_scene: bool = False,
    **_: Any,
) -> Demonstration:
    """Read a ROS 1 ``.bag`` or ROS 2 bag folder as one demonstration.

    Parameters
    ----------
    mapping : path, dict or BagMapping, optional
        The topic mapping; ``None`` reads a bag written by :func:`write_bag`.
    rate : float, optional
        Uniform time base (Hz) instead of the time-base topic's stamps; overrides the
        mapping's ``rate``.
    msg_files : sequence of paths
        Extra ``.msg`` definitions (``<package>/msg/<Type>.msg``) for ROS 2 custom types.
    partial_scene : bool
        An object of ``objects.ids`` that no message lists (as visible) is left out of the
        scene, its error kept in ``metadata["scene_missing"]`` (name: message), instead of
        refused: a part of a longer recording in which a marker stays hidden
        (:func:`demoskill.io.load_demonstrations` with ``join``).

    The times are seconds since the first sample of the time base, whose absolute stamp is
    ``metadata["time_origin_ns"]``.
    """
    path = Path(path)
    parsed = load_mapping(mapping) if mapping is not None else None
    fmt = "ros2" if path.is_dir() else "ros1"
    topics, messages = _collect(path, parsed, [Path(f) for f in msg_files])
    if parsed is None:
        return _read_own_layout(path, topics, messages, fmt)
    _missing_topics(path, parsed, topics)
    groups = list(parsed.channels)
    streams = [_read_stream(path, g, messages.get(g.topic, []), parsed.stamps) for g in groups]
    joints = (
        _read_stream(
            path, parsed.joints, messages.get(parsed.joints.topic, []), parsed.stamps, joints=True
        )
        if parsed.joints
        else None
    )
    base = _time_base(
        path,
        parsed,
        [*streams, *([joints] if joints else [])],
        messages,
        rate if rate is not None else parsed.rate,
    )
    values = np.hstack([_rows_at(s, base) for s in streams])
    names = [n for s in streams for n in s.names]
    if len(set(names)) != len(names):
        raise fail(path, f"the mapping gives channel names twice: {' '.join(names)} (set 'names')")
    times = (base - base[0]) / 1e9
    where = [f"time base sample {i}" for i in range(len(times))]
    check_quaternion_channels(path, values, names, where)
    metadata: dict[str, Any] = {
        "time_origin_ns": int(base[0]),
        "topics": sorted(_wanted_topics(parsed) or ()),
    }
    missing: dict[str, str] | None = {} if partial_scene else None
    scene = _scene(path, parsed, messages, int(base[0]), missing)
    if missing:
        metadata["scene_missing"] = missing
    return build_demonstration(
        path,
        times=times,
        values=values,
        channels=tuple(names),
        joints=_rows_at(joints, base) if joints else None,
        joint_names=joints.names if joints else None,
        scene=scene,
        name=path.stem if fmt == "ros1" else path.name,
        metadata=reader_metadata(path, fmt, metadata),
    )


# -- the exact layout of write_bag -------------------------------------------------------------
def _read_own_layout(path: Path, topics: dict[str, str], messages: dict, fmt: str) -> Demonstration:
    if INFO_TOPIC not in topics:
        listing = ", ".join(f"{t} ({k})" for t, k in sorted(topics.items())) or "none"
        raise fail(
            path,
            f"no mapping given and not a bag written by demoskill; pass a mapping "
            f"(docs/formats.md) naming topics and fields. Topics: {listing}",
        )
    try:
        info = json.loads(messages[INFO_TOPIC][0][1].data)
        channels = tuple(info["channels"])
        rows = np.array([m.data for _, m in messages.get(VALUES_TOPIC, [])], dtype=float)
        joint_rows = [m.data for _, m in messages.get(JOINTS_TOPIC, [])]
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
        raise fail(path, f"damaged demoskill bag ({INFO_TOPIC} / {VALUES_TOPIC}): {exc}") from None
    if rows.ndim != 2 or rows.shape[1] != len(channels) + 1:
        raise fail(path, f"{VALUES_TOPIC}: expected {len(channels) + 1} numbers per message")
    joints = np.array(joint_rows, dtype=float)[:, 1:] if joint_rows else None
    return build_demonstration(
        path,
        times=rows[:, 0],
        values=rows[:, 1:],
        channels=channels,
        joints=joints,
        joint_names=tuple(info["joint_names"]) if joints is not None else None,
        scene=info.get("scene", {}),
        name=str(info.get("name", path.stem)),
        metadata=reader_metadata(path, fmt, info.get("metadata", {})),
    )


def _log_times(times: np.ndarray) -> list[int]:
    """Strictly increasing non-negative ns log stamps for sample times (seconds)."""
    out, last = [], -1
    for t in times:
        ns = max(round((float(t) - float(times[0])) * 1e9), last + 1)
        out.append(ns)
        last = ns
    return out


def write_bag(demo: Demonstration, path: str | os.PathLike[str], ros2: bool = False) -> None:
    """Write ``demo`` as a ROS 1 bag file (``ros2=False``) or a ROS 2 bag folder, atomically.

    The bag is written beside ``path`` under a temporary name and renamed into place.
    """
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    info = {
        "format": "demoskill",
        "version": 1,
        "channels": list(demo.channels),
        "joint_names": list(demo.joint_names or ()),
        "name": demo.name,
        "scene": demo.scene.to_dict(),
        "metadata": stored_metadata(demo),
    }
    text = metadata_json(path, info)
    store = get_typestore(Stores.ROS2_HUMBLE if ros2 else Stores.ROS1_NOETIC)
    array_cls = store.types[ARRAY_TYPE]
    layout_cls = store.types["std_msgs/msg/MultiArrayLayout"]
    string_cls = store.types[STRING_TYPE]
    serialize = store.serialize_cdr if ros2 else store.serialize_ros1
    stamps = _log_times(demo.times)
    with atomic_bag(path, ros2) as writer:

        def add(topic: str, kind: str) -> Any:
            return writer.add_connection(topic, kind, typestore=store)

        info_conn = add(INFO_TOPIC, STRING_TYPE)
        writer.write(info_conn, 0, serialize(string_cls(data=text), STRING_TYPE))
        for topic, array in ((VALUES_TOPIC, demo.values), (JOINTS_TOPIC, demo.joints)):
            if array is None:
                continue
            conn = add(topic, ARRAY_TYPE)
            for t, ns, row in zip(demo.times, stamps, array, strict=True):
                message = array_cls(
                    layout=layout_cls(dim=[], data_offset=0), data=np.concatenate([[t], row])
                )
                writer.write(conn, ns, serialize(message, ARRAY_TYPE))


@contextlib.contextmanager
def atomic_bag(path: str | os.PathLike[str], ros2: bool, storage: str = "sqlite3") -> Iterator[Any]:
    """An open rosbags writer of a ROS 1 bag file or a ROS 2 bag folder at a temporary path
    beside ``path``, renamed onto ``path`` when the block succeeds (an old bag there is
    replaced; on failure nothing is left behind).

    ``storage`` (ROS 2): ``sqlite3`` (``.db3``, the default of Humble) or ``mcap``.
    """
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2

    path = Path(path)
    plugins = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}
    if storage not in plugins:
        raise fail(path, f"unknown ROS 2 storage {storage!r}; expected sqlite3 or mcap")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        workdir = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}."))
    except OSError as exc:
        raise OutputError(f"{path}: cannot write here ({exc.strerror or exc})") from None
    try:
        tmp = workdir / path.name
        writer = Writer2(tmp, version=9, storage_plugin=plugins[storage]) if ros2 else Writer1(tmp)
        with writer:
            yield writer
        if path.is_dir():  # a folder cannot be replaced in one step: move the old one aside
            old = workdir / ".old"
            os.replace(path, old)
            try:
                os.replace(tmp, path)
            except BaseException:
                os.replace(old, path)
                raise
        else:
            os.replace(tmp, path)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
