"""The collapsed log posterior of a chain's final state: what picks the best chain.

Niekum et al. (2012) keep the chain with the highest log likelihood of its final feature
setting. :func:`log_posterior` scores that setting with the skills' dynamics :math:`\\theta`
and the transition weights :math:`\\eta` integrated out,

.. math::

    \\log p(F \\mid \\gamma, c) + \\sum_i \\log p(z^{(i)} \\mid F_i, \\alpha, \\kappa)
    + \\sum_k \\log p(Y_k),

the target of the split-merge moves (:mod:`demoskill.segment.splitmerge`), so every skill pays
its Occam factor. The plain :math:`\\log p(y \\mid F, \\theta, \\eta)` of
:func:`demoskill.segment.sampler.log_likelihood` depends on the last draw of :math:`\\theta` and
rewards a skill fitted to the very steps it explains; on mocap6 (10 chains x 1000 sweeps,
seeds 0-2) choosing by it gives Hamming 0.297, 0.287, 0.330, and by this posterior 0.269,
0.288, 0.258 (docs/segmentation.md).

The IBP term is that of :func:`~demoskill.segment.densities.log_ibp`, the probability of the
feature matrix up to the order of its columns (exact when no two skills have the same owners),
so chains with different numbers of skills compare fairly; ``tests/segment/test_posterior.py``
checks the whole score against the independent enumeration helper.

With known skills from a library (:mod:`demoskill.segment.known`) the first ``n_known``
features also carry their ownership prior and their *predictive* likelihood given the
library's data, :math:`\\log p(Y^\\text{lib}_k, Y_k) - \\log p(Y^\\text{lib}_k)`. With
candidate reference frames (:mod:`demoskill.segment.framed`) each skill's frame is integrated
out too: its term is :math:`\\log \\sum_f \\tfrac1F p(Y^{(f)}_k)` (a library skill keeps the frame
the library gave it).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from demoskill.segment import kernels, noise
from demoskill.segment.densities import log_ibp, log_modes_collapsed
from demoskill.segment.framed import collapsed_log_marginals
from demoskill.segment.splitmerge import prior_constants
from demoskill.segment.state import ChainState, compute_stats

if TYPE_CHECKING:
    from demoskill.segment.ardata import ARData
    from demoskill.segment.sampler import SamplerSettings


def log_posterior(state: ChainState, data: ARData, settings: SamplerSettings) -> float:
    """:math:`\\log p(F, z, y)` up to a constant, with :math:`\\theta, \\eta` integrated out
    (with noise scales :math:`\\log p(F, z, s, y)`: their prior and the recorded data's
    Jacobian, :mod:`demoskill.segment.noise`)."""
    lp = 0.0
    if state.noise_scales is not None:
        lp = noise.log_prior(state.noise_scales, settings.noise_scale_prior)
        lp += noise.log_jacobian(state, data)
        data = noise.working_data(state, data)
    return lp + _log_posterior(state, data, settings)


def _log_posterior(state: ChainState, data: ARData, settings: SamplerSettings) -> float:
    known = settings.known
    consts = prior_constants(settings.prior)
    nk = state.n_known if known is not None else 0
    F = state.features
    lp = log_ibp(F[:, nk:], state.gamma, state.c) if F.shape[1] > nk else 0.0
    N = state.n_demos
    if nk:
        denom = known.n_library_demos + N + state.c - 1.0
        for i in range(N):
            for k in range(nk):
                m = float(known.demo_counts[k] + F[:, k].sum() - F[i, k])
                lp += np.log(m / denom) if F[i, k] else np.log1p(-m / denom)
    for i in range(N):
        lp += log_modes_collapsed(
            state.modes[i], state.active(i), state.n_skills, state.alpha, state.kappa,
            int(settings.min_duration),
        )  # fmt: skip
    Sxx, Syx, Syy, n = compute_stats(state, data)  # each skill in its own frame
    collapsed = collapsed_log_marginals(state, data, settings.prior) if data.n_frames > 1 else None
    for k in range(state.n_skills):
        if k < nk:
            lib = (known.Sxx[k], known.Syx[k], known.Syy[k], float(known.n[k]))
            both = (lib[0] + Sxx[k], lib[1] + Syx[k], lib[2] + Syy[k], lib[3] + float(n[k]))
            lp += kernels.log_marginal(*both, *consts) - kernels.log_marginal(*lib, *consts)
        elif collapsed is not None:
            lp += float(collapsed[k])
        elif n[k] > 0:
            lp += kernels.log_marginal(Sxx[k], Syx[k], Syy[k], float(n[k]), *consts)
    return float(lp)
