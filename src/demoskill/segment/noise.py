"""Per-demonstration noise scales: one demonstration may follow its skills less closely.

The BP-AR-HMM gives skill ``k`` one noise covariance :math:`\\Sigma_k` in every demonstration.
Demonstrations of one task differ in how closely they follow it: a faster one lags further
behind what the demonstrator meant (a robot's servos, a person's hand), a careless one wobbles
more. With a second-order skill, whose noise is small, such a demonstration gets skills of its
own though it does the same thing (docs/segmentation.md, "Demonstrations in any arrangement").
Here demonstration ``i`` has a noise scale :math:`s_i` and skill ``k``'s noise in it is
:math:`s_i \\Sigma_k`:

.. math::

    y_t = A_k x_t + e_t, \\quad e_t \\sim N(0, s_i \\Sigma_k), \\qquad
    s_i \\sim \\text{InvGamma}(a, b).

Given :math:`s`, demonstration ``i``'s regression pairs :math:`(y_t, x_t)` divided by
:math:`\\sqrt{s_i}` follow the plain model (the AR map is linear; an intercept's constant is
divided too), so every move of the sampler runs unchanged on the rescaled data
(:func:`rescaled_data`). The density of the recorded data is that of the rescaled data times
:math:`s_i^{-D/2}` per step (:func:`log_jacobian`), a factor that every skill of a step shares:
it cancels in the acceptance ratio of every move except the update of :math:`s` itself, which is
Gibbs (:func:`sample_noise_scales`):

.. math::

    s_i \\mid \\theta, z, y \\sim \\text{InvGamma}\\Big(a + \\tfrac{n_i D}{2},\\;
    b + \\tfrac12 \\sum_t r_t^\\top \\Sigma_{z_t}^{-1} r_t\\Big), \\qquad r_t = y_t - A_{z_t} x_t,

on the recorded data, each skill in its own frame (``n_i`` the demonstration's AR steps), when
a library's demonstrations (at scale 1) anchor the common scale. Without a library only the
scales relative to each other are free, :math:`\\prod_i s_i = 1`: a factor common to every
:math:`s_i` is a factor of every :math:`\\Sigma_k`, which :math:`\\Sigma`'s prior already sets
(left free, it drifts along that ridge and changes what ``S0`` means); a Metropolis step on pairs
of :math:`\\log s_i` samples that conditional (:func:`relative_scales_mh`). One demonstration
alone keeps :math:`s = 1`, the plain model.

Verified against brute force (the rescaled data against the weighted regression, the
likelihood against the scaled noise's densities, the conditional on a grid), by exact
enumeration with the relative scales integrated out and by Geweke's test
(``tests/segment/test_noise.py``, ``test_exact_enumeration.py``, ``test_geweke.py``).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg import solve_triangular
from scipy.special import gammaln

if TYPE_CHECKING:
    from demoskill.segment.ardata import ARData
    from demoskill.segment.state import ChainState

#: Default ``(a, b)`` (shape, scale) of the inverse-gamma prior of every scale: mean
#: ``b / (a - 1) = 1`` and standard deviation 1; a demonstration's own steps (hundreds times
#: ``D / 2``) dominate it. Without a library only ``b`` matters: on the plane
#: ``sum_i log s_i = 0`` the shape's factor ``prod_i s_i^-a`` is 1.
NOISE_SCALE_PRIOR = (3.0, 2.0)


def rescaled_data(data: ARData, scales: np.ndarray) -> ARData:
    """``data`` with demonstration ``i``'s rows of ``Y`` and ``X`` divided by
    ``sqrt(scales[i])``, in every frame."""
    weights = 1.0 / np.sqrt(np.asarray(scales, dtype=np.float64))
    per_row = np.repeat(weights, data.lengths)[:, None]

    def one(view: ARData) -> ARData:
        return dataclasses.replace(
            view,
            Ys=[y * w for y, w in zip(view.Ys, weights, strict=True)],
            Xs=[x * w for x, w in zip(view.Xs, weights, strict=True)],
            Y=view.Y * per_row,
            X=view.X * per_row,
            design=np.ascontiguousarray(view.design * per_row),
            shifted=(),
        )

    return dataclasses.replace(one(data), shifted=tuple(one(v) for v in data.shifted))


def working_data(state: ChainState, data: ARData) -> ARData:
    """The data the moves see: ``data`` itself without noise scales, else the rescaled data
    (cached on the state for these scales)."""
    if state.noise_scales is None:
        return data
    key = np.asarray(state.noise_scales).tobytes()
    cached = state.cache.get("noise_data")
    if cached is not None and cached[0] is data and cached[1] == key:
        return cached[2]
    work = rescaled_data(data, state.noise_scales)
    state.cache["noise_data"] = (data, key, work)
    return work


def log_jacobian(state: ChainState, data: ARData) -> float:
    """``log p(y | ...) - log p(y / sqrt(s) | ...)``: ``-D/2 sum_i n_i log s_i``."""
    if state.noise_scales is None:
        return 0.0
    return float(-0.5 * data.n_dims * np.sum(data.lengths * np.log(state.noise_scales)))


def log_prior(scales: np.ndarray, prior: tuple[float, float] = NOISE_SCALE_PRIOR) -> float:
    """Sum of the inverse-gamma log densities of ``scales``."""
    a, b = prior
    s = np.asarray(scales, dtype=np.float64)
    return float(np.sum(a * np.log(b) - gammaln(a) - (a + 1.0) * np.log(s) - b / s))


def residual_quadratic_forms(state: ChainState, data: ARData) -> np.ndarray:
    """Per demonstration, :math:`\\sum_t r_t^\\top \\Sigma_{z_t}^{-1} r_t` on the recorded data
    ``data``, each skill in its own frame (one pass over the skills)."""
    z = state.all_modes()
    demo_of_step = np.repeat(np.arange(state.n_demos), data.lengths)
    out = np.zeros(state.n_demos)
    for k in np.unique(z):
        rows = np.flatnonzero(z == k)
        view = data.view(int(state.frames[k]))
        r = view.Y[rows] - view.X[rows] @ state.A[k].T
        u = solve_triangular(np.linalg.cholesky(state.Sigma[k]), r.T, lower=True)
        out += np.bincount(demo_of_step[rows], weights=np.sum(u * u, axis=0), minlength=out.size)
    return out


def noise_scale_posterior(
    state: ChainState, data: ARData, prior: tuple[float, float] = NOISE_SCALE_PRIOR
) -> tuple[np.ndarray, np.ndarray]:
    """Shape and scale of every :math:`s_i`'s inverse-gamma conditional (module docstring)."""
    a, b = prior
    shape = a + 0.5 * data.n_dims * data.lengths.astype(np.float64)
    scale = b + 0.5 * residual_quadratic_forms(state, data)
    return shape, scale


