"""Known skills from a skill library as the first ``n_known`` features of the BP-AR-HMM.

Niekum et al. (2012), section V-B: a new demonstration is segmented *with* the skills of a
library, so that known motion is recognised as a known skill and only genuinely new motion gets
new skills. Library skill ``k`` enters every chain as feature ``k < n_known``:

- *Dynamics.* Its :math:`\\theta_k = (A_k, \\Sigma_k)` is drawn each sweep from the MNIW posterior
  given the library's stored sufficient statistics plus those of the new steps assigned to it,

  .. math::

      \\theta_k \\sim p(\\theta \\mid S^{\\text{lib}}_k + S^{\\text{new}}_k),

  so one sweep costs in the number of library skills, never in the raw data that built them.
- *Ownership prior.* The library's demonstrations are the first :math:`N_\\text{lib}` customers
  of the Indian buffet process; library skill ``k`` was taken by :math:`m_k` of them (the
  number of library demonstrations with a segment of it). A new demonstration ``i`` owns it
  with the IBP predictive probability

  .. math::

      p(f_{ik} = 1 \\mid F_{-i}) = \\frac{m_k + m^{\\text{new}}_{-i,k}}
      {N_\\text{lib} + N + c - 1},

  with :math:`m^{\\text{new}}_{-i,k}` the other new demonstrations owning it. Since
  :math:`m_k \\le N_\\text{lib}` this is in (0, 1): a known skill can always be switched on and
  off. The flips are Metropolis-Hastings with the mode sequence marginalised, exactly like the
  shared-feature flips of :mod:`demoskill.segment.features`.
- *Fixed otherwise.* Births, deaths and split-merge never create, remove, split or merge a known
  skill; the hyperparameters ``gamma`` and ``c`` are updated from the new skills only (the IBP
  over the non-library columns), and new skills are born with the usual rate
  :math:`\\gamma c / (c + N - 1)` of the new demonstrations. This is a documented approximation
  of a joint IBP over library and new demonstrations.

Initialisation: the known skills' :math:`\\theta` from their library posterior; a
demonstration starts owning the known skills that explain at least :data:`MIN_INIT_STEPS` of
its steps better than the others and than one broad new skill (the posterior of the whole
demonstration), which it keeps only when no known skill qualifies; its modes are drawn by FFBS
from that state. New motion then gets new skills through births and splits. Starting from a
broad new skill instead lets it keep segments a known skill explains better (the FFBS and
flips compare likelihoods at a fitted :math:`\\theta`, without the new skill's Occam factor).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from demoskill.exceptions import SegmentationError
from demoskill.segment import forward, kernels
from demoskill.segment.framed import skill_log_likelihoods
from demoskill.segment.modes import sample_modes
from demoskill.segment.params import draw_theta, refresh_eta, update_parameters
from demoskill.segment.result import compact_labels, padded_modes
from demoskill.segment.state import ChainState, compute_stats

if TYPE_CHECKING:
    from demoskill.segment.ardata import ARData
    from demoskill.segment.sampler import SamplerSettings

#: A known skill is switched on at the start when it is the best-fitting skill of at least this
#: many steps of the demonstration (or 1% of them, whichever is more).
MIN_INIT_STEPS = 3


@dataclass(frozen=True, eq=False)
class KnownSkills:
    """The library skills a chain uses as fixed leading features.

    Attributes
    ----------
    ids : ndarray of int, shape (K,)
        Library skill ids, in feature order.
    Sxx, Syx, Syy : ndarray, shapes (K, D r, D r), (K, D, D r), (K, D, D)
        Stored data sums of every skill (no prior terms), in the library's normalised
        coordinates.
    n : ndarray, shape (K,)
        Steps summed per skill.
    demo_counts : ndarray of int, shape (K,)
        ``m_k``: library demonstrations that used skill ``k`` (at least 1).
    n_library_demos : int
        ``N_lib``: demonstrations in the library (at least ``max(m_k)``).
    channels : tuple of str
        The channels (names and order) new demonstrations must have; empty: not checked.
    order : int
        AR order of the skills.
    normalizer : DifferenceNormalizer, TabletopNormalizer or None
        The library's normalisation, applied to new demonstrations (never refitted); a
        :class:`~demoskill.segment.tabletop.TabletopNormalizer` for a library in the tabletop
        view, whose statistics have the view's dimensions.
    frames : ndarray of int, shape (K,), optional
        With reference frames (:mod:`demoskill.segment.framed`): each skill's frame, an index
        into ``frame_names``; the statistics are then those of the library's data seen from
        that frame, with an intercept. ``None`` for the plain model.
    frame_names : tuple of str
        The candidate frames (empty for the plain model).
    library_demos : tuple of Demonstration
        The library's task demonstrations (with their scenes), from which
        :func:`framed_known_skills` rebuilds the statistics in every frame; empty: not kept.
    library_labels : tuple of ndarray of int
        Per library demonstration, the library skill id of every row (``-1``: no skill).
    """

    ids: np.ndarray
    Sxx: np.ndarray
    Syx: np.ndarray
    Syy: np.ndarray
    n: np.ndarray
    demo_counts: np.ndarray
    n_library_demos: int
    channels: tuple[str, ...] = ()
    order: int = 1
    normalizer: Any = None
    frames: np.ndarray | None = None
    frame_names: tuple[str, ...] = ()
    library_demos: tuple[Any, ...] = ()
    library_labels: tuple[np.ndarray, ...] = ()

    def __post_init__(self) -> None:
        K = len(self.ids)
        shapes = {a.shape[0] for a in (self.Sxx, self.Syx, self.Syy, self.n, self.demo_counts)}
        if shapes != {K}:
            raise SegmentationError(f"known skills: arrays disagree on the number of skills {K}")
        if K and (np.min(self.demo_counts) < 1 or self.n_library_demos < np.max(self.demo_counts)):
            raise SegmentationError(
                "known skills: every demo count m_k must be in 1..n_library_demos"
            )

    @property
    def n_skills(self) -> int:
        return len(self.ids)

    @property
    def n_dims(self) -> int:
        return int(self.Syx.shape[1])

    @property
    def n_regressors(self) -> int:
        return int(self.Syx.shape[2])

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready summary (ids and counts; the statistics stay in the library)."""
        out = {
            "ids": [int(k) for k in self.ids],
            "steps": [int(v) for v in self.n],
            "demo_counts": [int(v) for v in self.demo_counts],
            "n_library_demos": int(self.n_library_demos),
        }
        if self.frames is not None:
            out["frames"] = [self.frame_names[int(f)] for f in self.frames]
        return out


