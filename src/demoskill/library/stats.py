"""VAR sufficient statistics of a skill: what the library keeps of the data a skill explains.

A skill of the BP-AR-HMM is a vector autoregressive process of order ``r`` (Fox et al. 2009,
used by Niekum et al. 2012):

.. math::

    y_t = A_k \\tilde y_t + e_t, \\qquad
    \\tilde y_t = [y_{t-1}; \\dots; y_{t-r}] \\in \\mathbb{R}^{Dr}, \\qquad
    e_t \\sim \\mathcal{N}(0, \\Sigma_k).

Under the matrix-normal inverse-Wishart prior the posterior of ``(A_k, Sigma_k)`` depends on the
data only through the sums over the time steps ``t`` the skill explains

.. math::

    S_{xx} = \\sum_t \\tilde y_t \\tilde y_t^\\top, \\quad
    S_{yx} = \\sum_t y_t \\tilde y_t^\\top, \\quad
    S_{yy} = \\sum_t y_t y_t^\\top, \\quad n = \\#\\{t\\},

so these (data sums only, without the prior terms) are what the library stores: their size
depends on ``D`` and ``r``, never on how much data built the skill. The first ``r`` steps of a
demonstration are conditioning only and contribute to no skill.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from demoskill.exceptions import LibraryError


@dataclass(frozen=True, eq=False)
class SkillStats:
    """Sufficient statistics of one VAR skill (data sums, no prior terms).

    Attributes
    ----------
    Sxx : ndarray, shape (D*r, D*r)
        :math:`\\sum_t \\tilde y_t \\tilde y_t^\\top`.
    Syx : ndarray, shape (D, D*r)
        :math:`\\sum_t y_t \\tilde y_t^\\top`.
    Syy : ndarray, shape (D, D)
        :math:`\\sum_t y_t y_t^\\top`.
    n : int
        Number of time steps summed.
    """

    Sxx: np.ndarray
    Syx: np.ndarray
    Syy: np.ndarray
    n: int

    def __post_init__(self) -> None:
        arrays = {}
        for key in ("Sxx", "Syx", "Syy"):
            array = np.array(getattr(self, key), dtype=np.float64, copy=True)
            if array.ndim != 2 or not np.all(np.isfinite(array)):
                raise LibraryError(
                    f"skill statistics {key} must be a finite 2-D array; got shape {array.shape}"
                )
            array.flags.writeable = False
            arrays[key] = array
        n_dims, n_regressors = arrays["Syx"].shape
        if arrays["Sxx"].shape != (n_regressors, n_regressors) or arrays["Syy"].shape != (
            n_dims,
            n_dims,
        ):
            raise LibraryError(
                f"skill statistics have inconsistent shapes: Sxx {arrays['Sxx'].shape}, "
                f"Syx {arrays['Syx'].shape}, Syy {arrays['Syy'].shape}; expected (Dr, Dr), "
                "(D, Dr), (D, D)"
            )
        n = int(self.n)
        if n < 0 or n != self.n:
            raise LibraryError(f"skill statistics n must be a count >= 0; got {self.n!r}")
        for key, array in arrays.items():
            object.__setattr__(self, key, array)
        object.__setattr__(self, "n", n)

    @property
    def n_dims(self) -> int:
        """``D``, the number of channels."""
        return int(self.Syx.shape[0])

    @property
    def n_regressors(self) -> int:
        """``D * r``, the length of the lagged regressor."""
        return int(self.Syx.shape[1])

    @classmethod
    def zeros(cls, n_dims: int, order: int) -> SkillStats:
        """Statistics of no data, for ``D = n_dims`` channels and AR order ``order``."""
        k = n_dims * order
        return cls(np.zeros((k, k)), np.zeros((n_dims, k)), np.zeros((n_dims, n_dims)), 0)

    def __add__(self, other: SkillStats) -> SkillStats:
        if not isinstance(other, SkillStats):
            return NotImplemented
        if other.Syx.shape != self.Syx.shape:
            raise LibraryError(
                f"cannot add skill statistics of shapes {other.Syx.shape} and {self.Syx.shape}"
            )
        return SkillStats(
            self.Sxx + other.Sxx, self.Syx + other.Syx, self.Syy + other.Syy, self.n + other.n
        )

    def equals(self, other: SkillStats) -> bool:
        """True when every array is bit-identical and ``n`` is equal."""
        return (
            self.n == other.n
            and np.array_equal(self.Sxx, other.Sxx)
            and np.array_equal(self.Syx, other.Syx)
            and np.array_equal(self.Syy, other.Syy)
        )

    # -- conversion to the sampler's class ---------------------------------------------
    @classmethod
    def from_any(cls, value: Any, what: str = "statistics") -> SkillStats:
        """Accept a :class:`SkillStats`, any object with ``Sxx Syx Syy n`` attributes (such as
        ``demoskill.segment.mniw.SufficientStats``) or a mapping with those keys."""
        if isinstance(value, SkillStats):
            return value
        try:
            if isinstance(value, Mapping):
                return cls(value["Sxx"], value["Syx"], value["Syy"], value["n"])
            return cls(value.Sxx, value.Syx, value.Syy, value.n)
        except (KeyError, AttributeError, TypeError, ValueError) as exc:
            raise LibraryError(
                f"{what} must have fields Sxx, Syx, Syy and n; got {type(value).__name__} ({exc})"
            ) from None

    def to_sufficient_stats(self) -> Any:
        """This as ``demoskill.segment.mniw.SufficientStats`` (the sampler's class).

        Raises
        ------
        LibraryError
            When that class is not available in this installation.
        """
        try:
            from demoskill.segment.mniw import SufficientStats
        except ImportError as exc:
            raise LibraryError(
                f"demoskill.segment.mniw.SufficientStats is not available: {exc}"
            ) from None
        return SufficientStats(Sxx=self.Sxx, Syx=self.Syx, Syy=self.Syy, n=float(self.n))


def lagged_regressors(values: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Regressors and targets of a VAR(``order``) model of ``values``.

    Parameters
    ----------
    values : ndarray, shape (T, D)
    order : int
        ``r >= 1``.

    Returns
    -------
    X : ndarray, shape (max(T - r, 0), D*r)
        Row ``t - r`` is :math:`\\tilde y_t = [y_{t-1}; \\dots; y_{t-r}]` (most recent lag first).
    Y : ndarray, shape (max(T - r, 0), D)
        Row ``t - r`` is :math:`y_t`.
    """
    values = np.asarray(values, dtype=np.float64)
    if order < 1:
        raise LibraryError(f"AR order must be >= 1; got {order}")
    n_steps = values.shape[0]
    n_rows = max(n_steps - order, 0)
    lags = [values[order - lag : order - lag + n_rows] for lag in range(1, order + 1)]
    X = np.concatenate(lags, axis=1) if n_rows else np.zeros((0, values.shape[1] * order))
    return X, values[order : order + n_rows]


def var_sufficient_stats(
    values: np.ndarray, labels: np.ndarray, order: int
) -> dict[int, SkillStats]:
    """Per-skill VAR sufficient statistics of one sequence.

    Step ``t >= r`` (with its regressor :math:`\\tilde y_t`, which may reach back into the
    previous segment, as in the sampler's likelihood) counts towards skill ``labels[t]``.

    Parameters
    ----------
    values : ndarray, shape (T, D)
        The sequence, in the coordinates the statistics are wanted in (normalised).
    labels : ndarray of int, shape (T,)
        Skill of every step.
    order : int
        AR order ``r``.

    Returns
    -------
    dict of int to SkillStats
        One entry per skill that labels at least one step ``t >= r``.
    """
    values = np.asarray(values, dtype=np.float64)
    labels = np.asarray(labels)
    if values.ndim != 2 or labels.shape != (values.shape[0],):
        raise LibraryError(
            f"need values (T, D) and one label per row; got {values.shape} and {labels.shape}"
        )
    X, Y = lagged_regressors(values, order)
    step_labels = labels[order:]
    out: dict[int, SkillStats] = {}
    for skill in np.unique(step_labels):
        mask = step_labels == skill
        Xk, Yk = X[mask], Y[mask]
        out[int(skill)] = SkillStats(Xk.T @ Xk, Yk.T @ Xk, Yk.T @ Yk, int(mask.sum()))
    return out
