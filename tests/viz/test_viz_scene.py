"""Scene figures: configurations seen from above, Figure 4 captions, layout and renders."""

from __future__ import annotations

import matplotlib.image as mpimg
import numpy as np
import pytest

from demoskill.demo import Scene
from demoskill.exceptions import SimulationError
from demoskill.viz.scene import plot_configurations, plot_snapshots, replay_captions


def _scene(red, green):
    return Scene({"red_block": [*red, 0.02], "green_block": [*green, 0.035]})


def _pixels_close_to(image: np.ndarray, rgb, tol: float = 0.05) -> int:
    return int(np.sum(np.all(np.abs(image[..., :3] - np.asarray(rgb)) < tol, axis=-1)))


def test_configurations_figure_draws_each_block_in_its_colour(tmp_path):
    path = tmp_path / "configs.png"
    demos = [_scene((0.45, 0.15), (0.55, -0.12)), _scene((0.6, -0.15), (0.42, 0.1))]
    fig = plot_configurations({"demonstrations": demos, "empty": []}, path=path)
    assert len(fig.axes) == 2
    assert fig.axes[0].get_title() == "demonstrations (2)"
    image = mpimg.imread(path)
    red = _pixels_close_to(image, (0.839, 0.153, 0.157))  # tab:red
    green = _pixels_close_to(image, (0.173, 0.627, 0.173))  # tab:green
    assert red > 20 and green > 20
    assert green > red  # the green block is the larger one


def test_configurations_figure_needs_a_group():
    with pytest.raises(SimulationError, match="at least one group"):
        plot_configurations({})


def test_replay_captions_name_the_frame_of_each_segment():
    assert replay_captions(["red_block", None, "robot"], [4, 1, 0]) == [
        "(a) start",
        "(b) skill 4 (red_block frame)",
        "(c) skill 1 (no frame)",
        "(d) skill 0 (robot frame)",
    ]
    with pytest.raises(SimulationError, match="2 frames for 1 skills"):
        replay_captions(["a", "b"], [1])


def test_snapshots_figure_has_one_panel_per_image(tmp_path):
    images = [np.full((30, 40, 3), k * 60, dtype=np.uint8) for k in range(5)]
    captions = replay_captions(["a", "b", "c", "d"], [0, 1, 2, 3])
    fig = plot_snapshots(images, captions, path=tmp_path / "snap.png", columns=3)
    shown = [ax for ax in fig.axes if ax.images]
    assert len(shown) == 5
    assert [ax.get_title() for ax in shown] == captions
    assert (tmp_path / "snap.png").stat().st_size > 0
    with pytest.raises(SimulationError, match="2 images for 1 captions"):
        plot_snapshots(images[:2], captions[:1])
