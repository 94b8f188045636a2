"""Speed equalisation: resample demonstrations to one path speed before segmenting.

An AR skill :math:`y_t = A y_{t-1} + e_t` is tied to the sampling rate: the same movement
performed 1.5 times faster moves 1.5 times farther per step and so has other dynamics, and the
BP-AR-HMM gives it other skills (docs/segmentation.md measures this on the pick-and-place
demonstrations). :func:`equalize_speed` removes that dependence by resampling every
demonstration so that its mean step length (its path length per row, in the normalised
space the sampler sees) equals the median over the demonstrations; :func:`labels_to_rows`
carries the labels of the resampled rows back to the rows the user gave.

Only the number of rows changes, never the order or the shape of a trajectory, so a
demonstration that is slow throughout is stretched uniformly; speed changes inside one
demonstration are left to the model.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from demoskill.exceptions import DemoskillError


@dataclass(frozen=True)
class SpeedWarp:
    """How each demonstration was resampled by :func:`equalize_speed`.

    Attributes
    ----------
    n_rows : tuple of int
        Rows of each demonstration as given.
    n_resampled : tuple of int
        Rows after resampling.
    step_lengths : tuple of float
        Mean step length of each demonstration before resampling.
    target : float
        The common mean step length (the median of the non-zero ``step_lengths``).
    """

    n_rows: tuple[int, ...]
    n_resampled: tuple[int, ...]
    step_lengths: tuple[float, ...]
    target: float

    @property
    def factors(self) -> tuple[float, ...]:
        """Time-stretch factor of each demonstration (resampled steps per given step)."""
        return tuple(
            (m - 1) / (n - 1) if n > 1 else 1.0
            for n, m in zip(self.n_rows, self.n_resampled, strict=True)
        )

    def to_dict(self) -> dict[str, object]:
        """JSON-ready summary (for a segmentation's settings)."""
        return {
            "target_step": self.target,
            "step_lengths": list(self.step_lengths),
            "factors": list(self.factors),
            "n_rows": list(self.n_rows),
            "n_resampled": list(self.n_resampled),
        }


def mean_step_length(x: np.ndarray) -> float:
    """Mean Euclidean length of the rows' first differences of ``x`` (T, D)."""
    if x.shape[0] < 2:
        return 0.0
    return float(np.mean(np.linalg.norm(np.diff(x, axis=0), axis=1)))


def resample_rows(x: np.ndarray, n: int) -> np.ndarray:
    """``x`` (T, D) interpolated at ``n`` evenly spaced points of its row index.

    Piecewise-cubic Hermite (PCHIP): smooth movements stay smooth where linear interpolation
    would put corners at every given row (corners the AR model would read as dynamics), and,
    unlike a cubic spline, a step such as a gripper closing does not overshoot.
    """
    t = x.shape[0]
    if n == t:
        return x.copy()
    return PchipInterpolator(np.arange(t), x, axis=0)(np.linspace(0.0, t - 1.0, n))


def equalize_speed(
    arrays: Sequence[np.ndarray], min_rows: int = 2
) -> tuple[list[np.ndarray], SpeedWarp]:
    """Resample each array so that all have the median mean step length.

    Parameters
    ----------
    arrays : sequence of (T_i, D) arrays
        Demonstrations, already normalised (the step length is measured in their units).
    min_rows : int
        No demonstration is resampled to fewer rows (the estimator passes the AR order + 2).

    Returns
    -------
    resampled : list of arrays
    warp : SpeedWarp
        What was done, for :func:`labels_to_rows`.
    """
    if not arrays:
        raise DemoskillError("no demonstrations to equalise")
    steps = np.array([mean_step_length(np.asarray(a, dtype=float)) for a in arrays])
    moving = steps[steps > 0]
    target = float(np.median(moving)) if moving.size else 0.0
    out, sizes = [], []
    for a, step in zip(arrays, steps, strict=True):
        a = np.asarray(a, dtype=float)
        n = a.shape[0]
        if target > 0 and step > 0 and n > 1:
            m = max(min_rows, round((n - 1) * step / target) + 1)
        else:
            m = n
        out.append(resample_rows(a, m))
        sizes.append(m)
    warp = SpeedWarp(
        n_rows=tuple(int(a.shape[0]) for a in arrays),
        n_resampled=tuple(sizes),
        step_lengths=tuple(float(s) for s in steps),
        target=target,
    )
    return out, warp


def labels_to_rows(labels: Sequence[np.ndarray], warp: SpeedWarp) -> list[np.ndarray]:
    """Labels of the resampled rows carried back to the given rows (nearest row index, the
    resampled rows being evenly spaced over the given ones)."""
    out = []
    for lab, n, m in zip(labels, warp.n_rows, warp.n_resampled, strict=True):
        lab = np.asarray(lab)
        if lab.size != m:
            raise DemoskillError(f"expected {m} resampled labels; got {lab.size}")
        if n == m:
            out.append(lab.copy())
            continue
        index = np.rint(np.arange(n) * ((m - 1) / max(n - 1, 1))).astype(np.int64)
        out.append(lab[np.clip(index, 0, m - 1)])
    return out


#: Demonstrations count as performed at different speeds when the fastest one's typical moving
#: step (:func:`moving_step_length`) is at least this many times the slowest one's.
SPEED_RATIO = 1.35

#: The step-length percentile that measures how fast a demonstration moves: high enough to
#: ignore pauses and slow approaches, low enough to ignore single jumps.
MOVING_PERCENTILE = 90.0


def moving_step_length(x: np.ndarray) -> float:
    """The :data:`MOVING_PERCENTILE` th percentile of the row step lengths of ``x`` (T, D)."""
    if x.shape[0] < 2:
        return 0.0
    return float(np.percentile(np.linalg.norm(np.diff(x, axis=0), axis=1), MOVING_PERCENTILE))


def speeds_differ(arrays: Sequence[np.ndarray]) -> tuple[bool, float]:
    """Whether the (normalised) demonstrations move at different speeds, and the ratio.

    The ratio is the fastest demonstration's :func:`moving_step_length` over the slowest
    one's; they differ when it is at least :data:`SPEED_RATIO` (the ratios of the data sets
    this was measured on are in ``docs/segmentation.md``).
    """
    steps = np.array([moving_step_length(np.asarray(a, dtype=float)) for a in arrays])
    moving = steps[steps > 0]
    if moving.size < 2:
        return False, 1.0
    ratio = float(moving.max() / moving.min())
    return ratio >= SPEED_RATIO, ratio
