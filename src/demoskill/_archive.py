"""NPZ archives of named arrays: deterministic bytes, named by their checksum, read checked.

Tasks (:mod:`demoskill.task`) and skill libraries (:mod:`demoskill.library.store`) keep their
arrays in archives written here: the same arrays give the same bytes (fixed zip dates), so a
file named by its sha256 holds exactly those bytes and never needs rewriting.
"""

from __future__ import annotations

import hashlib
import io
import zipfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from demoskill._atomic import write_bytes_atomic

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
    if not (target.is_file() and file_sha256(target) == digest):
        write_bytes_atomic(target, data)
    return {"file": name, "sha256": digest, "bytes": len(data)}


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def read_archive(data: bytes) -> dict[str, np.ndarray]:
    """The arrays of NPZ bytes (no pickle). Raises ``OSError``/``ValueError`` on bad data."""
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as archive:
            return {key: archive[key] for key in archive.files}
    except zipfile.BadZipFile as exc:
        raise ValueError(str(exc)) from None
