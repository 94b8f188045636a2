"""``demoskill segment``: split demonstrations into shared skills with the BP-AR-HMM.

    demoskill segment INPUT... [input options of demoskill info]
                      [--chains 10] [--iters 1000] [--jobs N] [--seed 0]
                      [--scheduler tcp://HOST:8786]
                      [--preprocess auto|paper|none] [--equalize-speed [auto|on|off]]
                      [--min-duration SECONDS]
                      [--out seg.json] [--plot seg.png] [--quiet]

Runs ``--chains`` independent MCMC chains of ``--iters`` sweeps each (the protocol of Niekum et
al. 2012), keeps the best chain, prints a short summary and optionally writes the segmentation
as JSON (the format of DESIGN.md) and the figure of the paper's Figure 3. With ``--scheduler``
the chains run on a dask cluster (``docs/cluster.md``). Recordings faster
than 15 Hz are first resampled to 10 Hz, and every recording is smoothed with the same 0.5 s
window (``--preprocess auto``); the labels have
one entry per input row all the same (each input row takes the label of the nearest resampled
step). Every segment but a demonstration's last lasts at least ``--min-duration`` seconds
(default the 0.5 s smoothing window; ``docs/segmentation.md``, "Minimum duration"). With
``--robot``, joint recordings are segmented as end-effector poses (the robot's
forward kinematics).
"""

from __future__ import annotations

import argparse
import math
import sys

from demoskill.cli._common import add_sampler_arguments, equalize_speed_of, progress_of
from demoskill.cli.info import (
    add_input_arguments,
    cartesian_inputs,
    load_inputs,
    robot_from_args,
)
from demoskill.exceptions import DemoskillError
from demoskill.segment.result import Segmentation


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "segment",
        help="segment demonstrations into skills (BP-AR-HMM)",
        description="Segment demonstrations into shared skills with the BP-AR-HMM.",
    )
    add_input_arguments(parser)
    add_sampler_arguments(parser)
    parser.add_argument(
        "--min-duration",
        type=float,
        default=None,
        metavar="SECONDS",
        help="shortest segment but a demo's last, in seconds (default: the 0.5 s smoothing "
        "window; 0: none)",
    )
    parser.add_argument("--out", default=None, help="write the segmentation JSON here")
    parser.add_argument("--plot", default=None, help="write the segmentation figure here")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from demoskill.preprocess import preprocess_auto, preprocess_paper
    from demoskill.segment.estimator import BPARHMM
    from demoskill.segment.result import labels_for_rows

    if args.plot:
        from demoskill.viz._save import figure_format

        figure_format(args.plot)  # a bad suffix fails before any work
    robot = robot_from_args(args)
    demos = load_inputs(args)
    if not demos:
        raise DemoskillError(f"no demonstrations found in {' '.join(args.inputs)}")
    demos = cartesian_inputs(demos, robot)
    modelled = demos
    if args.preprocess == "paper":
        modelled = preprocess_paper(demos)
    elif args.preprocess == "auto":
        modelled = preprocess_auto(demos)
    min_duration = None  # the default rule (segment.duration.min_duration_steps)
    if args.min_duration is not None:
        from demoskill.segment.duration import min_duration_steps

        if not (math.isfinite(args.min_duration) and args.min_duration >= 0):
            raise DemoskillError(
                f"--min-duration must be a number of seconds >= 0; got {args.min_duration}"
            )
        min_duration = min_duration_steps(modelled, args.min_duration)
    model = BPARHMM(
        min_duration=min_duration,
        n_chains=args.chains,
        n_iter=args.iters,
        random_state=args.seed,
        n_jobs=args.jobs,
        progress=progress_of(args),
        equalize_speed=equalize_speed_of(args),
        client=args.scheduler,
    )
    segmentation = labels_for_rows(model.fit_predict(modelled), modelled, demos)
    if args.out:
        segmentation.save(args.out)
    if args.plot:
        from demoskill.viz.segmentation import plot_segmentation

        plot_segmentation(demos, segmentation, path=args.plot)
    if not args.quiet:
        print(summary(segmentation), file=sys.stdout)
    return 0


def summary(segmentation: Segmentation) -> str:
    """A few lines: skills found, segments per demo, the best chain's scores."""
    lines = [f"{segmentation.n_skills} skills: {' '.join(map(str, segmentation.skills))}"]
    for i, demo in enumerate(segmentation.demos):
        segs = segmentation.segments(i)
        skills = " ".join(str(s.skill) for s in segs)
        lines.append(f"  {demo.name}: {len(segs)} segments ({skills})")
    if segmentation.chains and segmentation.best_chain >= 0:
        best = segmentation.chains[segmentation.best_chain]
        scores = f"log likelihood {best.log_likelihood:.2f}"
        if best.log_posterior is not None:
            scores = f"log posterior {best.log_posterior:.2f}, {scores}"
        chain = f"best chain {segmentation.best_chain} of {len(segmentation.chains)}"
        lines.append(f"{chain}: {scores}")
    return "\n".join(lines)
