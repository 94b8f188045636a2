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
    min_duration: int = 1,
    uniforms: np.ndarray | None = None,
) -> None:
    """Redraw every demo's mode sequence in place.

    Runs last at least ``min_duration`` steps (:mod:`demoskill.segment.duration`).
    ``messages`` (n_steps, >= :func:`forward.message_width`), if given, are every demo's
    filtered marginals under its current features and ``eta`` (left by the feature moves):
    then only the backward draws remain, every demo's in one call
    (:func:`forward.backward_samples`; the new mode sequences are views of one array); else
    the forward passes run here from ``log_lik``.
    ``uniforms`` (one per step) replace the draws from ``rng``.
    """
    u = rng.random(log_lik.shape[0]) if uniforms is None else uniforms
    if messages is not None:
        z = forward.backward_samples(
            messages, np.stack(state.eta), state.features, data.offsets, u, min_duration
        )
        offsets = data.offsets.tolist()
        state.modes = [z[offsets[i] : offsets[i + 1]] for i in range(state.n_demos)]
        return
    d = int(min_duration)
    if d > 1:  # the passes that keep every path that matters (forward.scaled_pass)
        lik, shift = forward.scaled_likelihoods(log_lik)
        messages = np.empty((log_lik.shape[0], forward.message_width(state.n_skills, d)))
        for i in range(state.n_demos):
            sl = data.demo_slice(i)
            active = state.active(i).astype(np.int64)
            forward.forward_scaled(
                lik[sl], shift[sl], log_lik[sl], state.eta[i], active, messages[sl], d
            )
        sample_modes(state, data, rng, log_lik, messages, d, u)
        return
    for i in range(state.n_demos):
        sl = data.demo_slice(i)
        active = state.active(i).astype(np.int64)
        trans = forward.transition_matrix(state.eta[i], active)
        alpha, _ = forward.forward_filter(np.ascontiguousarray(log_lik[sl][:, active]), trans)
        state.modes[i] = active[forward.backward_sample(alpha, trans, u[sl])]
