"""Reading and writing demonstrations: ``.npz``, ``.csv``, whitespace text, JSON manifests,
ROS 1 ``.bag`` files and ROS 2 bag folders; and writing the joint trajectory of a plan
(:func:`save_joint_trajectory`, ``trajectory_msgs/JointTrajectory`` in a bag, or CSV/NPZ).

The format is chosen by the file name: ``.npz``, ``.csv``, ``.txt``/``.dat``, ``.json``
(manifest), ``.bag`` (ROS 1), and a folder holding ``metadata.yaml`` (ROS 2). Any other folder
is a collection: its demonstrations are loaded in sorted order, without recursing, skipping
files that are not demonstrations. Every failure is a
:class:`~demoskill.exceptions.DemoFormatError` naming the file and the row or field. The
formats are described in ``docs/formats.md``.
"""

from __future__ import annotations

import errno
import os
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from demoskill.demo import Demonstration
from demoskill.exceptions import DemoFormatError
from demoskill.io._common import fail
from demoskill.io.join import group_parts, join_demonstrations, recording_stem, unique_names
from demoskill.io.joint_trajectory import load_joint_trajectory, save_joint_trajectory
from demoskill.io.manifest import manifest_data_paths, read_manifest, write_manifest
from demoskill.io.npz import read_npz, write_npz
from demoskill.io.table import read_csv, read_whitespace, write_csv, write_whitespace

__all__ = [
    "DEMO_SUFFIXES",
    "demonstration_files",
    "join_demonstrations",
    "load_demonstration",
    "load_demonstrations",
    "load_joint_trajectory",
    "save_demonstration",
    "save_joint_trajectory",
]

#: File suffixes read as demonstrations (a ROS 2 bag is a folder with ``metadata.yaml``).
DEMO_SUFFIXES = (".npz", ".csv", ".txt", ".dat", ".json", ".bag")

#: File-name beginnings (lower case) of files in a data folder that are never demonstrations.
_NOT_DEMO_PREFIXES = ("readme", "license", "licence", "copying", "notice", "changelog", "authors")

PathLike = str | os.PathLike[str]


def is_ros2_bag(path: Path) -> bool:
    """A ROS 2 bag is a folder with a ``metadata.yaml``."""
    return path.is_dir() and (path / "metadata.yaml").is_file()


def _read_bag(path: Path, **options: Any) -> Demonstration:
    from demoskill.io.rosbag import read_bag

    return read_bag(path, **options)


def load_demonstration(
    path: PathLike,
    *,
    rate: float | None = None,
    channels: Sequence[str] | None = None,
    mapping: Any = None,
    msg_files: Sequence[PathLike] = (),
    partial_scene: bool = False,
) -> Demonstration:
    """Read one demonstration from ``path``.

    Parameters
    ----------
    path : str or path
        A ``.npz``, ``.csv``, ``.txt``/``.dat``, ``.json`` manifest or ``.bag`` file, or a ROS 2
        bag folder.
    rate : float, optional
        Text and CSV files without a time column: Hz between rows (default 10 Hz, recorded in
        ``metadata["rate"]``). Bags: the rate of the common time base (default: the stamps of
        the mapping's time-base topic).
    channels : sequence of str, optional
        Text files: the names of the columns (default ``c0 c1 ...``). CSV: which columns are
        the channels, in order.
    mapping : path or mapping, optional
        Bags: the topic mapping (JSON or YAML file, or a dict); see ``docs/formats.md``.
        Without one, a bag written by :func:`save_demonstration` reads back exactly.
    msg_files : sequence of paths
        ROS 2 bags without embedded definitions: ``.msg`` files of custom message types.
    partial_scene : bool
        Bags: an object the mapping asks for by id that no message shows is left out of the
        scene (``metadata["scene_missing"]``) instead of refused; for the parts of one
        recording, whose scene is joined (:func:`load_demonstrations` with ``join``).

    Raises
    ------
    DemoFormatError
        Naming the file and the row, column, topic or field at fault.
    """
    path = Path(path)
    if not path.exists():
        raise fail(path, _missing_reason(path))
    suffix = path.suffix.lower()
    if path.is_dir():
        if not is_ros2_bag(path):
            raise fail(path, "a folder, not a demonstration (use load_demonstrations)")
        return _read_bag(
            path, rate=rate, mapping=mapping, msg_files=msg_files, partial_scene=partial_scene
        )
    if suffix == ".npz":
        return read_npz(path)
    if suffix == ".csv":
        return read_csv(path, rate=rate, channels=channels)
    if suffix in (".txt", ".dat"):
        return read_whitespace(path, rate=rate, channels=channels)
    if suffix == ".json":
        return read_manifest(
            path,
            read_bag=_read_bag,
            rate=rate,
            channels=channels,
            mapping=mapping,
            msg_files=msg_files,
        )
    if suffix == ".bag":
        return _read_bag(
            path, rate=rate, mapping=mapping, msg_files=msg_files, partial_scene=partial_scene
        )
    raise fail(
        path,
        f"unknown demonstration format {suffix or '(no suffix)'!r}; expected one of "
        f"{' '.join(DEMO_SUFFIXES)} or a ROS 2 bag folder",
    )


