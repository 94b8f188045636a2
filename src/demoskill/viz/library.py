"""Figure of a skill library: what each skill is, and where it was performed.

Left: one horizontal bar per skill, split by the coordinate frame its segments were assigned
(grey: no frame), so the length is the number of segments. Right: every demonstration of every
task as a row of coloured spans, one colour per library skill (the same colour as on the left),
so a skill reused across tasks shows up as the same colour in several rows.

Drawn on an Agg canvas without pyplot (no display needed, the user's pyplot state untouched).
"""

from __future__ import annotations

import os

import matplotlib
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure

from demoskill.library import SkillLibrary
from demoskill.viz._save import save_figure

#: Colour of the segments without a coordinate frame.
UNASSIGNED_COLOR = "0.8"


def library_skill_colors(library: SkillLibrary) -> dict[int, tuple[float, float, float, float]]:
    """One RGBA colour per skill id: ``tab10`` up to 10 skills, ``tab20`` to 20, else ``hsv``."""
    ids = library.skill_ids
    n = len(ids)
    if n <= 10:
        palette = [matplotlib.colormaps["tab10"](i) for i in range(n)]
    elif n <= 20:
        palette = [matplotlib.colormaps["tab20"](i) for i in range(n)]
    else:
        palette = [matplotlib.colormaps["hsv"](i / n) for i in range(n)]
    return {k: to_rgba(c) for k, c in zip(ids, palette, strict=True)}


def plot_library(library: SkillLibrary, path: str | os.PathLike[str] | None = None) -> Figure:
    """Draw the skills of ``library`` and the tasks they came from.

    Parameters
    ----------
    library : SkillLibrary
    path : path-like, optional
        Write the figure there (format from the suffix, default PNG), atomically.

    Returns
    -------
    matplotlib.figure.Figure
    """
    skills = library.skills
    rows = [
        (task.name, demo, seg)
        for task in library.tasks
        for demo, seg in zip(task.demos, task.segmentation.demos, strict=True)
    ]
    height = 1.5 + 0.3 * max(len(skills), len(rows), 3)
    fig = Figure(figsize=(12, min(height, 40)))
    FigureCanvasAgg(fig)
    ax_skills, ax_tasks = fig.subplots(1, 2, gridspec_kw={"width_ratios": (1, 2)})
    colors = library_skill_colors(library)
    _draw_skill_bars(ax_skills, library, colors)
    _draw_task_rows(ax_tasks, rows, colors)
    fig.suptitle(
        f"skill library: {len(skills)} skills, {len(library.tasks)} tasks "
        f"({' '.join(library.channels)}, AR order {library.order})",
        fontsize=10,
    )
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, dpi=100)
    return fig


def _draw_skill_bars(ax, library: SkillLibrary, colors) -> None:
    skills = library.skills
    frames = sorted({f for s in skills for f in s.frames})
    for row, skill in enumerate(skills):
        left = 0
        for frame in frames:
            count = skill.frames.get(frame, 0)
            if count:
                ax.barh(row, count, left=left, color=colors[skill.id], edgecolor="k", linewidth=0.8)
                ax.text(left + count / 2, row, frame, ha="center", va="center", fontsize=7)
                left += count
        rest = skill.n_segments - left
        if rest > 0:
            ax.barh(row, rest, left=left, color=UNASSIGNED_COLOR, edgecolor="k", linewidth=0.5)
    ax.set_yticks(range(len(skills)))
    ax.set_yticklabels([f"{s.id}: {s.name}" for s in skills], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("segments (by coordinate frame; grey: none)")
    ax.set_title("skills", fontsize=9)


def _draw_task_rows(ax, rows, colors) -> None:
    for row, (_, demo, seg) in enumerate(rows):
        times = demo.times - demo.times[0]
        step = float(times[1] - times[0]) if len(times) > 1 else 1.0
        for s in seg.segments:
            start = times[s.start]
            end = times[s.end - 1] + step
            ax.barh(row, end - start, left=start, color=colors[s.skill], edgecolor="none")
            if s.end - s.start > 0.06 * len(times):
                ax.text((start + end) / 2, row, str(s.skill), ha="center", va="center", fontsize=7)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([f"{task} / {demo.name}" for task, demo, _ in rows], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("time (s)")
    ax.set_title("tasks: library skill over time", fontsize=9)
