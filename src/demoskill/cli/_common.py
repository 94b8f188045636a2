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
