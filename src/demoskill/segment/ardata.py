"""Demonstrations as vector-autoregression regression pairs ``(Y_i, X_i)``.

For AR order ``r`` the steps ``t = r .. T_i - 1`` of demo ``i`` (0-based) are modelled:
``Y_i[t - r] = y_t`` and ``X_i[t - r] = [y_{t-1}; ...; y_{t-r}]`` (Fox et al. 2009), with a
trailing constant ``1`` in ``X`` when the model has an intercept. The first ``r`` rows are
conditioning only. Everything is also kept concatenated over demos (``Y``, ``X``,
``offsets``) for the numba kernels, with the design matrix ``[Y X]`` built once (every
sweep's likelihood matrix and sufficient statistics are products with it).

With candidate reference frames (:mod:`demoskill.segment.framed`) the data are also kept as
seen from every frame: :meth:`ARData.view` ``(f)`` is the same demonstrations shifted by
frame ``f``'s origin, one constant vector per demonstration; :attr:`ARData.frame_design`
(and ``frame_Y``, ``frame_X``) stack every frame's arrays for the kernels that choose a
frame per skill.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from demoskill.exceptions import DemoskillError


@dataclass(frozen=True, eq=False)
class ARData:
    """AR regression data of ``N`` demonstrations.

    Attributes
    ----------
    order : int
        AR order ``r``.
    Ys, Xs : list of ndarray
        Per demo ``(T_i - r, D)`` outputs and ``(T_i - r, D r)`` regressors.
    Y, X : ndarray
        The same concatenated over demos: ``(n_steps, D)``, ``(n_steps, D r)``.
    design : ndarray, shape (n_steps, D + D r)
        ``[Y X]``, C-contiguous.
    offsets : ndarray of int, shape (N + 1,)
        Demo ``i`` is rows ``offsets[i]:offsets[i + 1]`` of ``Y`` and ``X``.
    n_rows : tuple of int
        ``T_i``, the number of input rows per demo.
    intercept : bool
        ``X`` ends with a constant ``1`` column.
    shifted : tuple of ARData
        The data in the candidate frames ``1 .. F-1`` (frame 0 is this object); empty when
        the model has no frames.
    frame_names : tuple of str
        Names of the frames ``0 .. F-1`` (empty when there are none).
    """

    order: int
    Ys: list[np.ndarray]
    Xs: list[np.ndarray]
    Y: np.ndarray
    X: np.ndarray
    offsets: np.ndarray
    n_rows: tuple[int, ...]
    design: np.ndarray
    intercept: bool = False
    shifted: tuple[ARData, ...] = ()
    frame_names: tuple[str, ...] = ()

    @property
    def n_demos(self) -> int:
        return len(self.Ys)

    @property
    def n_dims(self) -> int:
        return int(self.Y.shape[1])

    @property
    def n_regressors(self) -> int:
        return int(self.X.shape[1])

    @property
    def lengths(self) -> np.ndarray:
        """Number of AR steps per demo, ``T_i - r``."""
        return np.diff(self.offsets)

    def demo_slice(self, i: int) -> slice:
        return slice(int(self.offsets[i]), int(self.offsets[i + 1]))

    @property
    def n_frames(self) -> int:
        """Number of candidate frames ``F`` (1 without frames)."""
        return 1 + len(self.shifted)

    def view(self, frame: int) -> ARData:
        """The data as seen from frame ``frame`` (0 is this object)."""
        return self if frame == 0 else self.shifted[frame - 1]

    @cached_property
    def frame_design(self) -> np.ndarray:
        """``(F, n_steps, D + D r)``: :attr:`design` seen from every frame, C-contiguous."""
        return self._stacked("design")

    @cached_property
    def frame_Y(self) -> np.ndarray:
        """``(F, n_steps, D)``: ``Y`` seen from every frame, C-contiguous."""
        return self._stacked("Y")

    @cached_property
    def frame_X(self) -> np.ndarray:
        """``(F, n_steps, D r)``: ``X`` seen from every frame, C-contiguous."""
        return self._stacked("X")

    def _stacked(self, name: str) -> np.ndarray:
        if not self.shifted:  # a view, no copy
            return getattr(self, name)[None]
        return np.ascontiguousarray(
            np.stack([getattr(self.view(f), name) for f in range(self.n_frames)])
        )


def make_ar_data(arrays: Sequence[np.ndarray], order: int, intercept: bool = False) -> ARData:
    """Build :class:`ARData` from sequences of shape ``(T_i, D)``.

    With ``intercept`` every regressor row ends with a constant ``1``.

    Raises
    ------
    DemoskillError
        Not a non-empty list of 2-D finite arrays with equal ``D``, or a sequence with no
        more than ``order`` rows.
    """
    if isinstance(order, bool) or not isinstance(order, int | np.integer) or order < 1:
        raise DemoskillError(f"AR order must be a positive integer; got {order!r}")
    order = int(order)
    if len(arrays) == 0:
        raise DemoskillError("no demonstrations to segment")
    data = []
    for i, a in enumerate(arrays):
        a = np.asarray(a, dtype=float)
        if a.ndim != 2:
            raise DemoskillError(f"demos[{i}] must be a (T, D) array; got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise DemoskillError(f"demos[{i}] contains NaN or inf")
        if a.shape[0] <= order:
            raise DemoskillError(
                f"demos[{i}] has {a.shape[0]} rows; AR order {order} needs more than {order}"
            )
        if a.shape[1] != np.asarray(arrays[0]).shape[1]:
            raise DemoskillError(
                f"demos[{i}] has {a.shape[1]} dimensions; expected "
                f"{np.asarray(arrays[0]).shape[1]} as demos[0]"
            )
        data.append(a)
    Ys, Xs = [], []
    for a in data:
        T = a.shape[0]
        Ys.append(np.ascontiguousarray(a[order:]))
        lags = [a[order - j : T - j] for j in range(1, order + 1)]
        if intercept:
            lags.append(np.ones((T - order, 1)))
        Xs.append(np.ascontiguousarray(np.hstack(lags)))
    offsets = np.concatenate([[0], np.cumsum([y.shape[0] for y in Ys])]).astype(np.int64)
    Y = np.ascontiguousarray(np.concatenate(Ys, axis=0))
    X = np.ascontiguousarray(np.concatenate(Xs, axis=0))
    return ARData(
        order=order,
        Ys=Ys,
        Xs=Xs,
        Y=Y,
        X=X,
        offsets=offsets,
        n_rows=tuple(int(a.shape[0]) for a in data),
        design=np.ascontiguousarray(np.hstack([Y, X])),
        intercept=bool(intercept),
    )
