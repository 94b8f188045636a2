"""The state of one BP-AR-HMM Markov chain and the operations that keep it consistent.

Skills are the columns ``0..K-1`` of ``features``; every per-skill array (``A``, ``Sigma``,
the Cholesky factors, the sufficient statistics, the rows and columns of each ``eta[i]``)
follows the same column order. Adding a skill appends a column; removing skills compacts all
of them and relabels the mode sequences.

Transition weights: ``eta[i]`` is a ``(K, K)`` array of the unnormalised weights
:math:`\\eta^{(i)}_{jk}` of demo ``i`` for *every* skill. Only the block of the skills the
demo owns is used (row-normalised it is the transition matrix :math:`\\pi^{(i)}`); the other
entries are auxiliary draws from the prior :math:`\\text{Gamma}(\\alpha + \\kappa[j = k], 1)`,
refreshed at the start of every sweep (:func:`demoskill.segment.params.refresh_eta`), which the
feature flips use when they switch a skill on.

Known skills (a skill library, later): the first ``n_known`` columns may be held fixed by the
moves; today ``n_known`` is always 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from demoskill.exceptions import SegmentationError
from demoskill.segment import kernels

if TYPE_CHECKING:
    from demoskill.segment.ardata import ARData


@dataclass(eq=False)
class ChainState:
    """One chain's sample of everything the sampler tracks.

    Attributes
    ----------
    features : ndarray of bool, shape (N, K)
        ``F``; ``features[i, k]`` is true when demo ``i`` owns skill ``k``.
    modes : list of ndarray of int
        ``z^{(i)}``, one skill index per AR step of demo ``i`` (length ``T_i - r``).
    A : ndarray, shape (K, D, D r)
    Sigma : ndarray, shape (K, D, D)
    eta : list of ndarray, each (K, K)
        Transition weights per demo (see the module docstring).
    gamma, alpha, kappa, c : float
        IBP mass, transition concentration, sticky bias, IBP concentration.
    stats : tuple of ndarray
        ``(Sxx (K, Dr, Dr), Syx (K, D, Dr), Syy (K, D, D), n (K,))`` of the current ``modes``.
    L_sigma : ndarray, shape (K, D, D)
        Lower Cholesky factors of ``Sigma``.
    n_known : int
        Number of leading skills that are fixed (library skills); 0 for now.
    frames : ndarray of int, shape (K,)
        Each skill's reference frame, an index into the data's candidate frames
        (:mod:`demoskill.segment.framed`); all 0 without frames.
    noise_scales : ndarray, shape (N,), optional
        Per-demonstration noise scales :math:`s_i` (:mod:`demoskill.segment.noise`); ``None``
        for the plain model (every scale 1).
    theta_version : int
        Bumped whenever ``A``, ``Sigma`` or the skill set changes (keys the likelihood cache).
    """

    features: np.ndarray
    modes: list[np.ndarray]
    A: np.ndarray
    Sigma: np.ndarray
    eta: list[np.ndarray]
    gamma: float
    alpha: float
    kappa: float
    c: float
    stats: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] = field(default=None)  # type: ignore[assignment]
    L_sigma: np.ndarray = field(default=None)  # type: ignore[assignment]
    n_known: int = 0
    frames: np.ndarray = field(default=None)  # type: ignore[assignment]
    theta_version: int = 0
    noise_scales: np.ndarray | None = None
    cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        if self.L_sigma is None:
            self.L_sigma = np.linalg.cholesky(self.Sigma) if len(self.Sigma) else self.Sigma.copy()
        if self.frames is None:
            self.frames = np.zeros(self.features.shape[1], dtype=np.int64)

    # -- queries ---------------------------------------------------------------------------
    @property
    def n_skills(self) -> int:
        """``K+``, the number of skills owned by at least one demo."""
        return int(self.features.shape[1])

    @property
    def n_demos(self) -> int:
        return int(self.features.shape[0])

    def all_modes(self) -> np.ndarray:
        """Every demo's modes concatenated, ``int64`` (the kernels' type); a new array."""
        if not self.modes:
            return np.zeros(0, dtype=np.int64)
        return np.concatenate(self.modes).astype(np.int64, copy=False)

    def active(self, i: int) -> np.ndarray:
        """Indices of the skills demo ``i`` owns."""
        return np.flatnonzero(self.features[i])

    def copy(self) -> ChainState:
        return ChainState(
            features=self.features.copy(),
            modes=[z.copy() for z in self.modes],
            A=self.A.copy(),
            Sigma=self.Sigma.copy(),
            eta=[e.copy() for e in self.eta],
            gamma=self.gamma,
            alpha=self.alpha,
            kappa=self.kappa,
            c=self.c,
            stats=None if self.stats is None else tuple(s.copy() for s in self.stats),  # type: ignore[arg-type]
            L_sigma=self.L_sigma.copy(),
            n_known=self.n_known,
            frames=self.frames.copy(),
            theta_version=self.theta_version,
            noise_scales=None if self.noise_scales is None else self.noise_scales.copy(),
        )

    # -- edits -----------------------------------------------------------------------------
    def invalidate(self) -> None:
        """Call after editing ``A`` or ``Sigma`` in place (refreshes factors and caches)."""
        self.L_sigma = np.linalg.cholesky(self.Sigma) if len(self.Sigma) else self.Sigma.copy()
        self.theta_version += 1
        self.cache.clear()

    def set_theta(self, k: int, A: np.ndarray, Sigma: np.ndarray) -> None:
        self.A[k] = A
        self.Sigma[k] = Sigma
        self.L_sigma[k] = np.linalg.cholesky(Sigma)
        self.theta_version += 1

    def append_skill(
        self,
        owners: np.ndarray,
        A: np.ndarray,
        Sigma: np.ndarray,
        eta_prior: list[tuple[np.ndarray, np.ndarray, float]],
        frame: int = 0,
    ) -> int:
        """Append a skill owned by the demos in the boolean mask ``owners``.

        ``eta_prior[i] = (row, col, diag)``: the new weights of demo ``i`` from the new skill to
        the old ones (K,), from the old ones to it (K,), and its self-transition weight;
        ``frame`` its reference frame. Returns the new skill's index. The statistics get a
        zero entry.
        """
        K = self.n_skills
        self.theta_version += 1
        self.frames = np.append(self.frames, np.int64(frame))
        self.features = np.concatenate([self.features, owners.reshape(-1, 1)], axis=1)
        self.A = np.concatenate([self.A, A[None]], axis=0)
        self.Sigma = np.concatenate([self.Sigma, Sigma[None]], axis=0)
        self.L_sigma = np.concatenate([self.L_sigma, np.linalg.cholesky(Sigma)[None]], axis=0)
        for i, (row, col, diag) in enumerate(eta_prior):
            e = np.empty((K + 1, K + 1))
            e[:K, :K] = self.eta[i]
            e[K, :K] = row
            e[:K, K] = col
            e[K, K] = diag
            self.eta[i] = e
        if self.stats is not None:
            self.stats = tuple(
                np.concatenate([s, np.zeros((1, *s.shape[1:]))], axis=0) for s in self.stats
            )  # type: ignore[assignment]
        return K

    def keep_skills(self, keep: np.ndarray) -> None:
        """Drop the skills where the boolean mask ``keep`` is false; relabel ``modes``."""
        keep = np.asarray(keep, dtype=bool)
        if keep.all():
            return
        self.theta_version += 1
        new_index = np.cumsum(keep) - 1
        new_index[~keep] = -1
        # C order (a boolean column mask gives Fortran order): the kernels are compiled for it
        self.features = np.ascontiguousarray(self.features[:, keep])
        self.frames = self.frames[keep]
        self.A = self.A[keep]
        self.Sigma = self.Sigma[keep]
        self.L_sigma = self.L_sigma[keep]
        self.eta = [e[np.ix_(keep, keep)] for e in self.eta]
        self.modes = [new_index[z] for z in self.modes]
        if self.stats is not None:
            self.stats = tuple(s[keep] for s in self.stats)  # type: ignore[assignment]


def compute_stats(
    state: ChainState, data: ARData
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sufficient statistics of every skill from the concatenated modes, each skill's seen
    from its own reference frame ``state.frames[k]`` (:mod:`demoskill.segment.framed`)."""
    z = state.all_modes()
    K, D = state.n_skills, data.n_dims
    if data.n_frames == 1:
        return kernels.accumulate_stats(data.design, z, K, D)
    out = kernels.accumulate_stats(data.design, np.full_like(z, -1), K, D)
    for f in np.unique(state.frames):
        in_f = state.frames == f
        mask = np.where(in_f[z], z, -1).astype(np.int64)
        stats = kernels.accumulate_stats(data.view(int(f)).design, mask, K, D)
        for o, s in zip(out, stats, strict=True):
            o[in_f] = s[in_f]
    return out


