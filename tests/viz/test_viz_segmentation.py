"""The segmentation figure (paper's Figure 3): one colour per skill, one row per channel group
(a multi-turn joint scaled, not flattening the others), the gripper on its own row with its
open/close events, and a grid of panels for many recordings."""

from __future__ import annotations

import matplotlib
import matplotlib.image as mpimg
import numpy as np
import pytest

from demoskill.demo import Demonstration
from demoskill.exceptions import SegmentationError
from demoskill.segment.result import Segmentation
from demoskill.viz.segmentation import (
    ROW_CHANNELS,
    channel_groups,
    plot_segmentation,
    short_names,
    skill_colors,
)

JOINTS = tuple(
    f"l_{n}_joint"
    for n in ("shoulder_pan", "shoulder_lift", "upper_arm_roll", "elbow", "forearm", "wrist")
)


def _demos_and_segmentation(rng):
    labels = [np.r_[[3] * 20, [7] * 15, [3] * 10], np.r_[[7] * 12, [9] * 30], np.r_[[9] * 25]]
    demos = [
        Demonstration(
            times=np.arange(lab.size) / 10.0,
            values=np.cumsum(rng.standard_normal((lab.size, 3)), axis=0),
            channels=("x", "y", "z"),
            name=f"d{i}",
        )
        for i, lab in enumerate(labels)
    ]
    return demos, Segmentation.from_labels(labels, names=[d.name for d in demos])


def _joint_demos(n_demos: int, rng) -> tuple[list[Demonstration], Segmentation]:
    """Six joints (the last a wrist near -17 rad) and a gripper that closes at 1 s and opens
    at 2.5 s; 30 rows at 10 Hz."""
    demos, labels = [], []
    t = np.arange(30) / 10.0
    for i in range(n_demos):
        q = 0.3 * np.sin(np.outer(t, rng.uniform(0.5, 2.0, 6)))
        q[:, 5] += -17.0
        gripper = np.where((t >= 1.0) & (t < 2.5), 0.0, 0.08)
        demos.append(
            Demonstration(t, np.column_stack([q, gripper]), (*JOINTS, "gripper"), name=f"r{i}")
        )
        labels.append(np.r_[[1] * 12, [2] * 18])
    return demos, Segmentation.from_labels(labels, names=[d.name for d in demos])


def _colour_pixels(image: np.ndarray, rgba) -> int:
    rgb = (np.asarray(rgba[:3]) * 255).round()
    pixels = (image[..., :3] * 255).round()
    return int(np.count_nonzero(np.all(pixels == rgb, axis=-1)))


def test_png_has_one_colour_per_skill(tmp_path, rng):
    demos, seg = _demos_and_segmentation(rng)
    path = tmp_path / "seg.png"
    plot_segmentation(demos, seg, path=path)
    assert 10_000 < path.stat().st_size < 2_000_000
    image = mpimg.imread(path)
    assert image.shape[0] > 200 and image.shape[1] > 400
    colours = skill_colors(seg)
    assert len(colours) == 3 == seg.n_skills
    # each skill's colour fills a large area (its bar cells); no other tab10 colour appears
    for rgba in colours.values():
        assert _colour_pixels(image, rgba) > 200
    unused = matplotlib.colormaps["tab10"](5)
    assert _colour_pixels(image, unused) == 0


def test_colours_consistent_across_demos(rng):
    demos, seg = _demos_and_segmentation(rng)
    fig = plot_segmentation(demos, seg, channels=["x", "z"])
    # per panel: the skill bar, then one row (position)
    bars, data_axes = fig.axes[0::2], fig.axes[1::2]
    assert len(bars) == len(data_axes) == len(demos)
    assert all(bar.get_yticks().size == 0 for bar in bars)
    colours = skill_colors(seg)
    for bar, lab in zip(bars, seg.labels, strict=True):
        mesh = bar.collections[0]
        facecolors = mesh.to_rgba(np.asarray(mesh.get_array()).ravel())
        expected = np.array([colours[int(k)] for k in lab])
        np.testing.assert_allclose(facecolors, expected)
    # two channels drawn per data axes, boundaries = segments - 1 vertical lines
    for ax, lab in zip(data_axes, seg.labels, strict=True):
        n_boundaries = np.count_nonzero(np.diff(lab))
        assert len(ax.lines) == 2 + n_boundaries
        assert ax.get_ylabel() in ("position (m)", "")
    assert data_axes[0].get_xlabel() == "time (s)"


