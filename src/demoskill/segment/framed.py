"""Skills with a latent reference frame: the same skill wherever the objects are.

An AR skill of positions is a direction of motion: reaching for a block on the left and one on
the right are two different dynamics, so demonstrations in different arrangements of the
objects share few skills. Here every skill ``k`` also has a reference frame ``f_k``, one of the
robot's frame and frames attached to the objects of each demonstration's scene
(:func:`frame_transforms`), and its dynamics act on the position seen from that frame, with an
intercept:

.. math::

    T_{f_k, i}(y_t) = A_k \\begin{bmatrix} T_{f_k, i}(y_{t-1}) \\\\ 1 \\end{bmatrix} + e_t,
    \\qquad e_t \\sim N(0, \\Sigma_k), \\qquad f_k \\sim \\text{Uniform}\\{0, \\dots, F-1\\},

with :math:`T_{f, i}(y) = R_{f, i} (y - p_{f, i})` the rigid map of frame ``f`` in
demonstration ``i`` (identity for the robot frame ``f = 0``; it moves the position channels
only; order ``r`` stacks ``r`` lags). With :math:`A_k = [\\tilde A_k, b_k]` the skill converges
to a point fixed in its frame, reached from wherever the demonstration is: what a reach, a
grasp or a return home is. :math:`|\\det R| = 1`, so the densities of the data seen from
different frames compare. Given the frame the model is the BP-AR-HMM of the data seen from it
(:meth:`ARData.view`), so every conjugate update stays as it is; this module adds

- the data in every frame (:func:`framed_ar_data`),
- the likelihood matrix and the statistics with each skill in its own frame
  (:func:`skill_log_likelihoods`, :func:`own_frame_stats`),
- the Gibbs update of the frames with :math:`\\theta` integrated out (:func:`sample_frames`):
  :math:`p(f_k = f \\mid z, y) \\propto p(Y^{(f)}_k \\mid X^{(f)}_k)`, the MNIW marginal
  likelihood of the skill's steps seen from frame ``f``; the sweep's :math:`\\theta` move then
  draws :math:`\\theta_k` given that frame, so the pair is one blocked Gibbs step;
- the frame-collapsed score of a skill, :math:`\\log \\sum_f p(f)\\, p(Y^{(f)}_k \\mid
  X^{(f)}_k)` (:func:`collapsed_log_marginals`), which picks the best chain.

Births draw a frame uniformly (the prior, so it cancels in the Hastings ratio) and their
:math:`\\theta` in that frame; a split keeps the frame of the skill it splits and a merge
joins two skills of one frame only (:mod:`demoskill.segment.splitmerge`); the frame prior
:math:`1/F` of the added or removed skill enters their acceptance ratios. Verified by exact
enumeration (``tests/segment/test_framed_exact.py``) and Geweke's test
(``tests/segment/test_framed_geweke.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.special import logsumexp

from demoskill.exceptions import SegmentationError
from demoskill.segment import kernels
from demoskill.segment.ardata import ARData, make_ar_data
from demoskill.segment.state import ChainState, compute_stats

if TYPE_CHECKING:
    from demoskill.segment.mniw import MNIWPrior
    from demoskill.segment.sampler import SamplerSettings

Stats = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]

#: Name of frame 0, the frame the demonstrations are recorded in (the robot's; the same name
#: as :data:`demoskill.frames.ROBOT_FRAME`).
ROBOT_FRAME = "robot"


# -- the candidate frames of a set of demonstrations -------------------------------------------
def common_objects(demos: Sequence[Any]) -> list[str]:
    """Objects (sorted names) in every demonstration's scene, if all are demonstrations with
    ``x y z`` channels; else none."""
    from demoskill.demo import POSITION_CHANNELS, Demonstration

    if not demos or not all(isinstance(d, Demonstration) for d in demos):
        return []
    if not all(all(c in d.channels for c in POSITION_CHANNELS) for d in demos):
        return []
    names = set(demos[0].scene.objects)
    for d in demos[1:]:
        names &= set(d.scene.objects)
    return sorted(n for n in names if n != ROBOT_FRAME)


def frame_transforms(
    demos: Sequence[Any], names: Sequence[str], normalizer: Any = None
) -> tuple[list[str], np.ndarray, np.ndarray]:
    """The candidate frames of ``demos``: names, origins ``(F, N, D)``, rotations ``(F, N, D, D)``.

    Frame 0 is the robot's (the recording frame, identity). For each object ``o`` of
    ``names`` two frames follow, both turned about the vertical axis so that their ``x``
    axis points horizontally from where the demonstration starts (its first ``x y z``) to
    the object: ``o`` itself, centred on the object, and ``start>o``, centred on the start.
    Seen from them, a reach for the object, the return from it and the moves above it are the
    same motion along ``x`` in every arrangement of the scene; only its length differs.
    (When the object is straight above or below the start the frame is not turned.)

    Origins and rotations act on the segmenter's (normalised) coordinates: with ``S`` the
    normaliser's scales of the ``x y z`` channels, a point ``y`` is mapped to
    ``S^-1 R S (y - p)``, the normalised image of the rigid motion ``R (y_raw - p_raw)``; its
    determinant is 1, so likelihoods in different frames compare. Other channels are not
    moved. Object orientations are not used.
    """
    from demoskill.demo import POSITION_CHANNELS

    D = demos[0].n_dims
    N = len(demos)
    F = 1 + 2 * len(names)
    origins = np.zeros((F, N, D))
    rotations = np.tile(np.eye(D), (F, N, 1, 1))
    frame_names = [ROBOT_FRAME]
    for name in names:
        frame_names += [name, f"start>{name}"]
    for i, demo in enumerate(demos):
        cols = demo.channel_index(POSITION_CHANNELS)
        scale = np.ones(3) if normalizer is None else normalizer.scale_[cols]
        mean = np.zeros(3) if normalizer is None else normalizer.mean_[cols]
        start = np.asarray(demo.values[0, cols], dtype=float)
        for j, name in enumerate(names):
            target = np.asarray(demo.scene.position(name), dtype=float)
            turn = _heading_rotation(target - start)
            block = turn * scale[None, :] / scale[:, None]  # S^-1 R S
            for f, origin in ((1 + 2 * j, target), (2 + 2 * j, start)):
                origins[f, i, cols] = origin / scale - mean
                rotations[f, i][np.ix_(cols, cols)] = block
    return frame_names, origins, rotations


def _heading_rotation(direction: np.ndarray) -> np.ndarray:
    """The rotation about ``z`` taking the horizontal part of ``direction`` to ``+x``."""
    xy = np.asarray(direction[:2], dtype=float)
    norm = float(np.hypot(*xy))
    if norm <= 1e-9:
        return np.eye(3)
    c, s = xy / norm
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def framed_ar_data(
    arrays: Sequence[np.ndarray],
    order: int,
    origins: np.ndarray,
    names: Sequence[str],
    rotations: np.ndarray | None = None,
) -> ARData:
    """:class:`ARData` with an intercept, seen from every candidate frame.

    Parameters
    ----------
    arrays : sequence of (T_i, D) arrays
    order : int
    origins : ndarray, shape (F, N, D)
        Origin of frame ``f`` in demonstration ``i`` in the arrays' coordinates (zero on
        channels that are not positions). Frame 0 must be the recording frame (origin 0).
    names : sequence of str
        ``F`` frame names.
    rotations : ndarray, shape (F, N, D, D), optional
        Volume-preserving linear maps applied after the shift, ``R (y - p)``; default the
        identity. Frame 0's must be the identity.

    Raises
    ------
    SegmentationError
        Shapes that disagree, or a frame 0 that is not the recording frame.
    """
    origins = np.asarray(origins, dtype=float)
    N = len(arrays)
    F = len(names)
    if origins.ndim != 3 or origins.shape[:2] != (F, N):
        raise SegmentationError(
            f"frame origins must have shape (F={F}, N={N}, D); got {origins.shape}"
        )
    if rotations is not None:
        rotations = np.asarray(rotations, dtype=float)
        D = origins.shape[2]
        if rotations.shape != (F, N, D, D):
            raise SegmentationError(
                f"frame rotations must have shape ({F}, {N}, {D}, {D}); got {rotations.shape}"
            )
        dets = np.abs(np.linalg.det(rotations))
        if not np.allclose(dets, 1.0, atol=1e-9) or not np.allclose(rotations[0], np.eye(D)):
            raise SegmentationError(
                "frame rotations must have determinant +-1, and frame 0's must be the identity"
            )
    if np.any(origins[0] != 0.0):
        raise SegmentationError("frame 0 must be the recording frame (origin 0)")
    views = []
    for f in range(F):
        moved = [np.asarray(a, dtype=float) - origins[f, i] for i, a in enumerate(arrays)]
        if rotations is not None and f > 0:
            moved = [x @ rotations[f, i].T for i, x in enumerate(moved)]
        views.append(make_ar_data(moved, order, intercept=True))
    base = views[0]
    return ARData(
        order=base.order,
        Ys=base.Ys,
        Xs=base.Xs,
        Y=base.Y,
        X=base.X,
        offsets=base.offsets,
        n_rows=base.n_rows,
        design=base.design,
        intercept=True,
        shifted=tuple(views[1:]),
        frame_names=tuple(str(n) for n in names),
    )


# -- likelihoods and statistics with each skill in its own frame -------------------------------
def skill_log_likelihoods(state: ChainState, data: ARData) -> np.ndarray:
    """``(n_steps, K)``: :math:`\\log N(y_t - p_{f_k}; A_k \\tilde x^{(f_k)}_t, \\Sigma_k)`."""
    if data.n_frames == 1:
        return kernels.ar_log_likelihoods(data.design, state.A, state.L_sigma)
    out = np.empty((data.Y.shape[0], state.n_skills))
    for f in range(data.n_frames):
        cols = np.flatnonzero(state.frames == f)
        if cols.size:
            view = data.view(f)
            out[:, cols] = kernels.ar_log_likelihoods(
                view.design, state.A[cols], state.L_sigma[cols]
            )
    return out


def stats_in_frames(state: ChainState, data: ARData) -> Stats:
    """Every skill's statistics seen from every frame: arrays with a leading ``F`` axis."""
    z = state.all_modes()
    per_frame = [
        kernels.accumulate_stats(data.view(f).design, z, state.n_skills, data.n_dims)
        for f in range(data.n_frames)
    ]
    return tuple(np.stack([s[j] for s in per_frame]) for j in range(4))  # type: ignore[return-value]


