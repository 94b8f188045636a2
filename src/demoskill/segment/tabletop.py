"""The tabletop view: what the segmenter sees of a Cartesian demonstration, the same in any
arrangement of the scene.

An AR skill of end-effector positions is a direction of motion: a reach to a block on the left
and one to a block on the right are different linear systems, so demonstrations in different
arrangements get different skills (docs/segmentation.md, "Demonstrations in any
arrangement"). Turning the scene about the vertical axis or moving it on the table changes
every position but none of these per-row quantities, which still tell a descent from a lift
and a reach from a grasp:

========================  =======================================================================
``height``                :math:`z_t`, the end effector's height in the robot's base frame
``horizontal_speed``      :math:`\\lVert (\\dot x_t, \\dot y_t) \\rVert`, per row
``vertical_velocity``     :math:`\\dot z_t`, per row (signed: down is not up)
``angular_speed``         :math:`L \\lVert \\omega_t \\rVert`, per row, at lever arm :math:`L`
(the other channels)      as recorded (the gripper, ...)
========================  =======================================================================

Derivatives are central differences per row (one-sided at the ends), so the view has as many
rows as the recording and needs no time stamps. The segmenter equalises the demonstrations'
speeds on the recorded channels *before* taking this view, so a demonstration shown faster is
resampled first and its per-row speeds are then the others' (:meth:`BPARHMM.fit`).

The view is then normalised like the recorded channels (:class:`DifferenceNormalizer`): each
channel's first differences to unit variance, then centred, except the angular speed, which
gets the scale of the linear speeds (the lever-arm rule of :class:`DifferenceNormalizer`: a
rotation that moves a point at the workspace's scale :math:`L` as far as a translation moves the
end effector weighs as much). Without the rule a nearly still wrist's jitter would be blown up
to the weight of the arm's motion.

The z axis of the robot's base frame must point up (the URDF/REP-103 convention, and MuJoCo's),
and ``x y z`` must share one unit: the horizontal speed mixes ``x`` and ``y``, so a
demonstration with ``x`` in millimetres and ``y`` in metres has no tabletop view (the recorded
view, normalised per channel, does not mind).
Segment frames are found afterwards from the recorded poses (:mod:`demoskill.frames`), so the
view loses nothing the replay needs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from demoskill.demo import (
    POSITION_CHANNELS,
    QUATERNION_CHANNELS,
    Demonstration,
    check_same_channels,
)
from demoskill.exceptions import InvalidDemonstrationError, NotFittedError
from demoskill.preprocess import DifferenceNormalizer
from demoskill.segment.speed import resample_rows

#: The view's own channels, in order, before the passed-through ones.
LINEAR_CHANNELS = ("height", "horizontal_speed", "vertical_velocity")
ANGULAR_CHANNEL = "angular_speed"


def has_tabletop_view(channels: Sequence[str]) -> bool:
    """Whether demonstrations with these channels have a tabletop view (``x y z`` recorded)."""
    return set(POSITION_CHANNELS) <= set(channels)


def table_lever_arm(arrays: Sequence[np.ndarray], position: Sequence[int]) -> float:
    """The workspace's scale :math:`L`, unchanged when any demonstration's scene is turned
    about the vertical or moved on the table: per demonstration, the diagonal of the
    upright cylinder about its horizontal centroid that just holds its positions,
    :math:`\\sqrt{(2 r_{max})^2 + (z_{max} - z_{min})^2}`; their root mean square over the
    demonstrations (1 when nothing moves)."""
    diagonals = []
    for a in arrays:
        xyz = np.asarray(a, dtype=float)[:, list(position)]
        radius = np.linalg.norm(xyz[:, :2] - xyz[:, :2].mean(axis=0), axis=1).max()
        diagonals.append(np.hypot(2.0 * radius, np.ptp(xyz[:, 2])))
    lever = float(np.sqrt(np.mean(np.square(diagonals))))
    return lever if lever > 0 else 1.0


def speed_normalizer(
    demos: Sequence[Demonstration], arrays: Sequence[np.ndarray]
) -> DifferenceNormalizer:
    """A :class:`DifferenceNormalizer` of the recorded channels to measure speeds by (the step
    lengths of speed equalisation), unchanged when any demonstration's scene is turned about
    the vertical or moved on the table: ``x`` and ``y`` share one scale (``shared_xy``), the
    quaternions get the lever-arm rule's scale from it, with :func:`table_lever_arm`'s lever
    arm."""
    position, _, _ = tabletop_columns(tuple(demos[0].channels))
    lever = table_lever_arm(arrays, position)
    return DifferenceNormalizer("lever", lever, shared_xy=True).fit(list(demos))


def spline_resample_rows(values: np.ndarray, n: int, columns: Sequence[int]) -> np.ndarray:
    """``values`` (T, D) resampled to ``n`` evenly spaced rows: ``columns`` by a cubic spline,
    the others by :func:`~demoskill.segment.speed.resample_rows` (PCHIP).

    A spline is linear in the data, so on ``x y`` and the quaternions resampling commutes with
    turning the scene (PCHIP's slope limiter does not, which would make the view of a
    resampled demonstration depend on its arrangement). PCHIP keeps the other channels inside
    their range (a spline overshoots a gripper's step by about 10 %).
    """
    values = np.asarray(values, dtype=float)
    t = values.shape[0]
    if n == t or t < 2:
        return values.copy()
    out = resample_rows(values, n)
    cols = list(columns)
    out[:, cols] = CubicSpline(np.arange(t), values[:, cols], axis=0)(np.linspace(0.0, t - 1, n))
    return out


def row_velocities(values: np.ndarray) -> np.ndarray:
    """Central differences per row (one-sided at the ends), shape ``values.shape``."""
    if values.shape[0] < 2:
        return np.zeros_like(values)
    return np.gradient(values, axis=0)


def angular_speeds(quaternions: np.ndarray) -> np.ndarray:
    """Rotation angle per row, shape (T,): half the angle between rows ``t-1`` and ``t+1``
    (between neighbours at the ends), from scalar-last quaternions (normalised here)."""
    n = quaternions.shape[0]
    if n < 2:
        return np.zeros(n)
    rotations = Rotation.from_quat(quaternions)
    prev = np.r_[0, np.arange(n - 1)]
    nxt = np.r_[np.arange(1, n), n - 1]
    span = (nxt - prev).astype(float)
    return (rotations[nxt] * rotations[prev].inv()).magnitude() / span


class TabletopNormalizer:
    """Recorded values -> the tabletop view (module docstring), normalised.

    It stands where a :class:`DifferenceNormalizer` stands for the recorded channels: the
    segmenter, a task and a skill library call ``transform(values)`` with the *recorded*
    values, shape ``(T, n_input_dims_)``, and get the normalised view, shape
    ``(T, n_dims_)``. Fitted on :class:`Demonstration` objects (their channel names say which
    columns are the pose).

    Parameters
    ----------
    lever_arm : float, optional
        :math:`L`, in the positions' unit. Default :func:`table_lever_arm` (unchanged by the
        arrangement, unlike the bounding box :class:`DifferenceNormalizer` takes).
    """

    kind = "tabletop"

    def __init__(self, lever_arm: float | None = None) -> None:
        self.lever_arm = lever_arm

    # -- the view -----------------------------------------------------------------------------
    def view(self, values: np.ndarray) -> np.ndarray:
        """The tabletop view of recorded ``values`` (not normalised), shape (T, n_dims_)."""
        self._check_fitted()
        values = np.asarray(values, dtype=np.float64)
        if values.ndim != 2 or values.shape[1] != self.n_input_dims_:
            raise InvalidDemonstrationError(
                f"values have shape {values.shape}; the tabletop view was fitted on "
                f"{self.n_input_dims_} recorded channels"
            )
        xyz = values[:, self.position_columns_]
        velocity = row_velocities(xyz)
        columns = [xyz[:, 2], np.hypot(velocity[:, 0], velocity[:, 1]), velocity[:, 2]]
        if self.quaternion_columns_:
            quaternions = values[:, self.quaternion_columns_]
            columns.append(self.lever_arm_ * angular_speeds(quaternions))
        columns.extend(values[:, c] for c in self.passed_columns_)
        return np.column_stack(columns)

    # -- fitting and transforming -------------------------------------------------------------
    def fit(self, demos: Sequence[Demonstration]) -> TabletopNormalizer:
        """Learn the pose columns, the lever arm and the normalisation of the view.

        Raises
        ------
        InvalidDemonstrationError
            No demonstration, one that is not a :class:`Demonstration`, channels that differ
            between them, or no ``x y z`` channels.
        """
        for i, demo in enumerate(demos):
            if not isinstance(demo, Demonstration):
                raise InvalidDemonstrationError(
                    f"demos[{i}]: the tabletop view needs Demonstration objects (channel names); "
                    f"got {type(demo).__name__}"
                )
        check_same_channels(demos)
        return self.fit_arrays([np.asarray(d.values) for d in demos], demos[0].channels)

    def fit_arrays(
        self, arrays: Sequence[np.ndarray], channels: Sequence[str]
    ) -> TabletopNormalizer:
        """:meth:`fit` on recorded values ``(T_i, D)`` with these channel names."""
        channels = tuple(str(c) for c in channels)
        if not has_tabletop_view(channels):
            raise InvalidDemonstrationError(
                f"the tabletop view needs x y z channels; the demonstrations have "
                f"({' '.join(channels)})"
            )
        if not arrays:
            raise InvalidDemonstrationError("TabletopNormalizer.fit needs demonstrations")
        position, quaternion, passed = tabletop_columns(channels)
        lever = self.lever_arm
        if lever is None:
            lever = table_lever_arm(arrays, position)
        self._set(channels, position, quaternion, passed, lever)
        views = [self.view(a) for a in arrays]
        self.scale_normalizer_ = self._with_angular_rule(
            DifferenceNormalizer("paper").fit(views), views
        )
        return self

    def _set(self, channels, position, quaternion, passed, lever) -> None:
        self.input_channels_ = tuple(channels)
        self.position_columns_ = list(position)
        self.quaternion_columns_ = list(quaternion)
        self.passed_columns_ = list(passed)
        self.lever_arm_ = float(lever)
        self.n_input_dims_ = len(channels)
        self.channels_ = (
            *LINEAR_CHANNELS,
            *((ANGULAR_CHANNEL,) if quaternion else ()),
            *(channels[c] for c in passed),
        )
        self.n_dims_ = len(self.channels_)

    def _with_angular_rule(
        self, normalizer: DifferenceNormalizer, views: list[np.ndarray]
    ) -> DifferenceNormalizer:
        """The angular speed scaled like the linear speeds that move (the lever-arm rule; a
        still one keeps the placeholder scale 1, which says nothing), centred again."""
        moving = [c for c in (1, 2) if not normalizer.constant_[c]]
        if not self.quaternion_columns_ or not moving:
            return normalizer
        normalizer.scale_[3] = float(np.sqrt(np.mean(normalizer.scale_[moving] ** 2)))
        normalizer.mean_ = (np.concatenate(views, axis=0) / normalizer.scale_).mean(axis=0)
        return normalizer

    def transform(self, values: np.ndarray) -> np.ndarray:
        """Recorded ``values`` (T, n_input_dims_) -> the normalised view (T, n_dims_)."""
        if not hasattr(self, "scale_normalizer_"):
            raise NotFittedError("TabletopNormalizer is not fitted; call fit(demos) first")
        return self.scale_normalizer_.transform(self.view(values))

    @property
    def scale_(self) -> np.ndarray:
        """The view's channel scales (as :attr:`DifferenceNormalizer.scale_`)."""
        self._check_fitted()
        return self.scale_normalizer_.scale_

    def _check_fitted(self) -> None:
        if not hasattr(self, "n_input_dims_"):
            raise NotFittedError("TabletopNormalizer is not fitted; call fit(demos) first")

    # -- saving -------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready state (``kind`` ``"tabletop"``)."""
        if not hasattr(self, "scale_normalizer_"):
            raise NotFittedError("TabletopNormalizer is not fitted; nothing to save")
        inner = self.scale_normalizer_.to_dict()
        return {
            "kind": self.kind,
            "input_channels": list(self.input_channels_),
            "lever_arm": self.lever_arm_,
            "scale": inner["scale"],
            "mean": inner["mean"],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TabletopNormalizer:
        """Inverse of :meth:`to_dict`."""
        try:
            channels = tuple(str(c) for c in data["input_channels"])
            lever = float(data["lever_arm"])
            inner = DifferenceNormalizer.from_dict(
                {"scale": data["scale"], "mean": data["mean"], "orientation": "paper"}
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise InvalidDemonstrationError(
                f"a tabletop normaliser needs 'input_channels', 'lever_arm', 'scale' and "
                f"'mean': {exc}"
            ) from None
        if not has_tabletop_view(channels) or not (np.isfinite(lever) and lever > 0):
            raise InvalidDemonstrationError(
                "a tabletop normaliser's input channels include x y z and its lever arm is > 0"
            )
        out = cls(lever)
        out._set(channels, *tabletop_columns(channels), lever)
        if inner.n_dims_ != out.n_dims_:
            raise InvalidDemonstrationError(
                f"a tabletop normaliser of ({' '.join(channels)}) has {out.n_dims_} view "
                f"channels; its scale has {inner.n_dims_}"
            )
        out.scale_normalizer_ = inner
        return out


def tabletop_columns(channels: Sequence[str]) -> tuple[list[int], list[int], list[int]]:
    """The position, quaternion (empty without all four) and passed-through columns."""
    index = {name: i for i, name in enumerate(channels)}
    position = [index[c] for c in POSITION_CHANNELS]
    has_q = set(QUATERNION_CHANNELS) <= set(channels)
    quaternion = [index[c] for c in QUATERNION_CHANNELS] if has_q else []
    pose = set(position) | set(quaternion)
    return position, quaternion, [i for i in range(len(channels)) if i not in pose]


def normalizer_from_dict(data: Mapping[str, Any]) -> DifferenceNormalizer | TabletopNormalizer:
    """A saved normaliser of either kind (:class:`DifferenceNormalizer` without ``kind``)."""
    kind = data.get("kind")
    if kind == TabletopNormalizer.kind:
        return TabletopNormalizer.from_dict(data)
    if kind is not None:
        raise InvalidDemonstrationError(
            f"unknown normaliser kind {kind!r}; known: {TabletopNormalizer.kind!r} (or none, "
            "a DifferenceNormalizer)"
        )
    return DifferenceNormalizer.from_dict(data)


def check_reads(normalizer: Any, channels: Sequence[str]) -> None:
    """Raise when ``normalizer`` reads other recorded channels than ``channels`` (a
    :class:`TabletopNormalizer` finds the pose by name; a :class:`DifferenceNormalizer` has no
    names to check)."""
    reads = getattr(normalizer, "input_channels_", None)
    if reads is not None and tuple(reads) != tuple(channels):
        raise InvalidDemonstrationError(
            f"the normaliser reads the channels ({' '.join(reads)}); expected "
            f"({' '.join(channels)})"
        )


def input_dims(normalizer: Any) -> int:
    """The number of recorded channels ``normalizer.transform`` takes."""
    if isinstance(normalizer, TabletopNormalizer):
        normalizer._check_fitted()
        return normalizer.n_input_dims_
    return len(normalizer.to_dict()["scale"])
