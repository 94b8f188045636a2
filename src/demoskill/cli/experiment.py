"""``demoskill experiment``: the paper's experiments, end to end, in the MuJoCo simulation.

    demoskill experiment pick-place --out DIR [--random N] [--seed S] [--chains C] [--iters I]
                                    [--jobs J] [--segmentation bparhmm|truth] [--demos fixed|any]
                                    [--quiet]
    demoskill experiment whiteboard --out DIR [--random N] [--robust-runs R] [...]
    demoskill experiment stack --out DIR [--random N] [--seed S] [--chains C] [--iters I] [...]
    demoskill experiment library --out DIR [--seeds 10] [--seed S] [--chains C] [--iters I]
                                 [--jobs J] [--grouping motion|oracle]
                                 [--variants given learned] [--exp1 DIR] [--quiet]

Every experiment also takes ``--segmenter default|paper|framed|tabletop``: the settings of the
segmenter ``demoskill.learn`` uses (``BPARHMM()``, ``BPARHMM.paper()``,
``BPARHMM.framed()``, ``BPARHMM.tabletop()``), recorded in ``results.json`` and the report.

Each experiment is a sub-command of ``experiment`` with its own options; it writes
``DIR/results.json``, ``DIR/report.md``, its figures and videos, and prints one line per stage on
standard error (nothing with ``--quiet``).
"""

from __future__ import annotations

import argparse
import importlib
import os

from demoskill.cli._common import add_jobs_and_seed, positive_int, seed_int

#: The experiments on a simulated task (:class:`demoskill.experiments.protocol.
#: TaskExperiment`): sub-command -> the module, its run function and its own options.
TASK_EXPERIMENTS = {
    "pick-place": ("demoskill.experiments.pickplace", "run_pick_place", ("segmentation", "demos")),
    "whiteboard": ("demoskill.experiments.whiteboard", "run_whiteboard", ("robust_runs",)),
    "stack": ("demoskill.experiments.stack", "run_stack", ()),
}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "experiment",
        help="run one of the paper's experiments in simulation",
        description="Run one of the paper's experiments end to end in the MuJoCo simulation.",
    )
    experiments = parser.add_subparsers(dest="experiment", metavar="EXPERIMENT", required=True)
    _register_pick_place(experiments)
    _register_whiteboard(experiments)
    _register_library(experiments)
    _register_stack(experiments)


