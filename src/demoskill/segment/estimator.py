"""The :class:`BPARHMM` estimator: many chains of the BP-AR-HMM sampler, best one kept.

Fox, Sudderth, Jordan & Willsky (2009, 2014) with the split-merge moves of Hughes, Fox &
Sudderth (2012), as Niekum et al. (2012) use it to segment demonstrations: every dimension
is normalised so its first differences have unit variance (pooled), ``n_chains`` chains of
``n_iter`` sweeps run from independent seeds, and the best chain's final state gives the
segmentation. The estimator follows scikit-learn: settings in the constructor, ``fit(demos)``
returns the estimator with ``segmentation_``, ``fit_predict(demos)`` returns the
:class:`~demoskill.segment.result.Segmentation`.
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Sequence
from typing import Any

import numpy as np

from demoskill._progress import ProgressLike
from demoskill._random import SeedLike
from demoskill.demo import Demonstration, check_same_channels
from demoskill.exceptions import DemoskillError, NotFittedError, SegmentationError
from demoskill.limits import REGRESSORS_VARIABLE, max_regressors_per_step, worker_count
from demoskill.preprocess import DifferenceNormalizer, continuous_quaternions
from demoskill.segment.ardata import ARData, make_ar_data
from demoskill.segment.chains import chain_seeds, run_chains
from demoskill.segment.duration import min_duration_steps
from demoskill.segment.framed import (
    common_objects,
    frame_names_of_skills,
    frame_transforms,
    framed_ar_data,
)
from demoskill.segment.known import KnownSkills
from demoskill.segment.mniw import MNIWPrior
from demoskill.segment.posterior import log_posterior
from demoskill.segment.result import (
    ChainSummary,
    DemoSegmentation,
    Segmentation,
    compact_labels,
    padded_modes,
)
from demoskill.segment.sampler import MOVES, ChainResult, SamplerSettings, log_likelihood
from demoskill.segment.speed import equalize_speed, labels_to_rows, speeds_differ

#: Ways to pick the best chain (``BPARHMM(select=...)``).
SELECTIONS = ("posterior", "likelihood")

#: What the sampler sees (``BPARHMM(view=...)``).
VIEWS = ("recorded", "tabletop", "auto")
#: Settings of :class:`BPARHMM` that say where, how or with what it runs, not what model it
#: samples (left out of :meth:`BPARHMM.model_settings`): the seed, the workers, the progress
#: display, the cluster, a library's skills.
RUN_SETTINGS = ("random_state", "n_jobs", "progress", "client", "known_skills")


class BPARHMM:
    """Beta-process autoregressive HMM segmentation (skills shared across demonstrations).

    Parameters
    ----------
    n_chains : int, default 10
        Independent MCMC chains (the paper: 10).
    n_iter : int, default 1000
        Sweeps per chain (the paper: 1000).
    random_state : None, int, SeedSequence or Generator
        The same value gives the same result for any ``n_jobs``; ``None`` draws fresh entropy.
    n_jobs : int, optional
        Worker processes for the chains; default all CPUs. Never more than ``n_chains``, nor
        than :func:`demoskill.limits.max_jobs` (the CPUs, unless the environment variable
        ``DEMOSKILL_MAX_JOBS`` says more): the result is the same for any number. Ignored
        with ``client``.
    progress : bool or callable(done, total), default False
        ``True``: a bar on a terminal, a line every 10 s otherwise (:mod:`demoskill._progress`).
    known_skills : KnownSkills, optional
        Skills of a library (:meth:`demoskill.SkillLibrary.known_skills`) to segment with as
        known features (:mod:`demoskill.segment.known`): the demonstrations must be
        :class:`Demonstration` objects with the library's channels; they are normalised with the
        library's normaliser and the AR order must be the library's.
        ``segmentation_.settings["known_skills"]`` maps each label that is a library skill to
        its library id (JSON keys: the label as a string).
    order : int, default 1
        AR order ``r``.
    prior : MNIWPrior, optional
        Prior of every skill's AR parameters; default :meth:`MNIWPrior.from_data` of the
        (normalised) demonstrations with ``prior_scale`` and ``s0_factor`` (the derivation and
        the protocol that chose them: ``docs/segmentation.md``).
    prior_scale : {"differences", "residual"}, default "differences"
        What the noise scale ``S0`` of the default prior follows: the covariance of the first
        differences (Fox et al.), or the residual covariance of one least-squares AR fit per
        demonstration (invariant to the recording's rate; :meth:`framed`).
    s0_factor : float, default 2.5
        Prior mean of a skill's noise covariance, in units of ``prior_scale``.
    noise_scales : bool, default False
        Give every demonstration a noise scale of its own, sampled with the rest
        (:mod:`demoskill.segment.noise`): skill ``k``'s noise in demonstration ``i`` is
        ``s_i Sigma_k``, so a demonstration that follows the task less closely (faster,
        lagging, wobbling) shares its skills instead of getting its own. The best chain's
        scales are ``noise_scales_``.
    frames : "none", "auto" or sequence of str, default "none"
        Candidate reference frames of the skills (:mod:`demoskill.segment.framed`): every
        skill acts relative to the robot frame or to one object of each demonstration's
        scene. ``"none"``: the plain BP-AR-HMM. ``"auto"``: the objects every
        demonstration's scene has, when the demonstrations have ``x y z`` channels
        (otherwise none). A sequence names the objects to use. With a library, the objects
        in the scenes of its demonstrations too; each library skill keeps the frame its
        library data fit best (:func:`~demoskill.segment.known.framed_known_skills`). Why
        the default is ``"none"`` (measured): ``docs/segmentation.md``.
    view : {"recorded", "tabletop", "auto"}, default "recorded"
        What the sampler sees. ``"recorded"``: the recorded channels, normalised. ``"tabletop"``:
        the end effector's height, horizontal speed, vertical velocity and angular speed with
        the other channels (the gripper), which do not change when the scene is turned about
        the vertical or moved on the table (:mod:`demoskill.segment.tabletop`), so
        demonstrations in different arrangements share their skills; needs ``x y z`` channels
        in a base frame with z up, and ``frames="none"`` (frames are detected after
        segmenting). The view has its own normalisation (``normalize`` applies to the recorded
        channels only). ``"auto"``: ``"tabletop"`` when that is possible. With a library, the
        library's view.
    gamma, alpha, kappa, c : float
        Initial IBP mass (5), transition concentration (1), sticky bias (25), IBP
        concentration (1) (Hughes et al. 2012 start values).
    gamma_prior, alpha_prior, kappa_prior, c_prior : (shape, rate)
        Gamma hyperpriors, rate parametrisation.
    sample_hyper : tuple of str
        Which of ``gamma alpha kappa c`` are sampled (default all).
    moves : tuple of str, optional
        Moves per sweep (default all: ``sampler.MOVES``).
    split_merge_trials : int, default 5
    birth_proposal : {"data", "prior"}, default "data"
    normalize : {True, "lever", "paper", False}, default True
        Apply :class:`~demoskill.preprocess.DifferenceNormalizer` first: every channel's
        first differences to unit variance (the paper), except that for demonstrations with
        named pose channels the quaternion channels weigh as the movement their rotation
        causes (``True`` or ``"lever"``; ``"paper"`` scales them like the rest).
    min_duration : int, optional
        Shortest run of a skill, in AR steps: every segment of a demonstration but its last
        lasts at least this many steps (:mod:`demoskill.segment.duration`; ``1``: the plain
        BP-AR-HMM). Default: for :class:`Demonstration` objects the preprocessing's smoothing
        window (:data:`~demoskill.segment.duration.MIN_DURATION_S`, 0.5 s) at their rate
        (5 steps at 10 Hz; :func:`~demoskill.segment.duration.min_duration_steps`), for plain
        arrays, which carry no times, 1. Why: ``docs/segmentation.md``, "Minimum
        duration".
    max_skills : int, optional
        Cap on the number of skills (births and splits beyond it are rejected).
    init : {"unique_blocks", "one_shared"}, default "unique_blocks"
        Start from 5 unique contiguous blocks per demo (Fox's toolbox; the split-merge moves
        then merge them) or from one shared skill (Hughes); ``docs/segmentation.md`` compares
        them.
    equalize_speed : {False, True, "auto"}, default False
        Resample every (normalised) demonstration to the median path speed before sampling
        (:func:`~demoskill.segment.speed.equalize_speed`), so a task shown faster or slower
        gets the same skills; labels are carried back to the given rows. ``"auto"``: when the
        demonstrations' speeds differ (:func:`~demoskill.segment.speed.speeds_differ`).
        Not with ``known_skills`` (a library's skills were learned at their demonstrations'
        recorded rate): ``fit`` refuses ``True`` and ``"auto"`` does not equalise.
    client : distributed.Client or str, optional
        Run the chains on this dask cluster (a client, or a scheduler address such as
        ``"tcp://host:8786"``, connected for the fit) instead of local processes; the data
        is sent to the cluster once and the same ``random_state`` gives the same result
        (``docs/cluster.md``). Needs the ``cluster`` extra.
    select : {"posterior", "likelihood"}, default "posterior"
        What picks the best chain: the collapsed log posterior of its final features and
        modes (:func:`~demoskill.segment.posterior.log_posterior`; every skill pays its
        Occam factor), or the paper's :math:`\\log p(y \\mid F, \\theta, \\eta)` at the
        final draw. Both are kept in every chain's summary; with a library the posterior
        always decides (``settings["select"]`` records the rule used).

    Attributes
    ----------
    segmentation_ : Segmentation
        The best chain's segmentation, with every chain's summary.
    min_duration_ : int
        The minimum duration the chains ran with (AR steps).
    best_chain_ : int
        Index of the chain kept (by ``select``).
    final_log_likelihoods_, final_log_posteriors_ : ndarray, shape (chains,)
        Both scores of every chain's final state.
    chains_ : list of ChainResult
    normalizer_ : DifferenceNormalizer, TabletopNormalizer or None
        The normalisation the sampler's data are in (the library's with known skills).
    view_ : {"recorded", "tabletop"}
        What the sampler saw (``view``, decided).
    prior_ : MNIWPrior
    settings_ : SamplerSettings
    data_ : ARData
        The data the sampler saw (resampled if ``equalize_speed``).
    speed_warp_ : SpeedWarp or None
        The resampling, if speeds were equalised.
    equalized_speed_ : bool
        Whether they were.
    speed_ratio_ : float
        Fastest over slowest demonstration speed (:func:`~demoskill.segment.speed.speeds_differ`).
    noise_scales_ : ndarray, shape (N,) or None
        The best chain's final noise scale of every demonstration (``noise_scales=True``).
    n_jobs_ : int
        Worker processes used (with ``client``: the cluster's worker threads at the end of
        the fit, at most ``n_chains``).
    """

    def __init__(
        self,
        n_chains: int = 10,
        n_iter: int = 1000,
        random_state: SeedLike = None,
        n_jobs: int | None = None,
        progress: ProgressLike = False,
        known_skills: KnownSkills | None = None,
        order: int = 1,
        prior: MNIWPrior | None = None,
        gamma: float = 5.0,
        alpha: float = 1.0,
        kappa: float = 25.0,
        c: float = 1.0,
        gamma_prior: tuple[float, float] = (1.0, 1.0),
        alpha_prior: tuple[float, float] = (1.0, 1.0),
        kappa_prior: tuple[float, float] = (1.0, 0.01),
        c_prior: tuple[float, float] = (1.0, 1.0),
        sample_hyper: tuple[str, ...] = ("gamma", "alpha", "kappa", "c"),
        moves: tuple[str, ...] | None = None,
        split_merge_trials: int = 5,
        birth_proposal: str = "data",
        normalize: bool | str = True,
        max_skills: int | None = None,
        min_duration: int | None = None,
        init: str = "unique_blocks",
        equalize_speed: bool | str = False,
        select: str = "posterior",
        prior_scale: str = "differences",
        s0_factor: float = 2.5,
        frames: str | Sequence[str] = "none",
        noise_scales: bool = False,
        view: str = "recorded",
        client: Any = None,
    ) -> None:
        self.n_chains = n_chains
        self.n_iter = n_iter
        self.random_state = random_state
        self.n_jobs = n_jobs
        self.progress = progress
        self.known_skills = known_skills
        self.order = order
        self.prior = prior
        self.gamma = gamma
        self.alpha = alpha
        self.kappa = kappa
        self.c = c
        self.gamma_prior = gamma_prior
        self.alpha_prior = alpha_prior
        self.kappa_prior = kappa_prior
        self.c_prior = c_prior
        self.sample_hyper = sample_hyper
        self.moves = moves
        self.split_merge_trials = split_merge_trials
        self.birth_proposal = birth_proposal
        self.normalize = normalize
        self.max_skills = max_skills
        self.min_duration = min_duration
        self.init = init
        self.equalize_speed = equalize_speed
        self.select = select
        self.prior_scale = prior_scale
        self.s0_factor = s0_factor
        self.frames = frames
        self.noise_scales = noise_scales
        self.view = view
        self.client = client

    @classmethod
    def paper(cls, **overrides: Any) -> BPARHMM:
        """The settings of Fox et al.'s BP-AR-HMM toolbox, as Niekum et al. (2012) used them.

        ``S0 = 0.75 (ν0 - D - 1) cov(Δy)``, ``K = 0.1 I``, ``κ ~ Gamma(100, 1)``,
        ``α ~ Gamma(1, 1)``, ``γ ~ Gamma(0.1, 1)``, ``c`` fixed at 1, every channel scaled
        alike, no frames, 5 unique blocks per demo to start, and the best chain by
        :math:`\\log p(y \\mid F, \\theta, \\eta)`
        (``../shared/reference/bparhmm.md``, the Fox toolbox column). ``overrides`` replace
        any of them.
        """
        settings: dict[str, Any] = dict(
            prior_scale="differences",
            s0_factor=0.75,
            kappa_prior=(100.0, 1.0),
            alpha_prior=(1.0, 1.0),
            gamma_prior=(0.1, 1.0),
            sample_hyper=("gamma", "alpha", "kappa"),
            c=1.0,
            normalize="paper",
            frames="none",
            init="unique_blocks",
            select="likelihood",
            min_duration=1,
        )
        settings.update(overrides)
        return cls(**settings)

    @classmethod
    def framed(cls, **overrides: Any) -> BPARHMM:
        """Skills with a latent reference frame and the noise prior from the AR residual.

        ``frames="auto"`` (every skill acts in the robot frame or in one object's,
        :mod:`demoskill.segment.framed`) and ``S0`` from each demonstration's least-squares
        AR residual covariance with factor 1 (:meth:`MNIWPrior.from_data`). Not the default:
        on the simulator's tasks it finds more skills than the defaults and shares fewer
        across demonstrations (``docs/segmentation.md`` has the measurements). ``overrides``
        replace any of them.
        """
        settings: dict[str, Any] = dict(frames="auto", prior_scale="residual", s0_factor=1.0)
        settings.update(overrides)
        return cls(**settings)

    @classmethod
    def tabletop(cls, **overrides: Any) -> BPARHMM:
        """Skills of the tabletop view: ``view="tabletop"`` (:mod:`demoskill.segment.tabletop`).

        The sampler sees the end effector's height, horizontal speed, vertical velocity and
        angular speed and the other channels, which do not change when a demonstration's scene
        is turned about the vertical or moved on the table, so demonstrations in different
        arrangements share their skills. Not the default: on the whiteboard task it loses
        the over-head lift more often (``docs/segmentation.md`` has the measurements).
        ``overrides`` replace any setting.
        """
        settings: dict[str, Any] = dict(view="tabletop")
        settings.update(overrides)
        return cls(**settings)

    # -- settings (scikit-learn's get_params / set_params) ---------------------------------
    @classmethod
    def _param_names(cls) -> list[str]:
        return [p for p in inspect.signature(cls.__init__).parameters if p != "self"]

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The constructor settings, ``{name: value}`` (scikit-learn's ``get_params``;
        ``deep`` is accepted for compatibility: no setting is itself an estimator).

        ``BPARHMM(**model.get_params())`` is a new, unfitted estimator with the same settings
        (what ``sklearn.base.clone`` makes, without copying the values).
        """
        return {name: getattr(self, name) for name in self._param_names()}

    def set_params(self, **params: Any) -> BPARHMM:
        """Replace constructor settings (scikit-learn's ``set_params``); returns ``self``.

        Raises
        ------
        DemoskillError
            For a name that is not a setting.
        """
        names = self._param_names()
        unknown = sorted(set(params) - set(names))
        if unknown:
            raise DemoskillError(
                f"BPARHMM has no setting(s) {', '.join(unknown)}; its settings: {', '.join(names)}"
            )
        for name, value in params.items():
            setattr(self, name, value)
        return self

    def model_settings(self) -> dict[str, Any]:
        """The settings that define the model and the sampler, JSON-ready: every constructor
        setting but those that only say where and how it runs or with what
        (:data:`RUN_SETTINGS`). A given ``prior`` is written as ``{"M", "K", "nu0", "S0"}``.

        Without a given prior, ``BPARHMM(**settings)`` rebuilds the estimator.
        """
        from demoskill._json import jsonable

        settings = {k: v for k, v in self.get_params().items() if k not in RUN_SETTINGS}
        prior = settings["prior"]
        if prior is not None:
            settings["prior"] = {"M": prior.M, "K": prior.K, "nu0": prior.nu0, "S0": prior.S0}
        return jsonable(settings)

    # -- fitting ---------------------------------------------------------------------------
    def fit(self, demos: Sequence[Demonstration | np.ndarray]) -> BPARHMM:
        """Run the chains on ``demos`` and keep the best one (``segmentation_``).

        Parameters
        ----------
        demos : sequence of Demonstration or (T_i, D) arrays

        Returns
        -------
        self
        """
        self._check_settings()
        if isinstance(self.order, int | np.integer) and self.order >= 1:  # else validate() says
            check_rows(demos, int(self.order))
        known = self.known_skills
        # q and -q are one orientation: a sign flip must not look like a jump
        demos = [continuous_quaternions(d) if isinstance(d, Demonstration) else d for d in demos]
        names, arrays = _as_arrays(demos)
        self.view_ = self._decide_view(demos, known)
        self.speed_warp_ = None
        fit_view = self.view_ == "tabletop" and known is None  # a library brings its own
        if known is not None:
            from demoskill.segment.known import library_arrays

            arrays = library_arrays(known, demos, self.order)
            self.normalizer_ = known.normalizer
        elif fit_view:
            arrays = self._tabletop_arrays(demos, arrays)
        elif self.normalize:
            self.normalizer_ = self._recorded_normalizer(demos, arrays)
            arrays = [self.normalizer_.transform(a) for a in arrays]
        else:
            self.normalizer_ = None
        if not fit_view:  # the tabletop view equalises before it is taken
            self.equalized_speed_, self.speed_ratio_ = self._decide_speed(arrays, known)
            if self.equalized_speed_:
                arrays, self.speed_warp_ = equalize_speed(arrays, min_rows=self.order + 2)
        frame_names = self._frame_names(demos) if self.view_ == "recorded" else []
        prior_arrays = arrays
        if known is not None:
            from demoskill.segment.known import library_demo_arrays, library_frame_names

            shared = set(library_frame_names(known, demos))
            frame_names = [n for n in frame_names if n in shared]
            # the prior describes the library's coordinates: estimate it from all their data
            prior_arrays = [*library_demo_arrays(known), *arrays]
        if frame_names:
            self.data_ = self._framed_data(demos, frame_names, arrays)
        else:
            self.data_ = make_ar_data(arrays, self.order)
        self.prior_ = (
            self.prior
            if self.prior is not None
            else MNIWPrior.from_data(
                prior_arrays,
                self.order,
                scale=self.prior_scale,
                s0_factor=self.s0_factor,
                intercept=self.data_.intercept,
            )
        )
        if known is not None and frame_names:
            from demoskill.segment.known import framed_known_skills

            known = framed_known_skills(known, frame_names, self.order, self.prior_)
        if self.prior_.n_regressors != self.data_.n_regressors:
            raise DemoskillError(
                f"prior has {self.prior_.n_regressors} regressors; the data have "
                f"{self.data_.n_regressors} (AR order {self.order}"
                f"{', an intercept' if self.data_.intercept else ''})"
            )
        # an explicit value goes to the sampler's settings as given (validate refuses a bad one)
        self.min_duration_ = (
            min_duration_steps(demos) if self.min_duration is None else self.min_duration
        )
        self.settings_ = self._settings(self.prior_, self.min_duration_)
        if known is not None:
            self.settings_ = dataclasses.replace(self.settings_, known=known)
        self.settings_.validate()
        seeds = chain_seeds(self.random_state, int(self.n_chains))
        self.chains_ = self._run_chains(seeds)
        self._names = names
        self._seeds = seeds
        d = self.settings_.min_duration
        finals = np.array([log_likelihood(r.state, self.data_, d) for r in self.chains_])
        posteriors = np.array(
            [log_posterior(r.state, self.data_, self.settings_) for r in self.chains_]
        )
        self.final_log_likelihoods_ = finals
        self.final_log_posteriors_ = posteriors
        # with a library the plain likelihood cannot compare chains fairly: always the posterior
        by_likelihood = self.select == "likelihood" and known is None
        self.selected_by_ = "likelihood" if by_likelihood else "posterior"
        self.best_chain_ = int(np.argmax(finals if by_likelihood else posteriors))
        scales = self.chains_[self.best_chain_].state.noise_scales
        self.noise_scales_ = None if scales is None else np.array(scales, dtype=float)
        self.segmentation_ = self.segmentation()
        return self

    def fit_predict(self, demos: Sequence[Demonstration | np.ndarray]) -> Segmentation:
        """:meth:`fit` and return ``segmentation_``."""
        return self.fit(demos).segmentation_

    def check_settings(self) -> None:
        """Refuse bad settings before any data is seen: the estimator's own and the
        sampler's (:meth:`SamplerSettings.validate`, with a stand-in prior of the AR order).

        Raises
        ------
        DemoskillError
            Naming the first bad setting.
        """
        self._check_settings()
        order = self.order
        if isinstance(order, bool) or not isinstance(order, int | np.integer) or order < 1:
            raise DemoskillError(f"order must be a positive integer; got {order!r}")
        prior = self.prior
        if prior is None:
            lags = int(order)
            prior = MNIWPrior(np.zeros((1, lags)), np.eye(lags), 3.0, np.eye(1))
        self._settings(prior, 1 if self.min_duration is None else self.min_duration).validate()

    def _check_settings(self) -> None:
        if self.equalize_speed not in (True, False, "auto"):
            raise DemoskillError(
                f"equalize_speed must be True, False or 'auto'; got {self.equalize_speed!r}"
            )
        if self.view not in VIEWS:
            raise DemoskillError(f"view must be one of {', '.join(VIEWS)}; got {self.view!r}")
        if self.select not in SELECTIONS:
            raise DemoskillError(
                f"select must be one of {', '.join(SELECTIONS)}; got {self.select!r}"
            )
        for name in ("n_chains", "n_iter"):
            _check_positive_int(name, getattr(self, name))
        if self.n_jobs is not None:
            _check_positive_int("n_jobs", self.n_jobs)
        if self.client is not None:
            from demoskill._parallel import check_client

            check_client(self.client)
        if self.known_skills is not None:
            from demoskill.segment.known import KnownSkills

            if not isinstance(self.known_skills, KnownSkills):
                raise DemoskillError(
                    "known_skills must be a KnownSkills (SkillLibrary.known_skills()); got "
                    f"{type(self.known_skills).__name__}"
                )
            if self.equalize_speed is True:
                raise DemoskillError(
                    "equalize_speed cannot be combined with known skills: the library's skills "
                    "were learned at the recorded rate of their demonstrations; segment with "
                    "equalize_speed=False"
                )

    def _decide_speed(self, arrays: list[np.ndarray], known: Any) -> tuple[bool, float]:
        """Whether to equalise speeds (``equalize_speed`` True, or ``"auto"`` and the
        demonstrations' speeds differ, never with known skills) and the speed ratio."""
        differ, ratio = speeds_differ(arrays)
        if self.equalize_speed == "auto":
            return differ and known is None, ratio
        return bool(self.equalize_speed), ratio

    def _run_chains(self, seeds: list[int]) -> list[ChainResult]:
        """The chains, locally (``n_jobs``) or on the cluster of ``client``; sets ``n_jobs_``."""
        iters = int(self.n_iter)
        if self.client is None:
            self.n_jobs_ = self._workers()
            return run_chains(self.data_, self.settings_, seeds, iters, self.n_jobs_, self.progress)
        from demoskill._parallel import using_client

        with using_client(self.client) as client:
            chains = run_chains(
                self.data_, self.settings_, seeds, iters, progress=self.progress, client=client
            )
            threads = sum(client.nthreads().values())
        self.n_jobs_ = max(1, min(threads, int(self.n_chains)))
        return chains

    def _workers(self) -> int:
        """Worker processes: ``n_jobs`` (default all CPUs), at most one per chain and at most
        :func:`demoskill.limits.max_jobs`."""
        return worker_count(self.n_jobs, self.n_chains)

    def normalizer_for(self, demos: Sequence[Demonstration]) -> Any:
        """The normaliser :meth:`fit` would fit to ``demos`` (without a library and without
        speed resampling: the rows as given), without sampling: a
        :class:`~demoskill.segment.tabletop.TabletopNormalizer` in the tabletop view, else the
        recorded channels' :class:`DifferenceNormalizer` (``None`` with ``normalize=False``).
        For a segmentation given by other means (``demoskill.learn(segmentation=...)``), so a
        library built from it is in the view this estimator segments in."""
        from demoskill.segment.tabletop import TabletopNormalizer

        self._check_settings()
        demos = [continuous_quaternions(d) if isinstance(d, Demonstration) else d for d in demos]
        if self._decide_view(demos, known=None) == "tabletop":
            return TabletopNormalizer().fit(demos)
        _, arrays = _as_arrays(demos)
        return self._recorded_normalizer(demos, arrays) if self.normalize else None

    def _recorded_normalizer(self, demos: Sequence[Any], arrays: list[np.ndarray]) -> Any:
        """A :class:`DifferenceNormalizer` of the recorded channels, fitted on ``demos``."""
        orientation = "lever" if self.normalize is True else str(self.normalize)
        named = all(isinstance(d, Demonstration) for d in demos)
        return DifferenceNormalizer(orientation).fit(list(demos) if named else arrays)

    def _decide_view(self, demos: Sequence[Any], known: Any) -> str:
        """``"tabletop"`` or ``"recorded"``: what the sampler sees (``view``; with a library,
        the library's view)."""
        from demoskill.segment.tabletop import TabletopNormalizer, has_tabletop_view

        if known is not None:
            return "tabletop" if isinstance(known.normalizer, TabletopNormalizer) else "recorded"
        if self.view == "recorded":
            return "recorded"
        named = all(isinstance(d, Demonstration) for d in demos)
        possible = named and has_tabletop_view(demos[0].channels)
        no_frames = isinstance(self.frames, str) and self.frames == "none"
        if self.view == "auto":
            return "tabletop" if possible and no_frames else "recorded"
        if not possible:
            raise DemoskillError(
                "view='tabletop' needs Demonstration objects with x y z channels (the end "
                "effector's position, z up); use view='recorded' for these data"
            )
        if not no_frames:
            raise DemoskillError(
                "view='tabletop' segments without positions, so skills cannot have frames: use "
                "frames='none' (frames are found after segmenting, demoskill.frames)"
            )
        return "tabletop"

    def _tabletop_arrays(
        self, demos: Sequence[Demonstration], arrays: list[np.ndarray]
    ) -> list[np.ndarray]:
        """The normalised tabletop view (:mod:`demoskill.segment.tabletop`) of ``arrays``,
        without a library.

        Speeds are equalised on the recorded channels first (measured alike in any turn of the
        scene, :func:`~demoskill.segment.tabletop.speed_normalizer`; ``x y`` and the
        quaternions resampled by a cubic spline, which commutes with the turn), so a faster
        demonstration is resampled before its per-row speeds are taken. Sets ``normalizer_``,
        ``equalized_speed_``, ``speed_ratio_`` and ``speed_warp_``.
        """
        from demoskill.segment.tabletop import (
            TabletopNormalizer,
            speed_normalizer,
            spline_resample_rows,
            tabletop_columns,
        )

        check_same_channels(demos)
        recorded = speed_normalizer(demos, arrays)
        scaled = [recorded.transform(a) for a in arrays]
        self.equalized_speed_, self.speed_ratio_ = self._decide_speed(scaled, None)
        if self.equalized_speed_:
            _, self.speed_warp_ = equalize_speed(scaled, min_rows=self.order + 2)
            position, quaternion, _ = tabletop_columns(tuple(demos[0].channels))
            turned = [*position[:2], *quaternion]
            arrays = [
                spline_resample_rows(a, m, turned)
                for a, m in zip(arrays, self.speed_warp_.n_resampled, strict=True)
            ]
        self.normalizer_ = TabletopNormalizer().fit_arrays(arrays, demos[0].channels)
        return [self.normalizer_.transform(a) for a in arrays]

    def _framed_data(self, demos, names: list[str], arrays: list[np.ndarray]) -> ARData:
        """The (normalised, resampled) ``arrays`` seen from the robot frame and each object's."""
        frame_names, origins, rotations = frame_transforms(demos, names, self.normalizer_)
        return framed_ar_data(arrays, self.order, origins, frame_names, rotations)

    def _frame_names(self, demos: Sequence[Demonstration | np.ndarray]) -> list[str]:
        """The object frames to use (``frames``); empty for the plain model."""
        if isinstance(self.frames, str):
            if self.frames == "none":
                return []
            if self.frames != "auto":
                raise DemoskillError(
                    f"frames must be 'auto', 'none' or a list of object names; got {self.frames!r}"
                )
            return common_objects(demos)
        names = [str(n) for n in self.frames]
        available = set(common_objects(demos))
        missing = [n for n in names if n not in available]
        if missing:
            raise DemoskillError(
                f"frames {missing} are not objects of every demonstration's scene (with x y z "
                f"channels); available: {sorted(available)}"
            )
        return names

    def _settings(self, prior: MNIWPrior, min_duration: Any) -> SamplerSettings:
        return SamplerSettings(
            prior=prior,
            order=self.order,
            gamma=self.gamma,
            alpha=self.alpha,
            kappa=self.kappa,
            c=self.c,
            gamma_prior=tuple(self.gamma_prior),
            alpha_prior=tuple(self.alpha_prior),
            kappa_prior=tuple(self.kappa_prior),
            c_prior=tuple(self.c_prior),
            sample_hyper=tuple(self.sample_hyper),
            moves=MOVES if self.moves is None else tuple(self.moves),
            split_merge_trials=self.split_merge_trials,
            birth_proposal=self.birth_proposal,
            max_skills=self.max_skills,
            min_duration=min_duration,
            init=self.init,
            noise_scales=bool(self.noise_scales),
        )

    def _orientation_rule(self) -> str | bool:
        """What ``normalize`` did: ``"lever"``, ``"paper"`` or ``False`` (for the settings)."""
        if self.normalizer_ is None:
            return False
        if self.view_ == "tabletop":
            return "tabletop"
        return "lever" if getattr(self.normalizer_, "lever_arm_", None) is not None else "paper"

    # -- queries ---------------------------------------------------------------------------
    def segmentation(self, chain: int | None = None) -> Segmentation:
        """The segmentation of chain ``chain`` (default: the best), without refitting."""
        if not hasattr(self, "chains_"):
            raise NotFittedError("BPARHMM is not fitted; call fit(demos) first")
        index = self.best_chain_ if chain is None else int(chain)
        if not 0 <= index < len(self.chains_):
            raise DemoskillError(f"chain must be in 0..{len(self.chains_) - 1}; got {chain!r}")
        known = self.settings_.known
        state = self.chains_[index].state
        labels, label_of_skill = compact_labels(padded_modes(state.modes, self.data_.n_rows))
        if known is not None:
            n_known = len(known.ids)
            known_labels = {
                label: int(known.ids[k]) for k, label in label_of_skill.items() if k < n_known
            }
        if self.speed_warp_ is not None:
            # a run shorter than a given row can vanish: keep the ids 0..K-1
            labels, renumber = compact_labels(labels_to_rows(labels, self.speed_warp_))
            label_of_skill = {
                k: renumber[lab] for k, lab in label_of_skill.items() if lab in renumber
            }
            if known is not None:
                known_labels = {
                    renumber[lab]: v for lab, v in known_labels.items() if lab in renumber
                }
        summaries = tuple(
            _summary(r, s, ll, lp)
            for r, s, ll, lp in zip(
                self.chains_,
                self._seeds,
                self.final_log_likelihoods_,
                self.final_log_posteriors_,
                strict=True,
            )
        )
        settings = self.settings_.to_dict()
        settings.update(
            normalize=self._orientation_rule(),
            chain=index,
            equalize_speed=self.equalized_speed_,
            speed_ratio=self.speed_ratio_,
            select=self.selected_by_,
        )
        if self.speed_warp_ is not None:
            settings["speed_warp"] = self.speed_warp_.to_dict()
        if known is not None:
            settings["known_skills"] = {str(k): v for k, v in sorted(known_labels.items())}
        settings.update(prior_scale=self.prior_scale, s0_factor=self.s0_factor)
        settings["frames"] = list(self.data_.frame_names)
        settings["view"] = self.view_
        if self.view_ == "tabletop":
            settings["view_channels"] = list(self.normalizer_.channels_)
        if state.noise_scales is not None:  # in demo order (names may repeat)
            settings["demo_noise_scales"] = [float(v) for v in state.noise_scales]
        if self.data_.frame_names:
            names = frame_names_of_skills(state, self.data_)
            by_label = sorted(label_of_skill.items(), key=lambda item: item[1])
            settings["skill_frames"] = {str(label): names[k] for k, label in by_label}
        return Segmentation(
            demos=tuple(
                DemoSegmentation(n, lab) for n, lab in zip(self._names, labels, strict=True)
            ),
            chains=summaries,
            best_chain=self.best_chain_,
            settings=settings,
        )


