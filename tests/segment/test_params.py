"""The per-sweep parameter kernel (eta directions, theta, hyperparameters) agrees with its
NumPy reference, and the eta refresh keeps what carries the data."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from demoskill.segment import params
from demoskill.segment.ardata import make_ar_data
from demoskill.segment.known import KnownSkills
from demoskill.segment.mniw import MNIWPrior
from demoskill.segment.sampler import SamplerSettings, init_state, sweep
from demoskill.segment.state import compute_stats


def _chain(rng: np.random.Generator, sweeps: int = 4):
    arrays = [np.cumsum(rng.standard_normal((50, 2)), axis=0) for _ in range(3)]
    data = make_ar_data(arrays, 1)
    settings = SamplerSettings(prior=MNIWPrior.from_data(arrays, 1))
    state = init_state(data, settings, rng)
    for _ in range(sweeps):
        sweep(state, data, settings, rng)
    return state, data, settings


def _known(state, n_known: int, rng: np.random.Generator) -> KnownSkills:
    """Library statistics for the first ``n_known`` skills (positive definite Sxx)."""
    D, Dr = state.A.shape[1:]
    X = rng.standard_normal((n_known, 30, Dr))
    Y = rng.standard_normal((n_known, 30, D))
    return KnownSkills(
        ids=np.arange(n_known),
        Sxx=np.einsum("kti,ktj->kij", X, X),
        Syx=np.einsum("kti,ktj->kij", Y, X),
        Syy=np.einsum("kti,ktj->kij", Y, Y),
        n=np.full(n_known, 30.0),
        demo_counts=np.ones(n_known, dtype=np.int64),
        n_library_demos=2,
    )


@pytest.mark.parametrize(
    ("moves", "n_known"),
    [
        ((True, True, True), 0),
        ((True, False, True), 0),
        ((False, True, True), 0),
        ((False, False, True), 0),
        ((True, True, False), 0),
        ((True, True, True), 2),
    ],
    ids=["all", "no-theta", "no-eta", "hyper-only", "no-hyper", "known-skills"],
)
def test_parameter_kernel_matches_numpy(moves, n_known, rng: np.random.Generator) -> None:
    state, data, settings = _chain(rng)
    if n_known:
        settings = dataclasses.replace(settings, known=_known(state, n_known, rng))
        state.n_known = n_known
        state.features[:, :n_known] = True  # every demo uses the library skills too
    state.stats = compute_stats(state, data)
    eta, theta, hyper = moves
    results = []
    for kernel in (params.parameter_kernel, params.parameter_kernel_numpy):
        trial = state.copy()
        params.update_parameters(
            trial, settings, np.random.default_rng(5), eta, theta, hyper, kernel=kernel
        )
        results.append(trial)
    a, b = results
    np.testing.assert_allclose(np.stack(a.eta), np.stack(b.eta), rtol=1e-10, atol=1e-300)
    for name in ("A", "Sigma", "L_sigma"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-9, atol=1e-12)
    for name in ("gamma", "alpha", "kappa", "c"):
        assert getattr(a, name) == pytest.approx(getattr(b, name), rel=1e-10)
    # each flag changes what it names and nothing else
    assert (not np.array_equal(np.stack(a.eta), np.stack(state.eta))) == eta
    assert (not np.array_equal(a.A, state.A)) == theta
    assert (a.gamma != state.gamma) == hyper  # a Gibbs draw: always moves


def test_eta_refresh_keeps_the_owned_directions(rng: np.random.Generator) -> None:
    """The refresh redraws each owned row's scale and every auxiliary entry, never the
    direction of an owned row (it carries the modes' transitions)."""
    state, _, _ = _chain(rng)
    before = [e.copy() for e in state.eta]
    params.refresh_eta(state, rng)
    for i, (old, new) in enumerate(zip(before, state.eta, strict=True)):
        a = state.active(i)
        old_block, new_block = old[np.ix_(a, a)], new[np.ix_(a, a)]
        np.testing.assert_allclose(
            new_block / new_block.sum(axis=1, keepdims=True),
            old_block / old_block.sum(axis=1, keepdims=True),
            rtol=1e-12,
        )
        assert not np.allclose(new_block.sum(axis=1), old_block.sum(axis=1))
        outside = ~np.outer(state.features[i], state.features[i])
        if outside.any():
            assert np.all(new[outside] != old[outside])
        assert np.all(new > 0)


def test_owned_row_scaling_matches_numpy(rng: np.random.Generator) -> None:
    N, K = 3, 5
    features = rng.random((N, K)) < 0.5
    features[:, 0] = True
    eta = rng.gamma(1.0, size=(N, K, K))
    aux = rng.gamma(0.5, size=(N, K, K))
    aux[0, 1, 2] = 0.0  # floored at the smallest positive float
    diagonal = rng.gamma(3.0, size=(N, K))
    scales = rng.gamma(4.0, size=(N, K))
    fast, ref = eta.copy(), eta.copy()
    params._scale_owned_rows(fast, features, aux, diagonal, scales)
    params._scale_owned_rows_numpy(ref, features, aux, diagonal, scales)
    np.testing.assert_allclose(fast, ref, rtol=1e-14, atol=0.0)
    assert np.all(fast > 0)
