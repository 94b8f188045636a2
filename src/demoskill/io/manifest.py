"""JSON demonstration manifests: a data file plus what it does not say itself.

A manifest is a JSON object::

    {
      "data": "run1.csv",              # required; relative to the manifest's folder (or a
                                       # list: consecutive parts of one recording, joined)
      "channels": ["x", "y", "z"],     # value channels (headerless text: names every column)
      "columns": ["x", "y", "z", "j1"],# headerless text only: names of all its columns
      "joints": ["j1"],                # columns holding the joint trajectory
      "time_column": "t",              # default: a column named t or time
      "rate": 10,                      # Hz between rows when there is no time column
      "scene": {"objects": {"block": {"position": [0.5, 0, 0.1]}}},
      "name": "run1",                  # default: the manifest's stem
      "metadata": {"operator": "..."},
      "mapping": "mapping.yaml",       # ROS bags only: the topic mapping (file or object)
      "msg_files": ["msg/Foo.msg"]     # ROS 2 bags only: custom message definitions
    }

The data file may be ``.csv``, ``.txt``/``.dat``, ``.npz``, a ROS 1 ``.bag`` or a ROS 2 bag
folder. Values given in the manifest take precedence over the caller's options.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from demoskill._atomic import write_text_atomic
from demoskill.demo import Demonstration
from demoskill.exceptions import DemoFormatError
from demoskill.io._common import (
    build_demonstration,
    fail,
    metadata_json,
    read_text,
    reader_metadata,
    stored_metadata,
)
from demoskill.io.table import (
    csv_text,
    demonstration_from_table,
    read_csv_table,
    read_whitespace_table,
)

MANIFEST_KEYS = frozenset(
    {
        "data",
        "channels",
        "columns",
        "joints",
        "time_column",
        "rate",
        "scene",
        "name",
        "metadata",
        "mapping",
        "msg_files",
    }
)


def read_manifest_json(path: Path) -> dict[str, Any]:
    """The manifest object of ``path``, checked for a ``data`` entry and unknown keys."""
    text = read_text(path)
    if not text.strip():
        raise fail(path, "empty file: expected a JSON manifest")
    try:
        manifest = json.loads(text)
    except json.JSONDecodeError as exc:
        raise fail(
            path, f"not valid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}"
        ) from None
    except RecursionError:
        raise fail(path, "JSON nested too deeply") from None
    if not isinstance(manifest, dict) or "data" not in manifest:
        raise fail(path, 'a demonstration manifest is a JSON object with a "data" file entry')
    unknown = sorted(set(manifest) - MANIFEST_KEYS)
    if unknown:
        raise fail(
            path,
            f"unknown manifest field {unknown[0]!r} (known: {', '.join(sorted(MANIFEST_KEYS))})",
        )
    if not _data_names(manifest["data"]):
        raise fail(
            path,
            f'"data" must be a file name or a non-empty list of file names (consecutive parts '
            f"of one recording); got {manifest['data']!r}",
        )
    return manifest


def _data_names(data: Any) -> list[str] | None:
    """The file names of a manifest's ``data``: one name, or a list of parts."""
    if isinstance(data, str) and data:
        return [data]
    if isinstance(data, list) and data and all(isinstance(d, str) and d for d in data):
        return list(data)
    return None


def is_manifest(path: Path) -> bool:
    """Whether ``path`` is a JSON object with a ``data`` entry (quietly False otherwise)."""
    return manifest_data_paths(path) is not None


def manifest_data_paths(path: Path) -> list[Path] | None:
    """The data files a manifest refers to (``None`` if ``path`` is not a manifest)."""
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    names = _data_names(manifest.get("data")) if isinstance(manifest, dict) else None
    return None if names is None else [path.parent / n for n in names]


def read_manifest(
    path: Path,
    *,
    read_bag: Callable[..., Demonstration],
    rate: float | None = None,
    channels: Any = None,
    mapping: Any = None,
    msg_files: Any = (),
    **_: Any,
) -> Demonstration:
    """Read the demonstration a manifest describes (see the module docstring).

    A list of ``data`` files is read part by part and joined
    (:func:`~demoskill.io.join.join_demonstrations`).
    """
    manifest = read_manifest_json(path)
    names = _data_names(manifest["data"]) or []
    if len(names) > 1:
        from demoskill.io.join import join_demonstrations

        options = {"rate": rate, "channels": channels, "mapping": mapping, "msg_files": msg_files}
        parts = [
            read_manifest_part(path, {**manifest, "data": name}, read_bag, **options)
            for name in names
        ]
        return join_demonstrations(parts, str(manifest.get("name", path.stem)))
    return read_manifest_part(
        path, manifest, read_bag, rate=rate, channels=channels, mapping=mapping, msg_files=msg_files
    )


