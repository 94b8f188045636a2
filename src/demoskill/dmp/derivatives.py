"""Smoothed central-difference derivatives of sampled demonstrations.

Backward differences with zero initial velocity and acceleration (as in several public DMP
implementations) distort the forcing-term target at the start of a movement. Here a
Savitzky–Golay filter fits a local cubic around every sample (a smoothed *central* difference)
and differentiates it; the ends use the polynomial fitted to the first and last windows.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import convolve1d
from scipy.signal import savgol_coeffs

#: Polynomial order of the Savitzky–Golay fit (a cubic gives exact derivatives of cubics).
POLYORDER = 3
#: Shortest window for smoothed derivatives; shorter segments fall back to plain differences.
MIN_WINDOW = 5


class Derivatives(NamedTuple):
    """A demonstration on a uniform time grid with its smoothed derivatives.

    Attributes
    ----------
    times : (n,) seconds from the segment's first sample (uniform).
    positions : (n, d) smoothed positions.
    velocities : (n, d) first time derivative, units per second.
    accelerations : (n, d) second time derivative, units per second squared.
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray


def default_window(n_steps: int) -> int:
    """Odd smoothing window scaled to the segment: about a fifteenth of it, at least 5 samples."""
    window = max(MIN_WINDOW, round(n_steps / 15))
    return window if window % 2 == 1 else window + 1


def uniform_resample(times: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The same number of samples on a uniform grid over ``[times[0], times[-1]]`` (cubic spline).

    A grid that is already uniform (to 1e-6 of the mean step) is returned unchanged.
    """
    steps = np.diff(times)
    mean_step = (times[-1] - times[0]) / (len(times) - 1)
    if np.all(np.abs(steps - mean_step) <= 1e-6 * mean_step):
        return times, values
    grid = np.linspace(times[0], times[-1], len(times))
    return grid, CubicSpline(times, values, axis=0)(grid)


def smoothed_derivatives(
    times: np.ndarray, values: np.ndarray, window: int | None = None
) -> Derivatives:
    """Positions, velocities and accelerations by Savitzky–Golay central differences.

    Parameters
    ----------
    times : (n,) strictly increasing seconds; resampled to a uniform grid if it is not one.
    values : (n, d) positions.
    window : odd number of samples of the local cubic fit; default :func:`default_window`.
        It is shortened to the segment's length; with fewer than 3 samples the derivatives are
        first-order differences and the acceleration is zero.

    Returns
    -------
    Derivatives
        On the (uniform) grid, ``times`` starting at 0.
    """
    times, values = uniform_resample(np.asarray(times, float), np.asarray(values, float))
    times = times - times[0]
    n = len(times)
    step = times[1] - times[0]
    window = default_window(n) if window is None else int(window)
    window = min(window, n if n % 2 == 1 else n - 1)
    if window < 3:
        velocity = np.gradient(values, times, axis=0)
        return Derivatives(times, values.copy(), velocity, np.zeros_like(values))
    order = min(POLYORDER, window - 1)
    derivs = [_savgol(values, window, order, k, step) for k in range(3)]
    return Derivatives(times, *derivs)


def _savgol(values: np.ndarray, window: int, order: int, deriv: int, step: float) -> np.ndarray:
    """:func:`scipy.signal.savgol_filter` (``mode="interp"``), faster for small arrays.

    The interior is SciPy's Savitzky–Golay convolution (its coefficients cached per window);
    the first and last ``window // 2`` rows are the derivatives of the polynomial fitted to the
    first and last window, for all columns at once with one cached operator (SciPy refits the
    coefficients and the edges column by column on every call, which dominated the cost of
    fitting a DMP).
    """
    out = convolve1d(values, _interior_coefficients(window, order, deriv), axis=0, mode="nearest")
    out /= step**deriv
    half = window // 2
    if half == 0:
        return out
    edge = _edge_operator(window, order, deriv) / step**deriv  # (2 half, window)
    out[:half] = edge[:half] @ values[:window]
    out[-half:] = edge[half:] @ values[-window:]
    return out


@functools.lru_cache(maxsize=64)
def _interior_coefficients(window: int, order: int, deriv: int) -> np.ndarray:
    """Convolution coefficients of the Savitzky–Golay filter for unit sample spacing."""
    coefficients = savgol_coeffs(window, order, deriv=deriv, delta=1.0, use="conv")
    coefficients.setflags(write=False)
    return coefficients


@functools.lru_cache(maxsize=64)
def _edge_operator(window: int, order: int, deriv: int) -> np.ndarray:
    """``(2 (window // 2), window)``: window samples -> derivative at the edge rows (step 1)."""
    half = window // 2
    local = np.arange(window) - half
    fit = np.linalg.pinv(np.vander(local, order + 1, increasing=True))  # (order+1, window)
    powers = np.arange(order + 1)
    factor = np.array([math.perm(int(p), deriv) for p in powers], dtype=float)
    exponent = np.maximum(powers - deriv, 0)
    at = np.concatenate([local[:half], local[-half:]])
    evaluate = factor * np.where(powers >= deriv, at[:, None] ** exponent, 0.0)
    operator = evaluate @ fit
    operator.setflags(write=False)
    return operator