def _missing_reason(path: Path) -> str:
    """Why ``path`` cannot be opened: missing, a symbolic link loop, or a dangling link."""
    if path.is_symlink():
        try:
            path.resolve(strict=True)
        except RuntimeError:  # Python < 3.13 reports a loop as RuntimeError
            return "a symbolic link loop (the link points back to itself)"
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                return "a symbolic link loop (the link points back to itself)"
            return f"a symbolic link to {os.readlink(path)!r}, which does not exist"
        return f"a symbolic link to {os.readlink(path)!r}, which does not exist"
    for parent in path.parents:
        if parent.is_symlink() and not parent.exists():
            return f"folder {parent} is a broken or looping symbolic link"
    return "no such file or folder"


def _is_demo_npz(path: Path) -> bool:
    """Whether an ``.npz`` in a folder holds a demonstration (``times`` and ``values``
    arrays); an unreadable archive counts as one, so that its reader reports the damage."""
    try:
        with zipfile.ZipFile(path) as archive:
            members = set(archive.namelist())
    except (OSError, zipfile.BadZipFile, ValueError):
        return True
    return {"times.npy", "values.npy"} <= members


def _skipped(path: Path) -> bool:
    name = path.name.lower()
    return (
        name.startswith(".")
        or name.startswith(_NOT_DEMO_PREFIXES)
        or "label" in name
        or not (path.suffix.lower() in DEMO_SUFFIXES or is_ros2_bag(path))
    )


def demonstration_files(folder: PathLike) -> list[Path]:
    """The demonstrations in ``folder``, sorted by name, not recursing.

    Skipped: hidden files, README/LICENSE/COPYING-like files, anything with ``label`` in its
    name, unknown suffixes, folders that are not ROS 2 bags, JSON files that are not
    manifests, ``.npz`` archives without ``times`` and ``values`` arrays (other data kept next
    to the recordings), and data files that a manifest in the folder refers to.
    """
    folder = Path(folder)
    try:
        entries = sorted(folder.iterdir(), key=lambda p: p.name)
    except OSError as exc:
        raise fail(folder, f"cannot list folder: {exc.strerror or exc}") from None
    candidates = [
        p for p in entries if not _skipped(p) and (p.suffix.lower() != ".npz" or _is_demo_npz(p))
    ]
    manifests = [p for p in candidates if p.suffix.lower() == ".json"]
    referenced = set()
    for manifest in manifests:
        for data in manifest_data_paths(manifest) or ():
            referenced.add(data.resolve())
    return [
        p
        for p in candidates
        if p.resolve() not in referenced
        and (p.suffix.lower() != ".json" or manifest_data_paths(p) is not None)
    ]


