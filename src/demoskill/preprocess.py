"""Preprocessing: normalisation, resampling, smoothing, quaternion continuity, pause removal.

The paper (Niekum et al. 2012, Sec. IV) resamples the recorded end-effector trajectories to
10 Hz, smooths them and makes the quaternions sign-continuous before the BP-AR-HMM sees them;
the segmenter then normalises every dimension so that its first differences have unit variance
(pooled over all demonstrations) and its mean is zero (Fox et al. 2009). Each step here is a
pure function returning a new :class:`~demoskill.demo.Demonstration`; the normalisation is an
invertible, serialisable transform (:class:`DifferenceNormalizer`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Protocol, overload

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.signal import savgol_filter

from demoskill.demo import (
    CARTESIAN_CHANNELS,
    POSITION_CHANNELS,
    QUATERNION_CHANNELS,
    QUATERNION_NORM_TOLERANCE,
    Demonstration,
)
from demoskill.exceptions import DemoskillError, InvalidDemonstrationError, NotFittedError
from demoskill.rotations import (
    make_quaternions_continuous,
    normalize_quaternions,
    slerp_quaternions,
)

#: Relative size below which the spread of a channel's first differences counts as zero.
_ZERO_SPREAD = 1e-12


def _as_array(data: np.ndarray | Demonstration, what: str) -> np.ndarray:
    values = data.values if isinstance(data, Demonstration) else data
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidDemonstrationError(f"{what} is not numeric: {exc}") from None
    if array.ndim != 2:
        raise InvalidDemonstrationError(
            f"{what} must be a (n_steps, n_dims) array; got shape {array.shape}"
        )
    if not np.all(np.isfinite(array)):
        raise InvalidDemonstrationError(f"{what} contains NaN or inf")
    return array


def _describe(data: Any, i: int) -> str:
    """``'name' (file)`` of a demonstration, ``sequence i`` of an array."""
    if not isinstance(data, Demonstration):
        return f"sequence {i}"
    source = data.metadata.get("source")
    return f"{data.name or f'sequence {i}'!r}" + (f" ({source})" if source else "")


# -- normalisation ---------------------------------------------------------------------------
class DifferenceNormalizer:
    """Scale every dimension so its first differences have unit variance, then centre it.

    Fitted on a list of sequences ``X_i`` of shape ``(T_i, D)`` (arrays or demonstrations):

    .. math::

        s_d = \\operatorname{std}\\big(\\{x_{i,t+1,d} - x_{i,t,d}\\}_{i,t}\\big), \\qquad
        m_d = \\operatorname{mean}\\big(\\{x_{i,t,d} / s_d\\}_{i,t}\\big), \\qquad
        \\tilde x_{t,d} = x_{t,d} / s_d - m_d,

    with the differences and the mean pooled over all sequences (never across the boundary
    between two sequences); ``std`` is the population standard deviation (``ddof=0``). This
    is the preprocessing of Fox et al. (2009) used by Niekum et al. (2012) for the BP-AR-HMM.
    A dimension whose differences do not vary (a constant channel) keeps ``s_d = 1``.

    With ``orientation="lever"`` and sequences that are :class:`Demonstration` objects with
    the channels ``x y z`` and ``qx qy qz qw``, the quaternion channels are instead scaled by
    what a rotation does to a point at the workspace's scale: a quaternion step of
    :math:`\\delta` is a rotation of about :math:`2\\delta` rad, which moves a point at lever
    arm :math:`L` by :math:`2 L \\delta`, so

    .. math::

        s_q = \\frac{\\bar s_p}{2 L}, \\qquad
        \\bar s_p = \\sqrt{\\operatorname{mean}_{d \\in xyz,\\ s_d > 0}\\, s_d^2},

    the mean over the position axes that move, with :math:`L` the diagonal of the positions'
    bounding box (pooled), or ``lever_arm``. When no position axis moves the rule does not
    apply and the quaternions are scaled per channel.
    Orientation then weighs as much as the movement it causes instead of always as much as a
    whole position channel: the paper's per-channel scaling blows an end effector's
    sub-degree tracking wobble up to the size of a reach, and that wobble differs with the
    speed of the demonstration (``docs/segmentation.md``). Rotations that matter (a pour, a
    turn of the wrist) keep their weight.

    Parameters
    ----------
    orientation : {"lever", "paper"}, default "lever"
        How quaternion channels are scaled when the pose channels are named (above);
        ``"paper"`` scales them like every other channel. Arrays without channel names are
        always scaled per channel.
    lever_arm : float, optional
        :math:`L` in the units of the positions; default the workspace diagonal.
    shared_xy : bool, default False
        With the lever rule, ``x`` and ``y`` share one scale, the root mean square of the
        horizontal steps (no mean removed), so turning any sequence about the vertical does
        not change the scales (the tabletop view's speed measure,
        :func:`demoskill.segment.tabletop.speed_normalizer`).

    Attributes
    ----------
    scale_ : ndarray, shape (D,)
        ``s_d``, the standard deviation of the pooled first differences (the divisor).
    mean_ : ndarray, shape (D,)
        ``m_d``, the pooled mean of the scaled data (subtracted after scaling).
    n_dims_ : int
        ``D``.
    lever_arm_ : float
        :math:`L` as used (only when the lever rule applied).
    constant_ : ndarray of bool, shape (D,)
        The channels whose differences do not vary (scale 1, a placeholder); set by
        :meth:`fit` only.
    """

    def __init__(
        self, orientation: str = "lever", lever_arm: float | None = None, shared_xy: bool = False
    ) -> None:
        if orientation not in ("lever", "paper"):
            raise DemoskillError(f"orientation must be 'lever' or 'paper'; got {orientation!r}")
        if lever_arm is not None and not (np.isfinite(lever_arm) and lever_arm > 0):
            raise DemoskillError(f"lever_arm must be a positive number; got {lever_arm!r}")
        self.orientation = orientation
        self.lever_arm = lever_arm
        self.shared_xy = shared_xy

    def fit(self, arrays: Sequence[np.ndarray | Demonstration]) -> DifferenceNormalizer:
        """Learn ``scale_`` and ``mean_`` from sequences of shape ``(T_i, D)``.

        Raises
        ------
        InvalidDemonstrationError
            No sequence, differing ``D``, non-finite values, or no first difference at all
            (every sequence has a single row).
        """
        if isinstance(arrays, np.ndarray | Demonstration):
            arrays = [arrays]
        self.__dict__.pop("lever_arm_", None)  # set again only if the rule applies
        data = [_as_array(a, f"sequence {i}") for i, a in enumerate(arrays)]
        if not data:
            raise InvalidDemonstrationError("DifferenceNormalizer.fit needs at least one sequence")
        n_dims = data[0].shape[1]
        for i, a in enumerate(data):
            if a.shape[1] != n_dims:
                raise InvalidDemonstrationError(
                    f"sequence {i} has {a.shape[1]} dimensions; expected {n_dims} as sequence 0"
                )
        diffs = np.concatenate([np.diff(a, axis=0) for a in data], axis=0)
        if diffs.shape[0] == 0:
            names = ", ".join(_describe(a, i) for i, a in enumerate(arrays))
            raise InvalidDemonstrationError(
                f"every sequence has a single row ({names}); DifferenceNormalizer.fit needs a "
                "sequence of at least two rows"
            )
        spread = diffs.std(axis=0)
        level = np.max(np.abs(np.concatenate(data, axis=0)), axis=0)
        constant = spread <= _ZERO_SPREAD * np.maximum(level, 1.0)
        scale = np.where(constant, 1.0, spread)
        pose = _pose_columns(arrays) if self.orientation == "lever" else None
        if pose is not None and self.shared_xy and not np.all(constant[pose[0][:2]]):
            # x and y share one scale, the root mean square of the horizontal steps (no mean
            # removed): unchanged when any sequence is turned about z
            scale[pose[0][:2]] = float(np.sqrt(np.mean(diffs[:, pose[0][:2]] ** 2)))
        if pose is not None:
            scale = self._lever_scales(scale, constant, data, *pose)
        pooled = np.concatenate(data, axis=0) / scale
        self.scale_ = scale
        self.mean_ = pooled.mean(axis=0)
        self.n_dims_ = int(n_dims)
        self.constant_ = constant
        return self

    def _lever_scales(
        self,
        scale: np.ndarray,
        constant: np.ndarray,
        data: list[np.ndarray],
        pcols: list[int],
        qcols: list[int],
    ) -> np.ndarray:
        """``scale`` with the quaternion channels scaled by the lever-arm rule."""
        if np.all(constant[pcols]):
            return scale
        positions = np.concatenate([a[:, pcols] for a in data], axis=0)
        lever = self.lever_arm
        if lever is None:
            lever = float(np.linalg.norm(np.ptp(positions, axis=0)))
        moving = [c for c in pcols if not constant[c]]  # a still axis keeps its placeholder 1
        position_scale = float(np.sqrt(np.mean(scale[moving] ** 2)))
        out = scale.copy()
        out[qcols] = position_scale / (2.0 * lever)
        self.lever_arm_ = lever
        return out

    def _check(self, array: np.ndarray) -> None:
        if not hasattr(self, "scale_"):
            raise NotFittedError("DifferenceNormalizer is not fitted; call fit(sequences) first")
        if array.shape[1] != self.n_dims_:
            raise InvalidDemonstrationError(
                f"array has {array.shape[1]} dimensions; the normaliser was fitted on "
                f"{self.n_dims_}"
            )

    @overload
    def transform(self, data: Demonstration) -> Demonstration: ...
    @overload
    def transform(self, data: np.ndarray) -> np.ndarray: ...
    def transform(self, data: np.ndarray | Demonstration) -> np.ndarray | Demonstration:
        """``x / scale_ - mean_`` for an array ``(T, D)``, or a demonstration's values."""
        array = _as_array(data, "input")
        self._check(array)
        out = array / self.scale_ - self.mean_
        if isinstance(data, Demonstration):
            return data.replace(values=out)
        return out

    @overload
    def inverse_transform(self, data: Demonstration) -> Demonstration: ...
    @overload
    def inverse_transform(self, data: np.ndarray) -> np.ndarray: ...
    def inverse_transform(self, data: np.ndarray | Demonstration) -> np.ndarray | Demonstration:
        """``(x + mean_) * scale_``, the inverse of :meth:`transform`."""
        array = _as_array(data, "input")
        self._check(array)
        out = (array + self.mean_) * self.scale_
        if isinstance(data, Demonstration):
            return data.replace(values=out)
        return out

    def fit_transform(
        self, arrays: Sequence[np.ndarray | Demonstration]
    ) -> list[np.ndarray | Demonstration]:
        """:meth:`fit` on ``arrays``, then :meth:`transform` each of them (a list)."""
        self.fit(arrays)
        return [self.transform(a) for a in arrays]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready state: ``{"scale": [...], "mean": [...]}``."""
        if not hasattr(self, "scale_"):
            raise NotFittedError("DifferenceNormalizer is not fitted; nothing to save")
        return {
            "scale": self.scale_.tolist(),
            "mean": self.mean_.tolist(),
            "orientation": self.orientation,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> DifferenceNormalizer:
        """Inverse of :meth:`to_dict`."""
        try:
            scale = np.asarray(data["scale"], dtype=float)
            mean = np.asarray(data["mean"], dtype=float)
        except (KeyError, TypeError, ValueError) as exc:
            raise InvalidDemonstrationError(
                f"a DifferenceNormalizer needs numeric 'scale' and 'mean' lists: {exc}"
            ) from None
        if scale.ndim != 1 or scale.shape != mean.shape or np.any(scale <= 0):
            raise InvalidDemonstrationError(
                "DifferenceNormalizer 'scale' and 'mean' must be equal-length lists, scale > 0"
            )
        orientation = data.get("orientation")
        if orientation not in ("lever", "paper"):
            raise InvalidDemonstrationError(
                f"a DifferenceNormalizer 'orientation' is 'lever' or 'paper'; got {orientation!r}"
            )
        out = cls(orientation)
        out.scale_ = scale
        out.mean_ = mean
        out.n_dims_ = int(scale.shape[0])
        return out


def _pose_columns(arrays: Sequence[Any]) -> tuple[list[int], list[int]] | None:
    """Position and quaternion columns shared by all ``arrays`` if they are demonstrations."""
    if not arrays or not all(isinstance(a, Demonstration) for a in arrays):
        return None
    channels = arrays[0].channels
    if any(a.channels != channels for a in arrays):
        return None
    names = (*POSITION_CHANNELS, *QUATERNION_CHANNELS)
    if not all(n in channels for n in names):
        return None
    return arrays[0].channel_index(POSITION_CHANNELS), arrays[0].channel_index(QUATERNION_CHANNELS)


# -- quaternion channels ---------------------------------------------------------------------
def quaternion_columns(demo: Demonstration) -> list[int] | None:
    """Column indices of ``qx qy qz qw`` in ``demo``, or ``None`` when they are not all there."""
    if all(name in demo.channels for name in QUATERNION_CHANNELS):
        return demo.channel_index(QUATERNION_CHANNELS)
    return None


def continuous_quaternions(demo: Demonstration) -> Demonstration:
    """Flip quaternion signs (channels ``qx qy qz qw``) so consecutive samples have a dot > 0.

    ``q`` and ``-q`` are the same rotation; a recording that switches hemisphere would look
    like a jump to the segmenter and to a DMP. Demonstrations without the four quaternion
    channels are returned unchanged.
    """
    cols = quaternion_columns(demo)
    if cols is None:
        return demo
    values = np.array(demo.values)
    values[:, cols] = make_quaternions_continuous(values[:, cols])
    return demo.replace(values=values)


# -- resampling ------------------------------------------------------------------------------
def uniform_times(start: float, stop: float, rate: float) -> np.ndarray:
    """``start + k / rate`` for every ``k >= 0`` with the time not after ``stop`` (seconds)."""
    n = int(np.floor((stop - start) * rate + 1e-9)) + 1
    return start + np.arange(n) / rate


def _check_rate(rate: float) -> float:
    rate = float(rate)
    if not np.isfinite(rate) or rate <= 0:
        raise InvalidDemonstrationError(f"rate must be a positive number of Hz; got {rate!r}")
    return rate


def interpolate_values(
    times: np.ndarray,
    values: np.ndarray,
    new_times: np.ndarray,
    quaternion_blocks: Sequence[Sequence[int]] = (),
) -> np.ndarray:
    """Interpolate columns of ``values`` (n, D) at ``new_times`` (m,): linear, or slerp.

    Columns listed in a ``quaternion_blocks`` entry (four indices, x y z w order) are
    interpolated by spherical linear interpolation (the short way), all others linearly.
    ``new_times`` outside ``[times[0], times[-1]]`` take the end values.
    """
    values = np.asarray(values, dtype=float)
    out = np.empty((len(new_times), values.shape[1]))
    quaternion = set()
    for block in quaternion_blocks:
        block = list(block)
        quaternion.update(block)
        q = make_quaternions_continuous(normalize_quaternions(values[:, block]))
        if len(times) == 1:
            out[:, block] = q[0]
        else:
            clipped = np.clip(new_times, times[0], times[-1])
            out[:, block] = slerp_quaternions(times, q, clipped)
    for j in range(values.shape[1]):
        if j not in quaternion:
            out[:, j] = np.interp(new_times, times, values[:, j])
    return out


def resample(demo: Demonstration, rate: float = 10.0) -> Demonstration:
    """Resample ``demo`` on the uniform grid ``t0 + k / rate`` (Hz) covering its duration.

    Positions, the gripper and every other channel are interpolated linearly; the quaternion
    channels ``qx qy qz qw`` (when all present) by slerp, which keeps them unit and takes the
    short way. The joint trajectory, if any, is interpolated linearly. The paper resamples to
    10 Hz (Niekum et al. 2012, Sec. IV). ``metadata["rate"]`` records the new rate.
    """
    rate = _check_rate(rate)
    new_times = uniform_times(float(demo.times[0]), float(demo.times[-1]), rate)
    cols = quaternion_columns(demo)
    blocks = [cols] if cols is not None else []
    values = interpolate_values(demo.times, demo.values, new_times, blocks)
    joints = None
    if demo.joints is not None:
        joints = interpolate_values(demo.times, demo.joints, new_times)
    metadata = {**demo.metadata, "rate": rate}
    return demo.replace(times=new_times, values=values, joints=joints, metadata=metadata)


# -- smoothing -------------------------------------------------------------------------------
#: Default smoothing window in seconds: five samples at the paper's 10 Hz.
DEFAULT_SMOOTHING_WINDOW = 0.5


def _odd_window(window: float, rate: float, n_steps: int) -> int:
    samples = round(window * rate)
    samples = min(samples, n_steps)
    if samples % 2 == 0:
        samples -= 1
    return samples


def smooth(
    demo: Demonstration,
    window: float = DEFAULT_SMOOTHING_WINDOW,
    method: str = "savgol",
    polyorder: int = 2,
    exclude: Sequence[str] = ("gripper",),
) -> Demonstration:
    """Low-pass filter every channel of ``demo`` except ``exclude``, along time.

    Parameters
    ----------
    window : float
        Filter length in seconds, turned into samples with the demonstration's own rate
        (rounded down to an odd count, at most the number of steps). For ``"gaussian"`` the
        kernel's standard deviation is a quarter of the window.
    method : {"savgol", "gaussian"}
        Savitzky–Golay (a local polynomial of degree ``polyorder``; keeps peaks and slopes)
        or a Gaussian kernel; both from :mod:`scipy`.
    exclude : sequence of str
        Channels left as they are (default the gripper, whose steps are events, not noise).

    Quaternion channels ``qx qy qz qw`` are made sign-continuous, filtered component-wise and
    renormalised (fine for windows much shorter than a turn). A demonstration too short for
    the window is returned with only that continuity applied.
    """
    if method not in ("savgol", "gaussian"):
        raise InvalidDemonstrationError(
            f"smoothing method must be 'savgol' or 'gaussian'; got {method!r}"
        )
    if not np.isfinite(window) or window <= 0:
        raise InvalidDemonstrationError(
            f"smoothing window must be positive seconds; got {window!r}"
        )
    demo = continuous_quaternions(demo)
    samples = _odd_window(window, demo.rate if demo.n_steps > 1 else 1.0, demo.n_steps)
    if samples < 3 or (method == "savgol" and samples <= polyorder):
        return demo
    keep = [demo.channels.index(c) for c in exclude if c in demo.channels]
    columns = [j for j in range(demo.n_dims) if j not in keep]
    values = np.array(demo.values)
    block = values[:, columns]
    if method == "savgol":
        block = savgol_filter(block, samples, polyorder, axis=0, mode="interp")
    else:
        block = gaussian_filter1d(block, sigma=samples / 4.0, axis=0, mode="nearest")
    values[:, columns] = block
    cols = quaternion_columns(demo)
    if cols is not None:
        values[:, cols] = normalize_quaternions(values[:, cols])
    return demo.replace(values=values)


# -- pauses ----------------------------------------------------------------------------------
def _group_speeds(demo: Demonstration, channels: Sequence[str] | None) -> list[np.ndarray]:
    """Per step (n-1,), one speed per channel group, each in its own units."""
    dt = np.diff(demo.times)
    qcols = quaternion_columns(demo)
    speeds = []
    if channels is None:
        skip = set(QUATERNION_CHANNELS) | {"gripper"} if qcols is not None else {"gripper"}
        if all(c in demo.channels for c in POSITION_CHANNELS):
            channels = list(POSITION_CHANNELS)
        else:
            channels = [c for c in demo.channels if c not in skip]
    if channels:
        diffs = np.diff(demo.select(channels), axis=0)
        speeds.append(np.linalg.norm(diffs, axis=1) / dt)
    if qcols is not None:
        q = normalize_quaternions(demo.values[:, qcols])
        dots = np.abs(np.sum(q[1:] * q[:-1], axis=1))
        speeds.append(2.0 * np.arccos(np.clip(dots, 0.0, 1.0)) / dt)
    if "gripper" in demo.channels:
        g = demo.channel("gripper")
        spread = float(np.ptp(g))
        if spread > 0:
            speeds.append(np.abs(np.diff(g)) / spread / dt)
    return speeds


def still_steps(
    demo: Demonstration,
    fraction: float = 0.05,
    channels: Sequence[str] | None = None,
) -> np.ndarray:
    """Boolean (n_steps - 1,): True where the step from ``t`` to ``t+1`` stands still.

    Each channel group (positions, orientation as an angular speed, gripper) has its speed
    divided by its own 90th percentile; a step is still when every group's relative speed is
    below ``fraction``. Scaling by the data's own speed distribution makes the threshold free
    of units and of the demonstrator's pace.
    """
    speeds = _group_speeds(demo, channels)
    still = np.ones(demo.n_steps - 1, dtype=bool)
    for speed in speeds:
        typical = float(np.percentile(speed, 90))
        if typical > 0:
            still &= speed < fraction * typical
    return still


def remove_pauses(
    demo: Demonstration,
    min_duration: float = 0.5,
    fraction: float = 0.05,
    channels: Sequence[str] | None = None,
) -> Demonstration:
    """Cut the spans of at least ``min_duration`` seconds where the motion stands still.

    A pause is a run of consecutive still steps (:func:`still_steps`). Its first and last
    samples are kept and the samples between them dropped; later times are shifted back so
    the pause lasts one median sample interval. ``metadata["pauses_removed"]`` lists the cut
    spans ``[start, end]`` in the original times (seconds).

    Parameters
    ----------
    min_duration : float
        Shortest still span (seconds) that counts as a pause; shorter ones are motion.
    fraction : float
        Relative speed threshold, see :func:`still_steps`.
    channels : sequence of str, optional
        Channels whose speed is measured; default x y z when present, else every channel
        other than the quaternion and the gripper.
    """
    if demo.n_steps < 3:
        return demo
    still = still_steps(demo, fraction, channels)
    keep = np.ones(demo.n_steps, dtype=bool)
    shift = np.zeros(demo.n_steps)
    dt = float(np.median(np.diff(demo.times)))
    spans = []
    for start, end in _runs(still):
        # still steps start..end-1 connect samples start..end
        t0, t1 = float(demo.times[start]), float(demo.times[end])
        if t1 - t0 < min_duration or end - start < 2:
            continue
        keep[start + 1 : end] = False
        shift[end:] += (t1 - t0) - dt
        spans.append([t0, t1])
    if not spans:
        return demo
    times = (demo.times - shift)[keep]
    joints = None if demo.joints is None else demo.joints[keep]
    metadata = {**demo.metadata, "pauses_removed": spans}
    return demo.replace(times=times, values=demo.values[keep], joints=joints, metadata=metadata)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, end exclusive) of every run of True in a boolean vector."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


# -- the paper's pipeline --------------------------------------------------------------------
def preprocess_paper(
    demos: Sequence[Demonstration] | Demonstration,
    rate: float | None = 10.0,
    window: float = DEFAULT_SMOOTHING_WINDOW,
) -> list[Demonstration]:
    """The preprocessing of Niekum et al. (2012): resample to ``rate`` Hz, smooth, continuity.

    Each demonstration is made quaternion-continuous, resampled (:func:`resample`, slerp for
    quaternions; ``rate=None`` keeps the recorded rows), smoothed with a Savitzky–Golay filter
    of ``window`` seconds (:func:`smooth`, gripper untouched) and made continuous again.
    Returns a new list.
    """
    if isinstance(demos, Demonstration):
        demos = [demos]
    out = []
    for demo in demos:
        demo = continuous_quaternions(demo)
        if rate is not None:
            demo = resample(demo, rate)
        out.append(continuous_quaternions(smooth(demo, window)))
    return out


#: The rate the paper segments at (Niekum et al. 2012, section IV), Hz.
PAPER_RATE = 10.0

#: A recording whose rate is above this (Hz) is resampled to :data:`PAPER_RATE` before
#: segmenting; a slower one keeps its rate (resampling it up would invent rows).
RESAMPLE_ABOVE = 1.5 * PAPER_RATE


def decide_preprocessing(demos: Sequence[Demonstration]) -> dict[str, Any]:
    """How ``demoskill.learn(preprocess="auto")`` prepares ``demos``, decided per recording
    from its rate.

    An AR skill is a relation between consecutive rows, so its dynamics change with the rate a
    recording was made at and with how smooth it is. Every recording is therefore given the
    same treatment in time units: a recording faster than :data:`RESAMPLE_ABOVE` is resampled
    to the paper's 10 Hz, a slower one keeps its rate (resampling it up would invent rows), and
    all are smoothed with the same :data:`DEFAULT_SMOOTHING_WINDOW` (seconds). A motion recorded
    at 10 Hz and the same motion recorded at 100 Hz then reach the sampler as the same rows (the
    10 Hz grid is part of the 100 Hz one); before, only the faster one was smoothed, and the two
    segmented differently (``docs/segmentation.md``, "Rate and units"). The window is a whole,
    odd number of samples (:func:`smooth`): 5 at 10 Hz, also 5 at 12 Hz (0.42 s), and at 3 or
    fewer below 10 Hz the quadratic filter leaves the recording as it is.

    Returns
    -------
    dict
        ``{"resample": [bool per demo], "rates_hz": [recorded rate per demo], "window_s":
        smoothing window, "reason": str}``.
    """
    rates = [float(d.rate) if d.n_steps > 1 else PAPER_RATE for d in demos]
    resample = [r > RESAMPLE_ABOVE for r in rates]
    window = DEFAULT_SMOOTHING_WINDOW
    median = float(np.median(rates)) if rates else PAPER_RATE
    fast = [r for r, f in zip(rates, resample, strict=True) if f]
    slow = [r for r, f in zip(rates, resample, strict=True) if not f]
    smoothed = f"smoothed ({window:g} s window)"
    if not slow:
        reason = (
            f"recorded at {median:.4g} Hz (median), above {RESAMPLE_ABOVE:g} Hz: resampled to "
            f"{PAPER_RATE:g} Hz and {smoothed}"
        )
    elif not fast:
        reason = (
            f"recorded at {median:.4g} Hz (median), at most {RESAMPLE_ABOVE:g} Hz: kept at that "
            f"rate and {smoothed}, as at every rate"
        )
    else:
        reason = (
            f"{len(fast)} of {len(rates)} recordings above {RESAMPLE_ABOVE:g} Hz "
            f"({min(fast):.4g}-{max(fast):.4g} Hz) resampled to {PAPER_RATE:g} Hz, {len(slow)} "
            f"kept at their rate ({min(slow):.4g}-{max(slow):.4g} Hz); all {smoothed}"
        )
    return {"resample": resample, "rates_hz": rates, "window_s": window, "reason": reason}


def preprocess_auto(
    demos: Sequence[Demonstration], decision: dict[str, Any] | None = None
) -> list[Demonstration]:
    """The preprocessing :func:`decide_preprocessing` decides (``decision``, default: decided
    from ``demos``): each recording faster than :data:`RESAMPLE_ABOVE` through
    :func:`preprocess_paper` at 10 Hz, each other one smoothed the same way at its own rate.
    Returns a new list."""
    decision = decide_preprocessing(demos) if decision is None else decision
    window = float(decision["window_s"])
    return [
        preprocess_paper(demo, PAPER_RATE if resample else None, window)[0]
        for demo, resample in zip(demos, decision["resample"], strict=True)
    ]


# -- forward kinematics ----------------------------------------------------------------------
class ForwardKinematics(Protocol):
    """What :func:`cartesian_from_joints` needs from a robot model.

    Optional attributes it uses when present (a :class:`~demoskill.robot.model.RobotModel`
    has them all): ``joint_names`` (joints are then matched to the recording by name),
    ``for_recording(names)`` (the model with the joints a recording lacks held fixed),
    ``forward_many(q)`` (rows at once) and ``unwrap(q)`` (continuous joints unwrapped).
    """

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position (3,) in metres and orientation (4,) x y z w for joints q."""
        ...