def framed_known_skills(
    known: KnownSkills, names: Sequence[str], order: int, prior: Any
) -> KnownSkills:
    """``known`` with reference frames, rebuilt from the library's demonstrations.

    Every library demonstration (``known.library_demos``) is seen from the candidate frames of
    its own scene (:func:`~demoskill.segment.framed.frame_transforms` with the objects
    ``names``, in the library's normalised coordinates), and each library skill's rows
    (``known.library_labels``, library ids) are summed in every frame, with an intercept. A
    skill keeps the frame in which its library data are most probable,
    :math:`\\arg\\max_f p(Y^{(f)}_k)` under ``prior`` (the frame Gibbs step's conditional,
    at its mode), and the statistics seen from it. The counts ``m_k`` and ``N_lib`` are
    ``known``'s.

    Raises
    ------
    SegmentationError
        ``known`` does not carry the library's demonstrations.
    """
    import dataclasses

    from demoskill.segment.framed import frame_log_marginals, frame_transforms, framed_ar_data

    if not known.library_demos or len(known.library_demos) != len(known.library_labels):
        raise SegmentationError(
            "known skills with reference frames need the library's demonstrations and their "
            "labels (SkillLibrary.known_skills() provides them)"
        )
    index = {int(k): j for j, k in enumerate(known.ids)}
    K = known.n_skills
    demos = list(known.library_demos)
    arrays = [_normalized(known, d) for d in demos]
    frame_names, origins, rotations = frame_transforms(demos, names, known.normalizer)
    data = framed_ar_data(arrays, order, origins, frame_names, rotations)
    z = np.concatenate(
        [
            np.array([index.get(int(v), -1) for v in labels[order:]], dtype=np.int64)
            for labels in known.library_labels
        ]
    )
    per_frame = [
        kernels.accumulate_stats(data.view(f).design, z, K, data.n_dims)
        for f in range(data.n_frames)
    ]
    totals = tuple(np.stack([s[j] for s in per_frame]) for j in range(4))
    frames = np.argmax(frame_log_marginals(totals, prior), axis=0).astype(np.int64)
    cols = np.arange(K)
    Sxx, Syx, Syy, n = (t[frames, cols] for t in totals)
    return dataclasses.replace(
        known, Sxx=Sxx, Syx=Syx, Syy=Syy, n=n, frames=frames, frame_names=tuple(frame_names)
    )


