"""The births-and-deaths kernel agrees with its NumPy reference, move by move."""

from __future__ import annotations

import numpy as np
import pytest

from demoskill.segment import features, forward
from demoskill.segment.ardata import make_ar_data
from demoskill.segment.framed import framed_ar_data
from demoskill.segment.mniw import MNIWPrior
from demoskill.segment.sampler import SamplerSettings, init_state, skill_log_likelihoods, sweep


@pytest.mark.parametrize("framed", [False, True])
@pytest.mark.parametrize("proposal", ["data", "prior"])
def test_births_and_deaths_match_numpy(
    proposal: str, framed: bool, rng: np.random.Generator
) -> None:
    arrays = [np.cumsum(rng.standard_normal((60, 2)), axis=0) for _ in range(4)]
    if framed:  # 3 frames with origins per demo; skills spread over them
        origins = np.zeros((3, 4, 2))
        origins[1:] = 3.0 * rng.standard_normal((2, 4, 2))
        data = framed_ar_data(arrays, 1, origins, ["robot", "a", "b"])
        prior = MNIWPrior.from_data(arrays, 1, intercept=True)
    else:
        data, prior = make_ar_data(arrays, 1), MNIWPrior.from_data(arrays, 1)
    settings = SamplerSettings(prior=prior, birth_proposal=proposal, birth_window=(5, 20))
    state = init_state(data, settings, rng)
    for _ in range(3):
        sweep(state, data, settings, rng)
    if framed:
        state.frames[:] = np.arange(state.n_skills) % data.n_frames
        state.cache.clear()  # the likelihood matrix follows the frames
    pa = settings.prior.arrays
    prior = (pa.M, pa.chol_K, pa.chol_S0, pa.nu0, pa.K, pa.MK, pa.MKM, pa.S0)
    log_lik = skill_log_likelihoods(state, data)
    lik, shift = forward.scaled_likelihoods(log_lik)
    kinds, born, dead = [], [], []
    for trial in range(30):
        randoms = features.draw_birth_randoms(state, data, settings, np.random.default_rng(trial))
        # every other trial with uniforms that accept nearly anything: births and deaths happen
        randoms = randoms._replace(accept=randoms.accept * (0.5 if trial % 2 else 1e-30))
        results = []
        for kernel in (features.births_and_deaths, features.births_and_deaths_numpy):
            F = state.features.copy()
            demo_ll = np.full(state.n_demos, np.nan)
            messages = np.empty((log_lik.shape[0], state.n_skills + 1))
            out = kernel(
                lik, shift, log_lik, data.frame_design, state.frames, data.offsets, F,
                np.stack(state.eta), state.A, state.L_sigma, demo_ll, 0, 2.0, -1,
                proposal == "data", prior, randoms, messages,
            )  # fmt: skip
            results.append((F, demo_ll, out))
        (F1, ll1, out1), (F2, ll2, out2) = results
        np.testing.assert_array_equal(F1, F2)
        np.testing.assert_allclose(ll1, ll2, atol=1e-8)
        for a, b in zip(out1, out2, strict=True):
            np.testing.assert_allclose(a, b, atol=1e-8)
        kinds.extend(out1[0].tolist())
        born.extend(out1[-1][out1[0] == 1].tolist())
        dead.extend(state.frames[out1[1][out1[0] == 2]].tolist())
    counts = np.bincount(kinds, minlength=3)
    assert counts[1] > 0 and counts[2] > 0, f"no births or no deaths: {counts}"
    if framed:  # births in several frames and deaths of skills outside frame 0
        assert len(set(born)) > 1 and max(dead) > 0, (born, dead)
    else:
        assert set(born) == {0}