def _recorded_joints(
    demo: Demonstration, kinematics: Any, gripper_channel: str | None, joint_channels: Any
) -> tuple[np.ndarray, tuple[str, ...]]:
    """The joint rows and their names: ``demo.joints``, or the channels ``joint_channels``
    (default: the model's joints if all are channels, else every channel but the gripper)."""
    if demo.joints is not None and joint_channels is None:
        return np.asarray(demo.joints), tuple(demo.joint_names or ())
    if joint_channels is None:
        model_names = tuple(getattr(kinematics, "joint_names", ()) or ())
        if model_names and all(n in demo.channels for n in model_names):
            joint_channels = list(model_names)
        else:
            joint_channels = [c for c in demo.channels if c != gripper_channel]
    return demo.select(joint_channels), tuple(joint_channels)


def _match_model_joints(
    demo: Demonstration, kinematics: Any, q_all: np.ndarray, names: tuple[str, ...]
) -> tuple[Any, np.ndarray, tuple[str, ...]]:
    """The model's joint columns of ``q_all``, by name when the model names its joints."""
    if hasattr(kinematics, "for_recording"):
        kinematics = kinematics.for_recording(names)
    model_names = tuple(getattr(kinematics, "joint_names", ()) or ())
    if not model_names or model_names == names:
        return kinematics, q_all, names
    if all(n in names for n in model_names):
        return kinematics, q_all[:, [names.index(n) for n in model_names]], model_names
    if len(model_names) == len(names) and not hasattr(kinematics, "for_recording"):
        return kinematics, q_all, names  # a model with generic names (joint1 ...): by position
    missing = [n for n in model_names if n not in names]
    raise InvalidDemonstrationError(
        f"demonstration {demo.name!r} has no joint {missing[0]!r} of the robot model (model "
        f"joints: {' '.join(model_names)}; recorded: {' '.join(names) or 'none'})"
    )