def _normalized(known: KnownSkills, demo: Any) -> np.ndarray:
    values = np.asarray(demo.values, dtype=np.float64)
    return values if known.normalizer is None else known.normalizer.transform(values)


def library_frame_names(known: KnownSkills, demos: Sequence[Any]) -> list[str]:
    """Objects in the scene of every library demonstration and every new one (else none)."""
    from demoskill.segment.framed import common_objects

    if not known.library_demos:
        return []
    return common_objects([*known.library_demos, *demos])


def library_demo_arrays(known: KnownSkills) -> list[np.ndarray]:
    """The library's demonstrations in its normalised coordinates."""
    return [_normalized(known, d) for d in known.library_demos]


# -- the moves ----------------------------------------------------------------------------------
def sample_known_features(
    state: ChainState,
    data: ARData,
    settings: SamplerSettings,
    rng: np.random.Generator,
    log_lik: np.ndarray,
) -> None:
    """One MH flip of every (new demo, known skill) with the IBP prior of the module docstring.

    The acceptance ratio of switching ``f_ik`` from 0 to 1 is
    :math:`\\frac{p}{1-p}\\,\\frac{p(y^{(i)} | F')}{p(y^{(i)} | F)}` (z marginalised); a demo never
    loses its last skill.
    """
    known = settings.known
    F = state.features
    N = state.n_demos
    denom = known.n_library_demos + N + state.c - 1.0
    lik, shift = forward.scaled_likelihoods(log_lik)
    no_messages = np.empty((0, 0))
    dur = int(settings.min_duration)
    for i in rng.permutation(N):
        sl = data.demo_slice(i)
        rows, lik_i, shift_i = log_lik[sl], lik[sl], shift[sl]
        eta = state.eta[i]
        ll = forward.forward_scaled(
            lik_i, shift_i, rows, eta, state.active(i).astype(np.int64), no_messages, dur
        )
        for k in rng.permutation(state.n_known):
            owned = bool(F[i, k])
            if owned and F[i].sum() == 1:
                continue
            m = float(known.demo_counts[k] + F[:, k].sum() - F[i, k])
            log_odds = float(np.log(m) - np.log(denom - m))
            F[i, k] = not owned
            ll_new = forward.forward_scaled(
                lik_i, shift_i, rows, eta, np.flatnonzero(F[i]), no_messages, dur
            )
            log_a = (-log_odds if owned else log_odds) + ll_new - ll
            if log_a >= 0 or rng.random() < np.exp(log_a):
                ll = ll_new
            else:
                F[i, k] = owned