def transition_counts(z: np.ndarray, active: np.ndarray, K: int, d: int = 1) -> np.ndarray | None:
    """``(K_i, K_i)`` counts of transitions ``j -> k`` in ``z`` among the ``active`` skills;
    with a minimum duration ``d`` the free transitions only, and ``None`` when a run but the
    last is shorter than ``d`` (:mod:`demoskill.segment.duration`).

    Raises
    ------
    SegmentationError
        ``z`` uses a skill that is not in ``active`` (or not in ``0..K-1``).
    """
    pos = np.full(K, -1, dtype=np.int64)
    pos[active] = np.arange(active.size)
    z = np.asarray(z)
    outside = (z < 0) | (z >= K)
    if not outside.any():
        outside = pos[z] < 0
    if outside.any():
        raise SegmentationError(
            f"modes use skill {int(z[np.argmax(outside)])} at step {int(np.argmax(outside))}, "
            f"which is not among the active skills {active.tolist()} (of {K})"
        )
    from demoskill.segment.duration import free_steps_numpy, runs_long_enough

    if d > 1 and not runs_long_enough(z.astype(np.int64), d):
        return None
    free = free_steps_numpy(z, np.array([0, z.size]), d)[:-1]
    a = pos[z[:-1]][free]
    b = pos[z[1:]][free]
    counts = np.zeros((active.size, active.size))
    np.add.at(counts, (a, b), 1.0)
    return counts
