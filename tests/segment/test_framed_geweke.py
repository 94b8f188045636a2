"""Geweke's joint-distribution test of the sweep with reference frames (Geweke 2004).

As ``test_geweke.py`` (the same priors and the same restricted IBP), for the model of
:mod:`demoskill.segment.framed`: scalar demos, AR order 1 with an intercept, two candidate
frames whose origins differ per demo. The forward simulator (written here) draws every variable
from the prior, each skill's frame uniformly, and the data given the state,
:math:`y_t = p + a (y_{t-1} - p) + b + e_t` with ``p`` the origin of the skill's frame in that
demo. The successive-conditional simulator alternates those data draws with one sweep. Besides
the hyperparameters, ``K+``, the AR coefficients, the noise and the self-transitions, the
statistics include the fraction of skills in the second frame and the mean intercept, so the
frame moves are checked too.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _exact import ibp_draw
from test_geweke import relative_scale_draw

from demoskill.segment import noise
from demoskill.segment.framed import framed_ar_data, own_frame_stats
from demoskill.segment.mniw import MNIWPrior
from demoskill.segment.sampler import MOVES, SamplerSettings, sweep
from demoskill.segment.state import ChainState

LENGTHS = (6, 6)  # rows per demo: 5 AR steps each after the conditioning row
INITIAL = (1.0, -0.5)
NU0, S0 = 10.0, 4.0  # E[sigma^2] = S0 / (nu0 - 2) = 0.5
PRIORS = {
    "gamma_prior": (4.0, 2.0),
    "alpha_prior": (4.0, 2.0),
    "kappa_prior": (4.0, 1.0),
    "c_prior": (4.0, 4.0),
}
MAX_SKILLS = 4
K_COLUMNS = np.diag([4.0, 2.0])  # column precision of (a, b)
ORIGINS = np.array([[0.0, 0.0], [1.5, -1.0]])  # frame f's origin in demo i
NAMES = (
    "gamma",
    "alpha",
    "kappa",
    "c",
    "K+",
    "mean a",
    "mean b",
    "mean log Sigma",
    "self-transitions",
    "frame 1",
)


def _settings(birth_proposal: str = "data") -> SamplerSettings:
    return SamplerSettings(
        prior=MNIWPrior([[0.0, 0.0]], K_COLUMNS, NU0, [[S0]]),
        order=1,
        moves=MOVES,
        sample_hyper=("gamma", "alpha", "kappa", "c"),
        max_skills=MAX_SKILLS,
        split_merge_trials=2,
        birth_proposal=birth_proposal,
        **PRIORS,
    )


def _batch_means_se(x: np.ndarray, n_batches: int = 10) -> np.ndarray:
    usable = x[: x.shape[0] // n_batches * n_batches]
    batches = usable.reshape(n_batches, -1, x.shape[1]).mean(axis=1)
    return batches.std(axis=0, ddof=1) / np.sqrt(n_batches)


def forward_state(
    rng: np.random.Generator, lengths=LENGTHS, noise_scales: bool = False
) -> ChainState:
    """Every variable from the prior, frames included (and two demos' relative noise scales,
    ``test_geweke.relative_scale_draw``)."""
    n_demos = len(lengths)
    while True:
        gamma = rng.gamma(PRIORS["gamma_prior"][0], 1 / PRIORS["gamma_prior"][1])
        c = rng.gamma(PRIORS["c_prior"][0], 1 / PRIORS["c_prior"][1])
        F = ibp_draw(gamma, c, n_demos, rng)
        if 1 <= F.shape[1] <= MAX_SKILLS and F.any(axis=1).all():
            break
    alpha = rng.gamma(PRIORS["alpha_prior"][0], 1 / PRIORS["alpha_prior"][1])
    kappa = rng.gamma(PRIORS["kappa_prior"][0], 1 / PRIORS["kappa_prior"][1])
    K = F.shape[1]
    sigma2 = S0 / 2 / rng.gamma(NU0 / 2, size=K)
    cov = np.linalg.inv(K_COLUMNS)
    A = np.stack([rng.multivariate_normal(np.zeros(2), s * cov) for s in sigma2])
    frames = rng.integers(ORIGINS.shape[0], size=K)
    eta, modes = [], []
    for i, rows in enumerate(lengths):
        weights = rng.gamma(alpha + kappa * np.eye(K))
        active = np.flatnonzero(F[i])
        P = weights[np.ix_(active, active)]
        P = P / P.sum(axis=1, keepdims=True)
        z = [rng.integers(active.size)]
        for _ in range(rows - 2):
            z.append(rng.choice(active.size, p=P[z[-1]]))
        eta.append(np.maximum(weights, np.finfo(float).tiny))
        modes.append(active[np.array(z)])
    return ChainState(
        features=F,
        modes=modes,
        A=A.reshape(K, 1, 2),
        Sigma=sigma2.reshape(K, 1, 1),
        eta=eta,
        gamma=float(gamma),
        alpha=float(alpha),
        kappa=float(kappa),
        c=float(c),
        frames=frames.astype(np.int64),
        noise_scales=relative_scale_draw(rng, n_demos) if noise_scales else None,
    )


def data_given_state(state: ChainState, lengths, rng: np.random.Generator) -> list[np.ndarray]:
    """y_t = p + a (y_{t-1} - p) + b + e_t, p the origin of the step's skill's frame, e_t of
    variance s_i Sigma_k with noise scales."""
    out = []
    for i, n in enumerate(lengths):
        y = np.empty(n)
        y[0] = INITIAL[i]
        s = 1.0 if state.noise_scales is None else float(state.noise_scales[i])
        for t, k in enumerate(state.modes[i], start=1):
            p = ORIGINS[state.frames[k], i]
            a, b = state.A[k, 0]
            y[t] = p + a * (y[t - 1] - p) + b + np.sqrt(s * state.Sigma[k, 0, 0]) * rng.normal()
        out.append(y[:, None])
    return out


def statistics(state: ChainState) -> np.ndarray:
    """NAMES (and NOISE_NAMES with noise scales)."""
    z = np.concatenate([np.r_[np.diff(m) == 0] for m in state.modes])
    extra = []
    if state.noise_scales is not None:
        u = float(np.log(state.noise_scales[0]))
        extra = [u, u * u]
    return np.array(
        [
            state.gamma,
            state.alpha,
            state.kappa,
            state.c,
            state.n_skills,
            float(np.mean(state.A[:, 0, 0])),
            float(np.mean(state.A[:, 0, 1])),
            float(np.mean(np.log(state.Sigma[:, 0, 0]))),
            float(np.mean(z)),
            float(np.mean(state.frames == 1)),
            *extra,
        ]
    )


def geweke_z(
    n_forward: int,
    n_sweeps: int,
    seed: int,
    lengths=LENGTHS,
    noise_scales: bool = False,
    **settings,
) -> np.ndarray:
    rng = np.random.default_rng(seed)
    sampler = dataclasses.replace(_settings(**settings), noise_scales=noise_scales)
    names = _names(noise_scales)
    forward = np.array(
        [statistics(forward_state(rng, lengths, noise_scales)) for _ in range(n_forward)]
    )
    state = forward_state(rng, lengths, noise_scales)
    chain = np.empty((n_sweeps, len(names)))
    for it in range(n_sweeps):
        arrays = data_given_state(state, lengths, rng)
        data = framed_ar_data(arrays, 1, ORIGINS[:, :, None], ["robot", "object"])
        state.cache.clear()
        state.stats = own_frame_stats(state, noise.working_data(state, data))
        state = sweep(state, data, sampler, rng)
        chain[it] = statistics(state)
    se = np.sqrt(forward.var(axis=0, ddof=1) / n_forward + _batch_means_se(chain) ** 2)
    z = (chain.mean(axis=0) - forward.mean(axis=0)) / se
    for name, f, s, zi in zip(names, forward.mean(axis=0), chain.mean(axis=0), z, strict=True):
        print(f"{name:>18}: forward {f:8.4f}  sampler {s:8.4f}  z = {zi:6.2f}")
    return z


def _names(noise_scales: bool) -> tuple[str, ...]:
    return NAMES + (("log s_1", "(log s_1)^2") if noise_scales else ())


def _assert_all_close(z: np.ndarray) -> None:
    # 10-12 statistics: |z| < 3.5 each is a family-wise level of about 0.005
    names = _names(z.size > len(NAMES))
    bad = [f"{n} (z = {v:.2f})" for n, v in zip(names, z, strict=True) if abs(v) >= 3.5]
    assert not bad, "Geweke test failed for " + ", ".join(bad)


def test_geweke_sweep_with_frames():
    """A short run in the default suite (frames are an option, not the default model)."""
    _assert_all_close(geweke_z(n_forward=4000, n_sweeps=1000, seed=31))


def test_geweke_sweep_with_frames_and_noise_scales():
    """Frames and per-demo noise scales together: the frame step must see the rescaled data
    (run on the recorded ones, (log s_1)^2 is off by z = -9)."""
    _assert_all_close(
        geweke_z(n_forward=4000, n_sweeps=2000, seed=41, lengths=(6, 11), noise_scales=True)
    )


@pytest.mark.slow
def test_geweke_sweep_with_frames_full_length():
    _assert_all_close(geweke_z(n_forward=20000, n_sweeps=5000, seed=31))


@pytest.mark.slow
def test_geweke_sweep_with_frames_long_windows():
    """Demos longer than the birth proposal's smallest window (random windows in a frame)."""
    _assert_all_close(geweke_z(n_forward=4000, n_sweeps=8000, seed=32, lengths=(31, 26)))
