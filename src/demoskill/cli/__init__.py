"""The ``demoskill`` command line.

Each sub-command lives in its own module of this package, exposing ``register(subparsers)``
(adds its parser and sets ``func``). A :class:`~demoskill.exceptions.DemoskillError` is printed
as one line on standard error with exit status 2; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import importlib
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
        try:
            module = importlib.import_module(f"demoskill.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"demoskill.cli.{name}":
                continue  # command not built yet
            raise
        module.register(subparsers)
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


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