# -- the initial state --------------------------------------------------------------------------
def init_known_state(
    data: ARData, settings: SamplerSettings, rng: np.random.Generator
) -> ChainState:
    """The starting state of a chain with known skills (see the module docstring)."""
    known = settings.known
    Kn, N = known.n_skills, data.n_demos
    D, Dr = settings.prior.n_dims, settings.prior.n_regressors
    if (known.n_dims, known.n_regressors) != (D, Dr):
        raise SegmentationError(
            f"the library's skills have D = {known.n_dims}, D r = {known.n_regressors}; the "
            f"data have D = {D}, D r = {Dr}"
        )
    if (data.n_frames > 1) != (known.frames is not None):
        raise SegmentationError(
            "the library's skills and the data disagree on reference frames (both or neither)"
        )
    pa = settings.prior.arrays
    K = Kn + N
    A, Sigma = np.zeros((K, D, Dr)), np.tile(np.eye(D), (K, 1, 1))
    for k in range(Kn):
        A[k], Sigma[k], _ = draw_theta(
            pa, (known.Sxx[k], known.Syx[k], known.Syy[k], float(known.n[k])), rng
        )
    for i in range(N):
        z = np.zeros(int(data.lengths[i]), dtype=np.int64)
        whole = kernels.accumulate_stats(data.design[data.demo_slice(i)], z, 1, D)
        A[Kn + i], Sigma[Kn + i], _ = draw_theta(pa, tuple(s[0] for s in whole), rng)
    frames = np.zeros(K, dtype=np.int64)
    if known.frames is not None:
        frames[:Kn] = known.frames
    features = np.zeros((N, K), dtype=bool)
    features[np.arange(N), Kn + np.arange(N)] = True
    state = ChainState(
        features=features,
        modes=[np.full(int(T), Kn + i, dtype=np.int64) for i, T in enumerate(data.lengths)],
        A=A,
        Sigma=Sigma,
        eta=[np.ones((K, K)) for _ in range(N)],
        gamma=float(settings.gamma),
        alpha=float(settings.alpha),
        kappa=float(settings.kappa),
        c=float(settings.c),
        n_known=Kn,
        frames=frames,
    )
    refresh_eta(state, rng)
    log_lik = skill_log_likelihoods(state, data)
    for i in range(N):
        candidates = _initial_known(log_lik[data.demo_slice(i)], Kn)
        state.features[i, :Kn] = candidates
        state.features[i, Kn + i] = not candidates.any()  # broad skill only if none fits
    keep = state.features.any(axis=0)
    keep[:Kn] = True
    state.keep_skills(keep)
    sample_modes(state, data, rng, log_lik[:, keep], min_duration=settings.min_duration)
    state.stats = compute_stats(state, data)  # each skill in its own frame
    update_parameters(state, settings, rng, theta=False, hyper=False)
    refresh_eta(state, rng)
    return state


def _initial_known(rows: np.ndarray, n_known: int) -> np.ndarray:
    """Known skills that are the best-fitting skill of enough steps of one demo."""
    best = np.argmax(rows, axis=1)
    counts = np.bincount(best, minlength=rows.shape[1])[:n_known]
    return counts >= max(MIN_INIT_STEPS, int(0.01 * rows.shape[0]))


# -- labels -------------------------------------------------------------------------------------
def labels_and_known(
    modes: Sequence[np.ndarray], n_rows: Sequence[int], ids: np.ndarray
) -> tuple[list[np.ndarray], dict[int, int]]:
    """Compact labels (by first appearance, as :func:`estimator.labels_from_modes`) and the
    map ``label -> library id`` of the labels that are known skills."""
    out, mapping = compact_labels(padded_modes(modes, n_rows))
    known = {label: int(ids[k]) for k, label in mapping.items() if k < len(ids)}
    return out, known


# -- inputs -------------------------------------------------------------------------------------
def library_arrays(known: KnownSkills, demos: Sequence[Any], order: int) -> list[np.ndarray]:
    """The new demonstrations in the known skills' (the library's) normalised coordinates.

    Raises
    ------
    SegmentationError
        There are no known skills, a demonstration is not a :class:`Demonstration`, its
        channels are not the library's (names and order), or the AR order differs from the
        skills'.
    """
    from demoskill.demo import Demonstration

    if known.n_skills == 0:
        raise SegmentationError("the library has no skills to segment with")
    if int(order) != known.order:
        raise SegmentationError(
            f"the library's skills are VAR({known.order}); the segmenter has AR order {order}"
        )
    arrays = []
    for i, demo in enumerate(demos):
        if not isinstance(demo, Demonstration):
            raise SegmentationError(
                f"demos[{i}]: segmenting with a library needs Demonstration objects (with "
                f"channel names); got {type(demo).__name__}"
            )
        if known.channels and tuple(demo.channels) != tuple(known.channels):
            raise SegmentationError(
                f"demos[{i}] ({demo.name or 'unnamed'}) has channels ({' '.join(demo.channels)}); "
                f"the library has ({' '.join(known.channels)}) in that order"
            )
        values = np.asarray(demo.values, dtype=np.float64)
        arrays.append(values if known.normalizer is None else known.normalizer.transform(values))
    return arrays
