"""The collapsed log posterior that picks the best chain, against the enumeration helper."""

from __future__ import annotations

import numpy as np
import pytest
from _exact import (
    TinyModel,
    ar1_design,
    log_data_given_modes,
    log_ibp_labelled,
    log_modes_given_features,
)
from test_exact_enumeration import ARRAYS, FULL, _settings

from demoskill.segment.ardata import make_ar_data
from demoskill.segment.estimator import BPARHMM
from demoskill.segment.posterior import log_posterior
from demoskill.segment.sampler import init_state, sweep


def test_log_posterior_is_the_exact_joint_up_to_a_constant():
    """Over the states a chain visits, ``log_posterior`` minus the independently written
    ``log P(F) + log p(z | F) + log p(y | z)`` is one constant. The helper's ``P(F)`` is that
    of one labelled matrix, ``1 / K+!`` of its column orders; the sampler's IBP term scores the
    class of all column orders (exactly, when no two skills have the same owners), so the two
    differ by ``log K+!``."""
    import math

    model = TinyModel()
    data = make_ar_data([a[:, None] for a in ARRAYS], 1)
    settings = _settings(model, FULL)
    rng = np.random.default_rng(3)
    state = init_state(data, settings, rng)
    ys, xs = ar1_design(ARRAYS)
    gaps, sizes = [], set()
    for _ in range(300):
        sweep(state, data, settings, rng)
        F, z = state.features.astype(bool), [np.asarray(m) for m in state.modes]
        exact = log_ibp_labelled(F, model) + log_modes_given_features(z, F, model)
        exact += log_data_given_modes(ys, xs, z, model)
        K = F.shape[1]
        gaps.append(log_posterior(state, data, settings) - exact - math.lgamma(K + 1))
        sizes.add(K)
    assert len(sizes) >= 2  # the check spans states with different numbers of skills
    np.testing.assert_allclose(gaps, gaps[0], atol=1e-8)


def test_best_chain_by_posterior_or_likelihood():
    """The two rules see the same chains (selection never touches sampling) and here disagree,
    so each must pick its own argmax."""
    rng = np.random.default_rng(1)
    arrays = [np.cumsum(rng.normal(size=(30, 2)), axis=0) for _ in range(3)]
    picked = {}
    for select in ("posterior", "likelihood"):
        seg = BPARHMM(n_chains=3, n_iter=10, random_state=5, select=select).fit_predict(arrays)
        score = "log_posterior" if select == "posterior" else "log_likelihood"
        assert seg.best_chain == int(np.argmax([getattr(c, score) for c in seg.chains]))
        assert seg.settings["select"] == select
        picked[select] = seg.best_chain
    assert picked["posterior"] != picked["likelihood"]
    with pytest.raises(Exception, match="select must be one of"):
        BPARHMM(n_chains=1, n_iter=1, select="max").fit(arrays)
