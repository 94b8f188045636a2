"""Small helpers shared by the sub-commands."""

from __future__ import annotations

import sys


def show_progress(args: object) -> bool:
    """Progress bars only on a terminal and only without ``--quiet``."""
    return not getattr(args, "quiet", False) and sys.stderr.isatty()
