"""Figure of a segmentation: the paper's Figure 3 (Niekum et al. 2012), readable at any scale.

One panel per demonstration, panels in a grid (at most ``columns`` per row, so 24 recordings
make a 6 x 4 grid, not one strip). Each panel has a coloured bar of the skill active at each
time, then one row per channel group, all on the same time axis with the segment boundaries
as dashed lines:

- ``position``: ``x y z`` in metres; ``orientation``: ``qx qy qz qw``; ``gripper``: its own
  row, so a 4 cm opening is not drawn against metres or radians;
- every other channel (joint angles, motion-capture markers, ``c0 c1 ...``), at most four per
  row, each scaled to its own range over all demonstrations: a multi-turn wrist joint at
  -17 rad does not flatten the others.

A group has the same y range in every panel, so panels compare; a key to each row's lines
sits to the right of the first row of panels. Where the gripper crosses
the middle of its range (opening or closing), a dotted line runs through the panel with a
marker on the gripper row (▲ rising, ▼ falling). A skill has the same colour in every
demonstration, and a legend names the skills.

The figure is drawn on an Agg canvas without pyplot, so it needs no display and leaves the
user's pyplot state and backend alone.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap, to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from demoskill.demo import POSITION_CHANNELS, QUATERNION_CHANNELS, Demonstration
from demoskill.exceptions import SegmentationError
from demoskill.segment.result import Segmentation
from demoskill.viz._save import save_figure

#: Line colours and styles of the data channels (greys, so they never look like a skill).
CHANNEL_COLORS = ("0.05", "0.6", "0.05", "0.6")
CHANNEL_STYLES = ("-", "-", "--", "--")
#: Colour of the gripper events (opening, closing).
EVENT_COLOR = "#7b3294"
#: Largest number of channels drawn in one scaled row (as many as there are line styles).
ROW_CHANNELS = 4
GRIPPER = "gripper"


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


@dataclass(frozen=True)
class ChannelGroup:
    """Channels drawn in one row: their names, column indices and whether each is scaled to
    its own range (``scaled``) or drawn in its units."""

    title: str
    names: tuple[str, ...]
    columns: tuple[int, ...]
    scaled: bool


def channel_groups(names: Sequence[str], columns: Sequence[int]) -> list[ChannelGroup]:
    """The rows of a panel for the channels ``names`` (at ``columns`` of the values):
    position, orientation, gripper, then the others in rows of at most :data:`ROW_CHANNELS`,
    scaled."""
    pairs = list(zip(names, columns, strict=True))
    groups: list[ChannelGroup] = []
    taken: set[str] = set()
    for title, members in (
        ("position (m)", POSITION_CHANNELS),
        ("orientation", QUATERNION_CHANNELS),
        (GRIPPER, (GRIPPER,)),
    ):
        chosen = [(n, c) for n, c in pairs if n in members]
        if chosen:
            groups.append(
                ChannelGroup(title, tuple(n for n, _ in chosen), tuple(c for _, c in chosen), False)
            )
            taken.update(n for n, _ in chosen)
    rest = [(n, c) for n, c in pairs if n not in taken]
    kind = "joints" if rest and all("joint" in n for n, _ in rest) else "channels"
    for start in range(0, len(rest), ROW_CHANNELS):
        chunk = rest[start : start + ROW_CHANNELS]
        title = f"{kind}\n(scaled)"
        if len(rest) > ROW_CHANNELS:
            title = f"{kind} {start + 1}-{start + len(chunk)}\n(scaled)"
        groups.append(
            ChannelGroup(title, tuple(n for n, _ in chunk), tuple(c for _, c in chunk), True)
        )
    return groups


def short_names(names: Sequence[str]) -> list[str]:
    """Channel names without the ``_``-separated words they all begin and end with
    (``l_shoulder_pan_joint l_elbow_flex_joint`` -> ``shoulder_pan elbow_flex``)."""
    words = [n.split("_") for n in names]
    if len(names) < 2 or min(len(w) for w in words) < 2:
        return list(names)
    head = 0
    while all(len(w) > head + 1 and w[head] == words[0][head] for w in words):
        head += 1
    tail = 0
    while all(len(w) > head + tail + 1 and w[-1 - tail] == words[0][-1 - tail] for w in words):
        tail += 1
    cut = ["_".join(w[head : len(w) - tail]) for w in words]
    return cut if len(set(cut)) == len(cut) else list(names)


def _times_and_values(demo: Demonstration | np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    if isinstance(demo, Demonstration):
        return demo.times - demo.times[0], demo.values, demo.name
    values = np.asarray(demo, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    return np.arange(values.shape[0], dtype=float), values, ""


def _channel_names(demo: Demonstration | np.ndarray, n_dims: int) -> tuple[str, ...]:
    if isinstance(demo, Demonstration):
        return demo.channels
    return tuple(f"c{j}" for j in range(n_dims))


def plot_segmentation(
    demos: Sequence[Demonstration | np.ndarray],
    segmentation: Segmentation,
    path: str | os.PathLike[str] | None = None,
    channels: Sequence[str] | Sequence[int] | None = None,
    *,
    columns: int = 4,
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
    columns : int
        Panels per row of the grid (default 4).

    Returns
    -------
    matplotlib.figure.Figure
        Its axes, panel by panel: the skill bar, then one axes per channel group
        (:func:`channel_groups`).
    """
    if len(demos) != len(segmentation.demos):
        raise SegmentationError(
            f"segmentation has {len(segmentation.demos)} demonstrations; {len(demos)} given"
        )
    if not demos:
        raise SegmentationError("no demonstrations to plot")
    data = []
    for i, demo in enumerate(demos):
        times, values, name = _times_and_values(demo)
        labels = segmentation.demos[i].labels
        if labels.size != times.size:
            raise SegmentationError(
                f"demos[{i}] has {times.size} rows but the segmentation has {labels.size} labels"
            )
        selected = _channel_columns(demo, channels, values.shape[1])
        names = [_channel_names(demo, values.shape[1])[j] for j in selected]
        data.append((times, values, name, channel_groups(names, selected)))
    layouts = {tuple((g.title, g.names) for g in d[3]) for d in data}
    if len(layouts) != 1:
        raise SegmentationError("the demonstrations have different channels; plot them apart")
    groups = data[0][3]
    limits = _group_limits(groups, [d[1] for d in data])
    events = _gripper_events(groups, data)
    fig = _figure(len(demos), len(groups), columns)
    colors = skill_colors(segmentation)
    skill_index = {k: i for i, k in enumerate(colors)}
    cmap = ListedColormap(list(colors.values()))
    n_cols = min(columns, len(demos))
    grid = fig.add_gridspec(math.ceil(len(demos) / n_cols), n_cols, hspace=0.45, wspace=0.08)
    for i, (times, values, name, _) in enumerate(data):
        cell = grid[i // n_cols, i % n_cols].subgridspec(
            1 + len(groups), 1, height_ratios=[0.3] + [1.0] * len(groups), hspace=0.06
        )
        bar = fig.add_subplot(cell[0])
        _draw_bar(bar, times, segmentation.demos[i].labels, skill_index, cmap)
        bar.set_title(name or segmentation.demos[i].name or f"demo {i}", fontsize=8, pad=2)
        rows = [fig.add_subplot(cell[1 + k], sharex=bar) for k in range(len(groups))]
        for k, (ax, group) in enumerate(zip(rows, groups, strict=True)):
            _draw_group(ax, times, values, group, limits[k])
            _draw_boundaries(ax, times, segmentation.segments(i))
            ax.tick_params(labelsize=6, labelbottom=k == len(groups) - 1, labelleft=i % n_cols == 0)
            if i % n_cols == 0:
                ax.set_ylabel(group.title, fontsize=7)
        _draw_events(rows, groups, times, events[i])
        if i == n_cols - 1:  # the key to each row's lines, right of the first grid row
            for ax, group in zip(rows, groups, strict=True):
                if len(group.names) > 1:
                    ax.legend(
                        labels=short_names(group.names),
                        handles=ax.lines[: len(group.names)],
                        loc="center left",
                        bbox_to_anchor=(1.01, 0.5),
                        fontsize=6,
                        frameon=False,
                        handlelength=2.2,
                    )
        rows[-1].set_xlabel(
            "time (s)" if isinstance(demos[i], Demonstration) else "step", fontsize=7
        )
        bar.set_xlim(_edges(times)[0], _edges(times)[-1])
    _legend(fig, colors, any(len(e) for e in events))
    if path is not None:
        save_figure(fig, path, dpi=100)
    return fig


