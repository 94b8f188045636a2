"""Blocked Gibbs update of the mode sequences: forward filtering, backward sampling (FFBS).

Given the skills demo ``i`` owns, their AR parameters and the demo's transition matrix
:math:`\\pi^{(i)}` (row-normalised ``eta`` block), :math:`z^{(i)}_{1:T}` is drawn exactly from
:math:`p(z^{(i)} \\mid y^{(i)}, F_i, \\theta, \\eta^{(i)})` with a uniform initial distribution
over the owned skills (Fox et al. 2009; Scott 2002 for FFBS).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from demoskill.segment import kernels
from demoskill.segment.state import ChainState

if TYPE_CHECKING:
    from demoskill.segment.ardata import ARData


def sample_modes(
    state: ChainState, data: ARData, rng: np.random.Generator, log_lik: np.ndarray
) -> None:
    """Redraw every demo's mode sequence in place."""
    for i in range(state.n_demos):
        active = state.active(i).astype(np.int64)
        trans = kernels.transition_matrix(state.eta[i], active)
        alpha, _ = kernels.forward_filter(
            np.ascontiguousarray(log_lik[data.demo_slice(i)][:, active]), trans
        )
        u = rng.random(alpha.shape[0])
        state.modes[i] = active[kernels.backward_sample(alpha, trans, u)]
