"""Experiment 1 with demonstrations in any arrangement of the blocks (issue 17, item 2).

    python benchmarks/pickplace_any.py --out DIR [--seeds 0 1 2] [--random 100]
                                       [--chains 10] [--iters 1000] [--jobs 2]
                                       [--demos any|fixed] [--segmenter default|paper|framed]
                                       [--model '{"order": 2}'] [--learn-only]

For each seed ``S`` the whole of Experiment 1 runs (``demoskill experiment pick-place --demos
any --seed S``, :func:`demoskill.experiments.pickplace.run_pick_place` with ``demos="any"``):
the 5 demonstration configurations are drawn like the random novel scenes
(:meth:`demoskill.sim.pickplace.PickPlace.random_demonstration_configurations`, both blocks
anywhere on the table, at least 15 cm apart), the 5th again the 1st at 1.5x speed, from a seed
stream of their own, so the sampler's and the random novel scenes' streams are those of
``--demos fixed``. Prints one row per seed: segments per demonstration, demonstrator phases
with one skill in all 5 demonstrations, segments of a repeated skill with a wrong or missing
frame, fixed and random replay successes. ``--model`` changes settings of the ``--segmenter``
preset (``BPARHMM.set_params``).

``--learn-only`` runs only the experiment's demonstrate and learn stages (the same
configurations, recordings, seeds and :func:`demoskill.learn`; no replays) and prints, besides
the phases with one skill in all 5 demonstrations, those with one skill in the 4 demonstrations
at speed 1 (the 5th is the 1st at 1.5x speed), to tell a direction limit from a speed limit.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from _common import segmenter_from_args


def run(seed: int, args: argparse.Namespace) -> dict:
    from demoskill.experiments.pickplace import run_pick_place

    return run_pick_place(
        args.out / f"seed{seed}", n_random=args.random, seed=seed, chains=args.chains,
        iters=args.iters, jobs=args.jobs, progress=False, video=False, demos=args.demos,
        segmenter=segmenter_from_args(args.segmenter, args.model),
    )  # fmt: skip


def learn_only(seed: int, args: argparse.Namespace) -> dict:
    """The experiment's demonstrate and learn stages alone, scored as the experiment does."""
    from demoskill.experiments.pickplace import PickPlaceExperiment
    from demoskill.experiments.protocol import learned_summary
    from demoskill.experiments.runner import demonstrate

    experiment = PickPlaceExperiment(
        args.out / f"seed{seed}", seed=seed, chains=args.chains, iters=args.iters,
        jobs=args.jobs, progress=False, video=False, demos=args.demos,
        segmenter=segmenter_from_args(args.segmenter, args.model),
    )  # fmt: skip
    experiment.check()
    task = experiment.sim_task()
    seeds = experiment.seed_streams()
    demos, _ = demonstrate(task, experiment.demonstration_configurations(task, seeds), args.jobs)
    summary = learned_summary(experiment.learn(demos, seeds, bars=False))
    speeds = [d.metadata["config"]["speed"] for d in demos]
    same = [i for i, v in enumerate(speeds) if v == 1.0]
    summary["phases_shared_at_speed_1"] = sum(
        len(skills := {p["skills"][i] for i in same}) == 1 and None not in skills
        for p in summary["phase_skills"].values()
    )
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--random", type=int, default=100)
    parser.add_argument("--chains", type=int, default=10)
    parser.add_argument("--iters", type=int, default=1000)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--demos", choices=("any", "fixed"), default="any")
    parser.add_argument("--segmenter", default="default")
    parser.add_argument("--model", default="{}", help="JSON BPARHMM settings")
    parser.add_argument("--learn-only", action="store_true", help="no replays")
    args = parser.parse_args()
    if args.learn_only:
        print("| seed | skills | segments per demo | phases sharing a skill: all 5 demos / the "
              "4 at speed 1 | frames wrong / missing (of segments needing one) |")  # fmt: skip
        print("|---|---|---|---|---|")
        for seed in args.seeds:
            r = learn_only(seed, args)
            print(
                f"| {seed} | {len(r['skills'])} | {', '.join(map(str, r['segments_per_demo']))} "
                f"| {r['phases_with_a_shared_skill']} / {r['phases_shared_at_speed_1']} of "
                f"{len(r['phase_skills'])} | {r['frames_wrong']} / {r['frames_missing']} (of "
                f"{r['frames_needed']}) |",
                flush=True,
            )
        return
    print("| seed | segments per demo | phases sharing a skill | frames wrong / missing "
          "(of segments needing one) | fixed novel | random novel |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for seed in args.seeds:
        r = run(seed, args)
        novel, random = r["novel"], r["random"]
        print(
            f"| {seed} | {', '.join(map(str, r['segments_per_demo']))} | "
            f"{r['phases_with_a_shared_skill']} / {len(r['phase_skills'])} | "
            f"{r['frames_wrong']} / {r['frames_missing']} (of {r['frames_needed']}) | "
            f"{novel['successes']} / {novel['trials']} | "
            f"{random['successes']} / {random['trials']} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
