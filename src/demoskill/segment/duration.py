"""A minimum duration of the skills: every run of a mode sequence lasts at least ``d`` steps.

The BP-AR-HMM's sticky transitions make a long stay likely, but the autoregressive likelihood
can still prefer a skill for a handful of steps: on real recordings, a short "transition"
skill between two others (docs/segmentation.md, "Minimum duration"). The model here forbids
it: every run of a demonstration's mode sequence except its last lasts at least ``d`` AR
steps,

.. math::

    p(z^{(i)} \\mid \\pi^{(i)}) = \\frac{1}{K_i} \\prod_{t \\,\\text{free}}
    \\pi^{(i)}_{z_t z_{t+1}} \\; \\mathbb{1}[\\text{every run but the last} \\ge d],

where the transition out of step ``t`` is *free* when the run containing ``t`` has lasted at
least ``d`` steps up to and including ``t``; before that the run goes on with probability
one. With ``d = 1`` every step is free: the plain model. It is a semi-Markov chain whose
durations are ``d - 1`` plus a geometric number of steps, and a plain HMM over the states
(skill, run length clipped at ``d``): the forward passes run over those ``K d`` states
(:func:`demoskill.segment.forward.expanded_chain`; the passes cost ``K^2 + O(K)`` a step), the
transition rows :math:`\\pi_j \\sim \\text{Dir}(\\alpha + \\kappa e_j)` are conditionally
conjugate with the counts of free transitions only, and the collapsed probability of ``z``
(split-merge, the chain's posterior) is the Dirichlet-multinomial of those counts, zero for
a sequence with a short run (a split that would make one is rejected).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import numba
import numpy as np

from demoskill.exceptions import DemoskillError
from demoskill.preprocess import DEFAULT_SMOOTHING_WINDOW

_jit = numba.njit(cache=True, nogil=True)

#: The default minimum duration of a skill (seconds): the smoothing window of the paper's
#: preprocessing (:func:`demoskill.preprocess.preprocess_paper`). Motion on a shorter time
#: scale is averaged away before segmenting, so a segment that short is not motion the data
#: still resolve: it is the boundary between two (docs/segmentation.md, "Minimum duration").
MIN_DURATION_S = DEFAULT_SMOOTHING_WINDOW


@_jit
def free_steps(z: np.ndarray, offsets: np.ndarray, d: int) -> np.ndarray:
    """``(n_steps,)`` bool: the transition out of step ``t`` is free (its run has lasted ``d``
    steps or more at ``t``), for every demo ``offsets[i]:offsets[i + 1]`` of ``z``; a demo's
    last step has no transition (``False``)."""
    free = np.zeros(z.shape[0], dtype=np.bool_)
    for i in range(offsets.shape[0] - 1):
        run = 0
        for t in range(offsets[i], offsets[i + 1]):
            run = run + 1 if t > offsets[i] and z[t] == z[t - 1] else 1
            free[t] = run >= d and t < offsets[i + 1] - 1
    return free


def free_steps_numpy(z: np.ndarray, offsets: np.ndarray, d: int) -> np.ndarray:
    """NumPy reference of :func:`free_steps` (run lengths from the run starts)."""
    free = np.zeros(z.size, dtype=bool)
    for r0, r1 in itertools.pairwise(offsets):
        zi = np.asarray(z[r0:r1])
        if zi.size == 0:
            continue
        starts = np.flatnonzero(np.r_[True, zi[1:] != zi[:-1]])
        run = np.arange(zi.size) - starts[np.searchsorted(starts, np.arange(zi.size), "right") - 1]
        free[r0:r1] = run + 1 >= d
        free[r1 - 1] = False
    return free


@_jit
def runs_long_enough(z: np.ndarray, d: int) -> bool:
    """Whether every run of the mode sequence ``z`` but its last lasts at least ``d`` steps."""
    run = 0
    for t in range(z.shape[0]):
        if t > 0 and z[t] != z[t - 1]:
            if run < d:
                return False
            run = 0
        run += 1
    return True


def min_duration_steps(demos: Sequence[Any], seconds: float = MIN_DURATION_S) -> int:
    """The default minimum duration of ``demos`` in AR steps: ``seconds`` at their rate (the
    median over demonstrations of their median row rate), at least 1; 1 when any of them is
    a plain array (no times)."""
    from demoskill.demo import Demonstration

    if seconds == 0 or not demos or not all(isinstance(d, Demonstration) for d in demos):
        return 1
    rates = [1.0 / float(np.median(np.diff(d.times))) for d in demos if len(d.times) > 1]
    return steps_of_duration(seconds, float(np.median(rates))) if rates else 1


def steps_of_duration(seconds: float, rate_hz: float) -> int:
    """A minimum duration in AR steps: ``seconds`` at ``rate_hz`` rows per second, rounded,
    at least 1."""
    if not (np.isfinite(seconds) and seconds >= 0):
        raise DemoskillError(f"a minimum duration must be >= 0 seconds; got {seconds!r}")
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise DemoskillError(f"a sampling rate must be > 0 Hz; got {rate_hz!r}")
    return max(1, math.floor(seconds * rate_hz + 0.5))  # half up, not to even
