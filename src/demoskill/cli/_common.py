"""Small helpers shared by the sub-commands: argument types and the sampler options."""

from __future__ import annotations

import argparse

#: ``--seed`` when none is given: the same command gives the same result.
DEFAULT_SEED = 0


def _int_at_least(text: str, minimum: int, expected: str) -> int:
    """``text`` as an integer >= ``minimum``; ``argparse``'s one-line error naming
    ``expected`` otherwise."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected}; got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"expected {expected}; got {value}")
    return value


def positive_int(text: str) -> int:
    """``argparse`` type: an integer >= 1, with a one-line error otherwise."""
    return _int_at_least(text, 1, "a positive integer")


def seed_int(text: str) -> int:
    """``argparse`` type: a seed, an integer >= 0."""
    return _int_at_least(text, 0, "an integer >= 0")


def add_jobs_and_seed(parser: argparse.ArgumentParser) -> None:
    """``--jobs`` (default all CPUs) and ``--seed`` (default :data:`DEFAULT_SEED`)."""
    parser.add_argument(
        "--jobs", type=positive_int, default=None, help="worker processes (default: all CPUs)"
    )
    parser.add_argument(
        "--seed",
        type=seed_int,
        default=DEFAULT_SEED,
        help=f"random seed; the same seed gives the same result (default {DEFAULT_SEED})",
    )


def add_sampler_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``segment`` and ``learn``: chains, sweeps, jobs, seed, scheduler,
    preprocessing, speed equalisation, quiet."""
    parser.add_argument("--chains", type=positive_int, default=10, help="MCMC chains (10)")
    parser.add_argument("--iters", type=positive_int, default=1000, help="sweeps per chain (1000)")
    add_jobs_and_seed(parser)
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run the chains on the dask cluster of this scheduler, e.g. tcp://host:8786 "
        "(needs the 'cluster' extra; --jobs is then ignored; the same seed gives the same "
        "result)",
    )
    parser.add_argument(
        "--preprocess",
        choices=("auto", "paper", "none"),
        default="auto",
        help="'auto' (default): resample to 10 Hz when recorded faster than 15 Hz and smooth "
        "(0.5 s) at every rate; 'paper': resample to 10 Hz and smooth whatever the rate; 'none'",
    )
    parser.add_argument(
        "--equalize-speed",
        nargs="?",
        choices=("auto", "on", "off"),
        const="on",
        default="auto",
        help="resample the demos to one path speed before segmenting: 'auto' (default) when "
        "their speeds differ, 'on' (or the bare flag), 'off'",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress or summary")


def equalize_speed_of(args: argparse.Namespace) -> bool | str:
    """The ``equalize_speed`` argument for ``--equalize-speed``."""
    return {"auto": "auto", "on": True, "off": False}[args.equalize_speed]


def progress_of(args: argparse.Namespace) -> bool:
    """Progress unless ``--quiet``: a bar on a terminal, a line every 10 s in a log."""
    return not getattr(args, "quiet", False)


def show_progress(args: object) -> bool:
    """Progress bars only on a terminal and only without ``--quiet``."""
    import sys

    return not getattr(args, "quiet", False) and sys.stderr.isatty()
