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
) -> None:
    """Redraw every demo's mode sequence in place.

    ``messages`` (n_steps, >= K_i), if given, are every demo's filtered marginals under its
    current features and ``eta`` (left by the feature moves): then only the backward draws
    remain, every demo's in one call (:func:`forward.backward_samples`; the new mode
    sequences are views of one array); else the forward passes run here from ``log_lik``.
    """
    u = rng.random(log_lik.shape[0])
    if messages is not None:
        z = forward.backward_samples(messages, np.stack(state.eta), state.features, data.offsets, u)
        offsets = data.offsets.tolist()
        state.modes = [z[offsets[i] : offsets[i + 1]] for i in range(state.n_demos)]
        return
    for i in range(state.n_demos):
        sl = data.demo_slice(i)
        active = state.active(i).astype(np.int64)
        trans = forward.transition_matrix(state.eta[i], active)
        alpha, _ = forward.forward_filter(np.ascontiguousarray(log_lik[sl][:, active]), trans)
        state.modes[i] = active[forward.backward_sample(alpha, trans, u[sl])]
