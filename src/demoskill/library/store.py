"""The skill library on disk: a directory with ``manifest.json`` and NPZ array files.

Layout (the format is described field by field in ``docs/library.md``)::

    DIR/manifest.json                 what the library holds, and a sha256 of every array file
    DIR/arrays/skills-<sha16>.npz     skill ids and sufficient statistics
    DIR/arrays/task-<sha16>.npz       one per task: times, values, joints, labels, DMPs per demo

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
or the new one with all its files; a first save killed before its commit leaves no manifest, and
the folder is then a new, empty library again (what the killed save left is removed by the next
one). :func:`update_library` (what ``SkillLibrary.add`` does
for a library opened on a folder) holds the folder's lock from reading the current manifest to
committing the new one, so concurrent writers serialise and none loses another's task. Loading
checks that the manifest parses and has every field
with the right type, that the schema version is not newer than this code, and that every array
file exists with its recorded checksum; any failure is a :class:`LibraryError` naming the file.

Nothing outside the folder is read, written or removed: ``arrays/``, ``manifest.json``, the
array files and ``.lock`` are never followed through a symbolic link (a link is refused on
reading; on writing, a file is put in place of a link, never through it).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import re
import stat
import weakref
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from demoskill import __version__
from demoskill._archive import ArchiveError, holds_bytes, load_arrays, npz_bytes, read_own_file
from demoskill._atomic import atomic_path, write_bytes_atomic
from demoskill._fields import Fields
from demoskill.exceptions import DemoskillError, LibraryError
from demoskill.library.model import LibrarySkill, SkillLibrary, SkillSegment
from demoskill.library.stats import SkillStats
from demoskill.task import Task, task_from_document, task_to_document

#: Version of the on-disk format this code writes and reads (2: tasks keep their DMPs).
SCHEMA_VERSION = 2
FORMAT_NAME = "demoskill-library"
MANIFEST = "manifest.json"
ARRAY_DIR = "arrays"

#: Fields of a saved task's document that a manifest keeps once, not per task.
_DOCUMENT_ONLY = ("format", "schema_version", "demoskill_version", "channels")

_ARRAY_FILE = re.compile(r"^(skills|task)-[0-9a-f]{16}\.npz$")
_TEMP_FILE = re.compile(r"^\..+\.tmp$")
_TEMP_MANIFEST = re.compile(rf"^\.{re.escape(MANIFEST)}\..+\.tmp$")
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

    One process at a time may save to a directory (an advisory lock serialises them). This
    replaces what the folder held; to add a task to it, use :func:`update_library`.
    """
    root = _library_folder(path)
    with _directory_lock(root):
        _save_locked(library, root)


def update_library(
    path: str | os.PathLike[str], change: Callable[[SkillLibrary], Any]
) -> tuple[SkillLibrary, Any]:
    """Read the library in ``path`` (a new one if there is none), apply ``change``, save.

    The folder's lock is held throughout, so concurrent updates serialise and each one sees
    the others' results. ``change(library)`` modifies the library in place; its return value
    is returned with the saved library. If ``change`` raises, nothing is written.
    """
    root = _library_folder(path)
    with _directory_lock(root):
        library = load_library(root) if os.path.lexists(root / MANIFEST) else SkillLibrary()
        result = change(library)
        _save_locked(library, root)
    return library, result


def holds_library(path: str | os.PathLike[str]) -> bool:
    """A library is there, or ``path`` is a folder holding something else (loading then names
    the problem). The remains of a first save that was killed (``.lock``, ``arrays/``, a
    temporary manifest) are not a library: the folder is a new one."""
    root = Path(path)
    if os.path.lexists(root / MANIFEST):
        return True
    return root.is_dir() and any(not _leftover(p.name) for p in root.iterdir())


def _leftover(name: str) -> bool:
    """What a library folder holds besides its manifest: the lock, the arrays folder, and
    temporary manifests of saves that did not finish."""
    return name in (ARRAY_DIR, ".lock") or bool(_TEMP_MANIFEST.match(name))


def _library_folder(path: str | os.PathLike[str]) -> Path:
    root = Path(path)
    if root.exists() and not root.is_dir():
        raise LibraryError(f"{root}: exists and is not a directory; cannot save a library there")
    _refuse_links(root)
    try:
        (root / ARRAY_DIR).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LibraryError(f"{root}: cannot create the library folder ({exc.strerror})") from None
    return root


def _refuse_links(root: Path) -> None:
    """``arrays/`` must be the library's own folder, not a link to another one (whose files a
    save would otherwise clean up)."""
    arrays = root / ARRAY_DIR
    if arrays.is_symlink():
        raise LibraryError(
            f"{arrays}: is a symbolic link (to {os.readlink(arrays)!r}); a library keeps its "
            "arrays in a folder of its own and never reads or removes files through a link"
        )
    if arrays.exists() and not arrays.is_dir():
        raise LibraryError(f"{arrays}: is not a folder; a library keeps its arrays there")


