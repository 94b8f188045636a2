"""``demoskill segment``: split demonstrations into shared skills with the BP-AR-HMM.

    demoskill segment INPUT... [--chains 10] [--iters 1000] [--jobs N] [--seed S]
                               [--preprocess paper|none] [--equalize-speed]
                               [--out seg.json] [--plot seg.png] [--quiet]

Runs ``--chains`` independent MCMC chains of ``--iters`` sweeps each (the protocol of Niekum et
al. 2012), keeps the chain whose final state has the highest collapsed log posterior
(``demoskill.segment.posterior``), prints a
short summary and optionally writes the segmentation as JSON (the format of DESIGN.md) and the
figure of the paper's Figure 3. The labels have one entry per input row, also when the
demonstrations were resampled by ``--preprocess paper`` (each input row takes the label of the
nearest resampled step).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import numpy as np

from demoskill.cli._common import add_sampler_arguments, show_progress
from demoskill.demo import Demonstration
from demoskill.exceptions import DemoskillError
from demoskill.segment.result import DemoSegmentation, Segmentation


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "segment",
        help="segment demonstrations into skills (BP-AR-HMM)",
        description="Segment demonstrations into shared skills with the BP-AR-HMM.",
    )
    parser.add_argument("inputs", nargs="+", metavar="INPUT", help="files or folders of demos")
    add_sampler_arguments(parser)
    parser.add_argument("--out", default=None, help="write the segmentation JSON here")
    parser.add_argument("--plot", default=None, help="write the segmentation figure here")
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from demoskill.io import load_demonstrations
    from demoskill.segment.estimator import BPARHMM

    demos = list(load_demonstrations(args.inputs))
    if not demos:
        raise DemoskillError(f"no demonstrations found in {' '.join(args.inputs)}")
    modelled = demos
    if args.preprocess == "paper":
        from demoskill.preprocess import preprocess_paper

        modelled = preprocess_paper(demos)
    model = BPARHMM(equalize_speed=args.equalize_speed)
    fitted = model.fit(
        modelled,
        chains=args.chains,
        iters=args.iters,
        seed=args.seed,
        jobs=args.jobs,
        progress=show_progress(args),
    )
    segmentation = labels_for_input_rows(fitted, modelled, demos)
    if args.out:
        segmentation.save(args.out)
    if args.plot:
        from demoskill.viz.segmentation import plot_segmentation

        plot_segmentation(demos, segmentation, path=args.plot)
    if not args.quiet:
        print(summary(segmentation), file=sys.stdout)
    return 0


def labels_for_input_rows(
    segmentation: Segmentation,
    modelled: Sequence[Demonstration],
    inputs: Sequence[Demonstration],
) -> Segmentation:
    """Carry labels of (possibly resampled) demonstrations back to the input rows.

    Each input row takes the label of the modelled step nearest in time; when the modelled
    demonstrations are the inputs the segmentation is returned with the input names.
    """
    demos = []
    for seg, mod, inp in zip(segmentation.demos, modelled, inputs, strict=True):
        labels = seg.labels
        if mod is not inp:
            idx = np.searchsorted(mod.times, inp.times)
            idx = np.clip(idx, 1, mod.times.size - 1)
            left_closer = (inp.times - mod.times[idx - 1]) <= (mod.times[idx] - inp.times)
            labels = labels[np.where(left_closer, idx - 1, idx)]
        demos.append(DemoSegmentation(inp.name or seg.name, labels))
    return Segmentation(
        tuple(demos), segmentation.chains, segmentation.best_chain, segmentation.settings
    )


def summary(segmentation: Segmentation) -> str:
    """A few lines: skills found, segments per demo, best chain's log likelihood."""
    lines = [f"{segmentation.n_skills} skills: {' '.join(map(str, segmentation.skills))}"]
    for i, demo in enumerate(segmentation.demos):
        segs = segmentation.segments(i)
        skills = " ".join(str(s.skill) for s in segs)
        lines.append(f"  {demo.name}: {len(segs)} segments ({skills})")
    if segmentation.chains and segmentation.best_chain >= 0:
        best = segmentation.chains[segmentation.best_chain]
        scores = f"log likelihood {best.log_likelihood:.2f}"
        if best.log_posterior is not None:  # files written before it was kept have none
            scores = f"log posterior {best.log_posterior:.2f}, {scores}"
        chain = f"best chain {segmentation.best_chain} of {len(segmentation.chains)}"
        lines.append(f"{chain}: {scores}")
    return "\n".join(lines)
