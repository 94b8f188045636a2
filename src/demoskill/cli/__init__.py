"""The ``demoskill`` command line.

Each sub-command lives in its own module of this package, exposing ``register(subparsers)``
(adds its parser and sets ``func``). A :class:`~demoskill.exceptions.DemoskillError` is printed
as one line on standard error with exit status 2; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from demoskill import __version__
from demoskill.exceptions import DemoskillError

#: Sub-command modules, in the order ``demoskill --help`` lists them.
COMMANDS = ("info", "segment", "learn", "replay", "library", "sim", "experiment")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="demoskill",
        description="Learn multi-step robot tasks from unsegmented demonstrations "
        "(BP-AR-HMM segmentation, coordinate frames, DMPs, task replay).",
    )
    parser.add_argument("--version", action="version", version=f"demoskill {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"demoskill.cli.{name}").register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``demoskill`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 1
    try:
        return int(args.func(args) or 0)
    except DemoskillError as exc:
        print(f"demoskill {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (``demoskill library show ... | head``): not an error of ours;
        # point stdout at devnull so the interpreter's final flush does not fail again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
