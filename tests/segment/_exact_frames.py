"""Exact posterior over (F, z, frames) of a tiny BP-AR-HMM whose skills have reference frames.

A test helper written without the sampler's code (nothing from ``demoskill.segment``): it
extends ``_exact.py`` (whose IBP, mode and canonical-form pieces it reuses) to the model of
:mod:`demoskill.segment.framed` with D = 1 and AR order 1. Every skill k has a frame f_k, uniform
over F candidates; frame f has origin p[f][i] in demo i (p[0] = 0), and the skill's steps obey

    y_t - p = a_k (y_{t-1} - p) + b_k + e_t,   e_t ~ N(0, s2_k),   p = p[f_k][i],

with (a_k, b_k) | s2_k ~ N(0, s2_k K^-1) (K a 2 x 2 column precision) and s2_k ~
InvGamma(nu0 / 2, S0 / 2): the matrix-normal inverse-Wishart prior with D = 1 and two
regressors. ``log_evidence`` is the normal-inverse-gamma evidence of a linear regression with a
vector regressor, derived here:

    K_n = K + X'X,  m_n = K_n^-1 X'y,  a_n = (nu0 + n) / 2,
    b_n = S0 / 2 + (y'y - m_n' K_n m_n) / 2,
    log p(y | X) = -n/2 log 2 pi + 1/2 (log|K| - log|K_n|) + log Gamma(a_n) - log Gamma(a_0)
                   + a_0 log b_0 - a_n log b_n,   a_0 = nu0 / 2, b_0 = S0 / 2.

The class of a state is the canonical key of ``_exact.canonical_key`` plus the frames of the
used skills in their canonical order; the frames of owned-but-unused skills carry no data and
sum out to 1.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from _exact import canonical_key, log_ibp_labelled, log_modes_given_features
from scipy.special import gammaln, logsumexp


@dataclass(frozen=True)
class FramedModel:
    """Fixed hyperparameters of the enumerated model."""

    gamma: float = 1.0
    c: float = 1.0
    alpha: float = 1.0
    kappa: float = 2.0
    K: tuple[tuple[float, float], tuple[float, float]] = ((1.0, 0.0), (0.0, 0.5))
    nu0: float = 3.0
    S0: float = 1.0
    max_skills: int = 3


def log_evidence(y: np.ndarray, X: np.ndarray, model: FramedModel) -> float:
    """Normal-inverse-gamma evidence of y = X beta + e (module docstring)."""
    n = y.size
    if n == 0:
        return 0.0
    K = np.array(model.K, float)
    K_n = K + X.T @ X
    m_n = np.linalg.solve(K_n, X.T @ y)
    a_0, b_0 = model.nu0 / 2, model.S0 / 2
    a_n = a_0 + n / 2
    b_n = b_0 + 0.5 * (y @ y - m_n @ K_n @ m_n)
    return float(
        -0.5 * n * math.log(2 * math.pi)
        + 0.5 * (np.linalg.slogdet(K)[1] - np.linalg.slogdet(K_n)[1])
        + gammaln(a_n)
        - gammaln(a_0)
        + a_0 * math.log(b_0)
        - a_n * math.log(b_n)
    )


def skill_design(arrays, z, k, origin):
    """Targets y_t - p and regressors [y_{t-1} - p, 1] of skill k's steps, p per demo."""
    ys, xs = [], []
    for i, (a, zi) in enumerate(zip(arrays, z, strict=True)):
        a = np.asarray(a, float) - origin[i]
        rows = np.flatnonzero(np.asarray(zi) == k) + 1
        ys.append(a[rows])
        xs.append(np.column_stack([a[rows - 1], np.ones(rows.size)]))
    return np.concatenate(ys), np.concatenate(xs)


def exact_posterior(
    arrays: Sequence[np.ndarray], origins: np.ndarray, model: FramedModel
) -> dict[tuple, float]:
    """Probability of every class (canonical key of (F, z), frames of the used skills).

    ``origins[f][i]`` is frame f's origin in demo i (``origins[0]`` all zero).
    """
    n_frames = len(origins)
    n_demos = len(arrays)
    steps = [len(a) - 1 for a in arrays]
    patterns = [p for p in itertools.product((0, 1), repeat=n_demos) if any(p)]
    weights: dict[tuple, list[float]] = {}
    for k_plus in range(1, model.max_skills + 1):
        for columns in itertools.product(patterns, repeat=k_plus):
            F = np.array(columns, dtype=bool).T
            if not F.any(axis=1).all():
                continue
            log_f = log_ibp_labelled(F, model) - k_plus * math.log(n_frames)
            per_demo = [
                itertools.product(np.flatnonzero(F[i]).tolist(), repeat=steps[i])
                for i in range(n_demos)
            ]
            for z_tuple in itertools.product(*per_demo):
                z = [np.array(zi, dtype=np.int64) for zi in z_tuple]
                base = log_f + log_modes_given_features(z, F, model)
                key = canonical_key(F, z)
                order: list[int] = []
                for zi in z:
                    for k in zi.tolist():
                        if k not in order:
                            order.append(k)
                evidence = {
                    (k, f): log_evidence(*skill_design(arrays, z, k, origins[f]), model)
                    for k in order
                    for f in range(n_frames)
                }
                unused = k_plus - len(order)
                for frames in itertools.product(range(n_frames), repeat=len(order)):
                    lw = base + unused * math.log(n_frames)  # unused frames sum out
                    lw += sum(evidence[(k, f)] for k, f in zip(order, frames, strict=True))
                    weights.setdefault((key, frames), []).append(lw)
    keys = list(weights)
    lw = np.array([logsumexp(weights[k]) for k in keys])
    p = np.exp(lw - logsumexp(lw))
    return dict(zip(keys, p.tolist(), strict=True))


def framed_key(features: np.ndarray, modes: Sequence[np.ndarray], frames: np.ndarray) -> tuple:
    """The class of a sampler state: canonical key plus the used skills' frames in order."""
    order: list[int] = []
    for zi in modes:
        for k in np.asarray(zi).tolist():
            if k not in order:
                order.append(k)
    return canonical_key(features, modes), tuple(int(frames[k]) for k in order)
