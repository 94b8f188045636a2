"""Experiment 1 with demonstrations in any arrangement of the blocks (issue 17, item 2).

    python benchmarks/pickplace_any.py --out DIR [--seeds 0 1 2] [--random 100]
                                       [--chains 10] [--iters 1000] [--jobs 2]

For each seed ``S`` the 5 demonstration configurations are drawn like the random novel scenes
(:func:`demoskill.sim.pickplace.random_configurations`, both blocks anywhere on the table,
at least 15 cm apart), the 5th again the 1st at 1.5x speed, from a stream of its own
(``SeedSequence(S).spawn(3)[2]``, so the experiment's sampler and scene streams are those of
``demoskill experiment pick-place --seed S``), and the whole of Experiment 1 runs on them
(``demoskill experiment pick-place --demos any``,
:func:`demoskill.experiments.pickplace.run_pick_place` with ``demo_set="any"``: the BP-AR-HMM
with speed equalisation, frames, replay in the 5 fixed and ``--random`` random novel scenes).
Prints one row per seed: segments per
demonstration, phases with one skill in all 5 demonstrations, segments with a wrong or missing
frame, fixed and random replay successes.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def run(seed: int, out: Path, n_random: int, chains: int, iters: int, jobs: int) -> dict:
    from demoskill.experiments.pickplace import run_pick_place

    return run_pick_place(
        out / f"seed{seed}",
        n_random=n_random,
        seed=seed,
        chains=chains,
        iters=iters,
        jobs=jobs,
        progress=False,
        demo_set="any",
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--random", type=int, default=100)
    parser.add_argument("--chains", type=int, default=10)
    parser.add_argument("--iters", type=int, default=1000)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    print("| seed | segments per demo | phases sharing a skill | frames wrong / missing "
          "(of segments needing one) | fixed novel | random novel |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for seed in args.seeds:
        r = run(seed, args.out, args.random, args.chains, args.iters, args.jobs)
        needing = sum(1 for f in r["frames"] if f["needs_frame"])
        fixed = sum(t["success"] for t in r["novel"])
        print(
            f"| {seed} | {', '.join(map(str, r['segments_per_demo']))} | "
            f"{r['phases_with_a_shared_skill']} / 10 | {r['frames_wrong']} / "
            f"{r['frames_missing']} (of {needing}) | {fixed} / {len(r['novel'])} | "
            f"{r['random_successes']} / {r['random_trials']} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
