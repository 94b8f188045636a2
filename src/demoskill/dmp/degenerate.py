"""Warnings for DMP inputs that are legal but degenerate.

Warnings rather than errors: the result is still defined (and what is done about it is said in the
message), but the user should know that it may not be what they meant.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np


class DMPWarning(UserWarning):
    """A DMP was fitted or planned in a degenerate case (short segment, collapsed scaling, ...)."""


#: Fewest rows (samples) a segment needs for its DMP to resolve the movement: with fewer, the
#: plan between the samples departs from the movement by more than 1 % of its range even for
#: the simplest rest-to-rest reach (measured in ``docs/dmp.md``, "Short segments").
MIN_SEGMENT_ROWS = 7


def min_segment_rows() -> int:
    """The fewest rows a segment needs for a DMP to be resolved (:data:`MIN_SEGMENT_ROWS`).

    A segment with fewer rows is fitted (the plan still passes through its samples) but warned
    about once at ``fit``: merge it into a neighbouring segment, or record faster.
    """
    return MIN_SEGMENT_ROWS


def warn(message: str, stacklevel: int = 4) -> None:
    """Issue a :class:`DMPWarning` pointing at the caller of the public method."""
    warnings.warn(message, DMPWarning, stacklevel=stacklevel)


def warn_short_segments(
    times: Sequence[np.ndarray], name: str | None, owner: str, stacklevel: int = 5
) -> None:
    """One :class:`DMPWarning` if any segment has fewer than :data:`MIN_SEGMENT_ROWS` rows.

    Parameters
    ----------
    times : the segments' time stamps. name : what the caller calls the segment(s).
    owner : the fitting class, for the message.
    """
    short = [i for i, t in enumerate(times) if len(t) < MIN_SEGMENT_ROWS]
    if not short:
        return
    label = name or f"{owner} segment"
    if len(times) == 1:
        t = times[0]
        what = f"{label}: {len(t)} rows ({t[-1] - t[0]:.3g} s)"
    else:
        rows = ", ".join(f"{i}: {len(times[i])}" for i in short)
        what = f"{label}: {len(short)} of {len(times)} segments have too few rows ({rows})"
    warn(
        f"{what}; a DMP needs at least {MIN_SEGMENT_ROWS} rows to resolve a movement. It is "
        f"fitted, but its plan between the samples is a guess: merge it into a neighbouring "
        f"segment, or record faster",
        stacklevel,
    )


def degenerate_amplitudes(amplitude: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Mask of dimensions whose goal equals their start, ``|g - x0| <= 1e-3 * scale``.

    Parameters
    ----------
    amplitude : (d,) goal minus start.
    scale : (d,) the demonstration's range per dimension (a zero range counts as degenerate).
    """
    amplitude = np.asarray(amplitude, dtype=float)
    scale = np.asarray(scale, dtype=float)
    return np.abs(amplitude) <= 1e-3 * scale + 1e-12
