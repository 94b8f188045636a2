"""NumPy ``.npz`` archives: the exact, complete form of a demonstration.

Arrays ``times`` (n,), ``values`` (n, d), ``channels`` (d,) str, optionally ``joints``
(n, j) and ``joint_names`` (j,) str, and ``meta``: a JSON string with ``name``, ``scene``
(:meth:`Scene.to_dict`) and ``metadata``. Read without pickles.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from demoskill._atomic import atomic_path
from demoskill.demo import Demonstration
from demoskill.io._common import (
    RowNames,
    build_demonstration,
    check_quaternion_channels,
    check_times,
    fail,
    metadata_json,
    read_npz_arrays,
    reader_metadata,
    stored_metadata,
)


def _numeric(path: Path, arrays: dict[str, np.ndarray], key: str, ndim: int) -> np.ndarray:
    if key not in arrays:
        raise fail(
            path,
            f"missing array {key!r} (arrays: {', '.join(sorted(arrays)) or 'none'}): not a "
            "demonstration archive, which holds times, values and channels (docs/formats.md; "
            "a folder skips such archives)",
        )
    array = arrays[key]
    if array.dtype.kind not in "biuf" or array.ndim != ndim:
        raise fail(
            path,
            f"array {key!r} must be {ndim}-d numbers; got dtype {array.dtype} shape {array.shape}",
        )
    array = array.astype(float)
    finite = np.isfinite(array)
    if not finite.all():
        rows = ~finite if ndim == 1 else ~finite.all(axis=1)
        row = int(np.flatnonzero(rows)[0])
        column = "" if ndim == 1 else f"column {int(np.flatnonzero(~finite[row])[0])}: "
        value = float(array[row] if ndim == 1 else array[row][~finite[row]][0])
        raise fail(path, f"array {key!r}: row {row} is not finite ({column}{value!r})")
    return array


def _names(path: Path, arrays: dict[str, np.ndarray], key: str) -> tuple[str, ...] | None:
    if key not in arrays:
        return None
    array = arrays[key]
    if array.dtype.kind != "U" or array.ndim != 1:
        raise fail(path, f"array {key!r} must be a 1-d array of strings; got {array.dtype}")
    return tuple(str(s) for s in array)


def read_npz(path: Path, **_: Any) -> Demonstration:
    """Read a demonstration written by :func:`write_npz` (or any archive with the arrays)."""
    arrays = read_npz_arrays(path)
    times = _numeric(path, arrays, "times", 1)
    values = _numeric(path, arrays, "values", 2)
    joints = _numeric(path, arrays, "joints", 2) if "joints" in arrays else None
    channels = _names(path, arrays, "channels") or ()
    meta: dict[str, Any] = {}
    if "meta" in arrays:
        try:
            meta = json.loads(str(arrays["meta"]))
        except (json.JSONDecodeError, ValueError) as exc:
            raise fail(path, f"array 'meta' is not JSON: {exc}") from None
        except RecursionError:
            raise fail(path, "array 'meta' is JSON nested too deeply") from None
        if not isinstance(meta, dict):
            raise fail(path, "array 'meta' must hold a JSON object")
    if times.shape[0] == values.shape[0]:
        check_times(path, times, RowNames(range(len(times)), "row {}"))
        rows = RowNames(range(len(values)), "row {} of 'values'")
        check_quaternion_channels(path, values, channels, rows)
    metadata = meta.get("metadata", {})
    if not isinstance(metadata, dict):
        raise fail(path, "meta 'metadata' must be a JSON object")
    return build_demonstration(
        path,
        times=times,
        values=values,
        channels=channels,
        joints=joints,
        joint_names=_names(path, arrays, "joint_names"),
        scene=meta.get("scene", {}),
        name=str(meta.get("name", path.stem)),
        metadata=reader_metadata(path, "npz", metadata),
    )


def write_npz(demo: Demonstration, path: Path) -> None:
    """Write ``demo`` exactly (compressed), atomically."""
    meta = {"name": demo.name, "scene": demo.scene.to_dict(), "metadata": stored_metadata(demo)}
    arrays: dict[str, np.ndarray] = {
        "times": demo.times,
        "values": demo.values,
        "channels": np.array(demo.channels, dtype=str),
        "meta": np.array(metadata_json(path, meta)),
    }
    if demo.joints is not None:
        arrays["joints"] = demo.joints
        arrays["joint_names"] = np.array(demo.joint_names, dtype=str)
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        np.savez_compressed(handle, **arrays)
