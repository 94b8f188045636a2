"""Figure of a segmentation: the paper's Figure 3 (Niekum et al. 2012).

One column per demonstration: on top a coloured bar of the skill active at each time, below it
the demonstration's channels over time with the segment boundaries as vertical lines. A skill
has the same colour in every demonstration, and a legend names the skills.

The figure is drawn on an Agg canvas without pyplot, so it needs no display and leaves the
user's pyplot state and backend alone.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap, to_rgba
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from demoskill._atomic import atomic_path
from demoskill.demo import Demonstration
from demoskill.exceptions import SegmentationError
from demoskill.segment.result import Segmentation

#: Line colour of the data channels (greys, so they never look like a skill colour).
CHANNEL_COLORS = ("0.1", "0.35", "0.55", "0.7")


def skill_colors(segmentation: Segmentation) -> dict[int, tuple[float, float, float, float]]:
    """One RGBA colour per skill id used, the same for every demonstration.

    Skills are coloured in the order of their sorted ids from ``tab10`` (up to 10 skills),
    ``tab20`` (up to 20) or evenly spaced ``hsv`` hues beyond.
    """
    skills = segmentation.skills
    n = len(skills)
    if n <= 10:
        palette = [matplotlib.colormaps["tab10"](i) for i in range(n)]
    elif n <= 20:
        palette = [matplotlib.colormaps["tab20"](i) for i in range(n)]
    else:
        palette = [matplotlib.colormaps["hsv"](i / n) for i in range(n)]
    return {k: to_rgba(c) for k, c in zip(skills, palette, strict=True)}


def _times_and_values(demo: Demonstration | np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    if isinstance(demo, Demonstration):
        return demo.times - demo.times[0], demo.values, demo.name
    values = np.asarray(demo, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    return np.arange(values.shape[0], dtype=float), values, ""


def plot_segmentation(
    demos: Sequence[Demonstration | np.ndarray],
    segmentation: Segmentation,
    path: str | os.PathLike[str] | None = None,
    channels: Sequence[str] | Sequence[int] | None = None,
) -> Figure:
    """Draw the skills of each demonstration above its data (Figure 3 of Niekum et al. 2012).

    Parameters
    ----------
    demos : sequence of Demonstration (or arrays of shape (n_steps, n_dims))
        The segmented demonstrations; time is in seconds from each one's start (arrays are
        drawn against their row index).
    segmentation : Segmentation
        One label per row of each demonstration.
    path : path-like, optional
        Write the figure there (format from the suffix, e.g. ``.png``), atomically.
    channels : sequence of channel names or column indices, optional
        The channels to draw; default all.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if len(demos) != len(segmentation.demos):
        raise SegmentationError(
            f"segmentation has {len(segmentation.demos)} demonstrations; {len(demos)} given"
        )
    colors = skill_colors(segmentation)
    skill_index = {k: i for i, k in enumerate(colors)}
    cmap = ListedColormap(list(colors.values()))
    n = len(demos)
    fig = Figure(figsize=(max(4.0, 3.2 * n), 4.2))
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, n, gridspec_kw={"height_ratios": [1, 5]}, squeeze=False, sharex="col")
    for i, demo in enumerate(demos):
        times, values, name = _times_and_values(demo)
        labels = segmentation.demos[i].labels
        if labels.size != times.size:
            raise SegmentationError(
                f"demos[{i}] has {times.size} rows but the segmentation has {labels.size} labels"
            )
        columns = _channel_columns(demo, channels, values.shape[1])
        _draw_bar(axes[0, i], times, labels, skill_index, cmap)
        _draw_channels(axes[1, i], times, values[:, columns], segmentation.segments(i))
        axes[0, i].set_title(name or segmentation.demos[i].name or f"demo {i}", fontsize=9)
        axes[1, i].set_xlabel("time (s)" if isinstance(demo, Demonstration) else "step")
    handles = [Patch(facecolor=c, label=f"skill {k}") for k, c in colors.items()]
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 10), fontsize=8)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    if path is not None:
        suffix = os.fspath(path).rsplit(".", 1)[-1] if "." in os.fspath(path) else "png"
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=100, format=suffix)
    return fig


def _channel_columns(demo, channels, n_dims: int) -> list[int]:
    if channels is None:
        return list(range(n_dims))
    out = []
    for c in channels:
        if isinstance(c, str):
            if not isinstance(demo, Demonstration) or c not in demo.channels:
                raise SegmentationError(f"no channel {c!r} to plot")
            out.append(demo.channels.index(c))
        elif 0 <= int(c) < n_dims:
            out.append(int(c))
        else:
            raise SegmentationError(f"channel index {c} out of range for {n_dims} channels")
    return out


def _edges(times: np.ndarray) -> np.ndarray:
    """Cell edges around each time stamp, so that each row owns the interval to the next."""
    if times.size == 1:
        return np.array([times[0] - 0.5, times[0] + 0.5])
    mid = 0.5 * (times[1:] + times[:-1])
    return np.concatenate([[2 * times[0] - mid[0]], mid, [2 * times[-1] - mid[-1]]])


def _draw_bar(ax, times, labels, skill_index, cmap) -> None:
    index = np.array([skill_index[int(k)] for k in labels])[None, :]
    ax.pcolormesh(
        _edges(times), [0, 1], index, cmap=cmap, vmin=-0.5, vmax=cmap.N - 0.5, shading="flat"
    )
    ax.set_yticks([])
    ax.tick_params(labelbottom=False)


def _draw_channels(ax, times, values, segments) -> None:
    for j in range(values.shape[1]):
        ax.plot(times, values[:, j], color=CHANNEL_COLORS[j % len(CHANNEL_COLORS)], lw=0.8)
    edges = _edges(times)
    for seg in segments[1:]:
        ax.axvline(edges[seg.start], color="k", lw=0.6, ls="--")
    ax.set_xlim(edges[0], edges[-1])
