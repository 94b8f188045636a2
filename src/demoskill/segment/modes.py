"""Blocked Gibbs update of the mode sequences: forward filtering, backward sampling (FFBS).

Given the skills demo ``i`` owns, their AR parameters and the demo's transition matrix
:math:`\\pi^{(i)}` (row-normalised ``eta`` block), :math:`z^{(i)}_{1:T}` is drawn exactly from
:math:`p(z^{(i)} \\mid y^{(i)}, F_i, \\theta, \\eta^{(i)})` with a uniform initial distribution
over the owned skills (Fox et al. 2009; Scott 2002 for FFBS).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from demoskill.segment import forward
from demoskill.segment.state import ChainState

if TYPE_CHECKING:
    from demoskill.segment.ardata import ARData


def sample_modes(
    state: ChainState,
    data: ARData,
    rng: np.random.Generator,
    log_lik: np.ndarray,
    messages: np.ndarray | None = None,
    valid: np.ndarray | None = None,
) -> None:
    """Redraw every demo's mode sequence in place.

    ``messages`` (n_steps, >= K_i) are filtered marginals already computed under the demo's
    current features and ``eta`` (by the shared-feature flips) for the demos where ``valid``
    is true: those need only the backward draw.
    """
    u = rng.random(log_lik.shape[0])
    for i in range(state.n_demos):
        sl = data.demo_slice(i)
        active = state.active(i).astype(np.int64)
        trans = forward.transition_matrix(state.eta[i], active)
        if messages is not None and valid is not None and valid[i]:
            alpha = messages[sl]
        else:
            alpha, _ = forward.forward_filter(np.ascontiguousarray(log_lik[sl][:, active]), trans)
        state.modes[i] = active[forward.backward_sample(alpha, trans, u[sl])]
