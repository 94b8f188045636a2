"""Experiment 2 at the paper's sampler protocol, with the segmenter's settings varied.

    python benchmarks/library_protocol.py --out DIR [--seeds 10] [--chains 10] [--iters 1000]
        [--exp1-chains 10] [--exp1-iters 1000] [--arrangement any|left] [--grouping motion]
        [--segmenter default|paper|framed] [--model '{"kappa": 50}'] [--variants given learned]

Runs :func:`demoskill.experiments.library.run_library_experiment` (the given library: one
pre-segmented demonstration; the learned library: Experiment 1's demonstrations segmented by
the BP-AR-HMM) and prints, per variant, the seeds in which every segment of the new
demonstration was recognised, the segment recognition rate and every segment that was not
recognised (its step, the library skill it got, the ones expected). ``--segmenter`` names the
preset and ``--model`` changes settings of it (``BPARHMM.set_params``); the experiment learns
the library and segments the new demonstrations with that configured estimator.
``--arrangement any`` draws the new demonstrations' configurations without the experiment's
red-left-of-green condition (the library's demonstrations keep theirs).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from _common import segmenter_from_args


def _patch_arrangement() -> None:
    from demoskill.sim.pickplace import PickPlace

    original = PickPlace.random_configurations

    def anywhere(self, n, seed=None, red_left_of_green=False):
        return original(self, n, seed)

    PickPlace.random_configurations = anywhere


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--chains", type=int, default=10)
    parser.add_argument("--iters", type=int, default=1000)
    parser.add_argument("--exp1-chains", type=int, default=10)
    parser.add_argument("--exp1-iters", type=int, default=1000)
    parser.add_argument("--exp1", type=Path, default=None)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--grouping", default="motion")
    parser.add_argument("--arrangement", choices=("left", "any"), default="left")
    parser.add_argument("--variants", nargs="+", default=["given", "learned"])
    parser.add_argument("--segmenter", default="default")
    parser.add_argument("--model", default="{}", help="JSON BPARHMM settings")
    args = parser.parse_args()
    segmenter = segmenter_from_args(args.segmenter, args.model)
    if args.arrangement == "any":
        _patch_arrangement()
    from demoskill.experiments.library import run_library_experiment

    results = run_library_experiment(
        args.out,
        seeds=args.seeds,
        seed=args.seed,
        chains=args.chains,
        iters=args.iters,
        jobs=args.jobs,
        grouping=args.grouping,
        variants=args.variants,
        exp1_dir=args.exp1,
        exp1_chains=args.exp1_chains,
        exp1_iters=args.exp1_iters,
        progress=False,
        segmenter=segmenter,
    )
    print(f"settings: {json.dumps(vars(args), default=str)}")
    for name, variant in results["variants"].items():
        print(
            f"{name}: every segment recognised in {variant['seeds_all_recognised']}/"
            f"{args.seeds} seeds, segments recognised {variant['recognition_rate']:.1%}, "
            f"library {[(s['id'], s['name'], s['steps']) for s in variant['library']['skills']]}"
        )
        for run in variant["runs"]:
            for seg in run["segments"]:
                if not seg["recognised"]:
                    print(
                        f"  seed {run['seed_index']} {run['configuration']}: {seg['step']} "
                        f"rows {seg['start']}-{seg['end']} got {seg['library_skill']} "
                        f"(overlap {seg['overlap']}), expected {seg['expected_skills']}"
                    )


if __name__ == "__main__":
    main()