def cartesian_from_joints(
    demo: Demonstration,
    kinematics: ForwardKinematics,
    gripper_channel: str | None = "gripper",
    joint_channels: Sequence[str] | None = None,
) -> Demonstration:
    """Turn a joint-space demonstration into ``x y z qx qy qz qw [gripper]``.

    Parameters
    ----------
    demo : Demonstration
        Joint angles in ``demo.joints`` (a recording's raw joint trajectory), or in channels.
    kinematics : ForwardKinematics
        ``forward(q) -> (position (3,), quaternion x y z w (4,))``, e.g. a
        :class:`~demoskill.robot.model.RobotModel`. A model that names its joints takes them
        from the recording by name, whatever the recorded order; joints of its chain that the
        recording lacks are held at the model's neutral (``RobotModel.for_recording``), and
        the recording's other joints are ignored.
    gripper_channel : str or None
        The channel copied as the gripper column (``None``: no gripper column).
    joint_channels : sequence of str, optional
        Channels holding the joint angles when ``demo.joints`` is not used (default: the
        model's joint names if they are all channels, else every channel but the gripper).

    Returns
    -------
    Demonstration
        Channels ``x y z qx qy qz qw [gripper]``, quaternions sign-continuous, in the model's
        base frame. ``joints`` keeps the joint trajectory the poses came from (the model's
        joints in its order, continuous joints unwrapped with :func:`numpy.unwrap`);
        ``metadata["robot"]`` says which model, end effector, base, joints and held joints.
    """
    q_all, names = _recorded_joints(demo, kinematics, gripper_channel, joint_channels)
    kinematics, q_all, names = _match_model_joints(demo, kinematics, q_all, names)
    if hasattr(kinematics, "unwrap"):
        q_all = kinematics.unwrap(q_all)
    if hasattr(kinematics, "forward_many") and hasattr(kinematics, "for_recording"):
        positions, quaternions = kinematics.forward_many(q_all)  # a RobotModel: checked output
        rows = np.column_stack([positions, quaternions])
    else:
        rows = np.empty((demo.n_steps, 7))
        for t, q in enumerate(q_all):
            rows[t] = _forward_row(kinematics, np.array(q), t, demo.name)
    rows[:, 3:] = make_quaternions_continuous(rows[:, 3:])
    channels = list(CARTESIAN_CHANNELS[:7])
    values = rows
    if gripper_channel is not None:
        values = np.column_stack([rows, demo.channel(gripper_channel)])
        channels.append(gripper_channel)
    metadata = dict(demo.metadata)
    if hasattr(kinematics, "for_recording"):
        metadata["robot"] = _robot_metadata(kinematics)
    return demo.replace(
        values=values,
        channels=tuple(channels),
        joints=q_all,
        joint_names=names,
        metadata=metadata,
    )