def read_manifest_part(
    path: Path,
    manifest: dict[str, Any],
    read_bag: Callable[..., Demonstration],
    *,
    rate: float | None = None,
    channels: Any = None,
    mapping: Any = None,
    msg_files: Any = (),
) -> Demonstration:
    """The demonstration of a manifest with one ``data`` file."""
    data = path.parent / manifest["data"]
    if not data.exists():
        raise fail(path, f'"data" file {manifest["data"]!r} does not exist next to the manifest')
    name = manifest.get("name", path.stem)
    scene = manifest.get("scene")
    metadata = manifest.get("metadata", {})
    if not isinstance(metadata, dict) or not isinstance(name, str):
        raise fail(path, '"metadata" must be a JSON object and "name" a string')
    suffix = data.suffix.lower()
    table_options = {
        "rate": manifest.get("rate", rate),
        "channels": manifest.get("channels", channels),
        "columns": manifest.get("columns"),
        "joints": manifest.get("joints"),
        "time_column": manifest.get("time_column"),
        "name": name,
        "scene": scene,
        "metadata": metadata,
        "source": path,
    }
    try:
        if suffix == ".csv":
            demo = demonstration_from_table(read_csv_table(data), fmt="manifest", **table_options)
        elif suffix in (".txt", ".dat"):
            table = read_whitespace_table(data)
            demo = demonstration_from_table(table, fmt="manifest", **table_options)
        else:
            demo = _read_other(path, data, manifest, read_bag, rate, mapping, msg_files)
    except DemoFormatError as exc:
        raise DemoFormatError(f"{exc} (read through manifest {path})") from None
    return demo


def _read_other(
    path: Path,
    data: Path,
    manifest: dict[str, Any],
    read_bag: Callable[..., Demonstration],
    rate: float | None,
    mapping: Any,
    msg_files: Any,
) -> Demonstration:
    from demoskill.io.npz import read_npz

    if data.suffix.lower() == ".npz":
        demo = read_npz(data)
    elif data.suffix.lower() == ".bag" or data.is_dir():
        raw_mapping = manifest.get("mapping", mapping)
        if isinstance(raw_mapping, str):
            raw_mapping = path.parent / raw_mapping
        files = [path.parent / f for f in manifest.get("msg_files", [])] or msg_files
        demo = read_bag(data, mapping=raw_mapping, rate=manifest.get("rate", rate), msg_files=files)
    else:
        raise fail(path, f'"data" file {data.name!r} has an unknown format')
    scene = manifest.get("scene")
    fields = {
        "times": demo.times,
        "values": demo.values,
        "channels": demo.channels,
        "joints": demo.joints,
        "joint_names": demo.joint_names,
        "scene": scene if scene is not None else demo.scene,
        "name": manifest.get("name", path.stem),
        "metadata": reader_metadata(
            path, "manifest", {**stored_metadata(demo), **manifest.get("metadata", {})}
        ),
    }
    return build_demonstration(path, **fields)


def write_manifest(demo: Demonstration, path: Path) -> None:
    """Write ``<stem>.csv`` (times, channels, joint columns) and the manifest ``path``.

    The data file is written first, the manifest last, both atomically: a manifest on disk
    always refers to a complete data file.
    """
    data = path.with_suffix(".csv")
    manifest: dict[str, Any] = {
        "data": data.name,
        "channels": list(demo.channels),
        "time_column": "t",
        "name": demo.name,
        "scene": demo.scene.to_dict(),
        "metadata": stored_metadata(demo),
    }
    if demo.joints is not None:
        manifest["joints"] = list(demo.joint_names or ())
    text = metadata_json(path, manifest)
    write_text_atomic(data, csv_text(path, demo, joints=True))
    write_text_atomic(path, json.dumps(json.loads(text), indent=2) + "\n")