def _summary(result: ChainResult, seed: int, final_ll: float, final_lp: float) -> ChainSummary:
    return ChainSummary(
        seed=int(seed),
        log_likelihood=float(final_ll),
        log_posterior=float(final_lp),
        n_skills=int(result.state.n_skills),
        log_likelihood_trace=result.log_likelihood_trace,
        n_skills_trace=result.n_skills_trace,
    )


def check_rows(demos: Any, order: int) -> None:
    """Enough rows for the AR model, checked before any work.

    Every demonstration needs ``order + 1`` rows (one AR step), and all of them together at
    least one AR step per regressor of a skill's VAR model (channels x ``order``; the limit
    :func:`demoskill.limits.max_regressors_per_step`): a 50-row file with 10,000 columns is
    refused here instead of filling memory with (D r)^2 statistics.

    Raises
    ------
    SegmentationError
        Naming the demonstration (and its file) or the numbers and the limit's variable.
    """
    if isinstance(demos, np.ndarray | Demonstration) or not isinstance(demos, Sequence):
        return  # _as_arrays reports it
    shapes = [np.shape(d.values if isinstance(d, Demonstration) else d) for d in demos]
    if not shapes or any(len(shape) != 2 for shape in shapes):
        return
    for i, ((rows, _), demo) in enumerate(zip(shapes, demos, strict=True)):
        if rows < order + 1:
            raise SegmentationError(
                f"{_who(demo, i)} has {rows} row{'s' * (rows != 1)}; the AR({order}) model needs "
                f"at least {order + 1} (one step and the {order} before it)"
            )
    steps = sum(rows - order for rows, _ in shapes)
    regressors = shapes[0][1] * order
    limit = max_regressors_per_step()
    if regressors > limit * steps:
        raise SegmentationError(
            f"{len(shapes)} demonstration(s) give {steps} AR steps for {shapes[0][1]} channels "
            f"(AR order {order}: {regressors} regressors per skill); at most {limit:g} "
            f"regressor(s) per step are allowed, or a skill's dynamics are not determined by "
            f"the data. Record more rows or select fewer channels; to try anyway, raise the "
            f"limit with the environment variable {REGRESSORS_VARIABLE} (docs/reliability.md)"
        )


