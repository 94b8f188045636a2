"""Figures of the whiteboard survey (Experiment 3): the ink on the board, and renders.

:func:`plot_ink` draws one board as the robot sees it (``u`` to the right, ``v`` up the slope,
metres from the centre of the board's surface): its outline, the three checkboxes with their
names and fiducials, and the ink points the marker's nib left, one colour per stroke.
:func:`plot_ink_grid` lays out one such panel per trial.

Figures are drawn on an Agg canvas without pyplot.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from demoskill.exceptions import SimulationError
from demoskill.sim.drawing import split_strokes
from demoskill.sim.task import Configuration
from demoskill.sim.whiteboard import BOARD_HALF, BOX_NAMES, BOX_SIZE, FIDUCIAL_SIZE, fiducial_uv
from demoskill.viz._save import save_figure

_STROKE_COLOURS = ("tab:red", "tab:blue", "tab:purple", "tab:orange", "tab:brown", "tab:olive")


def draw_ink(ax: Any, ink: np.ndarray, config: Configuration, title: str = "") -> None:
    """Draw the board of ``config`` and the ink ``(m, 3)`` ``t u v`` on a matplotlib axis."""
    ink = np.asarray(ink, dtype=float).reshape(-1, 3)
    bu, bv, _ = BOARD_HALF
    ax.add_patch(Rectangle((-bu, -bv), 2 * bu, 2 * bv, facecolor="0.97", edgecolor="0.3"))
    half = BOX_SIZE / 2
    for box in BOX_NAMES:
        u, v = config[f"box_{box}"]
        target = box == "robot"
        ax.add_patch(
            Rectangle(
                (u - half, v - half),
                BOX_SIZE,
                BOX_SIZE,
                fill=False,
                edgecolor="k",
                linewidth=1.6 if target else 1.0,
            )
        )
        fu, fv = fiducial_uv(config, box)
        s = FIDUCIAL_SIZE / 2
        ax.add_patch(Rectangle((fu - s, fv - s), 2 * s, 2 * s, facecolor="0.2"))
        ax.text(u, v - half - 0.006, box, ha="center", va="top", fontsize=6)
    for k, (start, end) in enumerate(split_strokes(ink)):
        colour = _STROKE_COLOURS[k % len(_STROKE_COLOURS)]
        ax.plot(ink[start:end, 1], ink[start:end, 2], "-", color=colour, linewidth=1.5)
    ax.set_xlim(-bu - 0.01, bu + 0.01)
    ax.set_ylim(-bv - 0.01, bv + 0.01)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=7)


def plot_ink(
    ink: np.ndarray,
    config: Configuration,
    path: str | os.PathLike[str] | None = None,
    title: str = "",
) -> Figure:
    """One board with its ink (see :func:`draw_ink`); written to ``path`` as PNG if given."""
    fig = Figure(figsize=(4.0, 2.6))
    FigureCanvasAgg(fig)
    draw_ink(fig.add_subplot(1, 1, 1), ink, config, title)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, dpi=110)
    return fig


def plot_ink_grid(
    panels: Sequence[tuple[np.ndarray, Configuration, str]],
    path: str | os.PathLike[str] | None = None,
    columns: int = 5,
    title: str | None = None,
) -> Figure:
    """One board panel per trial: ``panels`` of ``(ink, config, title)``."""
    if not panels:
        raise SimulationError("plot_ink_grid needs at least one panel")
    columns = max(1, min(columns, len(panels)))
    rows = -(-len(panels) // columns)
    fig = Figure(figsize=(2.6 * columns, 1.8 * rows + (0.4 if title else 0)))
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, columns, squeeze=False)
    for k, ax in enumerate(axes.flat):
        if k < len(panels):
            draw_ink(ax, *panels[k])
        else:
            ax.set_axis_off()
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, dpi=110)
    return fig
