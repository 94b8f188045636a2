"""The segmentation figure (paper's Figure 3): file written, one colour per skill used."""

from __future__ import annotations

import matplotlib
import matplotlib.image as mpimg
import numpy as np
import pytest

from demoskill.demo import Demonstration
from demoskill.exceptions import SegmentationError
from demoskill.segment.result import Segmentation
from demoskill.viz.segmentation import plot_segmentation, skill_colors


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
    bars = [ax for ax in fig.axes[: 2 * len(demos)] if ax.get_yticks().size == 0]
    assert len(bars) == len(demos)
    colours = skill_colors(seg)
    for bar, lab in zip(bars, seg.labels, strict=True):
        mesh = bar.collections[0]
        facecolors = mesh.to_rgba(np.asarray(mesh.get_array()).ravel())
        expected = np.array([colours[int(k)] for k in lab])
        np.testing.assert_allclose(facecolors, expected)
    # two channels drawn per data axes, boundaries = segments - 1 vertical lines
    data_axes = fig.axes[len(demos) : 2 * len(demos)]
    for ax, lab in zip(data_axes, seg.labels, strict=True):
        n_boundaries = np.count_nonzero(np.diff(lab))
        assert len(ax.lines) == 2 + n_boundaries
    assert data_axes[0].get_xlabel() == "time (s)"


def test_mismatched_input_raises(rng):
    demos, seg = _demos_and_segmentation(rng)
    with pytest.raises(SegmentationError, match="3 demonstrations; 2 given"):
        plot_segmentation(demos[:2], seg)
    with pytest.raises(SegmentationError, match="channel 'q'"):
        plot_segmentation(demos, seg, channels=["q"])