def _add_common(parser: argparse.ArgumentParser) -> None:
    """Options every experiment takes."""
    parser.add_argument("--out", required=True, metavar="DIR", help="folder for the results")
    add_jobs_and_seed(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress output")


def _add_segmenter(parser: argparse.ArgumentParser) -> None:
    from demoskill.experiments.runner import SEGMENTERS

    parser.add_argument(
        "--segmenter",
        choices=SEGMENTERS,
        default="default",
        help="the segmenter's settings: 'default' BPARHMM(), 'paper' BPARHMM.paper() (Fox et "
        "al.'s), 'framed' BPARHMM.framed() (latent reference frames), 'tabletop' "
        "BPARHMM.tabletop() (skills of the end effector's height and speeds, the same in any "
        "arrangement)",
    )


def _add_video(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--no-video",
        dest="video",
        action="store_false",
        help="no videos (rendering is slow on a machine without a GPU)",
    )


def _add_sampling(
    parser: argparse.ArgumentParser, chains: int, iters: int, random: int | None = None
) -> None:
    """``--chains``, ``--iters`` and (for experiments with random scenes) ``--random``."""
    if random is not None:
        parser.add_argument(
            "--random",
            type=seed_int,
            default=random,
            metavar="N",
            help=f"random novel scenes ({random})",
        )
    parser.add_argument(
        "--chains", type=positive_int, default=chains, help=f"MCMC chains ({chains})"
    )
    parser.add_argument(
        "--iters", type=positive_int, default=iters, help=f"sweeps per chain ({iters})"
    )


def _add_task_experiment(
    experiments: argparse._SubParsersAction, name: str, random: int, **texts: str
) -> argparse.ArgumentParser:
    """The sub-command of a task experiment with the options they share."""
    parser = experiments.add_parser(name, **texts)
    _add_common(parser)
    _add_sampling(parser, chains=10, iters=1000, random=random)
    _add_segmenter(parser)
    _add_video(parser)
    parser.set_defaults(func=_run_task_experiment)
    return parser


def _run_task_experiment(args: argparse.Namespace) -> int:
    """Run the task experiment ``args.experiment`` (:data:`TASK_EXPERIMENTS`); one line:
    fixed and random novel scenes solved, wall time, where the report is."""
    module, function, own = TASK_EXPERIMENTS[args.experiment]
    run = getattr(importlib.import_module(module), function)
    results = run(
        args.out,
        n_random=args.random,
        seed=args.seed,
        chains=args.chains,
        iters=args.iters,
        jobs=args.jobs,
        progress=not args.quiet,
        video=args.video,
        segmenter=args.segmenter,
        **{option: getattr(args, option) for option in own},
    )
    if not args.quiet:
        novel, random = results["novel"], results["random"]
        extra = ""
        if "overhead_unique_runs" in results:
            extra = f", over-head unique {results['overhead_unique_runs']}/{args.robust_runs}"
        print(
            f"{args.experiment}: fixed novel {novel['successes']}/{novel['trials']}, random "
            f"{random['successes']}/{random['trials']}{extra}, {results['wall_time_s']:.0f} s; "
            f"report: {os.path.join(args.out, 'report.md')}"
        )
    return 0


def _register_pick_place(experiments: argparse._SubParsersAction) -> None:
    parser = _add_task_experiment(
        experiments,
        "pick-place",
        random=100,
        help="Experiment 1: pick and place learned from 5 demonstrations",
        description="Experiment 1 of Niekum et al. (2012): learn pick and place from 5 "
        "scripted demonstrations (segmentation, frames, DMPs) and replay it with physics in "
        "5 fixed and N random novel scenes.",
    )
    parser.add_argument(
        "--segmentation",
        choices=("bparhmm", "truth"),
        default="bparhmm",
        help="'truth': use the demonstrator's true phases (an oracle ablation)",
    )
    parser.add_argument(
        "--demos",
        choices=("fixed", "any"),
        default="fixed",
        help="demonstration configurations: 'fixed' keeps the red block left of the green "
        "one; 'any' draws them like the random novel scenes from the seed (the 5th again the "
        "1st at 1.5x speed) (fixed)",
    )


def _register_whiteboard(experiments: argparse._SubParsersAction) -> None:
    parser = _add_task_experiment(
        experiments,
        "whiteboard",
        random=30,
        help="Experiment 3: the whiteboard survey (draw an X in the 'robot' box)",
        description="Experiment 3 of Niekum et al. (2012): learn to pick a marker from its "
        "holder and draw an X in the 'robot' checkbox from 7 scripted demonstrations, replay it "
        "with physics in 3 fixed and N random novel configurations, and check over repeated "
        "segmentations that the over-head lift gets a skill of its own.",
    )
    parser.add_argument(
        "--robust-runs",
        type=positive_int,
        default=20,
        metavar="R",
        help="independent segmentations of the robustness check (20)",
    )


def _register_library(experiments: argparse._SubParsersAction) -> None:
    parser = experiments.add_parser(
        "library",
        help="Experiment 2: segment one new demonstration with a skill library",
        description="Experiment 2 of Niekum et al. (2012): a library of skills is given (one "
        "pre-segmented demonstration, and the library Experiment 1 learns); one new "
        "demonstration in a random configuration is segmented with it, and every segment is "
        "checked against the demonstrator's true steps. Repeated over --seeds seeds.",
    )
    _add_common(parser)
    parser.add_argument("--seeds", type=positive_int, default=10, help="repetitions (10)")
    _add_sampling(parser, chains=10, iters=1000)
    parser.add_argument(
        "--grouping",
        choices=("motion", "oracle"),
        default="motion",
        help="skills of the given library: by kind of motion (3) or the oracle steps (5)",
    )
    parser.add_argument(
        "--variants", nargs="+", choices=("given", "learned"), default=["given", "learned"]
    )
    parser.add_argument(
        "--exp1", default=None, metavar="DIR", help="Experiment 1 output to take the library from"
    )
    parser.add_argument("--exp1-chains", type=positive_int, default=10, help="(10)")
    parser.add_argument("--exp1-iters", type=positive_int, default=1000, help="(1000)")
    _add_segmenter(parser)
    _add_video(parser)
    parser.set_defaults(func=_run_library)


def _run_library(args: argparse.Namespace) -> int:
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
        progress=not args.quiet,
        video=args.video,
        segmenter=args.segmenter,
    )
    if not args.quiet:
        for name, v in results["variants"].items():
            print(
                f"library {name}: every segment recognised in {v['seeds_all_recognised']}/"
                f"{args.seeds} seeds ({v['recognition_rate']:.0%} of segments)"
            )
        print(f"{results['wall_time_s']:.0f} s; report: {os.path.join(args.out, 'report.md')}")
    return 0


def _register_stack(experiments: argparse._SubParsersAction) -> None:
    _add_task_experiment(
        experiments,
        "stack",
        random=100,
        help="stack three blocks (red on green, blue on red) learned from 5 demonstrations",
        description="Learn to stack three blocks from 5 scripted demonstrations in random "
        "arrangements through the same pipeline as Experiment 1, and replay it with physics in "
        "5 fixed and N random novel arrangements.",
    )
