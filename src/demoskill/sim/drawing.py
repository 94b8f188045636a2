"""Judging what a pen drew: strokes of ink points, and whether they make an X inside a box.

Ink is an array ``(m, 3)`` of ``t u v``: the time (s) of every control step at which the pen
touched the surface and where (surface coordinates, metres), in time order.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from demoskill.sim.task import Check

#: A stroke is a run of ink points without a gap longer than this (s) or a jump longer than
#: :data:`STROKE_JUMP` (m).
STROKE_GAP = 0.035
STROKE_JUMP = 0.005
#: A stroke of an X is at least this share of the box side long (chord).
MIN_STROKE_SHARE = 0.4
#: Smallest angle between the two strokes of an X (radians).
MIN_CROSSING_ANGLE = np.deg2rad(30.0)


def split_strokes(ink: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges ``(start, end)`` of the strokes of ``ink`` (m, 3) ``t u v``, in time order.

    A new stroke starts where consecutive points are more than :data:`STROKE_GAP` seconds or
    :data:`STROKE_JUMP` metres apart.
    """
    ink = np.asarray(ink, dtype=float).reshape(-1, 3)
    if len(ink) == 0:
        return []
    gaps = np.diff(ink[:, 0]) > STROKE_GAP
    jumps = np.linalg.norm(np.diff(ink[:, 1:], axis=0), axis=1) > STROKE_JUMP
    cuts = np.flatnonzero(gaps | jumps) + 1
    return list(itertools.pairwise([0, *cuts.tolist(), len(ink)]))


def _segments_cross(p1, p2, q1, q2) -> bool:
    """Whether segment p1-p2 and segment q1-q2 (2-D) properly intersect."""

    def orient(a, b, c) -> float:
        return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    return (orient(p1, p2, q1) * orient(p1, p2, q2) < 0) and (
        orient(q1, q2, p1) * orient(q1, q2, p2) < 0
    )


def _polylines_cross(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two polylines (k, 2) cross anywhere (each thinned to at most 40 points)."""
    a = a[np.linspace(0, len(a) - 1, min(len(a), 40)).round().astype(int)]
    b = b[np.linspace(0, len(b) - 1, min(len(b), 40)).round().astype(int)]
    return any(
        _segments_cross(a[i], a[i + 1], b[j], b[j + 1])
        for i in range(len(a) - 1)
        for j in range(len(b) - 1)
    )


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (rad, in [0, π/2]) between the chords of two strokes."""
    da, db = a[-1] - a[0], b[-1] - b[0]
    cos = abs(float(da @ db)) / max(float(np.linalg.norm(da) * np.linalg.norm(db)), 1e-12)
    return float(np.arccos(min(cos, 1.0)))


def check_x(ink: np.ndarray, centre: Sequence[float], size: float, box: str = "robot") -> Check:
    """Is there an X inside the square box ``box`` (``centre`` (u, v), side ``size``) and no
    ink anywhere else?

    Success requires (1) every ink point inside the square, :math:`|u - u_b| \\le s/2` and
    :math:`|v - v_b| \\le s/2`; (2) two strokes (:func:`split_strokes`) whose chords are at
    least :data:`MIN_STROKE_SHARE` of the side long, that cross each other, at an angle of at
    least :data:`MIN_CROSSING_ANGLE`. ``details``: ``n_ink``, ``n_outside``, ``strokes`` (index
    ranges), ``long_strokes``, ``crossing``.
    """
    ink = np.asarray(ink, dtype=float).reshape(-1, 3)
    outside = np.any(np.abs(ink[:, 1:] - np.asarray(centre)) > size / 2, axis=1)
    strokes = split_strokes(ink)
    points = [ink[s:e, 1:] for s, e in strokes]
    long = [p for p in points if np.linalg.norm(p[-1] - p[0]) >= MIN_STROKE_SHARE * size]
    crossing = any(
        _angle(a, b) >= MIN_CROSSING_ANGLE and _polylines_cross(a, b)
        for i, a in enumerate(long)
        for b in long[i + 1 :]
    )
    if len(ink) == 0:
        reason = "no ink on the board"
    elif outside.any():
        reason = f"{int(outside.sum())} of {len(ink)} ink points outside the {box!r} box"
    elif len(long) < 2:
        reason = f"{len(long)} long stroke(s) in the {box!r} box; an X needs 2"
    elif not crossing:
        reason = "the strokes do not cross"
    else:
        reason = "ok"
    details = {
        "n_ink": len(ink),
        "n_outside": int(outside.sum()),
        "strokes": [list(s) for s in strokes],
        "long_strokes": len(long),
        "crossing": bool(crossing),
    }
    return Check(reason == "ok", reason, details)
