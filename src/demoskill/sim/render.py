"""Offscreen rendering of the pick-and-place scene (``MUJOCO_GL=egl``, works on the CPU).

Used for the paper's Figure 4 (start pose and the final point of each executed DMP).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from demoskill.exceptions import SimulationError
from demoskill.sim.assets import require_mujoco

if TYPE_CHECKING:  # mujoco is an optional dependency (the sim extra)
    import mujoco

    from demoskill.sim.pickplace import ExecutionResult
from demoskill.sim.scene import (
    CAMERAS,
    HOME_Q,
    RED_BLOCK,
    build_model,
    finger_command,
    model_index,
    reset_data,
)


def render_state(
    arm_q: np.ndarray | None = None,
    red: np.ndarray | None = None,
    green: np.ndarray | None = None,
    gripper: float = 0.0,
    camera: str = "front",
    width: int = 640,
    height: int = 480,
    red_position: np.ndarray | None = None,
) -> np.ndarray:
    """An RGB image ``(height, width, 3)`` uint8 of the scene in a given state.

    Parameters
    ----------
    arm_q : (7,), optional
        Arm joint angles (default home).
    red, green : (2,), optional
        Block positions (x, y) on the table; default the scene's.
    gripper : float
        0 open, 1 closed.
    camera : one of :data:`~demoskill.sim.scene.CAMERAS`.
    red_position : (3,), optional
        Put the red block's centre here instead (e.g. in the hand or on the green block).
    """
    if camera not in CAMERAS:
        raise SimulationError(f"unknown camera {camera!r}; expected one of {', '.join(CAMERAS)}")
    mujoco = require_mujoco()
    model, index = build_model(), model_index()
    data = mujoco.MjData(model)
    red = np.array([0.5, 0.1]) if red is None else np.asarray(red, dtype=float)
    green = np.array([0.5, -0.1]) if green is None else np.asarray(green, dtype=float)
    reset_data(model, data, red, green, HOME_Q if arm_q is None else arm_q)
    data.qpos[index.finger_qpos] = finger_command(gripper)
    if red_position is not None:
        adr = index.block_qpos[RED_BLOCK]
        data.qpos[adr : adr + 3] = red_position
    mujoco.mj_forward(model, data)
    return render_data(model, data, camera, width, height)


def render_data(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    camera: str = "front",
    width: int = 640,
    height: int = 480,
) -> np.ndarray:
    """Render an existing ``(MjModel, MjData)`` pair from ``camera``; RGB uint8 array."""
    mujoco = require_mujoco()
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # the GL back end is missing or has no display
        raise SimulationError(
            f"offscreen rendering is unavailable ({exc}); set MUJOCO_GL=egl (or osmesa) before "
            "importing mujoco"
        ) from None
    try:
        renderer.update_scene(data, camera=camera)
        return renderer.render().copy()
    finally:
        renderer.close()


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


def render_execution_frame(
    result: ExecutionResult,
    time: float,
    camera: str = "front",
    width: int = 640,
    height: int = 480,
) -> np.ndarray:
    """An RGB image of an executed run at ``time`` seconds (the recorded sample at or before).

    Arm joints, finger opening and both blocks' poses are those measured in the run, so e.g.
    the paper's Figure 4 (the state at the end of each executed DMP) is a few calls of this.
    """
    if camera not in CAMERAS:
        raise SimulationError(f"unknown camera {camera!r}; expected one of {', '.join(CAMERAS)}")
    from demoskill.rotations import quaternion_wxyz_from_xyzw

    mujoco = require_mujoco()
    model, index = build_model(), model_index()
    data = mujoco.MjData(model)
    k = int(
        np.clip(np.searchsorted(result.times, time, side="right") - 1, 0, len(result.times) - 1)
    )
    data.qpos[index.arm_qpos] = result.joints[k]
    data.qpos[index.finger_qpos] = result.finger_width[k] / 2
    for name, adr in index.block_qpos.items():
        data.qpos[adr : adr + 3] = result.object_positions[name][k]
        data.qpos[adr + 3 : adr + 7] = quaternion_wxyz_from_xyzw(result.object_quaternions[name][k])
    mujoco.mj_forward(model, data)
    return render_data(model, data, camera, width, height)
