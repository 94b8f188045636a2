"""Figures of simulated scenes: the paper's Figure 4 and a top view of block configurations.

Figure 4 of Niekum et al. (2012) shows a novel test configuration: the robot's starting pose and
the state after each executed DMP, each panel captioned with the coordinate frame its segment
used. The images come from :mod:`demoskill.sim.render`; :func:`plot_snapshots` lays them out in
a row with captions; :func:`replay_captions` writes the captions from a replay plan.

:func:`plot_configurations` is the counterpart of the paper's Figure 2: the block positions of
the demonstrations and of the novel test scenes seen from above (x forward from the robot base,
y to its left, metres).

Figures are drawn on an Agg canvas without pyplot, so they need no display and leave the user's
pyplot state alone.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from demoskill.demo import Scene
from demoskill.exceptions import SimulationError
from demoskill.viz._save import save_figure

#: Default drawing style per object name: (edge length in metres, colour). Objects not listed
#: are drawn as 3 cm grey squares.
DEFAULT_OBJECT_STYLES: Mapping[str, tuple[float, str]] = {
    "red_block": (0.04, "tab:red"),
    "green_block": (0.07, "tab:green"),
    "blue_block": (0.04, "tab:blue"),
}
_FALLBACK_STYLE = (0.03, "0.5")


# -- Figure 2: configurations seen from above ----------------------------------------------
def plot_configurations(
    groups: Mapping[str, Sequence[Scene]],
    path: str | os.PathLike[str] | None = None,
    region: tuple[tuple[float, float], tuple[float, float]] | None = None,
    object_styles: Mapping[str, tuple[float, str]] | None = None,
    label_limit: int = 10,
) -> Figure:
    """Top view of object configurations, one panel per group (Figure 2 of the paper).

    Parameters
    ----------
    groups : mapping of str to sequence of Scene
        Panel title -> scenes, e.g. ``{"demonstrations": [...], "novel": [...]}``.
        Objects are drawn as squares of their edge length at their (x, y) position; the
        objects of one scene are numbered alike, so the pairs can be told apart.
    path : path-like, optional
        Write the figure there (format from the suffix), atomically.
    region : ((x_min, x_max), (y_min, y_max)), optional
        The table region scenes are drawn from, outlined with a dashed line.
    object_styles : mapping of str to (edge length m, colour), optional
        Default :data:`DEFAULT_OBJECT_STYLES`.
    label_limit : int
        Scenes are numbered only in panels with at most this many scenes.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not groups:
        raise SimulationError("plot_configurations needs at least one group of scenes")
    styles = dict(DEFAULT_OBJECT_STYLES if object_styles is None else object_styles)
    fig = Figure(figsize=(3.6 * len(groups), 3.9))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(groups), squeeze=False, sharex=True, sharey=True)[0]
    for ax, (title, scenes) in zip(axes, groups.items(), strict=True):
        if region is not None:
            (x0, x1), (y0, y1) = region
            ax.add_patch(Rectangle((y0, x0), y1 - y0, x1 - x0, fill=False, ls="--", ec="0.5"))
        numbered = len(scenes) <= label_limit
        for n, scene in enumerate(scenes, start=1):
            _draw_scene(ax, scene, styles, n if numbered else None, alpha=1.0 if numbered else 0.35)
        ax.set_title(f"{title} ({len(scenes)})", fontsize=9)
        ax.set_xlabel("y (m, robot's left)")
        ax.set_aspect("equal")
        ax.invert_xaxis()  # seen from behind the robot: its left is on the left
        ax.grid(True, lw=0.3)
    axes[0].set_ylabel("x (m, away from the robot)")
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, dpi=110)
    return fig


def _draw_scene(ax: Any, scene: Scene, styles: dict, number: int | None, alpha: float) -> None:
    for name, pose in scene.objects.items():
        size, color = styles.get(name, _FALLBACK_STYLE)
        x, y = float(pose.position[0]), float(pose.position[1])
        ax.add_patch(
            Rectangle(
                (y - size / 2, x - size / 2), size, size, fc=color, ec="k", lw=0.4, alpha=alpha
            )
        )
        if number is not None:
            ax.annotate(str(number), (y, x), ha="center", va="center", fontsize=6, color="w")
    ax.autoscale_view()


# -- Figure 4: snapshots of an executed task -------------------------------------------------
def replay_captions(frames: Sequence[str | None], skills: Sequence[int]) -> list[str]:
    """Panel captions of Figure 4: the start, then one per executed segment with its frame.

    >>> replay_captions(["red_block", "robot"], [3, 1])
    ['(a) start', '(b) skill 3 (red_block frame)', '(c) skill 1 (robot frame)']
    """
    if len(frames) != len(skills):
        raise SimulationError(f"{len(frames)} frames for {len(skills)} skills")
    letters = "abcdefghijklmnopqrstuvwxyz"
    captions = ["(a) start"]
    for k, (frame, skill) in enumerate(zip(frames, skills, strict=True), start=1):
        where = "no frame" if frame is None else f"{frame} frame"
        letter = letters[k] if k < len(letters) else str(k)
        captions.append(f"({letter}) skill {skill} ({where})")
    return captions


def plot_snapshots(
    images: Sequence[np.ndarray],
    captions: Sequence[str],
    path: str | os.PathLike[str] | None = None,
    title: str | None = None,
    columns: int | None = None,
) -> Figure:
    """Images in a grid, each with its caption below (the layout of the paper's Figure 4).

    Parameters
    ----------
    images : sequence of (h, w, 3) arrays
    captions : sequence of str, one per image
    path : path-like, optional
        Write the figure there, atomically.
    title : str, optional
    columns : int, optional
        Panels per row; default all in one row up to 6, else rows of 4.
    """
    if len(images) != len(captions) or not images:
        raise SimulationError(f"{len(images)} images for {len(captions)} captions")
    n = len(images)
    columns = columns or (n if n <= 6 else 4)
    rows = -(-n // columns)
    fig = Figure(figsize=(2.6 * columns, 2.3 * rows + (0.4 if title else 0)))
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, columns, squeeze=False)
    for k, ax in enumerate(axes.flat):
        ax.set_axis_off()
        if k < n:
            ax.imshow(images[k])
            ax.set_title(captions[k], fontsize=8, y=-0.16)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, dpi=110)
    return fig
