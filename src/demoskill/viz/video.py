"""Videos of simulated runs: MP4 (H.264 through imageio's ffmpeg plugin) or GIF (Pillow).

:func:`write_video` encodes frames; :func:`run_frames` renders a recorded run at a frame rate
(:mod:`demoskill.sim.render`); :func:`tile_clips` lays several clips out side by side, so that
e.g. all demonstrations play at once; :func:`replay_video` executes a replay
:class:`~demoskill.replay.Plan` with physics in a scene and writes its video. Needs the
``[sim]`` extra (MuJoCo, imageio, imageio-ffmpeg).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from demoskill._atomic import atomic_path
from demoskill.exceptions import OutputError, SimulationError

#: Formats :func:`write_video` writes, by suffix.
VIDEO_FORMATS = (".mp4", ".gif")
#: H.264 in yuv420p (what browsers and players decode) needs frame sides divisible by this.
MACRO_BLOCK = 16


def video_format(path: str | os.PathLike[str]) -> str:
    """The suffix of ``path`` if it names a video format :func:`write_video` writes.

    Raises
    ------
    OutputError
        Another suffix; call it before long work so a misspelt name fails early.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in VIDEO_FORMATS:
        raise OutputError(
            f"{os.fspath(path)}: cannot write a video as {suffix or 'no suffix'!r}; "
            f"use {' or '.join(VIDEO_FORMATS)}"
        )
    return suffix


def write_video(
    frames: Sequence[np.ndarray], path: str | os.PathLike[str], fps: float = 10.0
) -> Path:
    """Encode RGB frames ``(h, w, 3)`` uint8 at ``fps`` into ``path`` (.mp4 or .gif), atomically.

    MP4 is H.264 in yuv420p, so frame sides must be multiples of :data:`MACRO_BLOCK`; a GIF
    loops forever.
    """
    import imageio.v3 as iio

    path = Path(path)
    suffix = video_format(path)
    frames = [np.asarray(f) for f in frames]
    if not frames or any(f.shape != frames[0].shape or f.ndim != 3 for f in frames):
        raise SimulationError(f"{path}: a video needs frames of one shape (h, w, 3)")
    h, w = frames[0].shape[:2]
    if suffix == ".mp4" and (h % MACRO_BLOCK or w % MACRO_BLOCK):
        raise SimulationError(f"{path}: MP4 frame sides must be multiples of 16; got {w} x {h}")
    with atomic_path(path) as tmp:
        named = tmp.with_name(tmp.name + suffix)  # the encoders pick the format by suffix
        try:
            if suffix == ".mp4":
                iio.imwrite(named, np.stack(frames), plugin="FFMPEG", fps=fps,
                            codec="libx264", pixelformat="yuv420p")  # fmt: skip
            else:
                iio.imwrite(named, np.stack(frames), duration=1000.0 / fps, loop=0)
            os.replace(named, tmp)
        finally:
            named.unlink(missing_ok=True)
    return path


def read_video(path: str | os.PathLike[str]) -> np.ndarray:
    """Decode a video written by :func:`write_video`: frames ``(n, h, w, 3)`` uint8."""
    if video_format(path) == ".gif":
        import imageio.v3 as iio

        return np.asarray(iio.imread(path))[..., :3]
    import re
    import subprocess

    import imageio_ffmpeg

    # the ffmpeg that imageio-ffmpeg ships, run to the end (its readers leave pipes open when
    # ffmpeg finishes first)
    command = [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", os.fspath(path)]
    done = subprocess.run(
        [*command, "-f", "rawvideo", "-pix_fmt", "rgb24", "-"], capture_output=True, check=False
    )
    size = re.search(rb"Video: .*?, (\d+)x(\d+)", done.stderr)
    if done.returncode != 0 or size is None:
        raise SimulationError(f"{path}: not a readable video ({done.stderr[-300:].decode()})")
    w, h = int(size.group(1)), int(size.group(2))
    return np.frombuffer(done.stdout, np.uint8).reshape(-1, h, w, 3)


def run_frames(task: Any, run: Any, fps: float = 10.0, speed: float = 1.0, **render: Any) -> list:
    """The frames of a recorded run at ``fps``, ``speed`` times real time (through the hold)."""
    from demoskill.sim.render import render_run

    times = np.arange(0.0, run.times[-1] + 1e-9, speed / fps)
    return render_run(task, run, times, **render)


def tile_clips(clips: Sequence[Sequence[np.ndarray]], columns: int | None = None) -> list:
    """Clips side by side in a grid, played together; a shorter clip holds its last frame and
    empty cells are black."""
    if not clips or not all(clips):
        raise SimulationError("tile_clips needs at least one clip, none of them empty")
    columns = columns or min(len(clips), 3)
    rows = -(-len(clips) // columns)
    h, w, _ = clips[0][0].shape
    out = []
    for k in range(max(len(c) for c in clips)):
        frame = np.zeros((rows * h, columns * w, 3), dtype=np.uint8)
        for i, clip in enumerate(clips):
            r, c = divmod(i, columns)
            frame[r * h : (r + 1) * h, c * w : (c + 1) * w] = clip[min(k, len(clip) - 1)]
        out.append(frame)
    return out


def replay_video(
    plan: Any,
    path: str | os.PathLike[str],
    task: Any = None,
    scene: Any = None,
    fps: float = 10.0,
    **render: Any,
) -> Any:
    """Execute a replay plan with physics in ``scene`` and write its video to ``path``.

    Parameters
    ----------
    plan : demoskill.replay.Plan
        Planned from the home pose (as :meth:`demoskill.Task.plan` does by default).
    path : path
        ``.mp4`` or ``.gif``.
    task : SimTask or str, optional
        The simulated task (or its name); default the one whose perceived objects are the
        scene's (:func:`demoskill.sim.tasks.task_for_scene`).
    scene : Scene, optional
        Default ``plan.scene``, the scene the plan was made for.
    fps : float
        Frames per second of real time.
    render
        Camera and size (:func:`demoskill.sim.render.render_states`).

    Returns
    -------
    demoskill.sim.task.Run
        The physics run (``run.check`` says whether the task succeeded).
    """
    from demoskill.sim.tasks import get_task, task_for_scene

    video_format(path)
    scene = plan.scene if scene is None else scene
    task = task_for_scene(scene) if task is None else get_task(task)
    run = task.execute_plan(plan, task.configuration_from_scene(scene, name="replay"))
    write_video(run_frames(task, run, fps, **render), path, fps)
    return run