def load_demonstrations(
    inputs: PathLike | Sequence[PathLike], *, join: bool = False, **options: Any
) -> list[Demonstration]:
    """Read every demonstration in ``inputs`` (files and folders), in order.

    Folders are expanded with :func:`demonstration_files` (sorted, non-recursive); files are
    read as given. ``options`` are those of :func:`load_demonstration`.

    Parameters
    ----------
    inputs : path or sequence of paths
    join : bool
        Make one demonstration of the consecutive parts of each recording: files whose names
        differ only by a trailing part number (``run1_part1.bag run1_part2.bag``; see
        :mod:`demoskill.io.join`). The time between parts is kept and reported in
        ``metadata["join_gaps_s"]``.

    Names are made unique by path: two recordings named ``run1`` in folders ``a`` and ``b``
    become ``a/run1`` and ``b/run1``.

    Raises
    ------
    DemoFormatError
        For the first input that cannot be read, or when no demonstration is found.
    """
    if isinstance(inputs, str | os.PathLike):
        inputs = [inputs]
    paths: list[Path] = []
    for item in inputs:
        path = Path(item)
        if path.is_dir() and not is_ros2_bag(path):
            files = demonstration_files(path)
            if not files:
                raise fail(
                    path,
                    "no demonstration files in this folder "
                    f"(looked for {' '.join(DEMO_SUFFIXES)} and ROS 2 bag folders)",
                )
            paths.extend(files)
        else:
            paths.append(path)
    if not paths:
        raise DemoFormatError("no inputs given")
    if not join:
        return unique_names([load_demonstration(p, **options) for p in paths], paths)
    groups = group_parts(paths)
    demos = []
    for group in groups:
        if len(group) == 1:
            demos.append(load_demonstration(paths[group[0]], **options))
            continue
        # a marker hidden during a whole part is fine: the scene is the recording's
        parts = [load_demonstration(paths[i], partial_scene=True, **options) for i in group]
        demos.append(
            _joined_scene_complete(
                join_demonstrations(parts, recording_stem(paths[group[0]])[0]), parts
            )
        )
    return unique_names(demos, [paths[group[0]] for group in groups])


def _joined_scene_complete(joined: Demonstration, parts: Sequence[Demonstration]) -> Demonstration:
    """``joined`` without ``scene_missing``, or the error of an object no part showed."""
    for part in parts:
        for name, error in part.metadata.get("scene_missing", {}).items():
            if name not in joined.scene:
                raise DemoFormatError(f"{error} (nor in the other parts of {joined.name!r})")
    metadata = {k: v for k, v in joined.metadata.items() if k != "scene_missing"}
    return joined.replace(metadata=metadata)


def save_demonstration(demo: Demonstration, path: PathLike) -> None:
    """Write ``demo`` to ``path`` atomically, in the format of its suffix.

    ``.npz``, ``.json`` (manifest + ``<stem>.csv``) and bags keep everything; ``.csv`` and
    ``.txt``/``.dat`` keep the times, values and channel names (they refuse a demonstration
    with joints or a scene). ``.bag`` writes a ROS 1 bag; a path without a suffix is written as
    a ROS 2 bag folder. Reading the result back gives the same demonstration.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    writers = {
        ".npz": write_npz,
        ".csv": write_csv,
        ".txt": write_whitespace,
        ".dat": write_whitespace,
        ".json": write_manifest,
    }
    if suffix in writers:
        writers[suffix](demo, path)
    elif suffix == ".bag" or suffix == "":
        from demoskill.io.rosbag import write_bag

        write_bag(demo, path, ros2=suffix == "")
    else:
        raise fail(
            path,
            f"cannot write format {suffix!r}; use one of {' '.join(DEMO_SUFFIXES)} "
            "or no suffix for a ROS 2 bag folder",
        )
