"""``demoskill experiment``: the paper's experiments, end to end, in the MuJoCo simulation.

    demoskill experiment pick-place --out DIR [--random N] [--seed S] [--chains C] [--iters I]
                                    [--jobs J] [--segmentation bparhmm|truth] [--quiet]
    demoskill experiment whiteboard --out DIR [--random N] [--robust-runs R] [...]
    demoskill experiment stack --out DIR [--random N] [--seed S] [--chains C] [--iters I] [...]
    demoskill experiment library --out DIR [--seeds 10] [--seed S] [--chains C] [--iters I]
                                 [--jobs J] [--grouping motion|oracle]
                                 [--variants given learned] [--exp1 DIR] [--quiet]

Each experiment is a sub-command of ``experiment`` with its own options; it writes
``DIR/results.json``, ``DIR/report.md``, its figures and videos, and prints one line per stage on
standard error (nothing with ``--quiet``).
"""

from __future__ import annotations

import argparse
import os

from demoskill.cli._common import positive_int as _positive_int


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0; got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0; got {value}")
    return value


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
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument(
        "--jobs",
        type=_positive_int,
        default=None,
        help=f"worker processes (default: the CPU count, {os.cpu_count()})",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress output")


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
            type=_count,
            default=random,
            metavar="N",
            help=f"random novel scenes ({random})",
        )
    parser.add_argument(
        "--chains", type=_positive_int, default=chains, help=f"MCMC chains ({chains})"
    )
    parser.add_argument(
        "--iters", type=_positive_int, default=iters, help=f"sweeps per chain ({iters})"
    )


def _register_pick_place(experiments: argparse._SubParsersAction) -> None:
    parser = experiments.add_parser(
        "pick-place",
        help="Experiment 1: pick and place learned from 5 demonstrations",
        description="Experiment 1 of Niekum et al. (2012): learn pick and place from 5 "
        "scripted demonstrations (segmentation, frames, DMPs) and replay it with physics in "
        "5 fixed and N random novel scenes.",
    )
    _add_common(parser)
    _add_sampling(parser, chains=10, iters=1000, random=100)
    parser.add_argument(
        "--segmentation",
        choices=("bparhmm", "truth"),
        default="bparhmm",
        help="'truth': use the demonstrator's true phases (an oracle ablation)",
    )
    _add_video(parser)
    parser.set_defaults(func=_run_pick_place)


def _run_pick_place(args: argparse.Namespace) -> int:
    from demoskill.experiments.pickplace import run_pick_place

    results = run_pick_place(
        args.out,
        n_random=args.random,
        seed=args.seed,
        chains=args.chains,
        iters=args.iters,
        jobs=args.jobs,
        segmentation=args.segmentation,
        progress=not args.quiet,
        video=args.video,
    )
    _print_trials("pick-place", results, args)
    return 0


def _print_trials(name: str, results: dict, args: argparse.Namespace, extra: str = "") -> None:
    """One line: fixed and random novel scenes solved, wall time, where the report is."""
    if not args.quiet:
        novel, random = results["novel"], results["random"]
        print(
            f"{name}: fixed novel {novel['successes']}/{novel['trials']}, random "
            f"{random['successes']}/{random['trials']}{extra}, {results['wall_time_s']:.0f} s; "
            f"report: {os.path.join(args.out, 'report.md')}"
        )


def _register_whiteboard(experiments: argparse._SubParsersAction) -> None:
    parser = experiments.add_parser(
        "whiteboard",
        help="Experiment 3: the whiteboard survey (draw an X in the 'robot' box)",
        description="Experiment 3 of Niekum et al. (2012): learn to pick a marker from its "
        "holder and draw an X in the 'robot' checkbox from 7 scripted demonstrations, replay it "
        "with physics in 3 fixed and N random novel configurations, and check over repeated "
        "segmentations that the over-head lift gets a skill of its own.",
    )
    _add_common(parser)
    _add_sampling(parser, chains=10, iters=1000, random=30)
    parser.add_argument(
        "--robust-runs",
        type=_positive_int,
        default=20,
        metavar="R",
        help="independent segmentations of the robustness check (20)",
    )
    _add_video(parser)
    parser.set_defaults(func=_run_whiteboard)


def _run_whiteboard(args: argparse.Namespace) -> int:
    from demoskill.experiments.whiteboard import run_whiteboard

    results = run_whiteboard(
        args.out,
        n_random=args.random,
        seed=args.seed,
        chains=args.chains,
        iters=args.iters,
        jobs=args.jobs,
        progress=not args.quiet,
        robust_runs=args.robust_runs,
        video=args.video,
    )
    unique = f", over-head unique {results['overhead_unique_runs']}/{args.robust_runs}"
    _print_trials("whiteboard", results, args, unique)
    return 0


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
    parser.add_argument("--seeds", type=_positive_int, default=10, help="repetitions (10)")
    _add_sampling(parser, chains=4, iters=300)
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
    parser.add_argument("--exp1-chains", type=_positive_int, default=4, help="(4)")
    parser.add_argument("--exp1-iters", type=_positive_int, default=300, help="(300)")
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
    parser = experiments.add_parser(
        "stack",
        help="stack three blocks (red on green, blue on red) learned from 5 demonstrations",
        description="Learn to stack three blocks from 5 scripted demonstrations in random "
        "arrangements through the same pipeline as Experiment 1, and replay it with physics in "
        "5 fixed and N random novel arrangements.",
    )
    _add_common(parser)
    _add_sampling(parser, chains=10, iters=1000, random=100)
    _add_video(parser)
    parser.set_defaults(func=_run_stack)


def _run_stack(args: argparse.Namespace) -> int:
    from demoskill.experiments.stack import run_stack

    results = run_stack(
        args.out,
        n_random=args.random,
        seed=args.seed,
        chains=args.chains,
        iters=args.iters,
        jobs=args.jobs,
        progress=not args.quiet,
        video=args.video,
    )
    _print_trials("stack", results, args)
    return 0