def sample_noise_scales(
    state: ChainState,
    data: ARData,
    rng: np.random.Generator,
    prior: tuple[float, float] = NOISE_SCALE_PRIOR,
    anchored: bool = False,
) -> None:
    """Update every demonstration's noise scale given ``θ`` and ``z`` (in place); ``data`` are
    the recorded (not rescaled) data.

    ``anchored`` (a library's demonstrations, at scale 1, fix the common scale): a Gibbs draw
    of every :math:`s_i` from its inverse-gamma conditional. Otherwise only the scales
    *relative* to each other are free, :math:`\\prod_i s_i = 1` (a common factor of every
    :math:`s_i` is a factor of every :math:`\\Sigma_k`, which the prior of :math:`\\Sigma`
    already sets; left free it would drift along the ridge and change what ``S0`` means), and
    :func:`relative_scales_mh` updates them.
    """
    shape, scale = noise_scale_posterior(state, data, prior)
    if anchored:
        state.noise_scales = scale / rng.gamma(shape)
        return
    n = state.n_demos
    steps = RELATIVE_STEPS_PER_DEMO * n if n > 1 else 0  # one demonstration keeps s = 1
    pairs = rng.integers(0, n, size=(steps, 2))
    normals = rng.standard_normal(steps)
    uniforms = rng.random(steps)
    state.noise_scales = relative_scales_mh(
        state.noise_scales, shape, scale, pairs, normals, uniforms
    )


#: Metropolis steps (pairs of demonstrations) per demonstration and sweep of the relative
#: scales; each costs a few floating-point operations (the quadratic forms do not change).
RELATIVE_STEPS_PER_DEMO = 10


def relative_scales_mh(
    scales: np.ndarray,
    shape: np.ndarray,
    scale: np.ndarray,
    pairs: np.ndarray,
    normals: np.ndarray,
    uniforms: np.ndarray,
) -> np.ndarray:
    """Random-walk Metropolis on :math:`u = \\log s` restricted to :math:`\\sum_i u_i = 0`.

    The target on that plane is :math:`\\prod_i s_i^{-a_i} e^{-b_i / s_i}` (each
    :math:`s_i`'s inverse-gamma conditional with shape ``a_i`` and scale ``b_i``, times the
    :math:`s_i` of the change to :math:`u_i`). A step moves one pair, :math:`u_i + \\delta`,
    :math:`u_j - \\delta`, with :math:`\\delta = 2.4 \\epsilon / \\sqrt{a_i + a_j}` (the
    target's curvature along the pair; it depends on the data only, so the proposal is
    symmetric); ``pairs`` with ``i == j`` are skipped. Random numbers are given.
    """
    u = np.log(np.asarray(scales, dtype=np.float64)).copy()
    u -= u.mean()
    for (i, j), eps, v in zip(pairs, normals, uniforms, strict=True):
        if i == j:
            continue
        delta = 2.4 * eps / np.sqrt(shape[i] + shape[j])
        old = _log_target(u[i], shape[i], scale[i]) + _log_target(u[j], shape[j], scale[j])
        new = _log_target(u[i] + delta, shape[i], scale[i]) + _log_target(
            u[j] - delta, shape[j], scale[j]
        )
        if np.log(v) < new - old:
            u[i] += delta
            u[j] -= delta
    return np.exp(u)


def _log_target(u: float, shape: float, scale: float) -> float:
    return float(-shape * u - scale * np.exp(-u))
