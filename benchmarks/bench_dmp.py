"""Quality and speed of demoskill's DMPs against movement_primitives on the same demonstrations.

For each of ``--demos`` random smooth 3-D demonstrations (rest to rest, 10 Hz, 2–6 s, two bumps
on a minimum-jerk reach) both libraries fit a DMP with the same model constants (the paper's
form: Hoffmann-style ``-K (g - x0) s`` term, K = 156.25 = movement_primitives' alpha_y beta_y,
critical damping, phase 0.01 at the end, the same number of weights) and plan:

- reproduction: the plan from the demonstration's start to its goal against the demonstration,
  RMSE over its samples as a percentage of its range (worst dimension);
- generalisation: the plan to a goal moved by up to half the range per dimension, distance of the
  last sample to the new goal in % of the range (worst dimension), with both libraries
  integrated for the same time: T (the demonstration's duration, where movement_primitives ends
  a plan by default) and 1.5 T. (demoskill's own plan() stops at the first sample after τ
  within 1 % of the range of the goal, so its default end is within 1 % by construction.);
- fit + plan time: one fit and one reproduction plan with fresh objects, median of
  ``--repeats``.

Run:  python benchmarks/bench_dmp.py [--demos 30] [--repeats 5] [--seed 0]

Timings are wall-clock on whatever else the machine is doing: treat them as rough. Threaded BLAS
is limited to one thread for both libraries (the matrices are tiny; threads only add noise).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import demoskill  # noqa: E402
from demoskill.dmp import DMP, DMPWarning  # noqa: E402

ALPHA_Y, BETA_Y = 25.0, 6.25  # movement_primitives' defaults: K = 156.25, D = 25 (critical)
FINAL_PHASE = 0.01  # movement_primitives: phase 0.01 at the end of the demonstration


def make_demos(n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Random smooth rest-to-rest 3-D movements sampled at 10 Hz."""
    rng = np.random.default_rng(seed)
    demos = []
    for _ in range(n):
        duration = rng.uniform(2.0, 6.0)
        times = np.linspace(0.0, duration, round(duration * 10) + 1)
        u = times / duration
        mj = 10 * u**3 - 15 * u**4 + 6 * u**5
        amplitude = rng.choice([-1, 1], size=3) * rng.uniform(0.1, 0.5, size=3)
        bumps = rng.uniform(-0.15, 0.15, size=(2, 3))
        wiggle = np.sin(np.pi * np.outer(u, [1, 2])) ** 2 @ bumps
        demos.append((times, rng.normal(scale=0.3, size=3) + np.outer(mj, amplitude) + wiggle))
    return demos


