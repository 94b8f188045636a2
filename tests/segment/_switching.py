"""Synthetic demonstrations for the estimator tests: 2-D AR(1) series that switch between a
smooth and a noisy regime every ``period`` steps."""

from __future__ import annotations

import numpy as np


def switching_demos(rng: np.random.Generator, n: int, T: int, period: int) -> list[np.ndarray]:
    """``n`` series of lengths T, T+1, ..., alternating y_t = 0.9 y_{t-1} + 0.1 e_t and
    y_t = -0.5 y_{t-1} + e_t (e_t standard normal) every ``period`` steps."""
    out = []
    for i in range(n):
        y = np.zeros((T + i, 2))
        for t in range(1, T + i):
            a, s = (0.9, 0.1) if (t // period) % 2 == 0 else (-0.5, 1.0)
            y[t] = a * y[t - 1] + s * rng.standard_normal(2)
        out.append(y)
    return out
