"""NPZ archives of named arrays: deterministic bytes, named by their checksum, read checked.

Tasks (:mod:`demoskill.task`) and skill libraries (:mod:`demoskill.library.store`) keep their
arrays in archives written here: the same arrays give the same bytes (fixed zip dates), so a
file named by its sha256 holds exactly those bytes and never needs rewriting.

Every ``.npz`` the package reads (these, plans, and through
:func:`demoskill.io._common.read_npz_arrays` demonstrations and joint trajectories) goes
through :func:`load_arrays`: no pickles, and no more unpacked bytes than
:func:`demoskill.limits.max_archive_bytes`, checked from the archive's directory and every
array's header *before* anything is unpacked (a 2.9 MB "zip bomb" claiming 3 GB is refused
without allocating it). Files a library or a saved task keeps are read with
:func:`read_own_file`, which never follows a symbolic link.
"""

from __future__ import annotations

import errno
import hashlib
import io
import math
import os
import stat
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import IO

import numpy as np

from demoskill._atomic import write_bytes_atomic
from demoskill.limits import ARCHIVE_BYTES_VARIABLE, format_bytes, max_archive_bytes

_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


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


def sha256_hex(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def write_named_archive(folder: Path, kind: str, arrays: Mapping[str, np.ndarray]) -> dict:
    """Write ``arrays`` to ``folder/<kind>-<sha16>.npz`` unless that file is there already.

    Returns ``{"file": name, "sha256": hex, "bytes": size}``.
    """
    data = npz_bytes(arrays)
    digest = sha256_hex(data)
    name = f"{kind}-{digest[:16]}.npz"
    target = folder / name
    if not holds_bytes(target, digest):
        write_bytes_atomic(target, data)  # replaces a link of that name, never writes through
    return {"file": name, "sha256": digest, "bytes": len(data)}


def holds_bytes(path: Path, digest: str) -> bool:
    """``path`` is a regular file, not a link, whose sha256 is ``digest``."""
    try:
        data = read_own_file(path, limit=1 << 62)
    except (OSError, ArchiveError):
        return False
    return sha256_hex(data) == digest


class ArchiveError(ValueError):
    """An archive cannot be read: damaged, not an NPZ, holding pickles, or over the limit.
    The message does not name the file; the caller adds it."""


def load_arrays(source: IO[bytes], limit: int | None = None) -> dict[str, np.ndarray]:
    """The arrays of the NPZ archive ``source`` (a binary file object), checked first.

    Parameters
    ----------
    source : binary file object, seekable
    limit : int, optional
        Most unpacked bytes (default :func:`demoskill.limits.max_archive_bytes`).

    Raises
    ------
    ArchiveError
        Not a zip archive; a member that is not a ``.npy`` array or holds Python objects;
        more unpacked bytes than ``limit`` (by the archive's directory or by an array's
        header); a damaged member (bad header, CRC, truncated data).
    """
    limit = max_archive_bytes() if limit is None else int(limit)
    try:
        archive = zipfile.ZipFile(source)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, ValueError, EOFError) as exc:
        raise ArchiveError(f"not a readable .npz archive (not a zip file: {exc})") from None
    with archive:
        infos = archive.infolist()
        total = sum(info.file_size for info in infos)
        _check_size(total, limit, f"unpacks to {format_bytes(total)} (by its directory)")
        out = {}
        for info in infos:
            key = info.filename.removesuffix(".npy")
            try:
                out[key] = _read_member(archive, info, limit)
            except ArchiveError as exc:
                raise ArchiveError(f"array {key!r}: {exc}") from None
            except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError) as exc:
                raise ArchiveError(
                    f"array {key!r} is damaged ({type(exc).__name__}: {exc})"
                ) from None
    return out


def _check_size(n_bytes: int, limit: int, what: str) -> None:
    if n_bytes > limit:
        raise ArchiveError(
            f"{what}, more than the limit of {format_bytes(limit)}; if the file is genuine, "
            f"raise the limit with the environment variable {ARCHIVE_BYTES_VARIABLE} (bytes; "
            "docs/reliability.md)"
        )


def _read_member(archive: zipfile.ZipFile, info: zipfile.ZipInfo, limit: int) -> np.ndarray:
    """One ``.npy`` member, its header checked against the member's size before reading."""
    if not info.filename.endswith(".npy"):
        raise ArchiveError("is not a .npy array (an .npz holds only arrays)")
    with archive.open(info) as handle:
        version = np.lib.format.read_magic(handle)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(handle)
        elif version == (2, 0):
            shape, _, dtype = np.lib.format.read_array_header_2_0(handle)
        else:
            raise ArchiveError(f"uses .npy format version {version}, which is not read")
    if dtype.hasobject:
        raise ArchiveError("holds Python objects (a pickle), which are never loaded")
    n_bytes = math.prod(int(n) for n in shape) * dtype.itemsize
    _check_size(n_bytes, limit, f"holds {format_bytes(n_bytes)} (by its header)")
    if n_bytes > info.file_size:
        raise ArchiveError(
            f"is damaged: its header claims {format_bytes(n_bytes)}, the member holds "
            f"{format_bytes(info.file_size)}"
        )
    with archive.open(info) as handle:
        return np.lib.format.read_array(handle, allow_pickle=False)


def read_own_file(path: Path, limit: int | None = None) -> bytes:
    """The bytes of ``path``, a file a library or saved task keeps: a regular file, never
    followed through a symbolic link (so nothing outside the folder is read), at most
    ``limit`` bytes (default :func:`demoskill.limits.max_archive_bytes`).

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    ArchiveError
        ``path`` is a symbolic link, not a regular file (a folder, a FIFO) or too large.
    OSError
        It cannot be read.
    """
    limit = max_archive_bytes() if limit is None else int(limit)
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(path, flags | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        if exc.errno == errno.ELOOP or (exc.errno == errno.EMLINK and Path(path).is_symlink()):
            raise ArchiveError(
                "is a symbolic link; a library or a saved task reads only its own files, "
                "never through a link"
            ) from None
        raise
    with os.fdopen(fd, "rb") as handle:
        status = os.fstat(handle.fileno())
        if not stat.S_ISREG(status.st_mode):
            raise ArchiveError("is not a regular file")
        _check_size(status.st_size, limit, f"is {format_bytes(status.st_size)} on disk")
        return handle.read()