def n_weights(times: np.ndarray) -> int:
    return int(np.clip(len(times) // 2, 5, 50))


def demoskill_factory(basis: str, method: str) -> Callable:
    def fit(times, positions):
        return DMP(
            n_basis=n_weights(times),
            basis=basis,
            stiffness=ALPHA_Y * BETA_Y,
            convergence=1.0 - FINAL_PHASE,
            fit_method=method,
        ).fit(times, positions)

    def plan(model, goal=None, duration=None):
        if duration is None:
            trajectory = model.plan(goal=goal)
        else:  # a fixed time: no stopping threshold, so the cap ends it (and warns)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DMPWarning)
                trajectory = model.plan(goal=goal, threshold=0.0, max_duration=duration)
        return trajectory.times, trajectory.positions

    return fit, plan


def mp_factory() -> tuple[Callable, Callable]:
    from movement_primitives.dmp import DMP as MPDMP

    def fit(times, positions):
        model = MPDMP(
            n_dims=positions.shape[1],
            execution_time=float(times[-1]),
            dt=float(times[1] - times[0]),
            n_weights_per_dim=n_weights(times),
            smooth_scaling=True,  # the paper's -K (g - x0) s term
        )
        model.imitate(times, positions)
        return model

    def plan(model, goal=None, duration=None):
        if goal is not None:
            model.configure(goal_y=goal)
        return model.open_loop(run_t=duration)

    return fit, plan


def evaluate(fit, plan, demos, goals) -> dict[str, np.ndarray]:
    repro, goal_err, goal_fixed = [], [], []
    for (times, positions), goal in zip(demos, goals, strict=True):
        span = np.ptp(positions, axis=0)
        _, y = plan(fit(times, positions))
        n = len(times)
        if len(y) < n:  # pad with the last sample (a plan that stopped early holds its end)
            y = np.vstack([y, np.repeat(y[-1:], n - len(y), axis=0)])
        repro.append(np.max(np.sqrt(np.mean((y[:n] - positions) ** 2, axis=0)) / span))
        _, y = plan(fit(times, positions), goal, times[-1])
        goal_err.append(np.max(np.abs(y[-1] - goal) / span))
        t, y = plan(fit(times, positions), goal, 1.5 * times[-1])
        assert abs(t[-1] - 1.5 * times[-1]) <= 1.01 * (times[1] - times[0])  # same time
        goal_fixed.append(np.max(np.abs(y[-1] - goal) / span))
    return {
        "reproduction": 100 * np.array(repro),
        "goal": 100 * np.array(goal_err),
        "goal_fixed": 100 * np.array(goal_fixed),
    }


def model_lag(demos, goals) -> float:
    """Mean % of range by which eqs. 1–3 themselves lag a moved goal at T (any implementation).

    The system is linear, so the effect of moving the goal by ``δ`` does not depend on the
    weights: it is the plan of a zero-weight DMP to ``g + δ`` minus its plan to ``g``.
    """
    lags = []
    for (times, positions), goal in zip(demos, goals, strict=True):
        fit, plan = demoskill_factory("fourier", "trajectory")
        model = fit(times, positions)
        model.weights_ = np.zeros_like(model.weights_)
        _, moved = plan(model, goal, times[-1])
        _, same = plan(model, model.goal_, times[-1])
        shift = goal - model.goal_
        lags.append(np.max(np.abs(moved[-1] - same[-1] - shift) / np.ptp(positions, axis=0)))
    return 100 * float(np.mean(lags))


def timing(fit, plan, demos, repeats: int) -> float:
    """Median over repeats of the mean fit + plan time per demonstration, milliseconds."""
    results = []
    for _ in range(repeats):
        start = time.perf_counter()
        for times, positions in demos:
            plan(fit(times, positions))
        results.append((time.perf_counter() - start) / len(demos))
    return 1e3 * float(np.median(results))


def git_commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        )
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--demos", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/bench_dmp.json"))
    args = parser.parse_args()

    import movement_primitives

    demos = make_demos(args.demos, args.seed)
    rng = np.random.default_rng(args.seed + 1)
    goals = [x[-1] + rng.uniform(-0.5, 0.5, size=3) * np.ptp(x, axis=0) for _, x in demos]

    contenders = {
        "movement_primitives (RBF, rk4-cython)": mp_factory(),
        "demoskill fourier, trajectory fit": demoskill_factory("fourier", "trajectory"),
        "demoskill rbf, trajectory fit": demoskill_factory("rbf", "trajectory"),
        "demoskill fourier, forcing fit (paper)": demoskill_factory("fourier", "forcing"),
        "demoskill rbf, forcing fit (paper)": demoskill_factory("rbf", "forcing"),
    }
    rows = {}
    for name, (fit, plan) in contenders.items():
        plan(fit(*demos[0]))  # warm-up (imports, caches)
        quality = evaluate(fit, plan, demos, goals)
        rows[name] = {
            "reproduction_mean": float(quality["reproduction"].mean()),
            "reproduction_max": float(quality["reproduction"].max()),
            "goal_mean": float(quality["goal"].mean()),
            "goal_max": float(quality["goal"].max()),
            "goal_fixed_mean": float(quality["goal_fixed"].mean()),
            "goal_fixed_max": float(quality["goal_fixed"].max()),
            "ms": timing(fit, plan, demos, args.repeats),
        }
    base = rows["movement_primitives (RBF, rk4-cython)"]
    header = (
        f"{'method':40s} {'repro %':>8s} {'max':>6s} {'@T %':>7s} {'max':>6s} "
        f"{'@1.5T %':>8s} {'max':>6s} {'ms/demo':>8s} {'repro ×':>8s} {'@T ×':>7s} "
        f"{'@1.5T ×':>8s} {'speed ×':>8s}"
    )
    print(f"{args.demos} demonstrations, seed {args.seed}, {args.repeats} timing repeats")
    print(header)
    print("-" * len(header))
    for name, row in rows.items():
        print(
            f"{name:40s} {row['reproduction_mean']:8.3f} {row['reproduction_max']:6.3f} "
            f"{row['goal_mean']:7.3f} {row['goal_max']:6.3f} "
            f"{row['goal_fixed_mean']:8.4f} {row['goal_fixed_max']:6.4f} {row['ms']:8.2f} "
            f"{row['reproduction_mean'] / base['reproduction_mean']:8.3f} "
            f"{row['goal_mean'] / base['goal_mean']:7.3f} "
            f"{row['goal_fixed_mean'] / base['goal_fixed_mean']:8.3f} "
            f"{base['ms'] / row['ms']:8.2f}"
        )
    print(
        "errors: mean and max over demonstrations of the worst dimension, % of its range; "
        "ratios: error / movement_primitives' (lower is better); speed ×: its time / this time"
    )
    print(
        f"lag of eqs. 1-3 themselves behind the moved goal at T (any exact implementation): "
        f"{model_lag(demos, goals):.3f} % mean"
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps(
            {
                "commit": git_commit(),
                "python": platform.python_version(),
                "numpy": np.__version__,
                "demoskill": demoskill.__version__,
                "movement_primitives": getattr(movement_primitives, "__version__", "unknown"),
                "args": {k: str(v) for k, v in vars(args).items()},
                "rows": rows,
            },
            indent=2,
        )
    )
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
