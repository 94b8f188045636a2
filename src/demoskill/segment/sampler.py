"""The BP-AR-HMM Gibbs sampler: settings, initial state, one sweep, one chain.

One sweep runs, in this order (../shared/reference/bparhmm.md, "One sweep"), the moves named
in :attr:`SamplerSettings.moves`:

1. ``shared_features``: MH flips of the features owned by other demos (z marginalised);
2. ``unique_features``: a reversible-jump birth or death per demo;
3. ``modes``: FFBS of every demo's mode sequence;
4. ``split_merge``: sequentially-allocated split-merge trials (collapsed);
5. ``eta``: transition weights (the Dirichlet directions here; the scales and auxiliary
   entries, which carry no data, at the start of the sweep: :mod:`demoskill.segment.params`);
6. ``theta``: with reference frames (:mod:`demoskill.segment.framed`) each skill's frame
   given the modes, :math:`\theta` integrated out; then the AR parameters from their MNIW
   posterior;
7. ``hyper``: ``gamma`` (Gibbs), ``alpha``, ``kappa``, ``c`` (Metropolis);
8. skills no demo owns are dropped (always).

Moves 5-7 are one compiled kernel call fed by random numbers drawn before it
(:func:`demoskill.segment.params.update_parameters`).

The per-skill log-likelihood matrix is computed once per sweep and shared by moves 1–3.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from demoskill._random import SeedLike, as_generator
from demoskill.exceptions import DemoskillError
from demoskill.segment import forward, noise
from demoskill.segment.ardata import ARData
from demoskill.segment.features import sample_shared_features, sample_unique_features
from demoskill.segment.framed import sample_frames
from demoskill.segment.framed import skill_log_likelihoods as framed_log_likelihoods
from demoskill.segment.known import init_known_state, sample_known_features
from demoskill.segment.mniw import MNIWPrior
from demoskill.segment.modes import sample_modes
from demoskill.segment.noise import NOISE_SCALE_PRIOR, sample_noise_scales
from demoskill.segment.params import refresh_eta, update_parameters
from demoskill.segment.splitmerge import split_merge
from demoskill.segment.state import ChainState, compute_stats

MOVES = ("shared_features", "unique_features", "modes", "split_merge", "eta", "theta", "hyper")
#: Moves that leave other variables stale and need these moves in the same sweep: the feature
#: moves sum the modes out (a switched-off skill may still be in use until FFBS redraws the
#: modes); births leave the other demos' auxiliary weights of a newborn to the eta move;
#: split-merge integrates ``theta`` and ``eta`` out, so both must be redrawn given the new
#: features and modes before any move conditions on them.
REQUIRED_MOVES = {
    "shared_features": ("modes",),
    "unique_features": ("modes", "eta"),
    "split_merge": ("eta", "theta"),
}
HYPERPARAMETERS = ("gamma", "alpha", "kappa", "c")
BIRTH_PROPOSALS = ("prior", "data")
INITS = ("one_shared", "unique_blocks")


@dataclass(frozen=True)
class SamplerSettings:
    """Everything a chain needs besides the data.

    Parameters
    ----------
    prior : MNIWPrior
        Prior of every skill's ``(A, Sigma)``.
    order : int
        AR order ``r``.
    gamma, alpha, kappa, c : float
        Initial IBP mass, transition concentration, sticky bias, IBP concentration.
    gamma_prior, alpha_prior, kappa_prior, c_prior : (shape, rate)
        Gamma hyperpriors (rate parametrisation).
    sample_hyper : tuple of str
        Which of ``("gamma", "alpha", "kappa", "c")`` the ``hyper`` move updates.
    moves : tuple of str
        Which moves a sweep runs (subset of :data:`MOVES`, run in the canonical order).
    split_merge_trials : int
        Split-merge trials per sweep.
    birth_proposal : {"data", "prior"}
        Proposal of a newborn skill's ``theta``: the 50/50 prior / windowed-posterior mixture,
        or the prior.
    birth_window : (int, int)
        Shortest and longest window (AR steps, inclusive) of the data-driven birth proposal;
        a window never exceeds its demo.
    max_skills : int or None
        Cap on ``K+``: births and splits beyond it are rejected (exact enumeration).
    init : {"unique_blocks", "one_shared"}
        ``init_blocks`` unique contiguous blocks per demo (default), or one skill shared by all
        demos.
    init_blocks : int
        Blocks per demo for ``init="unique_blocks"``.
    hyper_step : float
        Standard deviation of the log-scale random walk of ``alpha``, ``kappa``, ``c``.
    hyper_mh_steps : int
        Metropolis steps per hyperparameter per sweep.
    known : KnownSkills or None
        Library skills used as the first ``n_known`` fixed features
        (:mod:`demoskill.segment.known`); ``None`` for none.
    min_duration : int
        Shortest run of a skill, in AR steps (every run of a demo's mode sequence but its
        last; ``1``: the plain BP-AR-HMM): :mod:`demoskill.segment.duration`.
    noise_scales : bool
        Give every demonstration a noise scale :math:`s_i` (skill ``k``'s noise is
        :math:`s_i \\Sigma_k` in it), updated at the end of a sweep with ``theta``: by Gibbs
        with a library, else their ratios by Metropolis (:mod:`demoskill.segment.noise`);
        ``False``: the plain model.
    noise_scale_prior : (a, b)
        Shape and scale of the inverse-gamma prior of every :math:`s_i`.
    trace_every : int
        :func:`run_chain` records :math:`\\log p(y \\mid F, \\theta, \\eta)` after every
        ``trace_every``-th sweep and after the last (a forward pass per demo each time; only
        the final value selects chains).
    """

    prior: MNIWPrior
    order: int = 1
    gamma: float = 5.0
    alpha: float = 1.0
    kappa: float = 25.0
    c: float = 1.0
    gamma_prior: tuple[float, float] = (1.0, 1.0)
    alpha_prior: tuple[float, float] = (1.0, 1.0)
    kappa_prior: tuple[float, float] = (1.0, 0.01)
    c_prior: tuple[float, float] = (1.0, 1.0)
    sample_hyper: tuple[str, ...] = HYPERPARAMETERS
    moves: tuple[str, ...] = MOVES
    split_merge_trials: int = 5
    birth_proposal: str = "data"
    birth_window: tuple[int, int] = (15, 100)
    max_skills: int | None = None
    init: str = "unique_blocks"
    init_blocks: int = 5
    hyper_step: float = 0.3
    hyper_mh_steps: int = 3
    known: Any = None
    min_duration: int = 1
    trace_every: int = 10
    noise_scales: bool = False
    noise_scale_prior: tuple[float, float] = NOISE_SCALE_PRIOR

    def validate(self) -> None:
        """Raise :class:`DemoskillError` naming the first bad setting."""
        if not isinstance(self.prior, MNIWPrior):
            raise DemoskillError(f"prior must be an MNIWPrior; got {type(self.prior).__name__}")
        for name in ("gamma", "alpha", "c"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise DemoskillError(f"{name} must be a positive number; got {value!r}")
        if not (np.isfinite(self.kappa) and self.kappa >= 0):
            raise DemoskillError(f"kappa must be >= 0; got {self.kappa!r}")
        for name in ("gamma_prior", "alpha_prior", "kappa_prior", "c_prior", "noise_scale_prior"):
            value = getattr(self, name)
            if len(value) != 2 or not all(np.isfinite(v) and v > 0 for v in value):
                kind = "(shape, scale)" if name == "noise_scale_prior" else "(shape, rate)"
                raise DemoskillError(f"{name} must be {kind} > 0; got {value!r}")
        bad = [m for m in self.moves if m not in MOVES]
        if bad:
            raise DemoskillError(f"unknown moves {bad}; choose from {MOVES}")
        if not self.moves or len(set(self.moves)) != len(self.moves):
            raise DemoskillError(
                f"moves must name each move at most once and at least one; got {self.moves!r}"
            )
        for move, needs in REQUIRED_MOVES.items():
            missing = [m for m in needs if move in self.moves and m not in self.moves]
            if missing:
                raise DemoskillError(
                    f"moves has {move!r} without {', '.join(map(repr, missing))}: {move} leaves "
                    f"{' and '.join(needs)} stale, so the sweep must redraw them; add "
                    f"{' and '.join(missing)} to moves (got {self.moves!r})"
                )
        bad = [h for h in self.sample_hyper if h not in HYPERPARAMETERS]
        if bad:
            raise DemoskillError(f"unknown hyperparameters {bad}; choose from {HYPERPARAMETERS}")
        if self.birth_proposal not in BIRTH_PROPOSALS:
            raise DemoskillError(
                f"birth_proposal must be one of {BIRTH_PROPOSALS}; got {self.birth_proposal!r}"
            )
        window = tuple(self.birth_window)
        if (
            len(window) != 2
            or not all(isinstance(w, int | np.integer) for w in window)
            or not (1 <= window[0] <= window[1])
        ):
            raise DemoskillError(
                f"birth_window must be two integers 1 <= shortest <= longest; got "
                f"{self.birth_window!r}"
            )
        if self.init not in INITS:
            raise DemoskillError(f"init must be one of {INITS}; got {self.init!r}")
        if isinstance(self.trace_every, bool) or not (
            isinstance(self.trace_every, int | np.integer) and self.trace_every >= 1
        ):
            raise DemoskillError(
                f"trace_every must be a positive integer; got {self.trace_every!r}"
            )
        if isinstance(self.min_duration, bool) or not (
            isinstance(self.min_duration, int | np.integer) and self.min_duration >= 1
        ):
            raise DemoskillError(
                f"min_duration must be a positive integer (AR steps); got {self.min_duration!r}"
            )
        if int(self.split_merge_trials) < 0:
            raise DemoskillError(
                f"split_merge_trials must be >= 0; got {self.split_merge_trials!r}"
            )
        if self.max_skills is not None and int(self.max_skills) < 1:
            raise DemoskillError(f"max_skills must be >= 1 or None; got {self.max_skills!r}")
        lags = self.prior.n_dims * self.order
        if self.prior.n_regressors not in (lags, lags + 1):
            raise DemoskillError(
                f"prior has {self.prior.n_regressors} regressors; AR order {self.order} with "
                f"D = {self.prior.n_dims} needs {lags} (or {lags + 1} with an intercept)"
            )

    def to_dict(self) -> dict:
        """JSON-ready settings (the prior as lists)."""
        skip = ("prior", "known")
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in skip}
        if self.known is not None:
            out["known"] = self.known.to_dict()
        out["prior"] = {
            "M": self.prior.M.tolist(),
            "K": self.prior.K.tolist(),
            "nu0": self.prior.nu0,
            "S0": self.prior.S0.tolist(),
        }
        return out


@dataclass(frozen=True, eq=False)
class ChainResult:
    """A finished chain: its final state and traces.

    ``n_skills_trace[s]`` is ``K+`` after sweep ``s``; ``log_likelihood_trace[j]`` is
    :func:`log_likelihood` after sweep ``trace_sweeps[j]`` (every ``trace_every``-th sweep and
    the last, 1-based).
    """

    state: ChainState
    log_likelihood_trace: np.ndarray
    n_skills_trace: np.ndarray

    @property
    def log_likelihood(self) -> float:
        return float(self.log_likelihood_trace[-1]) if self.log_likelihood_trace.size else np.nan


def skill_log_likelihoods(state: ChainState, data: ARData) -> np.ndarray:
    """``(n_steps, K)``: :math:`\\log N(y_t; A_k \\tilde y_t, \\Sigma_k)`, all steps and skills.

    Cached on the state for the same ``data`` object until the AR parameters change.
    """
    cached = state.cache.get("log_lik")
    if cached is not None and cached[0] is data and cached[1] == state.theta_version:
        return cached[2]
    log_lik = framed_log_likelihoods(state, data)
    state.cache["log_lik"] = (data, state.theta_version, log_lik)
    return log_lik


def log_likelihood(state: ChainState, data: ARData, min_duration: int = 1) -> float:
    """:math:`\\log p(y \\mid F, \\theta, \\eta)`, modes marginalised (forward algorithm,
    runs of at least ``min_duration`` steps).

    The quantity that selects the best chain (Fox et al. 2009; Niekum et al. 2012). With noise
    scales, of the recorded data (:func:`demoskill.segment.noise.log_jacobian`).
    """
    log_lik = skill_log_likelihoods(state, noise.working_data(state, data))
    return noise.log_jacobian(state, data) + float(
        sum(
            forward.forward_log_likelihood(
                log_lik[data.demo_slice(i)],
                state.eta[i],
                state.active(i).astype(np.int64),
                min_duration,
            )
            for i in range(state.n_demos)
        )
    )


def init_state(data: ARData, settings: SamplerSettings, rng: np.random.Generator) -> ChainState:
    """The starting state: features and modes by ``settings.init``, then η and θ drawn."""
    settings.validate()
    if settings.known is not None:
        state = init_known_state(data, settings, rng)
    else:
        state = _init_plain_state(data, settings, rng)
    if settings.noise_scales:  # every scale starts at 1: the rescaled data are the data
        state.noise_scales = np.ones(state.n_demos)
    return state


def _init_plain_state(
    data: ARData, settings: SamplerSettings, rng: np.random.Generator
) -> ChainState:
    N = data.n_demos
    lengths = data.lengths
    if settings.init == "one_shared":
        features = np.ones((N, 1), dtype=bool)
        modes = [np.zeros(int(T), dtype=np.int64) for T in lengths]
    else:
        # blocks of at least min_duration steps (each a valid run)
        d = int(settings.min_duration)
        blocks = [max(1, min(settings.init_blocks, int(T) // d)) for T in lengths]
        if settings.max_skills is not None:
            blocks = _cap_blocks(blocks, int(settings.max_skills))
        features = np.zeros((N, sum(blocks)), dtype=bool)
        modes = []
        first = 0
        for i, (T, b) in enumerate(zip(lengths, blocks, strict=True)):
            features[i, first : first + b] = True
            modes.append(first + (np.arange(int(T)) * b // int(T)).astype(np.int64))
            first += b
    K = features.shape[1]
    D, Dr = settings.prior.n_dims, settings.prior.n_regressors
    state = ChainState(
        features=features,
        modes=modes,
        A=np.zeros((K, D, Dr)),
        Sigma=np.tile(np.eye(D), (K, 1, 1)),
        eta=[np.ones((K, K)) for _ in range(N)],
        gamma=float(settings.gamma),
        alpha=float(settings.alpha),
        kappa=float(settings.kappa),
        c=float(settings.c),
    )
    state.stats = compute_stats(state, data)
    sample_frames(state, data, settings, rng)  # no-op without frames
    update_parameters(state, settings, rng, hyper=False)
    refresh_eta(state, rng)
    return state


def _cap_blocks(blocks: list[int], cap: int) -> list[int]:
    blocks = list(blocks)
    while sum(blocks) > cap and max(blocks) > 1:
        blocks[int(np.argmax(blocks))] -= 1
    if sum(blocks) > cap:
        raise DemoskillError(f"max_skills = {cap} is below the number of demos ({len(blocks)})")
    return blocks


def sweep(
    state: ChainState, data: ARData, settings: SamplerSettings, rng: np.random.Generator
) -> ChainState:
    """One sweep of the moves in ``settings.moves`` (mutates and returns ``state``).

    ``data`` are the recorded data; with noise scales the moves see them rescaled
    (:func:`demoskill.segment.noise.working_data`) and the scales are updated last.
    """
    moves = settings.moves
    recorded, data = data, noise.working_data(state, data)
    if "eta" in moves:
        refresh_eta(state, rng)
    if {"shared_features", "unique_features", "modes"} & set(moves):
        log_lik = skill_log_likelihoods(state, data)
        flips, messages = None, None
        if "shared_features" in moves:
            if state.n_known:
                sample_known_features(state, data, settings, rng, log_lik)
            flips = sample_shared_features(state, data, settings, rng, log_lik)
            messages = flips.messages
        if "unique_features" in moves:
            messages = sample_unique_features(state, data, settings, rng, log_lik, flips)
        if "modes" in moves:
            sample_modes(state, data, rng, log_lik, messages, settings.min_duration)
        state.stats = compute_stats(state, data)  # each skill in its own frame
    if "split_merge" in moves:
        split_merge(state, data, settings, rng)
    if "theta" in moves:
        # the frames given the modes (theta integrated out), then theta given them in the
        # kernel below: one blocked Gibbs step; a no-op without frames
        sample_frames(state, data, settings, rng)
    if {"eta", "theta", "hyper"} & set(moves):
        update_parameters(
            state, settings, rng, eta="eta" in moves, theta="theta" in moves, hyper="hyper" in moves
        )
    owned = state.features.any(axis=0)
    owned[: state.n_known] = True
    state.keep_skills(owned)
    if settings.noise_scales and "theta" in moves:
        anchored = settings.known is not None  # the library's data are at scale 1
        sample_noise_scales(state, recorded, rng, settings.noise_scale_prior, anchored)
        state.stats = compute_stats(state, noise.working_data(state, recorded))
    return state


def run_chain(
    data: ARData,
    settings: SamplerSettings,
    seed: SeedLike,
    iters: int,
    callback: Callable[[int, ChainState], None] | None = None,
) -> ChainResult:
    """Initialise and run one chain for ``iters`` sweeps.

    Parameters
    ----------
    seed : None, int, SeedSequence or Generator
        The chain's random stream.
    callback : callable(sweep_index, state), optional
        Called after every sweep (progress, tests). It must not modify the state.

    Returns
    -------
    ChainResult
        Final state, ``log_likelihood`` (:func:`log_likelihood`) every
        ``settings.trace_every`` sweeps and at the last (:func:`trace_sweeps`), and ``K+``
        after each sweep.
    """
    settings.validate()
    rng = as_generator(seed)
    state = init_state(data, settings, rng)
    recorded = set(trace_sweeps(int(iters), settings.trace_every).tolist())
    ll_trace = []
    k_trace = np.empty(int(iters), dtype=np.int64)
    for it in range(int(iters)):
        sweep(state, data, settings, rng)
        if it + 1 in recorded:
            ll_trace.append(log_likelihood(state, data, settings.min_duration))
        k_trace[it] = state.n_skills
        if callback is not None:
            callback(it, state)
    return ChainResult(state, np.array(ll_trace), k_trace)


def trace_sweeps(iters: int, every: int) -> np.ndarray:
    """The sweeps (1-based) after which :func:`run_chain` records the log likelihood."""
    sweeps = np.arange(every, iters + 1, every)
    if iters >= 1 and (sweeps.size == 0 or sweeps[-1] != iters):
        sweeps = np.append(sweeps, iters)
    return sweeps.astype(np.int64)