def _save_locked(library: SkillLibrary, root: Path) -> None:
    if not library.channels:
        raise LibraryError(f"{root}: cannot save a library without channels (add a task first)")
    entries = [_task_entry(task) for task in library.tasks]  # refuses bad metadata first
    files: dict[str, dict[str, Any]] = {}
    stats_file = _write_array_file(root, "skills", _skill_arrays(library), files)
    for task, (entry, arrays) in zip(library.tasks, entries, strict=True):
        entry["file"] = _task_file(root, task, arrays, files)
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
        "tasks": [entry for entry, _ in entries],
        "files": files,
    }
    _commit_manifest(root, json.dumps(manifest, indent=1))
    _step("committed")
    _remove_unreferenced(root, set(files))
    _step("cleaned")


def _skill_arrays(library: SkillLibrary) -> dict[str, np.ndarray]:
    known = library.known_feature_stats()
    return {"ids": known.ids, "Sxx": known.Sxx, "Syx": known.Syx, "Syy": known.Syy, "n": known.n}


def _skill_entry(skill: LibrarySkill) -> dict[str, Any]:
    return {
        "id": skill.id,
        "name": skill.name,
        "frames": dict(skill.frames),
        "segments": [list(s) for s in skill.segments],
    }


def _task_entry(task: Task) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The manifest entry of ``task`` (its document without the format fields) and arrays."""
    try:
        document, arrays = task_to_document(task)
    except DemoskillError as exc:
        raise LibraryError(str(exc)) from None
    entry = {k: v for k, v in document.items() if k not in _DOCUMENT_ONLY}
    entry["file"] = None  # set once the array file is written
    return entry, arrays


def _task_file(
    root: Path, task: Task, arrays: Mapping[str, np.ndarray], files: dict[str, dict[str, Any]]
) -> str:
    """The task's array file: reused when this very Task object is stored there already.

    Tasks are immutable, so a task loaded from or saved to a file keeps its bytes; only the
    size is checked here (loading checks the full checksum).
    """
    known = _TASK_FILES.get(task)
    if known is not None:
        relative, entry = known
        if _regular_size(root / relative) == entry["bytes"]:
            files[relative] = dict(entry)
            return relative
    relative = _write_array_file(root, "task", arrays, files)
    _TASK_FILES[task] = (relative, dict(files[relative]))
    return relative


def _write_array_file(
    root: Path, kind: str, arrays: Mapping[str, np.ndarray], files: dict[str, dict[str, Any]]
) -> str:
    data = npz_bytes(arrays)
    digest = hashlib.sha256(data).hexdigest()
    relative = f"{ARRAY_DIR}/{kind}-{digest[:16]}.npz"
    target = root / relative
    if not holds_bytes(target, digest):
        write_bytes_atomic(target, data)  # replaces a link of that name, never writes through
        _step("array")
    files[relative] = {"sha256": digest, "bytes": len(data)}
    return relative


def _regular_size(path: Path) -> int | None:
    """The size of ``path`` if it is a regular file (not followed through a link)."""
    try:
        status = path.lstat()
    except OSError:
        return None
    return status.st_size if stat.S_ISREG(status.st_mode) else None


def _commit_manifest(root: Path, text: str) -> None:
    with atomic_path(root / MANIFEST) as tmp:
        tmp.write_text(text, encoding="utf-8")
        _step("manifest")
    _fsync_directory(root)


def _remove_unreferenced(root: Path, keep: set[str]) -> None:
    """Unlink the array and temporary files no manifest references: through a descriptor of
    ``arrays/`` opened without following links, so a folder swapped for a link meanwhile is
    never cleaned; a link of our naming is removed itself, never what it points to."""
    _remove_ours(
        root / ARRAY_DIR,
        lambda name: (
            f"{ARRAY_DIR}/{name}" not in keep
            and bool(_ARRAY_FILE.match(name) or _TEMP_FILE.match(name))
        ),
    )
    _remove_ours(root, lambda name: bool(_TEMP_MANIFEST.match(name)))


def _remove_ours(folder: Path, remove: Callable[[str], bool]) -> None:
    flags = os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(folder, flags)
    except OSError:
        return  # not a folder of ours (a link, or gone): nothing is removed
    try:
        for name in os.listdir(fd):
            if not remove(name):
                continue
            with contextlib.suppress(OSError):
                mode = os.lstat(name, dir_fd=fd).st_mode
                if stat.S_ISREG(mode) or stat.S_ISLNK(mode):
                    os.unlink(name, dir_fd=fd)
    finally:
        os.close(fd)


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
    flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(root / ".lock", flags, 0o644)
    except OSError as exc:
        raise LibraryError(
            f"{root / '.lock'}: cannot open the library's lock ({exc.strerror or exc}; it must "
            "be a plain file, not a symbolic link)"
        ) from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


# -- reading ----------------------------------------------------------------------------------
def _fields(file: Path) -> Fields:
    return Fields(file, LibraryError)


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
    if not os.path.lexists(manifest_path):
        raise LibraryError(f"{root}: not a skill library ({MANIFEST} is missing)")
    if (root / ARRAY_DIR).is_symlink():
        raise LibraryError(
            f"{root / ARRAY_DIR}: is a symbolic link; a library reads only its own files"
        )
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
        return read_own_file(path)
    except (OSError, ArchiveError):
        return None


def _load_once(root: Path, manifest_path: Path) -> SkillLibrary:
    manifest = _read_manifest(manifest_path)
    fields = _fields(manifest_path)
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
        text = read_own_file(manifest_path).decode("utf-8")
    except ArchiveError as exc:
        raise LibraryError(f"{manifest_path}: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise LibraryError(f"{manifest_path}: cannot read the manifest ({exc})") from None
    try:
        manifest = json.loads(text)
    except json.JSONDecodeError as exc:
        raise LibraryError(
            f"{manifest_path}: not valid JSON ({exc.msg} at line {exc.lineno} column "
            f"{exc.colno}); the manifest is truncated or was edited"
        ) from None
    except RecursionError:
        raise LibraryError(f"{manifest_path}: JSON nested too deeply") from None
    fields = _fields(manifest_path)
    if not isinstance(manifest, dict):
        raise LibraryError(f"{manifest_path}: the manifest must be a JSON object")
    version = fields.get(manifest, "schema_version", "integer", "")
    if version > SCHEMA_VERSION:
        raise LibraryError(
            f"{manifest_path}: schema_version {version} is newer than this demoskill "
            f"({__version__}) supports ({SCHEMA_VERSION}); upgrade demoskill to read it"
        )
    if version < SCHEMA_VERSION:
        raise LibraryError(
            f"{manifest_path}: schema_version {version} was written by an older demoskill; "
            f"this one ({__version__}) reads version {SCHEMA_VERSION}: learn the tasks again "
            "into a new library"
        )
    if fields.get(manifest, "format", "string", "") != FORMAT_NAME:
        raise fields.error("format", f"is {manifest['format']!r}; expected {FORMAT_NAME!r}")
    return manifest


def _file_table(fields: Fields, manifest: Mapping[str, Any]) -> dict[str, str]:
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

    def __init__(self, root: Path, digests: Mapping[str, str], fields: Fields) -> None:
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
            data = read_own_file(path)
        except FileNotFoundError:
            raise LibraryError(f"{path}: array file is missing (listed in {MANIFEST})") from None
        except ArchiveError as exc:
            raise LibraryError(f"{path}: {exc}") from None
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
            arrays = load_arrays(io.BytesIO(data))
        except ArchiveError as exc:
            raise LibraryError(f"{path}: {exc}") from None
        self._cache[name] = arrays
        return arrays

    def array(self, arrays: Mapping[str, np.ndarray], name: str, key: str) -> np.ndarray:
        if key not in arrays:
            raise LibraryError(f"{self.root / name}: array {key!r} is missing")
        return arrays[key]


def _empty_library(fields: Fields, manifest: Mapping[str, Any]) -> SkillLibrary:
    channels = fields.items(manifest, "channels", "string", "")
    order = fields.get(manifest, "order", "integer", "")
    normalizer = fields.get(manifest, "normalizer", "object", "", nullable=True)
    try:
        return SkillLibrary(channels, order, normalizer)
    except DemoskillError as exc:
        raise LibraryError(f"{fields.file}: {exc}") from None


def _read_skills(
    fields: Fields, manifest: Mapping[str, Any], arrays: _ArrayFiles, library: SkillLibrary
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
        skills.append(LibrarySkill(skill_id, name, skill_stats, frames, segments))
    if len({s.id for s in skills}) != len(skills):
        raise fields.error("skills", "repeats a skill id")
    return skills


def _read_task(
    fields: Fields,
    entry: Mapping[str, Any],
    where: str,
    arrays: _ArrayFiles,
    library: SkillLibrary,
) -> Task:
    fields.get(entry, "name", "string", where)
    file = fields.get(entry, "file", "string", where)
    data = arrays.open(file, f"{where}.file")
    document = {**entry, "channels": list(library.channels)}
    task = task_from_document(document, data, fields, where, array_file=arrays.root / file)
    unknown = set(task.segmentation.skills) - set(library._skills)
    if unknown:
        raise LibraryError(
            f"{arrays.root / file}: labels use skills {sorted(unknown)} that the "
            "library does not have"
        )
    _TASK_FILES[task] = (file, {"sha256": arrays.digests[file], "bytes": arrays.sizes[file]})
    return task
