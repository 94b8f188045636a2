"""The pick-and-place scene: the Franka Panda, a table, a small red and a larger green block.

Frames and units: the world frame is the robot base ("torso") frame, metres; the table top is
the plane ``z = 0`` with the robot mounted on it at the origin, facing +x. The red block is a
4 cm cube, the green block a 7 cm cube, both free bodies moved only by physics. The arm's
bodies are gravity-compensated, and its position servos (from the model) track joint commands.
The arm's "home" pose holds the hand high and to the robot's right (−y), out of the cameras'
view of the table, as the paper's PR2 holds its arms at its sides.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from demoskill.exceptions import SimulationError
from demoskill.sim.assets import panda_fragment, panda_mesh_assets, require_mujoco

if TYPE_CHECKING:  # mujoco is an optional dependency (the sim extra)
    import mujoco

#: Names of the seven arm joints in the model, base to wrist.
ARM_JOINTS: tuple[str, ...] = tuple(f"robot:panda0_joint{i}" for i in range(1, 8))
#: The two finger slide joints and their position actuators.
FINGER_JOINTS: tuple[str, ...] = ("robot:panda0_finger_joint1", "robot:panda0_finger_joint2")
FINGER_ACTUATORS: tuple[str, ...] = ("r_gripper_finger_joint", "l_gripper_finger_joint")
#: The end-effector site: on the hand's axis, between the finger pads.
EE_SITE = "end_effector"
#: Finger opening per finger (metres) when the gripper is fully open (0.04 = the joint range).
FINGER_OPEN = 0.04

#: Home joint configuration (radians): the hand pointing down, high and to the right of the table.
HOME_Q = np.array([-1.0, -0.27, 0.0, -2.18, 0.0, 0.34, -0.215])

RED_BLOCK = "red_block"
GREEN_BLOCK = "green_block"
#: Edge lengths of the cubes, metres.
RED_SIZE = 0.04
GREEN_SIZE = 0.07
RED_MASS = 0.05
GREEN_MASS = 0.3
#: The table region (x, y ranges, metres) the blocks are placed in.
TABLE_REGION = ((0.35, 0.65), (-0.25, 0.25))

#: Joint damping of the arm (N·m·s/rad), shoulder to wrist.
ARM_DAMPING = (40.0, 40.0, 40.0, 40.0, 4.0, 4.0, 4.0)

#: Physics timestep (s): 2 ms with the implicit-fast integrator keeps finger contacts stable.
TIMESTEP = 0.002

CAMERAS = ("front", "side", "top")


def _scene_xml() -> str:
    red, green = RED_SIZE / 2, GREEN_SIZE / 2
    return f"""
<mujoco model="demoskill_pick_place">
  {panda_fragment("assets.xml")}
  {panda_fragment("actuator.xml")}
  <option timestep="{TIMESTEP}" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual><global offwidth="1280" offheight="960"/><quality shadowsize="2048"/></visual>
  <asset>
    <texture name="floor" type="2d" builtin="checker" rgb1=".25 .3 .35" rgb2=".2 .25 .3"
             width="512" height="512"/>
    <material name="floor" texture="floor" texrepeat="4 4" texuniform="true"/>
    <material name="table" rgba=".62 .5 .38 1"/>
  </asset>
  <worldbody>
    <light pos="0.6 0.8 2.2" dir="-0.2 -0.4 -1" diffuse=".7 .7 .7" specular=".2 .2 .2"/>
    <light pos="0.6 -0.8 2.2" dir="-0.2 0.4 -1" diffuse=".5 .5 .5" specular=".1 .1 .1"/>
    <geom name="floor" type="plane" size="3 3 0.1" pos="0 0 -0.75" material="floor"/>
    <geom name="table" type="box" size="0.65 0.7 0.375" pos="0.35 0 -0.375" material="table"/>
    <camera name="front" pos="1.75 0 1.05" xyaxes="0 1 0 -0.5 0 0.87" fovy="50"/>
    <camera name="side" pos="0.4 -1.5 0.9" xyaxes="1 0 0 0 0.5 0.87" fovy="50"/>
    <camera name="top" pos="0.5 0 1.4" xyaxes="0 -1 0 1 0 0" fovy="45"/>
    {panda_fragment("chain.xml")}
    <body name="{RED_BLOCK}" pos="0.5 0.1 {red}">
      <freejoint name="{RED_BLOCK}"/>
      <geom name="{RED_BLOCK}" type="box" size="{red} {red} {red}" mass="{RED_MASS}"
            rgba=".85 .1 .1 1" friction="1 0.01 0.001" condim="4"/>
    </body>
    <body name="{GREEN_BLOCK}" pos="0.5 -0.1 {green}">
      <freejoint name="{GREEN_BLOCK}"/>
      <geom name="{GREEN_BLOCK}" type="box" size="{green} {green} {green}" mass="{GREEN_MASS}"
            rgba=".1 .7 .2 1" friction="1 0.01 0.001" condim="4"/>
    </body>
  </worldbody>
