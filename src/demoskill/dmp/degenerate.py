"""Warnings for DMP inputs that are legal but degenerate.

Warnings rather than errors: the result is still defined (and what is done about it is said in the
message), but the user should know that it may not be what they meant.
"""

from __future__ import annotations

import warnings

import numpy as np


class DMPWarning(UserWarning):
    """A DMP was fitted or planned in a degenerate case (short segment, collapsed scaling, ...)."""


def warn(message: str) -> None:
    """Issue a :class:`DMPWarning` pointing at the caller of the public method."""
    warnings.warn(message, DMPWarning, stacklevel=4)


def warn_if_short_plan(tau: float, dt: float, n_demo_samples: int, min_samples: int = 5) -> None:
    """Warn when ``tau`` is so short that fewer than ``min_samples`` plan samples cover it.

    The movement's shape is then not resolved by the output (the integration itself stays exact:
    it sub-steps), so a robot tracking the samples would cut the demonstrated path.
    """
    if tau < min_samples * dt:
        warn(
            f"tau={tau:.4g} s covers only {tau / dt:.1f} samples of dt={dt:.4g} s (the "
            f"demonstration had {n_demo_samples}); the planned movement is not resolved: "
            f"use a smaller dt or a larger tau"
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
