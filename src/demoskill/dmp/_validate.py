"""Checks of DMP settings, demonstrations and plan arguments (one clear error each)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from demoskill.dmp.bases import BASES
from demoskill.exceptions import DMPError, InvalidDemonstrationError


def check_settings(
    owner: str,
    n_basis: int | None,
    basis: str,
    stiffness: float,
    damping: float | None,
    convergence: float,
    regularization: float,
) -> None:
    """Raise :class:`DMPError` naming the first invalid setting of ``owner``."""
    if n_basis is not None and (
        isinstance(n_basis, bool) or not isinstance(n_basis, int | np.integer) or n_basis < 1
    ):
        raise DMPError(f"{owner}: n_basis must be a positive integer or None; got {n_basis!r}")
    if basis not in BASES:
        raise DMPError(f"{owner}: basis must be one of {BASES}; got {basis!r}")
    if not (np.isfinite(stiffness) and stiffness > 0):
        raise DMPError(f"{owner}: stiffness must be a finite positive number; got {stiffness!r}")
    if damping is not None and not (np.isfinite(damping) and damping >= 0):
        raise DMPError(f"{owner}: damping must be a finite number >= 0 or None; got {damping!r}")
    if not (0.0 < convergence < 1.0):
        raise DMPError(f"{owner}: convergence must lie in (0, 1); got {convergence!r}")
    if not (np.isfinite(regularization) and regularization >= 0):
        raise DMPError(f"{owner}: regularization must be finite and >= 0; got {regularization!r}")


def as_segments(times: Any, values: Any, owner: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """One segment ``(times (n,), values (n, d))`` or lists of each, validated.

    A 1-D ``values`` is one dimension. All segments must have the same number of dimensions.
    """
    several = isinstance(times, list | tuple) and len(times) > 0 and np.ndim(times[0]) == 1
    if several:
        if not isinstance(values, list | tuple) or len(values) != len(times):
            n_values = len(values) if isinstance(values, list | tuple) else "an array of"
            raise InvalidDemonstrationError(
                f"{owner}.fit: {len(times)} time arrays need as many value arrays; got "
                f"{n_values} values"
            )
        pairs = list(zip(times, values, strict=True))
    else:
        pairs = [(times, values)]
    if not pairs:
        raise InvalidDemonstrationError(f"{owner}.fit: no segments given")
    segments = [_one_segment(t, v, f"{owner}.fit: segment {i}") for i, (t, v) in enumerate(pairs)]
    for i, (_, v) in enumerate(segments):
        if v.shape[1] != segments[0][1].shape[1]:
            raise InvalidDemonstrationError(
                f"{owner}.fit: segment {i} has {v.shape[1]} dimensions; expected "
                f"{segments[0][1].shape[1]} to match segment 0"
            )
    return segments


def _one_segment(times: Any, values: Any, where: str) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(times, dtype=float)
    x = np.asarray(values, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if t.ndim != 1 or x.ndim != 2:
        raise InvalidDemonstrationError(
            f"{where}: expected times (n,) and values (n, d); got shapes {t.shape} and {x.shape}"
        )
    if t.shape[0] != x.shape[0]:
        raise InvalidDemonstrationError(
            f"{where}: {t.shape[0]} time stamps for {x.shape[0]} rows of values"
        )
    if t.shape[0] < 2 or x.shape[1] == 0:
        raise InvalidDemonstrationError(
            f"{where}: needs at least 2 samples of at least 1 dimension; got shape {x.shape}"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
        raise InvalidDemonstrationError(f"{where}: times and values must be finite")
    steps = np.diff(t)
    if np.any(steps <= 0):
        row = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise InvalidDemonstrationError(
            f"{where}: times must strictly increase; row {row} has t={t[row]!r} after "
            f"t={t[row - 1]!r}"
        )
    return t, x


def as_points(value: Any, default: np.ndarray, n_batch: int | None, what: str) -> np.ndarray:
    """``value`` (None → ``default``) as a finite ``(n_batch, d)`` array; ``(d,)`` broadcasts."""
    d = default.shape[-1]
    arr = np.asarray(default if value is None else value, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != d:
        raise DMPError(f"plan: {what} must have {d} values per point; got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise DMPError(f"plan: {what} must be finite; got {arr.tolist()}")
    if n_batch is not None and arr.shape[0] not in (1, n_batch):
        raise DMPError(f"plan: {what} has {arr.shape[0]} rows; expected 1 or {n_batch}")
    return arr


def broadcast_rows(arrays: Sequence[np.ndarray], names: Sequence[str]) -> list[np.ndarray]:
    """Broadcast ``(1 | B, d_i)`` arrays to a common ``B``; an error if two row counts differ."""
    rows = {a.shape[0] for a in arrays} - {1}
    if len(rows) > 1:
        counts = ", ".join(f"{n}: {a.shape[0]}" for n, a in zip(names, arrays, strict=True))
        raise DMPError(f"plan: batch sizes differ ({counts}); give 1 or the same number of rows")
    n_batch = rows.pop() if rows else 1
    return [np.broadcast_to(a, (n_batch, a.shape[1])).copy() for a in arrays]


def positive(value: Any, default: float, what: str) -> float:
    """``value`` (None → ``default``) as a finite positive float."""
    out = default if value is None else value
    try:
        out = float(out)
    except (TypeError, ValueError):
        raise DMPError(
            f"plan: {what} must be a positive number of seconds; got {value!r}"
        ) from None
    if not (np.isfinite(out) and out > 0):
        raise DMPError(f"plan: {what} must be a positive number of seconds; got {value!r}")
    return out


def thresholds(value: Any, default: np.ndarray, what: str = "threshold") -> np.ndarray:
    """Per-dimension goal thresholds ``(B, k)``: scalar, ``(k,)`` or None (→ ``default``)."""
    if value is None:
        return default
    arr = np.asarray(value, dtype=float)
    if arr.ndim > 1 or (arr.ndim == 1 and arr.shape[0] != default.shape[1]):
        raise DMPError(
            f"plan: {what} must be a scalar or {default.shape[1]} values; got shape {arr.shape}"
        )
    if not (np.all(np.isfinite(arr)) and np.all(arr >= 0)):
        raise DMPError(f"plan: {what} must be finite and >= 0; got {arr.tolist()}")
    return np.broadcast_to(arr, default.shape).copy()


def channel_columns(
    channels: Sequence[str] | None, n_columns: int, required: Sequence[str], optional: str
) -> tuple[list[int], bool]:
    """Column indices of ``required`` (+ ``optional`` if present) in ``channels``."""
    if channels is None:
        if n_columns == len(required) + 1:
            return [*range(len(required)), len(required)], True
        if n_columns == len(required):
            return list(range(len(required))), False
        raise InvalidDemonstrationError(
            f"PoseDMP.fit: values have {n_columns} columns; expected {len(required) + 1} "
            f"({' '.join([*required, optional])}) or {len(required)} without the gripper"
        )
    channels = list(channels)
    if len(channels) != n_columns:
        raise InvalidDemonstrationError(
            f"PoseDMP.fit: {len(channels)} channel names for {n_columns} value columns"
        )
    missing = [c for c in required if c not in channels]
    if missing:
        raise InvalidDemonstrationError(
            f"PoseDMP.fit: channels {channels} lack {missing}; a pose needs {list(required)}"
        )
    has_optional = optional in channels
    cols = [channels.index(c) for c in required]
    return ([*cols, channels.index(optional)] if has_optional else cols), has_optional