def own_frame_stats(state: ChainState, data: ARData) -> Stats:
    """Every skill's statistics in its own frame ``state.frames[k]``
    (:func:`~demoskill.segment.state.compute_stats`)."""
    return compute_stats(state, data)


# -- the frames' posterior ---------------------------------------------------------------------
def frame_log_marginals(stats: Stats, prior: MNIWPrior) -> np.ndarray:
    """``(F, K)``: the MNIW log marginal likelihood of each skill's steps in each frame."""
    from demoskill.segment.splitmerge import prior_constants

    consts = prior_constants(prior)
    Sxx, Syx, Syy, n = stats
    F, K = n.shape
    out = np.zeros((F, K))
    for f in range(F):
        for k in range(K):
            if n[f, k] > 0:
                out[f, k] = kernels.log_marginal(
                    Sxx[f, k], Syx[f, k], Syy[f, k], float(n[f, k]), *consts
                )
    return out


def collapsed_log_marginals(state: ChainState, data: ARData, prior: MNIWPrior) -> np.ndarray:
    """``(K,)``: :math:`\\log \\sum_f \\tfrac1F p(Y^{(f)}_k \\mid X^{(f)}_k)`, 0 for a skill with
    no steps."""
    stats = stats_in_frames(state, data)
    lml = frame_log_marginals(stats, prior)
    out = logsumexp(lml, axis=0) - np.log(data.n_frames)
    out[stats[3][0] <= 0] = 0.0
    return out


