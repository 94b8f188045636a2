"""Videos of simulated runs: encoding, decoding, tiling, a replayed plan you can watch."""

from __future__ import annotations

import numpy as np
import pytest

from demoskill.exceptions import OutputError, SimulationError
from demoskill.viz.video import read_video, tile_clips, video_format, write_video


def _red_centre(frame: np.ndarray) -> np.ndarray:
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    rows, cols = np.nonzero((r > g + 60) & (r > b + 60))
    assert rows.size > 5, "no red block in the frame"
    return np.array([rows.mean(), cols.mean()])


def test_frames_round_trip_through_mp4_and_gif(tmp_path):
    frames = np.zeros((6, 32, 48, 3), dtype=np.uint8)
    for k in range(6):  # a red square moving right
        frames[k, 8:24, 4 + 6 * k : 16 + 6 * k, 0] = 220
    for suffix in (".mp4", ".gif"):
        path = write_video(list(frames), tmp_path / f"v{suffix}", fps=5)
        decoded = read_video(path)
        assert decoded.shape == frames.shape
        assert np.abs(decoded.astype(int) - frames).mean() < 4  # lossy, but close
        assert _red_centre(decoded[-1])[1] - _red_centre(decoded[0])[1] == pytest.approx(30, abs=1)
    assert not list(tmp_path.glob(".*"))  # no temporary files left


def test_bad_videos_are_refused_before_any_work(tmp_path):
    with pytest.raises(OutputError, match=r"v\.avi: cannot write a video as '\.avi'"):
        video_format(tmp_path / "v.avi")
    with pytest.raises(SimulationError, match="multiples of 16"):
        write_video([np.zeros((30, 40, 3), dtype=np.uint8)], tmp_path / "v.mp4")
    with pytest.raises(SimulationError, match="frames of one shape"):
        write_video([np.zeros((16, 16, 3)), np.zeros((32, 16, 3))], tmp_path / "v.gif")


def test_tile_clips_plays_clips_side_by_side():
    a = [np.full((2, 3, 3), k, dtype=np.uint8) for k in (1, 2, 3)]
    b = [np.full((2, 3, 3), 9, dtype=np.uint8)]
    tiled = tile_clips([a, b, a], columns=2)
    assert len(tiled) == 3 and tiled[0].shape == (4, 6, 3)
    assert tiled[2][0, 0, 0] == 3 and tiled[2][0, 3, 0] == 9  # b holds its last frame
    assert tiled[2][2, 0, 0] == 3 and tiled[2][2, 3, 0] == 0  # the empty cell is black


@pytest.mark.sim
def test_a_replayed_plan_makes_a_video_in_which_the_block_moves(tmp_path):
    pytest.importorskip("mujoco")
    from demoskill.sim.pickplace import PickPlace

    task = PickPlace()
    config = task.novel_configurations()[0]
    plan = task.scripted_plan(config)  # a Cartesian plan from home, like a replay's
    path = tmp_path / "replay.mp4"
    run = task.execute_plan(plan, config)
    from demoskill.viz.video import run_frames

    write_video(run_frames(task, run, fps=4, camera="front"), path, fps=4)
    frames = read_video(path)
    assert len(frames) == int(run.times[-1] * 4) + 1
    moved = np.linalg.norm(_red_centre(frames[-1]) - _red_centre(frames[0]))
    assert run.success and moved > 10  # pixels: the red block is on the green one at the end
