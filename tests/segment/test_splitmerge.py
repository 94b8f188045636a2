"""The split-merge kernel agrees with its reference (the trials on the chain state one by one)."""

from __future__ import annotations

import numpy as np
import pytest

from demoskill.segment import splitmerge
from demoskill.segment.ardata import make_ar_data
from demoskill.segment.framed import framed_ar_data
from demoskill.segment.mniw import MNIWPrior
from demoskill.segment.sampler import SamplerSettings, init_state, sweep
from demoskill.segment.state import compute_stats


def _two_regimes(rng: np.random.Generator, n_demos: int = 3, T: int = 60) -> list[np.ndarray]:
    out = []
    for i in range(n_demos):
        y = np.zeros((T, 2))
        for t in range(1, T):
            a, s = (0.9, 0.1) if (t // 15 + i) % 2 == 0 else (-0.5, 1.0)
            y[t] = a * y[t - 1] + s * rng.standard_normal(2)
        out.append(y)
    return out


def _data(arrays: list[np.ndarray], framed: bool, rng: np.random.Generator):
    """The plain data, or the data with an intercept seen from 3 frames (origins per demo)."""
    if not framed:
        return make_ar_data(arrays, 1), MNIWPrior.from_data(arrays, 1)
    origins = np.zeros((3, len(arrays), 2))
    origins[1:] = rng.standard_normal((2, len(arrays), 2))
    data = framed_ar_data(arrays, 1, origins, ["robot", "a", "b"])
    return data, MNIWPrior.from_data(arrays, 1, intercept=True)


@pytest.mark.parametrize("framed", [False, True])
def test_split_merge_kernel_matches_reference(framed: bool, rng: np.random.Generator) -> None:
    arrays = _two_regimes(rng)
    data, prior = _data(arrays, framed, rng)
    settings = SamplerSettings(prior=prior, split_merge_trials=6, init_blocks=3)
    state = init_state(data, settings, rng)
    if framed:  # skills in every frame, so that splits and merges meet each case
        state.frames[:] = np.arange(state.n_skills) % data.n_frames
        state.stats = compute_stats(state, data)
    accepted, splits, merges = 0, 0, 0
    for trial in range(40):
        if trial % 8 == 0:
            sweep(state, data, settings, rng)
        randoms = splitmerge.draw_split_merge_randoms(
            state, data, settings, np.random.default_rng(trial)
        )
        # some trials with uniforms that accept nearly anything
        randoms = randoms._replace(accept=randoms.accept * (1.0 if trial % 2 else 1e-12))
        fast, ref = state.copy(), state.copy()
        n_fast = splitmerge.apply_split_merge(fast, data, settings, randoms)
        n_ref = splitmerge.split_merge_numpy(ref, data, settings, randoms)
        assert n_fast == n_ref
        np.testing.assert_array_equal(fast.features, ref.features)
        np.testing.assert_array_equal(fast.frames, ref.frames)
        for a, b in zip(fast.modes, ref.modes, strict=True):
            np.testing.assert_array_equal(a, b)
        for a, b in zip(fast.stats, ref.stats, strict=True):
            np.testing.assert_allclose(a, b, atol=1e-9)
        np.testing.assert_allclose(fast.A, ref.A)
        accepted += n_fast
        splits += fast.n_skills > state.n_skills
        merges += fast.n_skills < state.n_skills
        state = fast
        if framed:
            np.testing.assert_allclose(compute_stats(state, data)[0], state.stats[0], atol=1e-9)
    assert splits > 0 and merges > 0, (accepted, splits, merges)
    if framed:
        assert len(set(state.frames.tolist())) > 1, state.frames


def test_room_for_new_skills_appends_empty_columns(rng: np.random.Generator) -> None:
    N, K, D, Dr = 3, 4, 2, 3
    features = rng.random((N, K)) < 0.5
    stats = (
        rng.random((K, Dr, Dr)), rng.random((K, D, Dr)), rng.random((K, D, D)), rng.random(K)
    )  # fmt: skip
    frames = rng.integers(3, size=K).astype(np.int64)
    F, padded, fr = splitmerge._with_room(features, *stats, frames, 2)
    np.testing.assert_array_equal(F, np.hstack([features, np.zeros((N, 2), dtype=bool)]))
    for mine, s in zip(padded, stats, strict=True):
        np.testing.assert_array_equal(mine, np.concatenate([s, np.zeros((2, *s.shape[1:]))]))
    np.testing.assert_array_equal(fr, np.concatenate([frames, [0, 0]]))
    assert F.flags.c_contiguous and fr.dtype == np.int64
