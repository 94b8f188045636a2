"""Cost of per-demonstration noise scales: sweeps with and without them, in one process.

    python benchmarks/bench_noise.py [--order 1|2] [--burn 100] [--sweeps 50] [--rounds 3]
                                     [--min-duration 5]

One chain of the plain model runs ``--burn`` sweeps on mocap6 (6 demonstrations, 2064 AR
steps, D = 12, normalised as ``BPARHMM`` does) from seed 0; from a copy of that state, with the
same seed, ``--sweeps`` sweeps are timed with ``noise_scales=False`` (the baseline) and with
``noise_scales=True`` (every scale starting at 1), alternating ``--rounds`` times so that a
change in the machine's load hits both. Process CPU time, BLAS limited to one thread; the table
gives the medians in ms per sweep and their ratio. With noise scales a sweep also rescales the
data (every frame view), recomputes the statistics after the scales' update and computes one
residual quadratic form per demonstration and skill; the paths of the two runs differ after
the first update, so the ratio includes any change in how many skills the chain has (printed).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from _common import environment, environment_lines


def run(args: argparse.Namespace) -> None:
    from threadpoolctl import threadpool_limits

    from bench_sweep import mocap6_arrays
    from demoskill.segment import sampler
    from demoskill.segment.ardata import make_ar_data
    from demoskill.segment.mniw import MNIWPrior

    arrays = mocap6_arrays()
    data = make_ar_data(arrays, args.order)
    prior = MNIWPrior.from_data(arrays, args.order)
    plain = sampler.SamplerSettings(prior=prior, order=args.order, min_duration=args.min_duration)
    scaled = dataclasses.replace(plain, noise_scales=True)
    rng = np.random.default_rng(0)
    times: dict[str, list[float]] = {"plain": [], "noise scales": []}
    skills: dict[str, list[int]] = {"plain": [], "noise scales": []}
    with threadpool_limits(limits=1):
        start = sampler.init_state(data, plain, rng)
        for _ in range(args.burn):
            sampler.sweep(start, data, plain, rng)
        for _ in range(args.rounds):
            for name, settings in (("plain", plain), ("noise scales", scaled)):
                state = start.copy()
                state.cache.clear()
                if settings.noise_scales:
                    state.noise_scales = np.ones(state.n_demos)
                rng = np.random.default_rng(1)
                t0 = time.process_time()
                for _ in range(args.sweeps):
                    sampler.sweep(state, data, settings, rng)
                times[name].append(1000 * (time.process_time() - t0) / args.sweeps)
                skills[name].append(state.n_skills)
    base = float(np.median(times["plain"]))
    print(f"start state: {start.n_skills} skills after {args.burn} sweeps; AR order {args.order}; "
          f"minimum duration {args.min_duration}")  # fmt: skip
    print("| model | ms per sweep (median) | all rounds | skills at the end | ratio |")
    print("|---|---|---|---|---|")
    for name in times:
        med = float(np.median(times[name]))
        print(
            f"| {name} | {med:.1f} | {', '.join(f'{t:.1f}' for t in times[name])} | "
            f"{', '.join(map(str, skills[name]))} | {med / base:.2f} |"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--order", type=int, default=1)
    parser.add_argument("--burn", type=int, default=100)
    parser.add_argument("--sweeps", type=int, default=50)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--min-duration", type=int, default=1)
    args = parser.parse_args()
    for line in environment_lines(environment(("numpy", "numba"))):
        print(line)
    run(args)


if __name__ == "__main__":
    main()
