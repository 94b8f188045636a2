"""Experiment 1 with demonstrations in any arrangement of the blocks (issue 17, item 2).

    python benchmarks/pickplace_any.py --out DIR [--seeds 0 1 2] [--random 100]
                                       [--chains 10] [--iters 1000] [--jobs 2]

For each seed ``S`` the 5 demonstration configurations are drawn like the random novel scenes
(:func:`demoskill.sim.pickplace.random_configurations`, both blocks anywhere on the table,
at least 15 cm apart), the 5th again the 1st at 1.5x speed, from a stream of its own
(``SeedSequence(S).spawn(3)[2]``, so the experiment's sampler and scene streams are those of
``demoskill experiment pick-place --seed S``), and the whole of Experiment 1 runs on them
(:func:`demoskill.experiments.pickplace.run_pick_place`, its defaults: the BP-AR-HMM with speed
equalisation, frames, replay in the 5 fixed and ``--random`` random novel scenes). This is what
``demoskill experiment pick-place --demos any`` is to do; until the experiment has the option,
this script swaps the demonstration configurations in. Prints one row per seed: segments per
demonstration, phases with one skill in all 5 demonstrations, segments with a wrong or missing
frame, fixed and random replay successes.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from demoskill._random import spawn_seeds


def any_configurations(seed: int):
    """4 random arrangements and the 1st again at 1.5x speed, from the seed's 3rd stream."""
    from demoskill.sim.pickplace import PickPlaceConfig, random_configurations

    stream = spawn_seeds(seed, 3)[2]
    drawn = random_configurations(4, seed=stream)
    configs = [PickPlaceConfig(c.red, c.green, 1.0, f"demo{i + 1}") for i, c in enumerate(drawn)]
    return [*configs, PickPlaceConfig(configs[0].red, configs[0].green, 1.5, "demo5")]


def run(seed: int, out: Path, n_random: int, chains: int, iters: int, jobs: int) -> dict:
    from demoskill.experiments import pickplace as experiment
    from demoskill.sim import pickplace as sim

    original = sim.demonstration_configurations
    sim.demonstration_configurations = lambda: any_configurations(seed)
    try:
        return experiment.run_pick_place(
            out / f"seed{seed}",
            n_random=n_random,
            seed=seed,
            chains=chains,
            iters=iters,
            jobs=jobs,
            progress=False,
        )
    finally:
        sim.demonstration_configurations = original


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
        (args.out / f"seed{seed}" / "configurations_used.json").write_text(
            json.dumps([c.to_dict() for c in any_configurations(seed)], indent=1)
        )


if __name__ == "__main__":
    main()
