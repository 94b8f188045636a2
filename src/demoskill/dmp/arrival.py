"""The goal-reaching phase: from the DMP's state at ``τ`` to rest exactly at the goal.

At ``t = τ`` the paper's system is still a spring on its way to the goal: a plan whose goal was
moved lags behind it (the attractor shifts from ``x0`` to ``g`` as ``1 - s``, 95 % done at
``τ``), and a segment cut out of a moving demonstration ends with a velocity. Waiting for the
spring's exponential tail to bring the distance under 0.1 % takes another ``0.3–0.7 τ``
(``(1 + ω t) e^{-ω t}`` with ``ω = √K / τ``), and never ends at rest. Instead, from the first
sample with ``t >= τ``, the error ``e = x - g`` follows the quintic that matches the state
``(e0, ė0, ë0)`` and reaches ``(0, 0, 0)`` after ``D`` (the minimum-jerk completion, Flash and
Hogan 1985):

.. math::

    e(t) = e_0 + \\dot e_0 t + \\tfrac12 \\ddot e_0 t^2 + c_3 t^3 + c_4 t^4 + c_5 t^5,
    \\qquad 0 \\le t \\le D

so the plan is twice continuously differentiable and ends exactly at the goal with zero
velocity and acceleration. ``D`` is the shortest whole number of output steps for which the
quintic is no more violent than the plan itself: its peak speed and peak acceleration stay
within those of the plan before ``τ`` (the movement's own scale, so the rule has no constant
in metres or seconds and is invariant to the units and to ``τ``).
"""

from __future__ import annotations

import math

import numpy as np

#: Points per candidate duration at which the quintic's speed and acceleration are checked.
CHECK_POINTS = 33


def quintic_coefficients(
    e0: np.ndarray, v0: np.ndarray, a0: np.ndarray, duration: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``c3, c4, c5`` of the quintic from ``(e0, v0, a0)`` to ``(0, 0, 0)`` at ``duration``.

    .. math::

        c_3 = -\\frac{20 e_0 + 12 \\dot e_0 D + 3 \\ddot e_0 D^2}{2 D^3}, \\quad
        c_4 = \\frac{30 e_0 + 16 \\dot e_0 D + 3 \\ddot e_0 D^2}{2 D^4}, \\quad
        c_5 = -\\frac{12 e_0 + 6 \\dot e_0 D + \\ddot e_0 D^2}{2 D^5}

    Parameters
    ----------
    e0, v0, a0 : (..., k) error, its rate and its second derivative at the start.
    duration : broadcastable to ``e0[..., :1]``, seconds (> 0).
    """
    d = np.asarray(duration, dtype=float)
    c3 = -(20.0 * e0 + 12.0 * v0 * d + 3.0 * a0 * d**2) / (2.0 * d**3)
    c4 = (30.0 * e0 + 16.0 * v0 * d + 3.0 * a0 * d**2) / (2.0 * d**4)
    c5 = -(12.0 * e0 + 6.0 * v0 * d + a0 * d**2) / (2.0 * d**5)
    return c3, c4, c5


def quintic_samples(
    e0: np.ndarray, v0: np.ndarray, a0: np.ndarray, duration: np.ndarray, times: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The quintic's value, rate and second derivative at ``times`` (held at 0 after ``D``).

    Parameters
    ----------
    e0, v0, a0 : (B, k). duration : (B,) seconds. times : (n,) seconds from the start.

    Returns
    -------
    e, e_dot, e_ddot : (n, B, k).
    """
    d = np.asarray(duration, dtype=float)[:, None]
    c3, c4, c5 = quintic_coefficients(e0, v0, a0, d)
    t = np.minimum(np.asarray(times, dtype=float)[:, None], d.T)[:, :, None]  # (n, B, 1)
    e = e0 + t * (v0 + t * (0.5 * a0 + t * (c3 + t * (c4 + t * c5))))
    rate = v0 + t * (a0 + t * (3.0 * c3 + t * (4.0 * c4 + t * 5.0 * c5)))
    curvature = a0 + t * (6.0 * c3 + t * (12.0 * c4 + t * 20.0 * c5))
    done = np.asarray(times, dtype=float)[:, None, None] >= d.T[:, :, None]
    return np.where(done, 0.0, e), np.where(done, 0.0, rate), np.where(done, 0.0, curvature)


def arrival_steps(
    e0: np.ndarray,
    v0: np.ndarray,
    a0: np.ndarray,
    peak_speed: np.ndarray,
    peak_acceleration: np.ndarray,
    dt: float,
    max_steps: int,
) -> np.ndarray:
    """Shortest number of output steps ``m`` for the quintic to stay within the plan's peaks.

    ``m`` is the smallest whole number in ``1..max_steps`` for which ``max_t ‖ė(t)‖ <=
    peak_speed`` and ``max_t ‖ë(t)‖ <= peak_acceleration`` over ``D = m dt``; if none
    qualifies, the one with the smallest excess ratio. Candidates: every ``m`` up to 16, then
    about 48 geometrically spaced ones (a longer phase changes the quintic slowly).

    Parameters
    ----------
    e0, v0, a0 : (B, k) state of the error at the start of the phase.
    peak_speed, peak_acceleration : (B,) norms of the plan's largest rate and second derivative.
    dt : output step, seconds. max_steps : >= 1.

    Returns
    -------
    (B,) int.
    """
    candidates = np.unique(
        np.concatenate(
            [
                np.arange(1, min(16, max_steps) + 1),
                np.round(np.geomspace(1, max_steps, 48)).astype(int),
            ]
        )
    )
    d = (candidates * dt)[:, None, None, None]  # (C, 1, 1, 1)
    c3, c4, c5 = quintic_coefficients(e0[None, None], v0[None, None], a0[None, None], d)
    t = np.linspace(0.0, 1.0, CHECK_POINTS)[None, :, None, None] * d  # (C, P, 1, 1)
    rate = v0 + t * (a0 + t * (3.0 * c3 + t * (4.0 * c4 + t * 5.0 * c5)))  # (C, P, B, k)
    curvature = a0 + t * (6.0 * c3 + t * (12.0 * c4 + t * 20.0 * c5))
    speed = np.sqrt(np.sum(rate**2, axis=3)).max(axis=1)  # (C, B)
    accel = np.sqrt(np.sum(curvature**2, axis=3)).max(axis=1)
    ratios = np.maximum(_ratio(speed, peak_speed[None]), _ratio(accel, peak_acceleration[None]))
    ok = ratios <= 1.0 + 1e-9
    first_ok = np.argmax(ok, axis=0)
    best = np.where(ok.any(axis=0), first_ok, np.argmin(ratios, axis=0))
    return candidates[best]


def _ratio(value: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """``value / limit``, with ``0 / 0 = 0`` (a plan that never moves needs no phase)."""
    limit = np.asarray(limit, dtype=float)
    safe = np.where(limit > 0.0, limit, 1.0)
    return np.where(limit > 0.0, value / safe, np.where(value > 0.0, math.inf, 0.0))
