"""Figure of a replayed :class:`~demoskill.replay.Plan`: the path, its goals and their frames."""

from __future__ import annotations

import os
from collections.abc import Sequence

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from demoskill.demo import POSITION_CHANNELS, Demonstration
from demoskill.replay import Plan
from demoskill.viz._save import save_figure


def plot_plan(
    plan: Plan,
    demos: Sequence[Demonstration] | None = None,
    path: str | os.PathLike[str] | None = None,
) -> Figure:
    """Draw ``plan`` in 3-D and from above, coloured by segment.

    Each segment's goal is marked with a star and labelled with the segment's index (its frame
    is in the legend); the objects of the plan's scene
    are drawn as squares; the demonstration the plan was learned from (if ``demos`` is given) is
    drawn in grey.

    Parameters
    ----------
    plan : Plan
    demos : sequence of Demonstration, optional
        The task's demonstrations; ``demos[plan.demo_index]`` is drawn for comparison.
    path : path, optional
        Where to save the figure (PNG, PDF, ... from the suffix), written atomically.

    Returns
    -------
    matplotlib.figure.Figure
    """
    # A bare Figure (no pyplot): rendered by Agg when saved, never opens a window, and nothing
    # accumulates in pyplot's global figure list.
    fig = Figure(figsize=(11, 5))
    ax3d = fig.add_subplot(1, 2, 1, projection="3d")
    ax_top = fig.add_subplot(1, 2, 2)
    colours = matplotlib.colormaps["tab10"]
    if demos is not None and 0 <= plan.demo_index < len(demos):
        xyz = demos[plan.demo_index].select(POSITION_CHANNELS)
        ax3d.plot(*xyz.T, color="0.75", lw=1, label=f"demonstration {plan.demo_name}")
        ax_top.plot(xyz[:, 0], xyz[:, 1], color="0.75", lw=1)
    for k in range(plan.n_segments):
        rows = plan.segment == k
        colour = colours(k % 10)
        label = f"{k}: skill {plan.segment_skills[k]} ({plan.frames[k]})"
        ax3d.plot(*plan.positions[rows].T, color=colour, lw=2, label=label)
        ax_top.plot(plan.positions[rows, 0], plan.positions[rows, 1], color=colour, lw=2)
        goal = plan.goals[k, :3]
        ax3d.scatter(*goal, color=colour, marker="*", s=80)
        ax_top.scatter(goal[0], goal[1], color=colour, marker="*", s=80, zorder=3)
    for where, segments in _goal_labels(plan):
        ax_top.annotate(segments, where, textcoords="offset points", xytext=(4, 4))
    for name in plan.scene.names:
        p = plan.scene.position(name)
        ax3d.scatter(*p, color="k", marker="s", s=40)
        ax_top.scatter(p[0], p[1], color="k", marker="s", s=40, zorder=3)
        ax_top.annotate(name, p[:2], textcoords="offset points", xytext=(4, -10))
    ax3d.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title="plan")
    ax_top.set(xlabel="x (m)", ylabel="y (m)", title="top view")
    ax_top.set_aspect("equal", adjustable="datalim")
    ax3d.legend(loc="upper left", fontsize="small")
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, dpi=120)
    return fig


def _goal_labels(plan: Plan) -> list[tuple[np.ndarray, str]]:
    """One label per place in the top view: the segments whose goals are there (e.g. "1,3").

    Goals closer than 2 % of the path's extent share a label, so they do not overprint.
    """
    xy = plan.goals[:, :2]
    extent = float(np.ptp(plan.positions[:, :2], axis=0).max()) if plan.n_steps else 0.0
    groups: list[list[int]] = []
    for k in range(plan.n_segments):
        for group in groups:
            if np.linalg.norm(xy[k] - xy[group[0]]) <= 0.02 * extent:
                group.append(k)
                break
        else:
            groups.append([k])
    return [(xy[g[0]], ",".join(map(str, g))) for g in groups]
