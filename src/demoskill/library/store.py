"""The skill library on disk: a directory with ``manifest.json`` and NPZ array files.

Layout (the format is described field by field in ``docs/library.md``)::

    DIR/manifest.json                 what the library holds, and a sha256 of every array file
    DIR/arrays/skills-<sha16>.npz     skill ids, sufficient statistics, DMP weights
    DIR/arrays/task-<sha16>.npz       one per task: times, values, joints, labels per demo

Array files are named by (a prefix of) the sha256 of their bytes, and the bytes are
deterministic, so a file that exists under its name already holds exactly those bytes and is
never rewritten. Saving:

1. writes every array file the new manifest needs that is not there yet (temporary name,
   ``fsync``, rename), never touching a file the current manifest references;
2. writes the manifest to a temporary name and ``fsync`` s it;
3. renames it onto ``manifest.json`` with :func:`os.replace` -- the commit point -- and
   ``fsync`` s the directory;
4. removes the array files and temporary files no manifest references any more.

A process killed at any moment therefore leaves either the previous manifest with all its files
or the new one with all its files. Loading checks that the manifest parses and has every field
with the right type, that the schema version is not newer than this code, and that every array
file exists with its recorded checksum; any failure is a :class:`LibraryError` naming the file.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import re
import weakref
import zipfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from demoskill import __version__
from demoskill._atomic import atomic_path, write_bytes_atomic
from demoskill.demo import Demonstration, Scene
from demoskill.exceptions import DemoskillError, LibraryError
from demoskill.library.model import (
    LibrarySkill,
    SkillLibrary,
    SkillSegment,
    Task,
    _frames_from_dict,
)
from demoskill.library.stats import SkillStats
from demoskill.segment.result import ChainSummary, DemoSegmentation, Segmentation

#: Version of the on-disk format this code writes; it reads this and every older version.
SCHEMA_VERSION = 1
FORMAT_NAME = "demoskill-library"
MANIFEST = "manifest.json"
ARRAY_DIR = "arrays"

_ARRAY_FILE = re.compile(r"^(skills|task)-[0-9a-f]{16}\.npz$")
_TEMP_FILE = re.compile(r"^\..+\.tmp$")
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)
#: How often :func:`load_library` reads again when a concurrent save replaced the manifest.
_LOAD_ATTEMPTS = 3

#: Task object -> (array file, its files entry) where it was last saved or loaded from.
_TASK_FILES: weakref.WeakKeyDictionary[Task, tuple[str, dict[str, Any]]] = (
    weakref.WeakKeyDictionary()
)

#: Test hook: called with the name of each step of :func:`save_library` (``"array"``,
#: ``"arrays"``, ``"manifest"``, ``"committed"``, ``"cleaned"``).
_SAVE_HOOK: Callable[[str], None] | None = None


def _step(name: str) -> None:
    if _SAVE_HOOK is not None:
        _SAVE_HOOK(name)


# -- writing ----------------------------------------------------------------------------------
def save_library(library: SkillLibrary, path: str | os.PathLike[str]) -> None:
    """Write ``library`` to directory ``path`` atomically (see the module docstring).

    One process at a time may save to a directory (an advisory lock serialises them).
    """
    root = Path(path)
    if root.exists() and not root.is_dir():
        raise LibraryError(f"{root}: exists and is not a directory; cannot save a library there")
    try:
        (root / ARRAY_DIR).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LibraryError(f"{root}: cannot create the library folder ({exc.strerror})") from None
    with _directory_lock(root):
        tasks = [_task_entry(task) for task in library.tasks]  # refuses bad metadata first
        files: dict[str, dict[str, Any]] = {}
        stats_file = _write_array_file(root, "skills", _skill_arrays(library), files)
        for task, entry in zip(library.tasks, tasks, strict=True):
            entry["file"] = _task_file(root, task, files)
        _step("arrays")
        _fsync_directory(root / ARRAY_DIR)
        manifest = {
            "format": FORMAT_NAME,
            "schema_version": SCHEMA_VERSION,
            "demoskill_version": __version__,
            "channels": list(library.channels),
            "order": library.order,
            "normalizer": library.normalizer_dict,
            "stats_file": stats_file,
            "skills": [_skill_entry(s) for s in library.skills],
            "tasks": tasks,
            "files": files,
        }
        _commit_manifest(root, json.dumps(manifest, indent=1))
        _step("committed")
        _remove_unreferenced(root, set(files))
        _step("cleaned")


def _skill_arrays(library: SkillLibrary) -> dict[str, np.ndarray]:
    known = library.known_feature_stats()
    arrays = {"ids": known.ids, "Sxx": known.Sxx, "Syx": known.Syx, "Syy": known.Syy, "n": known.n}
    for skill in library.skills:
        for j, frame in enumerate(sorted(skill.dmp_weights)):
            arrays[f"dmp_{skill.id}_{j}"] = skill.dmp_weights[frame]
    return arrays


def _skill_entry(skill: LibrarySkill) -> dict[str, Any]:
    return {
        "id": skill.id,
        "name": skill.name,
        "frames": dict(skill.frames),
        "dmp_weights": {f: f"dmp_{skill.id}_{j}" for j, f in enumerate(sorted(skill.dmp_weights))},
        "segments": [list(s) for s in skill.segments],
    }


def _task_arrays(task: Task) -> dict[str, np.ndarray]:
    arrays: dict[str, np.ndarray] = {}
    for i, (demo, seg) in enumerate(zip(task.demos, task.segmentation.demos, strict=True)):
        arrays[f"times_{i}"] = demo.times
        arrays[f"values_{i}"] = demo.values
        if demo.joints is not None:
            arrays[f"joints_{i}"] = demo.joints
        arrays[f"labels_{i}"] = seg.labels
    return arrays


def _task_entry(task: Task) -> dict[str, Any]:
    demos = []
    for demo in task.demos:
        try:
            metadata = json.loads(json.dumps(dict(demo.metadata)))
        except (TypeError, ValueError) as exc:
            raise LibraryError(
                f"task {task.name!r}, demonstration {demo.name!r}: metadata is not "
                f"JSON-serialisable ({exc})"
            ) from None
        demos.append(
            {
                "name": demo.name,
                "n_steps": demo.n_steps,
                "joint_names": None if demo.joint_names is None else list(demo.joint_names),
                "scene": demo.scene.to_dict(),
                "metadata": metadata,
            }
        )
    seg = task.segmentation.to_dict()
    return {
        "name": task.name,
        "file": None,  # set once the array file is written
        "skill_map": [[k, v] for k, v in task.skill_map.items()],
        "demos": demos,
        "segmentation": {k: seg[k] for k in ("chains", "best_chain", "settings")},
        "frames": task.frames_dict,
    }


def npz_bytes(arrays: Mapping[str, np.ndarray]) -> bytes:
    """The bytes of an NPZ archive of ``arrays``, the same for the same arrays.

    ``numpy.savez`` stamps the current time into the zip entries; here every entry gets a
    fixed date, so equal contents give equal bytes (and equal checksums and file names).
    """
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_STORED) as archive:
        for key, array in arrays.items():
            info = zipfile.ZipInfo(f"{key}.npy", date_time=_ZIP_TIME)
            with archive.open(info, "w", force_zip64=True) as handle:
                np.lib.format.write_array(handle, np.asarray(array), allow_pickle=False)
    return buffer.getvalue()


def _task_file(root: Path, task: Task, files: dict[str, dict[str, Any]]) -> str:
    """The task's array file: reused when this very Task object is stored there already.

    Tasks are immutable, so a task loaded from or saved to a file keeps its bytes; only the
    size is checked here (loading checks the full checksum).
    """
    known = _TASK_FILES.get(task)
    if known is not None:
        relative, entry = known
        target = root / relative
        if target.is_file() and target.stat().st_size == entry["bytes"]:
            files[relative] = dict(entry)
            return relative
    relative = _write_array_file(root, "task", _task_arrays(task), files)
    _TASK_FILES[task] = (relative, dict(files[relative]))
    return relative


def _write_array_file(
    root: Path, kind: str, arrays: Mapping[str, np.ndarray], files: dict[str, dict[str, Any]]
) -> str:
    data = npz_bytes(arrays)
    digest = hashlib.sha256(data).hexdigest()
    relative = f"{ARRAY_DIR}/{kind}-{digest[:16]}.npz"
    target = root / relative
    if not (target.is_file() and _sha256_of(target) == digest):
        write_bytes_atomic(target, data)
        _step("array")
    files[relative] = {"sha256": digest, "bytes": len(data)}
    return relative


def _commit_manifest(root: Path, text: str) -> None:
    with atomic_path(root / MANIFEST) as tmp:
        tmp.write_text(text, encoding="utf-8")
        _step("manifest")
    _fsync_directory(root)


def _remove_unreferenced(root: Path, keep: set[str]) -> None:
    for entry in (root / ARRAY_DIR).iterdir():
        relative = f"{ARRAY_DIR}/{entry.name}"
        ours = _ARRAY_FILE.match(entry.name) or _TEMP_FILE.match(entry.name)
        if ours and relative not in keep and entry.is_file():
            entry.unlink(missing_ok=True)
    for entry in root.glob(f".{MANIFEST}.*.tmp"):
        entry.unlink(missing_ok=True)


def _fsync_directory(path: Path) -> None:
    with contextlib.suppress(OSError):  # not every platform can open a directory
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextlib.contextmanager
def _directory_lock(root: Path) -> Iterator[None]:
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    with open(root / ".lock", "a") as handle:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle.fileno(), fcntl.LOCK_UN)


def _sha256_of(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


# -- reading ----------------------------------------------------------------------------------
class _Fields:
    """Typed access to manifest fields; every failure names the file and the field path."""

    _KINDS: Mapping[str, tuple[type, ...]] = {
        "object": (dict,),
        "list": (list,),
        "string": (str,),
        "integer": (int,),
        "number": (int, float),
        "boolean": (bool,),
    }

    def __init__(self, file: Path) -> None:
        self.file = file

    def error(self, where: str, what: str) -> LibraryError:
        return LibraryError(f"{self.file}: field '{where}' {what}")

    def get(self, obj: Any, key: str | int, kind: str, where: str, nullable: bool = False) -> Any:
        path = f"{where}[{key}]" if isinstance(key, int) else (f"{where}.{key}" if where else key)
        if isinstance(key, int):
            value = obj[key]
        else:
            if key not in obj:
                raise self.error(path, "is missing")
            value = obj[key]
        if value is None and nullable:
            return None
        return self.check(value, kind, path)

    def check(self, value: Any, kind: str, path: str) -> Any:
        types = self._KINDS[kind]
        is_bool = isinstance(value, bool)
        if not isinstance(value, types) or (is_bool and kind != "boolean"):
            raise self.error(path, f"has type {_json_type(value)}; expected {kind}")
        return value

    def items(self, obj: Any, key: str, kind: str, where: str) -> list[Any]:
        """A list field whose every element has type ``kind``."""
        values = self.get(obj, key, "list", where)
        path = f"{where}.{key}" if where else key
        return [self.check(v, kind, f"{path}[{i}]") for i, v in enumerate(values)]


def _json_type(value: Any) -> str:
    names = {
        dict: "object",
        list: "list",
        str: "string",
        bool: "boolean",
        int: "integer",
        float: "number",
        type(None): "null",
    }
    return names.get(type(value), type(value).__name__)


def load_library(path: str | os.PathLike[str]) -> SkillLibrary:
    """Read the library in directory ``path``, checking every file (see the module docstring).

    Raises
    ------
    LibraryError
        Naming the file (and the field or array) that is missing, unreadable, corrupted or of
        a newer schema version.
    """
    root = Path(path)
    manifest_path = root / MANIFEST
    if root.exists() and not root.is_dir():
        raise LibraryError(f"{root}: not a directory; a skill library is a folder")
    if not root.is_dir():
        raise LibraryError(f"{root}: no such library directory")
    if not manifest_path.is_file():
        raise LibraryError(f"{root}: not a skill library ({MANIFEST} is missing)")
    for _ in range(_LOAD_ATTEMPTS - 1):
        before = _manifest_bytes(manifest_path)
        try:
            return _load_once(root, manifest_path)
        except LibraryError:
            # a save that committed meanwhile may have removed the files of the manifest read
            # first: read the new one; a manifest that did not change means a real error
            if _manifest_bytes(manifest_path) == before:
                raise
    return _load_once(root, manifest_path)


def _manifest_bytes(path: Path) -> bytes | None:
    try:
        return path.read_bytes()
    except OSError:
        return None


def _load_once(root: Path, manifest_path: Path) -> SkillLibrary:
    manifest = _read_manifest(manifest_path)
    fields = _Fields(manifest_path)
    files = _file_table(fields, manifest)
    arrays = _ArrayFiles(root, files, fields)
    library = _empty_library(fields, manifest)
    for skill in _read_skills(fields, manifest, arrays, library):
        library._skills[skill.id] = skill
    for i, entry in enumerate(fields.items(manifest, "tasks", "object", "")):
        task = _read_task(fields, entry, f"tasks[{i}]", arrays, library)
        if task.name in library._tasks:
            raise fields.error(f"tasks[{i}].name", f"repeats the task name {task.name!r}")
        library._tasks[task.name] = task
    return library


def _read_manifest(manifest_path: Path) -> dict[str, Any]:
    try:
        text = manifest_path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise LibraryError(f"{manifest_path}: cannot read the manifest ({exc})") from None
    try:
        manifest = json.loads(text)
    except json.JSONDecodeError as exc:
        raise LibraryError(
            f"{manifest_path}: not valid JSON ({exc.msg} at line {exc.lineno} column "
            f"{exc.colno}); the manifest is truncated or was edited"
        ) from None
    fields = _Fields(manifest_path)
    if not isinstance(manifest, dict):
        raise LibraryError(f"{manifest_path}: the manifest must be a JSON object")
    version = fields.get(manifest, "schema_version", "integer", "")
    if version > SCHEMA_VERSION:
        raise LibraryError(
            f"{manifest_path}: schema_version {version} is newer than this demoskill "
            f"({__version__}) supports ({SCHEMA_VERSION}); upgrade demoskill to read it"
        )
    if version < 1:
        raise fields.error("schema_version", f"is {version}; expected 1 to {SCHEMA_VERSION}")
    if fields.get(manifest, "format", "string", "") != FORMAT_NAME:
        raise fields.error("format", f"is {manifest['format']!r}; expected {FORMAT_NAME!r}")
    return manifest


def _file_table(fields: _Fields, manifest: Mapping[str, Any]) -> dict[str, str]:
    table = fields.get(manifest, "files", "object", "")
    out = {}
    for name, entry in table.items():
        where = f"files.{name}"
        if not _ARRAY_FILE.match(name.removeprefix(f"{ARRAY_DIR}/")) or not name.startswith(
            f"{ARRAY_DIR}/"
        ):
            raise fields.error(where, f"names {name!r}, not an array file of this library")
        fields.check(entry, "object", where)
        digest = fields.get(entry, "sha256", "string", where)
        if not re.fullmatch(r"[0-9a-f]{64}", digest):
            raise fields.error(f"{where}.sha256", "is not a sha256 hex digest")
        out[name] = digest
    return out


class _ArrayFiles:
    """Array files read once each, after checking existence and checksum."""

    def __init__(self, root: Path, digests: Mapping[str, str], fields: _Fields) -> None:
        self.root = root
        self.digests = digests
        self.fields = fields
        self._cache: dict[str, dict[str, np.ndarray]] = {}
        self.sizes: dict[str, int] = {}

    def open(self, name: str, where: str) -> dict[str, np.ndarray]:
        if name not in self.digests:
            raise self.fields.error(where, f"names {name!r}, which is not listed in 'files'")
        if name in self._cache:
            return self._cache[name]
        path = self.root / name
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            raise LibraryError(f"{path}: array file is missing (listed in {MANIFEST})") from None
        except OSError as exc:
            raise LibraryError(f"{path}: cannot read array file ({exc})") from None
        digest = hashlib.sha256(data).hexdigest()
        self.sizes[name] = len(data)
        if digest != self.digests[name]:
            raise LibraryError(
                f"{path}: array file is corrupted (sha256 {digest[:16]}..., the manifest "
                f"records {self.digests[name][:16]}...)"
            )
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as archive:
                arrays = {key: archive[key] for key in archive.files}
        except (OSError, ValueError, zipfile.BadZipFile) as exc:
            raise LibraryError(f"{path}: not a readable NPZ archive ({exc})") from None
        self._cache[name] = arrays
        return arrays

    def array(self, arrays: Mapping[str, np.ndarray], name: str, key: str) -> np.ndarray:
        if key not in arrays:
            raise LibraryError(f"{self.root / name}: array {key!r} is missing")
        return arrays[key]


def _empty_library(fields: _Fields, manifest: Mapping[str, Any]) -> SkillLibrary:
    channels = fields.items(manifest, "channels", "string", "")
    order = fields.get(manifest, "order", "integer", "")
    normalizer = fields.get(manifest, "normalizer", "object", "", nullable=True)
    try:
        return SkillLibrary(channels, order, normalizer)
    except DemoskillError as exc:
        raise LibraryError(f"{fields.file}: {exc}") from None


def _read_skills(
    fields: _Fields, manifest: Mapping[str, Any], arrays: _ArrayFiles, library: SkillLibrary
) -> list[LibrarySkill]:
    stats_name = fields.get(manifest, "stats_file", "string", "")
    stats = arrays.open(stats_name, "stats_file")
    entries = fields.items(manifest, "skills", "object", "")
    ids = arrays.array(stats, stats_name, "ids")
    k = library.n_dims * library.order
    d = library.n_dims
    expected = {"Sxx": (k, k), "Syx": (d, k), "Syy": (d, d), "n": ()}
    stacked = {}
    for key, shape in expected.items():
        stacked[key] = arrays.array(stats, stats_name, key)
        if stacked[key].shape != (len(entries), *shape):
            raise LibraryError(
                f"{arrays.root / stats_name}: array {key!r} has shape {stacked[key].shape}; "
                f"expected {(len(entries), *shape)} for {len(entries)} skills"
            )
    skills = []
    for i, entry in enumerate(entries):
        where = f"skills[{i}]"
        skill_id = fields.get(entry, "id", "integer", where)
        if ids.shape != (len(entries),) or int(ids[i]) != skill_id:
            raise LibraryError(
                f"{arrays.root / stats_name}: array 'ids' does not match the manifest's skills"
            )
        frames = fields.get(entry, "frames", "object", where)
        for frame, count in frames.items():
            fields.check(count, "integer", f"{where}.frames.{frame}")
        weights = {}
        for frame, key in fields.get(entry, "dmp_weights", "object", where).items():
            fields.check(key, "string", f"{where}.dmp_weights.{frame}")
            weights[frame] = arrays.array(stats, stats_name, key)
        segments = []
        for j, s in enumerate(fields.items(entry, "segments", "list", where)):
            if len(s) != 4 or not all(
                isinstance(v, t) for v, t in zip(s, (str, str, int, int), strict=True)
            ):
                raise fields.error(f"{where}.segments[{j}]", "must be [task, demo, start, end]")
            segments.append(SkillSegment(*s))
        skill_stats = SkillStats(
            stacked["Sxx"][i], stacked["Syx"][i], stacked["Syy"][i], int(stacked["n"][i])
        )
        name = fields.get(entry, "name", "string", where)
        skills.append(LibrarySkill(skill_id, name, skill_stats, frames, weights, segments))
    if len({s.id for s in skills}) != len(skills):
        raise fields.error("skills", "repeats a skill id")
    return skills


def _read_task(
    fields: _Fields,
    entry: Mapping[str, Any],
    where: str,
    arrays: _ArrayFiles,
    library: SkillLibrary,
) -> Task:
    name = fields.get(entry, "name", "string", where)
    file = fields.get(entry, "file", "string", where)
    data = arrays.open(file, f"{where}.file")
    skill_map = {}
    for j, pair in enumerate(fields.items(entry, "skill_map", "list", where)):
        if len(pair) != 2 or not all(isinstance(v, int) for v in pair):
            raise fields.error(f"{where}.skill_map[{j}]", "must be [segmentation id, library id]")
        skill_map[pair[0]] = pair[1]
    demos, labels = [], []
    for i, d in enumerate(fields.items(entry, "demos", "object", where)):
        at = f"{where}.demos[{i}]"
        demo_name = fields.get(d, "name", "string", at)
        joint_names = fields.get(d, "joint_names", "list", at, nullable=True)
        scene = fields.get(d, "scene", "object", at)
        metadata = fields.get(d, "metadata", "object", at)
        joints = data.get(f"joints_{i}")
        try:
            demo = Demonstration(
                arrays.array(data, file, f"times_{i}"),
                arrays.array(data, file, f"values_{i}"),
                library.channels,
                joints,
                None if joint_names is None else tuple(joint_names),
                Scene.from_dict(scene),
                demo_name,
                metadata,
            )
            labels.append(DemoSegmentation(demo_name, arrays.array(data, file, f"labels_{i}")))
        except DemoskillError as exc:
            raise LibraryError(f"{arrays.root / file} ({at}): {exc}") from None
        if labels[-1].labels.size != demo.n_steps:
            raise LibraryError(f"{arrays.root / file}: labels_{i} do not match values_{i}")
        demos.append(demo)
    unknown = {int(k) for lab in labels for k in np.unique(lab.labels)} - set(library._skills)
    if unknown:
        raise LibraryError(
            f"{arrays.root / file}: labels use skills {sorted(unknown)} that the "
            "library does not have"
        )
    seg = fields.get(entry, "segmentation", "object", where)
    try:
        chains = tuple(
            ChainSummary.from_dict(c)
            for c in fields.items(seg, "chains", "object", f"{where}.segmentation")
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise fields.error(f"{where}.segmentation.chains", f"is malformed ({exc!r})") from None
    segmentation = Segmentation(
        tuple(labels),
        chains,
        fields.get(seg, "best_chain", "integer", f"{where}.segmentation"),
        fields.get(seg, "settings", "object", f"{where}.segmentation"),
    )
    frames = fields.get(entry, "frames", "object", where, nullable=True)
    frames = _frames_from_dict(frames, source=f"{fields.file} {where}.frames")
    task = Task(name, tuple(demos), segmentation, frames, skill_map)
    _TASK_FILES[task] = (file, {"sha256": arrays.digests[file], "bytes": arrays.sizes[file]})
    return task