def _figure(n_demos: int, n_groups: int, columns: int) -> Figure:
    n_cols = min(columns, n_demos)
    n_rows = math.ceil(n_demos / n_cols)
    left, right = 0.8, 1.3  # inches: row titles; the key to the lines
    width = max(5.0, 3.4 * n_cols + left + right)
    height = n_rows * (0.75 + 0.85 * n_groups) + 0.8
    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    fig.subplots_adjust(
        left=left / width, right=1 - right / width, top=1 - 0.3 / height, bottom=0.8 / height
    )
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


def _group_limits(
    groups: Sequence[ChannelGroup], values: Sequence[np.ndarray]
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per group, the per-channel (low, high) over all demonstrations: the scaling of a scaled
    group, the shared y range of the others."""
    out = []
    for group in groups:
        stacked = np.vstack([v[:, list(group.columns)] for v in values])
        out.append((stacked.min(axis=0), stacked.max(axis=0)))
    return out


def _scaled(values: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    span = high - low
    return np.where(span > 0, (values - low) / np.where(span > 0, span, 1.0), 0.5)


def _draw_group(ax, times, values, group: ChannelGroup, limits) -> None:
    low, high = limits
    block = values[:, list(group.columns)]
    if group.scaled:
        block = _scaled(block, low, high)
        ax.set_ylim(-0.08, 1.08)
        ax.set_yticks([0, 1])
    else:
        lo, hi = float(low.min()), float(high.max())
        pad = 0.08 * (hi - lo) if hi > lo else 0.5 * max(abs(lo), 1e-3)
        ax.set_ylim(lo - pad, hi + pad)
    for j in range(block.shape[1]):
        style = CHANNEL_STYLES[j % len(CHANNEL_STYLES)]
        ax.plot(
            times,
            block[:, j],
            color=CHANNEL_COLORS[j % len(CHANNEL_COLORS)],
            lw=0.9,
            ls=style,
            label=group.names[j],
        )
    ax.margins(x=0)


def _gripper_events(groups: Sequence[ChannelGroup], data: list) -> list[list[tuple[int, int]]]:
    """Per demonstration, ``(row, +1 rising / -1 falling)`` where the gripper crosses the
    middle of its range over all demonstrations."""
    group = next((g for g in groups if g.title == GRIPPER), None)
    if group is None:
        return [[] for _ in data]
    column = group.columns[0]
    every = np.concatenate([d[1][:, column] for d in data])
    low, high = float(every.min()), float(every.max())
    if high <= low:
        return [[] for _ in data]
    middle = 0.5 * (low + high)
    out = []
    for _, values, _, _ in data:
        above = values[:, column] > middle
        rows = np.flatnonzero(above[1:] != above[:-1]) + 1
        out.append([(int(r), 1 if above[r] else -1) for r in rows])
    return out


def _draw_events(rows, groups, times, events) -> None:
    if not events:
        return
    gripper_row = next(k for k, g in enumerate(groups) if g.title == GRIPPER)
    for row, direction in events:
        for ax in rows:
            ax.axvline(times[row], color=EVENT_COLOR, lw=0.9, ls=":")
        ax = rows[gripper_row]
        low, high = ax.get_ylim()
        ax.plot(
            times[row],
            high - 0.12 * (high - low),
            marker="^" if direction > 0 else "v",
            color=EVENT_COLOR,
            ms=5,
            ls="none",
        )


def _legend(fig: Figure, colors, events: bool) -> None:
    handles = [Patch(facecolor=c, label=f"skill {k}") for k, c in colors.items()]
    handles.append(Line2D([], [], color="k", lw=0.8, ls="--", label="segment boundary"))
    if events:
        handles.append(
            Line2D(
                [],
                [],
                color=EVENT_COLOR,
                lw=0.9,
                ls=":",
                marker="^",
                ms=5,
                label="gripper rises / falls",
            )
        )
    fig.legend(
        handles=handles, loc="lower center", ncol=min(len(handles), 8), fontsize=7, frameon=False
    )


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
    ax.tick_params(labelbottom=False, bottom=False)


def _draw_boundaries(ax, times, segments) -> None:
    edges = _edges(times)
    for seg in segments[1:]:
        ax.axvline(edges[seg.start], color="k", lw=0.6, ls="--")
