"""Saving a figure the way every user file is saved: atomically, in a format checked first."""

from __future__ import annotations

import os
from pathlib import Path

from matplotlib.backend_bases import FigureCanvasBase
from matplotlib.figure import Figure

from demoskill._atomic import atomic_path
from demoskill.exceptions import OutputError


def figure_format(path: str | os.PathLike[str]) -> str:
    """The image format named by the suffix of ``path`` (``"png"`` when it has none).

    Call it before long work, so that a misspelt suffix fails before anything is computed.

    Raises
    ------
    OutputError
        Matplotlib cannot write that format; the message names the file and the formats.
    """
    suffix = Path(path).suffix.lstrip(".").lower() or "png"
    supported = FigureCanvasBase.get_supported_filetypes()
    if suffix not in supported:
        raise OutputError(
            f"{os.fspath(path)}: cannot write a figure as {suffix!r}; "
            f"use one of {', '.join(sorted(supported))}"
        )
    return suffix


def save_figure(fig: Figure, path: str | os.PathLike[str], dpi: int = 100) -> None:
    """Write ``fig`` to ``path`` atomically, in the format of its suffix, at ``dpi``."""
    fmt = figure_format(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=fmt, dpi=dpi)