def _who(demo: Any, i: int) -> str:
    """``demos[i] 'name' (file)`` for messages."""
    if not isinstance(demo, Demonstration):
        return f"demos[{i}]"
    source = demo.metadata.get("source")
    where = f" ({source})" if source else ""
    return f"demos[{i}] {demo.name!r}{where}" if demo.name else f"demos[{i}]{where}"


def _check_positive_int(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise DemoskillError(f"{name} must be a positive integer; got {value!r}")


def labels_from_modes(modes: Sequence[np.ndarray], data: ARData) -> list[np.ndarray]:
    """One label per input row, skill ids compacted to ``0..K-1`` by first appearance.

    The first ``r`` rows of each demo (conditioning only) copy the label of row ``r``.
    """
    return compact_labels(padded_modes(modes, data.n_rows))[0]


def _as_arrays(demos: Sequence[Demonstration | np.ndarray]) -> tuple[list[str], list[np.ndarray]]:
    if isinstance(demos, np.ndarray | Demonstration):
        raise DemoskillError("demos must be a list of demonstrations or (T, D) arrays")
    names, arrays = [], []
    for i, d in enumerate(demos):
        if isinstance(d, Demonstration):
            names.append(d.name or f"demo{i}")
            arrays.append(np.asarray(d.values, dtype=float))
        else:
            try:
                a = np.asarray(d, dtype=float)
            except (TypeError, ValueError) as exc:
                raise DemoskillError(f"demos[{i}] is not a numeric array: {exc}") from None
            names.append(f"demo{i}")
            arrays.append(a)
    if not arrays:
        raise DemoskillError("no demonstrations to segment")
    return names, arrays
