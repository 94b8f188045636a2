"""Offscreen rendering of a task's scene (``MUJOCO_GL=egl`` works without a display, on the CPU).

One renderer for every task, figure and video: :func:`render_states` draws simulator states
(``qpos``) of a configuration, from a camera of the scene or a free view
(:data:`DEFAULT_VIEW`); :func:`render_run` draws a recorded :class:`~demoskill.sim.task.Run` at
given times. The configuration places what ``qpos`` does not hold (mocap bodies such as the
whiteboard); the states move the rest.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from demoskill.exceptions import SimulationError
from demoskill.robot.panda_model import require_mujoco
from demoskill.sim.task import Configuration, Run, SimTask

#: The default view: a free camera in front of the table, looking at the robot, high enough to
#: show the arm's home pose (lookat in metres, angles in degrees).
DEFAULT_VIEW: Mapping[str, Any] = {
    "lookat": (0.35, -0.1, 0.3),
    "distance": 1.6,
    "azimuth": 180.0,
    "elevation": -30.0,
}

Camera = str | Mapping[str, Any]


def _camera(mujoco: Any, task: SimTask, camera: Camera) -> Any:
    """A camera of the task's scene (by name) as is, or a free ``MjvCamera`` from a view."""
    if not isinstance(camera, Mapping):
        if camera not in task.cameras:
            raise SimulationError(
                f"unknown camera {camera!r} in the {task.name} scene; expected one of "
                f"{', '.join(task.cameras)} or a view mapping (lookat, distance, azimuth, "
                "elevation)"
            )
        return camera
    free = mujoco.MjvCamera()
    free.type = mujoco.mjtCamera.mjCAMERA_FREE
    free.lookat[:] = camera["lookat"]
    free.distance = float(camera["distance"])
    free.azimuth = float(camera["azimuth"])
    free.elevation = float(camera["elevation"])
    return free


def render_states(
    task: SimTask,
    config: Configuration,
    states: Sequence[np.ndarray] | None = None,
    camera: Camera = DEFAULT_VIEW,
    width: int = 320,
    height: int = 240,
    shadows: bool = False,
) -> list[np.ndarray]:
    """RGB images ``(height, width, 3)`` uint8 of simulator states in ``config``.

    Parameters
    ----------
    task, config
        The scene and what places its objects (mocap bodies are not part of ``qpos``).
    states : sequence of (nq,) arrays, optional
        ``qpos`` to draw (velocities do not change the picture); default the one state after
        :meth:`~demoskill.sim.task.SimTask.reset`.
    camera : str or mapping
        A camera of the scene (:attr:`~demoskill.sim.task.SimTask.cameras`) or a free view
        ``{"lookat": (x, y, z), "distance": m, "azimuth": deg, "elevation": deg}``.
    width, height : int
        Pixels (at most the scene's offscreen buffer, 1280 x 960).
    shadows : bool
        Shadows cost about three times the rendering time on a CPU renderer; off by default.

    Raises
    ------
    SimulationError
        MuJoCo cannot render offscreen (set ``MUJOCO_GL=egl`` before importing mujoco), the
        camera is unknown, or a state has the wrong size.
    """
    mujoco = require_mujoco()
    model = task.model()
    data = mujoco.MjData(model)
    task.reset(data, config)
    view = _camera(mujoco, task, camera)
    states = [data.qpos.copy()] if states is None else states
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # MuJoCo raises plain exceptions for GL problems
        raise SimulationError(
            f"offscreen rendering is unavailable ({exc}); set MUJOCO_GL=egl (or osmesa) before "
            "importing mujoco"
        ) from None
    images = []
    try:
        for i, qpos in enumerate(states):
            qpos = np.asarray(qpos, dtype=float)
            if qpos.shape != (model.nq,):
                raise SimulationError(
                    f"states[{i}] has shape {qpos.shape}; the {task.name} scene needs "
                    f"({model.nq},) qpos"
                )
            data.qpos[:] = qpos
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=view)
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
            images.append(renderer.render().copy())
    finally:
        renderer.close()
    return images


def render_run(
    task: SimTask, run: Run, times: Sequence[float], camera: Camera = DEFAULT_VIEW, **kwargs: Any
) -> list[np.ndarray]:
    """Images of ``run`` at ``times`` (s; the recorded sample at or before each), as measured:
    the arm, the fingers and every free body where the physics had them."""
    states = [run.qpos[run.sample(t)] for t in times]
    return render_states(task, run.config, states, camera, **kwargs)


def save_png(rgb: np.ndarray, path: str | Path) -> Path:
    """Write an RGB image (h, w, 3) uint8 to ``path`` as PNG, atomically; returns the path."""
    import matplotlib.image

    from demoskill._atomic import atomic_path

    path = Path(path)
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise SimulationError(f"an RGB image must have shape (h, w, 3); got {rgb.shape}")
    with atomic_path(path) as tmp:
        matplotlib.image.imsave(tmp, rgb, format="png")
    return path