def _robot_metadata(robot: Any) -> dict[str, Any]:
    return {
        "model": str(getattr(robot, "path", "")),
        "ee": robot.ee,
        "base": robot.base,
        "joints": list(robot.joint_names),
        "continuous": [n for n, c in zip(robot.joint_names, robot.continuous, strict=True) if c],
        "held": {k: float(v) for k, v in robot.held.items()},
    }


def unwrap_continuous_joints(demo: Demonstration, robot: Any) -> Demonstration:
    """``demo`` with the robot's continuous joints unwrapped in time (:func:`numpy.unwrap`),
    in ``demo.joints`` and in channels of the same names, before segmentation and plotting.

    A continuous joint recorded wrapped into (-π, π] jumps by 2π when it crosses ±π; the
    segmenter would see that as a motion. Joints with limits are left as they are.
    """
    continuous = {n for n, c in zip(robot.joint_names, robot.continuous, strict=True) if bool(c)}
    if not continuous:
        return demo
    changes: dict[str, Any] = {}
    columns = [j for j, c in enumerate(demo.channels) if c in continuous]
    if columns:
        values = np.array(demo.values, copy=True)
        values[:, columns] = np.unwrap(values[:, columns], axis=0)
        changes["values"] = values
    if demo.joints is not None:
        columns = [j for j, n in enumerate(demo.joint_names or ()) if n in continuous]
        if columns:
            joints = np.array(demo.joints, copy=True)
            joints[:, columns] = np.unwrap(joints[:, columns], axis=0)
            changes["joints"] = joints
    return demo.replace(**changes) if changes else demo


def _forward_row(kinematics: ForwardKinematics, q: np.ndarray, row: int, name: str) -> np.ndarray:
    position, quaternion = kinematics.forward(q)
    position = np.asarray(position, dtype=float).reshape(-1)
    quaternion = np.asarray(quaternion, dtype=float).reshape(-1)
    if position.shape != (3,) or quaternion.shape != (4,):
        raise DemoskillError(
            f"kinematics.forward must return position (3,) and quaternion (4,); got "
            f"{position.shape} and {quaternion.shape} at row {row} of {name!r}"
        )
    norm = float(np.linalg.norm(quaternion))
    if not np.all(np.isfinite(position)) or abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise DemoskillError(
            f"kinematics.forward gave a non-finite position or a non-unit quaternion "
            f"(norm {norm:.6g}) at row {row} of {name!r}"
        )
    return np.concatenate([position, quaternion / norm])