def test_channel_groups():
    names = ("x", "y", "z", "qx", "qy", "qz", "qw", "gripper", *JOINTS)
    groups = channel_groups(names, range(len(names)))
    assert [g.title for g in groups] == [
        "position (m)",
        "orientation",
        "gripper",
        "joints 1-4\n(scaled)",
        "joints 5-6\n(scaled)",
    ]
    assert [g.scaled for g in groups] == [False, False, False, True, True]
    assert groups[3].columns == (8, 9, 10, 11) and len(groups[3].names) == ROW_CHANNELS
    assert channel_groups(("c0", "c1"), (4, 2))[0].title == "channels\n(scaled)"
    assert short_names(JOINTS[:3]) == ["shoulder_pan", "shoulder_lift", "upper_arm_roll"]
    assert short_names(("x", "y")) == ["x", "y"]


def test_a_multi_turn_joint_does_not_flatten_the_others(rng):
    demos, seg = _joint_demos(3, rng)
    fig = plot_segmentation(demos, seg)
    per_panel = 4  # bar, gripper, joints 1-4, joints 5-6
    assert len(fig.axes) == 3 * per_panel
    for panel in range(3):
        gripper, first, second = fig.axes[panel * per_panel + 1 : (panel + 1) * per_panel]
        assert gripper.get_ylim()[0] < 0.0 < 0.08 < gripper.get_ylim()[1] < 0.1
        for ax in (first, second):
            assert ax.get_ylim() == pytest.approx((-0.08, 1.08))
    # each scaled channel spans [0, 1] over all the demonstrations, the -17 rad wrist too
    for k in range(6):
        row = 2 if k < 4 else 3
        lines = [fig.axes[p * per_panel + row].lines[k % 4] for p in range(3)]
        ydata = np.concatenate([line.get_ydata() for line in lines])
        assert ydata.min() == pytest.approx(0.0) and ydata.max() == pytest.approx(1.0)
    wrist = np.concatenate([fig.axes[p * per_panel + 3].lines[1].get_ydata() for p in range(3)])
    values = np.concatenate([d.values[:, 5] for d in demos])
    np.testing.assert_allclose(wrist, (values - values.min()) / (values.max() - values.min()))


def test_gripper_events_are_marked(rng):
    demos, seg = _joint_demos(2, rng)
    fig = plot_segmentation(demos, seg)
    gripper = fig.axes[1]
    markers = [line for line in gripper.lines if line.get_marker() in ("^", "v")]
    assert [(line.get_marker(), float(line.get_xdata()[0])) for line in markers] == [
        ("v", 1.0),
        ("^", 2.5),
    ]
    # a dotted event line through every row of the panel, at both events
    for ax in fig.axes[1:4]:
        dotted = [line for line in ax.lines if line.get_linestyle() == ":"]
        assert sorted(float(line.get_xdata()[0]) for line in dotted) == [1.0, 2.5]


def test_many_recordings_make_a_grid(rng):
    demos, seg = _joint_demos(24, rng)
    fig = plot_segmentation(demos, seg)  # not saved: the PNG is written at 100 dpi
    width, height = fig.get_size_inches() * 100
    assert width < 1700 and height < 2400  # 4 columns x 6 rows, not a 7680 px strip
    bars = fig.axes[0::4]
    lefts = sorted({round(bar.get_position().x0, 3) for bar in bars})
    tops = sorted({round(bar.get_position().y1, 3) for bar in bars})
    assert len(lefts) == 4 and len(tops) == 6
    assert [bar.get_title() for bar in bars] == [f"r{i}" for i in range(24)]


def test_mismatched_input_raises(rng):
    demos, seg = _demos_and_segmentation(rng)
    with pytest.raises(SegmentationError, match="3 demonstrations; 2 given"):
        plot_segmentation(demos[:2], seg)
    with pytest.raises(SegmentationError, match="channel 'q'"):
        plot_segmentation(demos, seg, channels=["q"])
    other = [demos[0], demos[1].replace(channels=("a", "b", "c")), demos[2]]
    with pytest.raises(SegmentationError, match="different channels"):
        plot_segmentation(other, seg)
