"""Cost of the minimum duration: a forward pass over (skill, run length) states against the
plain pass, in one process.

    python benchmarks/bench_duration.py [--steps 400] [--repeats 300]

For ``K`` owned skills (4, 8, 12, 16) and minimum durations ``d`` (1, 2, 5, 10, 20 steps),
the time per step of :func:`demoskill.segment.forward.scaled_pass` (no messages, no bound)
on log densities of scale 3, and its ratio to the same pass at ``d = 1`` (the plain BP-AR-HMM
kernel; the best of three rounds each). For context, the same pass through the NumPy
reference of the expanded chain (:func:`forward.forward_log_likelihood_numpy`, the plain HMM
over ``K d`` states in logarithms) at ``K = 8``. A sweep's cost is mostly these passes
(docs/segmentation.md, "Speed"): the ratio is about what a sweep costs more.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def _case(K: int, T: int, seed: int = 0):
    from demoskill.segment import forward

    rng = np.random.default_rng(seed)
    log_lik = 3.0 * rng.standard_normal((T, K))
    eta = rng.gamma(1.0, size=(K, K)) + 50.0 * np.eye(K)
    lik, shift = forward.scaled_likelihoods(log_lik)
    active = np.arange(K)
    return log_lik, eta, lik, shift, active, forward.transition_matrix(eta, active)


def time_pass(K: int, d: int, T: int, repeats: int) -> float:
    """Best of three: nanoseconds per step of one scaled pass."""
    from demoskill.segment import forward

    log_lik, _, lik, shift, active, P = _case(K, T)
    none, unbounded = np.empty((0, 0)), np.empty(0)
    forward.scaled_pass(lik, shift, log_lik, P, active, none, unbounded, -np.inf, d)  # compile
    best = np.inf
    for _ in range(3):
        began = time.perf_counter()
        for _ in range(repeats):
            forward.scaled_pass(lik, shift, log_lik, P, active, none, unbounded, -np.inf, d)
        best = min(best, (time.perf_counter() - began) / repeats / T * 1e9)
    return best


def time_reference(K: int, d: int, T: int) -> float:
    from demoskill.segment import forward

    log_lik, eta, *_ = _case(K, T)
    began = time.perf_counter()
    forward.forward_log_likelihood_numpy(log_lik, eta, np.arange(K), d)
    return (time.perf_counter() - began) / T * 1e9


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400, help="rows per pass (mocap6: 200-450)")
    parser.add_argument("--repeats", type=int, default=300, help="passes per round")
    args = parser.parse_args(argv)
    durations = (1, 2, 5, 10, 20)
    print(f"scaled_pass, ns per step ({args.steps} steps; ratio to d = 1 in brackets)")
    print(f"{'K':>4} " + " ".join(f"{'d = ' + str(d):>16}" for d in durations))
    for K in (4, 8, 12, 16):
        times = [time_pass(K, d, args.steps, args.repeats) for d in durations]
        cells = [f"{t:8.0f} ({t / times[0]:4.2f}x)" for t in times]
        print(f"{K:>4} " + " ".join(f"{c:>16}" for c in cells))
    print("NumPy reference of the expanded chain, K = 8, ns per step:")
    for d in (1, 5):
        print(f"  d = {d}: {time_reference(8, d, args.steps):10.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
