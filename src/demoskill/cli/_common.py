"""Small helpers shared by the sub-commands."""

from __future__ import annotations

import argparse
import sys


def show_progress(args: object) -> bool:
    """Progress bars only on a terminal and only without ``--quiet``."""
    return not getattr(args, "quiet", False) and sys.stderr.isatty()


def positive_int(text: str) -> int:
    """``argparse`` type: an integer >= 1, with a one-line error otherwise."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer; got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer; got {value}")
    return value


def add_sampler_arguments(parser: argparse.ArgumentParser) -> None:
    """The BP-AR-HMM options of ``segment`` and ``learn``: chains, sweeps, jobs, seed,
    preprocessing and speed equalisation."""
    parser.add_argument("--chains", type=positive_int, default=10, help="MCMC chains (10)")
    parser.add_argument("--iters", type=positive_int, default=1000, help="sweeps per chain")
    parser.add_argument("--jobs", type=positive_int, default=1, help="worker processes (1)")
    parser.add_argument("--seed", type=int, default=None, help="random seed (default: fresh)")
    parser.add_argument(
        "--preprocess",
        choices=("paper", "none"),
        default="none",
        help="'paper': resample to 10 Hz, smooth, quaternion continuity first (default none)",
    )
    parser.add_argument(
        "--equalize-speed",
        action="store_true",
        help="resample every demo to the median path speed before segmenting (for one task "
        "shown at different speeds)",
    )