</mujoco>
"""


@functools.cache
def build_model() -> mujoco.MjModel:
    """Compile the pick-and-place scene (cached: one model per process, shared read-only).

    Returns
    -------
    mujoco.MjModel
        Every Panda body has gravity compensation. Block poses are set per run through
        :func:`reset_data`.
    """
    return compile_panda_scene(_scene_xml())


def compile_panda_scene(xml: str):  # -> mujoco.MjModel
    """Compile an MJCF scene holding the Panda, with the arm set up as every scene needs it.

    The arm's bodies get gravity compensation, and its joint damping is lowered to
    :data:`ARM_DAMPING`: the model's own (100 and 10 N·m·s/rad) saturates the servos' torque
    limits (87 and 12 N·m) above 0.9 rad/s; these values keep the servos well damped and let
    the arm reach 2 rad/s.
    """
    mujoco = require_mujoco()
    spec = mujoco.MjSpec.from_string(xml, assets=panda_mesh_assets())
    for body in spec.bodies:
        if body.name.startswith("panda0_"):
            body.gravcomp = 1.0
    model = spec.compile()
    for name, damping in zip(ARM_JOINTS, ARM_DAMPING, strict=True):
        model.dof_damping[model.joint(name).dofadr[0]] = damping
    return model


@dataclass(frozen=True)
class ModelIndex:
    """Addresses in ``qpos``/``qvel``/``ctrl`` of the arm, fingers and blocks."""

    arm_qpos: np.ndarray
    arm_dof: np.ndarray
    arm_ctrl: np.ndarray
    finger_qpos: np.ndarray
    finger_ctrl: np.ndarray
    site: int
    block_qpos: dict[str, int]
    block_body: dict[str, int]
    block_geom: dict[str, int]
    #: Joint damping / servo gain per arm joint (s): the velocity feed-forward of the servo.
    arm_feedforward: np.ndarray


@functools.cache
def model_index() -> ModelIndex:
    """Addresses in the model from :func:`build_model`."""
    mujoco = require_mujoco()
    model = build_model()
    joints = [model.joint(name) for name in ARM_JOINTS]
    arm_ctrl = np.array([model.actuator(name.split(":")[1]).id for name in ARM_JOINTS])
    arm_dof = np.array([int(j.dofadr[0]) for j in joints])
    gain = model.actuator_gainprm[arm_ctrl, 0]
    blocks = (RED_BLOCK, GREEN_BLOCK)
    return ModelIndex(
        arm_qpos=np.array([int(j.qposadr[0]) for j in joints]),
        arm_dof=arm_dof,
        arm_ctrl=arm_ctrl,
        finger_qpos=np.array([int(model.joint(n).qposadr[0]) for n in FINGER_JOINTS]),
        finger_ctrl=np.array([model.actuator(n).id for n in FINGER_ACTUATORS]),
        site=int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, EE_SITE)),
        block_qpos={b: int(model.joint(b).qposadr[0]) for b in blocks},
        block_body={b: int(model.body(b).id) for b in blocks},
        block_geom={b: int(model.geom(b).id) for b in blocks},
        arm_feedforward=model.dof_damping[arm_dof] / gain,
    )


def finger_command(gripper: np.ndarray | float) -> np.ndarray | float:
    """Finger servo set-point (m per finger) for a gripper command, 0 = open, 1 = closed."""
    return FINGER_OPEN * (1.0 - np.clip(gripper, 0.0, 1.0))


def block_centre(name: str, xy: np.ndarray) -> np.ndarray:
    """Centre (3,) of block ``name`` resting on the table at ``xy``."""
    size = RED_SIZE if name == RED_BLOCK else GREEN_SIZE
    return np.array([xy[0], xy[1], size / 2])


def reset_data(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    red_xy: np.ndarray,
    green_xy: np.ndarray,
    q: np.ndarray | None = None,
) -> None:
    """Put the arm at ``q`` (default :data:`HOME_Q`) with the gripper open, blocks on the table.

    Velocities are zeroed, the servos are set to hold the pose and ``mj_forward`` is called.
    """
    mujoco = require_mujoco()
    index = model_index()
    mujoco.mj_resetData(model, data)
    q = HOME_Q if q is None else np.asarray(q, dtype=float)
    data.qpos[index.arm_qpos] = q
    data.qpos[index.finger_qpos] = FINGER_OPEN
    for name, xy in ((RED_BLOCK, red_xy), (GREEN_BLOCK, green_xy)):
        adr = index.block_qpos[name]
        data.qpos[adr : adr + 3] = block_centre(name, xy)
        data.qpos[adr + 3 : adr + 7] = (1.0, 0.0, 0.0, 0.0)
    data.ctrl[index.arm_ctrl] = q
    data.ctrl[index.finger_ctrl] = FINGER_OPEN
    mujoco.mj_forward(model, data)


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
    index: Any,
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
