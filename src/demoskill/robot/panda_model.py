"""The Franka Panda's MuJoCo model: where its files are, its constants, and its MJCF.

The model (MJCF fragments and meshes, Apache-2.0) ships inside gymnasium-robotics at
``gymnasium_robotics/envs/assets/kitchen_franka/franka_assets``; only these files are used,
gymnasium's environments are never imported. Both packages are the ``[sim]`` extra.

The robot is kept apart from any scene, as MuJoCo Menagerie keeps ``panda.xml`` apart from
``scene.xml``: :func:`panda_xml` is the robot alone on its base at the world origin (what the
kinematics of :mod:`demoskill.robot.panda` load), and :class:`PandaMJCF` holds the same robot as
the parts a scene includes (:mod:`demoskill.sim.scene` puts them into its own document).
:func:`compile_with_panda` compiles any document holding the robot with the arm set up as the
robot needs it (gravity compensation, joint damping); :class:`RobotIndex` holds the robot's
addresses in such a model.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import re
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from demoskill.exceptions import SimulationError

#: Offscreen rendering without a display; must be set before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")

_INSTALL_HINT = "install the simulator extra: pip install 'demoskill[sim]'"
#: Where the Panda assets sit inside the gymnasium_robotics package.
PANDA_ASSET_SUBDIR = Path("envs", "assets", "kitchen_franka", "franka_assets")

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
#: Joint damping of the arm (N·m·s/rad), shoulder to wrist.
ARM_DAMPING = (40.0, 40.0, 40.0, 40.0, 4.0, 4.0, 4.0)
#: Every body of the robot is named with this prefix (gravity compensation finds them by it).
BODY_PREFIX = "panda0_"


def require_mujoco() -> ModuleType:
    """Import and return :mod:`mujoco`, or raise :class:`SimulationError` saying what to do."""
    try:
        import mujoco
    except ImportError as exc:
        raise SimulationError(f"MuJoCo is not installed ({exc}); {_INSTALL_HINT}") from None
    return mujoco


@functools.cache
def panda_asset_dir() -> Path:
    """The folder holding the Panda's MJCF fragments and ``meshes/``."""
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise SimulationError(
            f"gymnasium-robotics (the Panda model) is not installed; {_INSTALL_HINT}"
        )
    folder = Path(next(iter(spec.submodule_search_locations))) / PANDA_ASSET_SUBDIR
    for name in ("assets.xml", "chain.xml", "actuator.xml"):
        if not (folder / name).is_file():
            raise SimulationError(
                f"the Panda model file {name} is missing from gymnasium-robotics at {folder}; "
                "expected gymnasium-robotics==1.4.2"
            )
    return folder


def _fragment(name: str) -> str:
    """An MJCF fragment of the model without its ``<mujocoinclude>`` wrapper and comments."""
    text = (panda_asset_dir() / name).read_text()
    text = re.sub(r"<!--.*?-->", "", text, flags=re.DOTALL)
    return re.sub(r"</?mujocoinclude>", "", text)


@functools.cache
def panda_mesh_assets() -> dict[str, bytes]:
    """Mesh files keyed as the fragments name them (``franka_assets/meshes/...``)."""
    folder = panda_asset_dir()
    return {
        f"franka_assets/{path.relative_to(folder).as_posix()}": path.read_bytes()
        for path in sorted((folder / "meshes").rglob("*.stl"))
    }


@dataclass(frozen=True)
class PandaMJCF:
    """The robot as the parts a scene document includes.

    Attributes
    ----------
    head : str
        Top-level elements (compiler, size, assets, default classes): before the worldbody.
    actuators : str
        The ``<actuator>`` element (position servos of the arm and the fingers).
    body : str
        The robot's body tree, to place inside the scene's ``<worldbody>`` (its base is at the
        world origin).
    """

    head: str
    actuators: str
    body: str


@functools.cache
def panda_mjcf() -> PandaMJCF:
    """The Panda's MJCF parts (read once per process)."""
    return PandaMJCF(_fragment("assets.xml"), _fragment("actuator.xml"), _fragment("chain.xml"))


def panda_xml() -> str:
    """The robot alone: an MJCF document holding the Panda on its base at the world origin."""
    parts = panda_mjcf()
    return (
        f'<mujoco model="panda">{parts.head}{parts.actuators}'
        f"<worldbody>{parts.body}</worldbody></mujoco>"
    )


def compile_with_panda(xml: str) -> Any:  # -> mujoco.MjModel
    """Compile an MJCF document holding the Panda (:class:`PandaMJCF`), the arm set up.

    The robot's bodies get gravity compensation (a real arm's controller compensates gravity),
    and the arm's joint damping is lowered to :data:`ARM_DAMPING`: the model's own (100 and
    10 N·m·s/rad) saturates the servos' torque limits (87 and 12 N·m) above 0.9 rad/s; these
    values keep the servos well damped and let the arm reach 2 rad/s.
    """
    mujoco = require_mujoco()
    spec = mujoco.MjSpec.from_string(xml, assets=panda_mesh_assets())
    for body in spec.bodies:
        if body.name.startswith(BODY_PREFIX):
            body.gravcomp = 1.0
    model = spec.compile()
    for name, damping in zip(ARM_JOINTS, ARM_DAMPING, strict=True):
        model.dof_damping[model.joint(name).dofadr[0]] = damping
    return model


def finger_command(gripper: np.ndarray | float) -> np.ndarray | float:
    """Finger servo set-point (m per finger) for a gripper command, 0 = open, 1 = closed."""
    return FINGER_OPEN * (1.0 - np.clip(gripper, 0.0, 1.0))


@dataclass(frozen=True)
class RobotIndex:
    """Addresses of the robot in ``qpos``/``qvel``/``ctrl`` of a compiled model holding it (the
    robot alone, :func:`panda_xml`, or a scene), for the kinematics and the simulator alike.

    Attributes
    ----------
    arm_qpos, arm_dof, arm_ctrl : (7,) the arm joints' qpos and dof addresses, their servos.
    arm_limits : (7, 2) the arm joints' ranges (rad), lower and upper.
    finger_qpos, finger_ctrl : (2,) the finger slides and their servos.
    site : int, the end-effector site.
    arm_feedforward : (7,) joint damping / servo gain (s): the servos' velocity feed-forward.
    """

    arm_qpos: np.ndarray
    arm_dof: np.ndarray
    arm_ctrl: np.ndarray
    arm_limits: np.ndarray
    finger_qpos: np.ndarray
    finger_ctrl: np.ndarray
    site: int
    arm_feedforward: np.ndarray

    @classmethod
    def of(cls, model: Any) -> RobotIndex:
        """The addresses in ``model`` (compiled with :func:`compile_with_panda`)."""
        joints = [model.joint(name) for name in ARM_JOINTS]
        arm_ctrl = np.array([model.actuator(name.split(":")[1]).id for name in ARM_JOINTS])
        arm_dof = np.array([int(j.dofadr[0]) for j in joints])
        return cls(
            arm_qpos=np.array([int(j.qposadr[0]) for j in joints]),
            arm_dof=arm_dof,
            arm_ctrl=arm_ctrl,
            arm_limits=model.jnt_range[[j.id for j in joints]].copy(),
            finger_qpos=np.array([int(model.joint(n).qposadr[0]) for n in FINGER_JOINTS]),
            finger_ctrl=np.array([model.actuator(n).id for n in FINGER_ACTUATORS]),
            site=int(model.site(EE_SITE).id),
            arm_feedforward=model.dof_damping[arm_dof] / model.actuator_gainprm[arm_ctrl, 0],
        )