def sample_frames(
    state: ChainState, data: ARData, settings: SamplerSettings, rng: np.random.Generator
) -> None:
    """Gibbs draw of every new skill's frame given the modes, :math:`\\theta` integrated out.

    A skill without steps gets a frame from the uniform prior. ``state.stats`` are replaced by
    the statistics in the drawn frames (the :math:`\\theta` move that follows uses them).
    """
    if data.n_frames == 1:
        return
    stats = stats_in_frames(state, data)
    lml = frame_log_marginals(stats, settings.prior)
    F = data.n_frames
    for k in range(state.n_known, state.n_skills):
        if stats[3][0, k] <= 0:
            state.frames[k] = int(rng.integers(F))
            continue
        p = np.exp(lml[:, k] - lml[:, k].max())
        cdf = np.cumsum(p / p.sum())
        state.frames[k] = min(int(np.searchsorted(cdf, rng.random(), "right")), F - 1)
    K = state.n_skills
    idx = state.frames
    state.stats = tuple(s[idx, np.arange(K)] for s in stats)  # type: ignore[assignment]
    state.theta_version += 1
    state.cache.clear()


def frame_names_of_skills(state: ChainState, data: ARData) -> list[str | None]:
    """The name of every skill's frame (``None`` for all without frames)."""
    if not data.frame_names:
        return [None] * state.n_skills
    return [data.frame_names[int(f)] for f in state.frames]
