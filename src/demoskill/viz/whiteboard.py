"""Figures of the whiteboard survey (Experiment 3): the ink on the board, and renders.

:func:`plot_ink` draws one board as the robot sees it (``u`` to the right, ``v`` up the slope,
metres from the centre of the board's surface): its outline, the three checkboxes with their
names and fiducials, and the ink points the marker's nib left, one colour per stroke.
:func:`plot_ink_grid` lays out one such panel per trial. :func:`render_whiteboard_states`
renders simulator states of a configuration offscreen (``MUJOCO_GL=egl``).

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

from demoskill._atomic import atomic_path
from demoskill.exceptions import SimulationError
from demoskill.sim.whiteboard import (
    BOARD_HALF,
    BOX_NAMES,
    BOX_SIZE,
    FIDUCIAL_SIZE,
    WhiteboardConfig,
    split_strokes,
)

_STROKE_COLOURS = ("tab:red", "tab:blue", "tab:purple", "tab:orange", "tab:brown", "tab:olive")


def _save(fig: Figure, path: str | os.PathLike[str], dpi: int = 110) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")


def draw_ink(ax: Any, ink: np.ndarray, config: WhiteboardConfig, title: str = "") -> None:
    """Draw the board of ``config`` and the ink ``(m, 3)`` ``t u v`` on a matplotlib axis."""
    ink = np.asarray(ink, dtype=float).reshape(-1, 3)
    bu, bv, _ = BOARD_HALF
    ax.add_patch(Rectangle((-bu, -bv), 2 * bu, 2 * bv, facecolor="0.97", edgecolor="0.3"))
    half = BOX_SIZE / 2
    for box in BOX_NAMES:
        u, v = config.boxes[box]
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
        fu, fv = config.box_fiducial_uv(box)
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
    config: WhiteboardConfig,
    path: str | os.PathLike[str] | None = None,
    title: str = "",
) -> Figure:
    """One board with its ink (see :func:`draw_ink`); written to ``path`` as PNG if given."""
    fig = Figure(figsize=(4.0, 2.6))
    FigureCanvasAgg(fig)
    draw_ink(fig.add_subplot(1, 1, 1), ink, config, title)
    fig.tight_layout()
    if path is not None:
        _save(fig, path)
    return fig


def plot_ink_grid(
    panels: Sequence[tuple[np.ndarray, WhiteboardConfig, str]],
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
        _save(fig, path)
    return fig


def render_whiteboard_states(
    config: WhiteboardConfig,
    states: Sequence[np.ndarray],
    camera: str = "front",
    width: int = 400,
    height: int = 300,
) -> list[np.ndarray]:
    """Offscreen RGB images of simulator states ``qpos`` (nq,) in configuration ``config``.

    The board, checkboxes and holder (mocap bodies, not part of ``qpos``) are placed as in
    ``config``.
    """
    from demoskill.sim.assets import require_mujoco
    from demoskill.sim.whiteboard import CAMERAS, build_model, reset_data

    if camera not in CAMERAS:
        raise SimulationError(f"unknown camera {camera!r}; expected one of {', '.join(CAMERAS)}")
    mujoco = require_mujoco()
    model = build_model()
    data = mujoco.MjData(model)
    reset_data(model, data, config)
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # MuJoCo raises plain exceptions for GL problems
        raise SimulationError(
            f"offscreen rendering failed ({exc}); set MUJOCO_GL=egl before importing mujoco"
        ) from None
    images = []
    try:
        for i, qpos in enumerate(states):
            qpos = np.asarray(qpos, dtype=float)
            if qpos.shape != (model.nq,):
                raise SimulationError(
                    f"states[{i}] has shape {qpos.shape}; the model needs ({model.nq},) qpos"
                )
            data.qpos[:] = qpos
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=camera)
            images.append(renderer.render().copy())
    finally:
        renderer.close()
    return images
