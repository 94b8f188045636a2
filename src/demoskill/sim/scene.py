"""The workspace every simulated task shares: a table with the Franka Panda, and its servo loop.

Frames and units: the world frame is the robot base ("torso") frame, metres; the table top is
the plane ``z = 0`` with the robot mounted on it at the origin, facing +x. :func:`scene_xml`
writes the MJCF document of a task's scene: the robot (included from
:mod:`demoskill.robot.panda_model`), the table, the floor, two lights, and the task's objects and
cameras. :class:`~demoskill.robot.panda_model.RobotIndex` holds the robot's addresses in a
compiled scene; :func:`reset_robot`, :func:`held_commands` and :func:`run_commands` put the arm
at a pose and drive its position servos through a joint trajectory.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from demoskill.exceptions import SimulationError
from demoskill.robot.panda_model import (
    FINGER_OPEN,
    HOME_Q,
    RobotIndex,
    finger_command,
    panda_mjcf,
    require_mujoco,
)

#: Physics timestep (s): 2 ms with the implicit-fast integrator keeps finger contacts stable.
TIMESTEP = 0.002
#: Rate of the joint commands and of the recordings, Hz (one command every 5 physics steps).
CONTROL_RATE = 100.0
#: The cameras around the table: name -> MJCF attributes.
TABLE_CAMERAS = {
    "front": 'pos="1.75 0 1.05" xyaxes="0 1 0 -0.5 0 0.87" fovy="50"',
    "side": 'pos="0.4 -1.5 0.9" xyaxes="1 0 0 0 0.5 0.87" fovy="50"',
    "top": 'pos="0.5 0 1.4" xyaxes="0 -1 0 1 0 0" fovy="45"',
}
#: The table region (x, y ranges, metres) objects are placed in: 0.35–0.65 m ahead of the
#: base and ±0.25 m to the side, all reachable with the hand pointing down.
TABLE_REGION = ((0.35, 0.65), (-0.25, 0.25))


def scene_xml(name: str, objects: str, cameras: str, assets: str = "") -> str:
    """The MJCF document of a scene: the robot on the table, with ``objects`` and ``cameras``.

    Parameters
    ----------
    name : str
        The model's name.
    objects : str
        MJCF bodies placed in the worldbody after the robot.
    cameras : str
        MJCF ``<camera>`` elements (fixed in the world).
    assets : str
        Extra ``<asset>`` children (textures, materials) the objects use.
    """
    robot = panda_mjcf()
    return f"""
<mujoco model="{name}">
  {robot.head}
  {robot.actuators}
  <option timestep="{TIMESTEP}" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual><global offwidth="1280" offheight="960"/><quality shadowsize="2048"/></visual>
  <asset>
    <texture name="floor" type="2d" builtin="checker" rgb1=".25 .3 .35" rgb2=".2 .25 .3"
             width="512" height="512"/>
    <material name="floor" texture="floor" texrepeat="4 4" texuniform="true"/>
    <material name="table" rgba=".62 .5 .38 1"/>
    {assets}
  </asset>
  <worldbody>
    <light pos="0.6 0.8 2.2" dir="-0.2 -0.4 -1" diffuse=".7 .7 .7" specular=".2 .2 .2"/>
    <light pos="0.6 -0.8 2.2" dir="-0.2 0.4 -1" diffuse=".5 .5 .5" specular=".1 .1 .1"/>
    <geom name="floor" type="plane" size="3 3 0.1" pos="0 0 -0.75" material="floor"/>
    <geom name="table" type="box" size="0.65 0.7 0.375" pos="0.35 0 -0.375" material="table"/>
    {cameras}
    {robot.body}
    {objects}
  </worldbody>
</mujoco>
"""


def reset_robot(data: Any, index: RobotIndex, q: np.ndarray | None = None) -> None:
    """The arm at ``q`` (default :data:`~demoskill.robot.panda_model.HOME_Q`), the gripper
    open, the servos holding that pose (velocities as ``mj_resetData`` left them)."""
    q = HOME_Q if q is None else np.asarray(q, dtype=float)
    data.qpos[index.arm_qpos] = q
    data.qpos[index.finger_qpos] = FINGER_OPEN
    data.ctrl[index.arm_ctrl] = q
    data.ctrl[index.finger_ctrl] = FINGER_OPEN


def held_commands(
    trajectory: Any, hold: float, feedforward: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The servo commands of a joint trajectory, its last command held ``hold`` more seconds.

    Returns ``(command_times (n,), arm_ctrl (n, 7), finger_ctrl (n, 2), gripper (n,))``. The
    arm set-point carries the velocity feed-forward ``q* + (d / k_p) q̇*`` that cancels the
    joint damping's lag.
    """
    dt = float(np.median(np.diff(trajectory.times)))
    n_hold = max(1, round(hold / dt))
    command_times = np.r_[trajectory.times, trajectory.times[-1] + dt * np.arange(1, n_hold + 1)]
    targets = np.vstack([trajectory.positions, np.tile(trajectory.positions[-1], (n_hold, 1))])
    velocities = np.vstack([trajectory.velocities, np.zeros((n_hold, trajectory.n_joints))])
    gripper = np.r_[trajectory.gripper, np.full(n_hold, trajectory.gripper[-1])]
    return command_times, targets + velocities * feedforward, finger_command(gripper), gripper


def run_commands(
    model: Any,
    data: Any,
    index: RobotIndex,
    command_times: np.ndarray,
    arm_ctrl: np.ndarray,
    finger_ctrl: np.ndarray,
    record: Callable[[int], None],
) -> None:
    """Step the physics through the commands (zero-order hold), calling ``record(k)`` before
    each command ``k`` is applied (and once after the last interval)."""
    mujoco = require_mujoco()
    for k in range(len(command_times)):
        record(k)
        if k == len(command_times) - 1:
            break
        data.ctrl[index.arm_ctrl] = arm_ctrl[k]
        data.ctrl[index.finger_ctrl] = finger_ctrl[k]
        substeps = max(1, round((command_times[k + 1] - command_times[k]) / TIMESTEP))
        mujoco.mj_step(model, data, nstep=substeps)
        if not np.all(np.isfinite(data.qpos)):
            t = command_times[k + 1] - command_times[0]
            raise SimulationError(f"the simulation diverged at t={t:.3f} s")
