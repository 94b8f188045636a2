"""Experiment 3 of Niekum et al. (2012) in MuJoCo: the whiteboard survey.

The robot picks a marker out of its holder and draws an X in the checkbox labelled "robot" on a
tilted whiteboard, leaving the "male" and "female" boxes alone (paper section V-C). This module
holds the scene, its configurations, the scripted demonstrator, execution with physics, the ink
the marker leaves and the success check.

Scene (robot base frame, metres; the table top is ``z = 0``, the Panda at the origin facing +x):

- a whiteboard, a 2 cm thick slab tilted :data:`BOARD_TILT` about the y axis (rising away from
  the robot, like a drafting table). Its surface frame has ``u`` to the reader's right (−y),
  ``v`` up the slope and ``n`` the outward normal; board coordinates ``(u, v)`` are measured
  from the centre of its surface;
- three checkboxes drawn on it, :data:`BOX_SIZE` square, named by :data:`BOX_NAMES`; each has a
  fiducial :data:`FIDUCIAL_OFFSET` (one inch) to the left of its left edge (``−u``);
- a marker holder on the table: a cup turned 45° about z (square to the gripper's fingers at
  home) with a plate in front carrying its fiducial (facing −x, towards the robot), and a
  marker standing in the cup. The marker is a free body gripped by friction only (no
  welds); its nib is a sphere on a spring-loaded slide along the marker's axis, like a
  spring-loaded pen, so it keeps a light, nearly constant pressure on the board while the arm
  follows its path. Every control step where the nib touches the board adds an ink point (board
  coordinates): what was drawn can be checked and shown.

The perceived :class:`~demoskill.demo.Scene` holds the fiducials only: ``holder``,
``box_male``, ``box_female``, ``box_robot`` (positions and orientations, x y z w). The board
pose itself is not perceived; its tilt is the same in every configuration.
"""

from __future__ import annotations

import functools
import itertools
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from demoskill._random import SeedLike, as_generator
from demoskill.demo import Demonstration, ObjectPose, Scene
from demoskill.exceptions import SimulationError
from demoskill.robot.trajectory import JointTrajectory, plan_to_joint_trajectory
from demoskill.rotations import quaternion_from_rotation_matrix, quaternion_xyzw_from_wxyz
from demoskill.sim.assets import panda_fragment, require_mujoco
from demoskill.sim.scene import (
    ARM_JOINTS,
    EE_SITE,
    FINGER_ACTUATORS,
    FINGER_JOINTS,
    FINGER_OPEN,
    HOME_Q,
    TIMESTEP,
    compile_panda_scene,
    held_commands,
    run_commands,
)

# -- geometry ---------------------------------------------------------------------------------

#: Tilt of the board surface from the horizontal, radians (rising away from the robot).
BOARD_TILT = np.deg2rad(20.0)
#: Half extents of the board surface (u, v) and half thickness, metres.
BOARD_HALF = (0.20, 0.12, 0.01)
#: Names of the checkboxes, as printed next to them on the survey.
BOX_NAMES = ("male", "female", "robot")
#: Side of a checkbox, metres.
BOX_SIZE = 0.06
#: Gap between a box's left edge and its fiducial's centre: one inch, metres.
FIDUCIAL_OFFSET = 0.0254
#: Side of a (square) fiducial, metres.
FIDUCIAL_SIZE = 0.02
#: Names of the perceived objects (fiducials) in a Scene.
HOLDER = "holder"
BOX_OBJECTS = tuple(f"box_{name}" for name in BOX_NAMES)
TARGET_BOX = "box_robot"

#: Marker body half extents (square section, metres) and mass (kg).
MARKER_HALF = (0.01, 0.01, 0.055)
MARKER_MASS = 0.02
#: Nib: sphere radius, its centre's distance below the marker body's end, its travel (m), the
#: spring stiffness (N/m) and damping (N·s/m) of the slide, its mass (kg).
NIB_RADIUS = 0.004
NIB_OFFSET = 0.012
NIB_TRAVEL = 0.012
NIB_STIFFNESS = 400.0
NIB_DAMPING = 2.0
NIB_MASS = 0.01
#: Holder cup: inner half width, wall thickness, wall height, floor thickness (metres). Its
#: walls are smooth (friction 0.2, taking precedence over the marker's), so lifting the marker
#: out does not drag it down in the grip.
CUP_INNER = 0.013
CUP_WALL = 0.004
CUP_HEIGHT = 0.035
CUP_FLOOR = 0.005
#: Distance from the cup's axis to the centre of the fiducial plate on the holder's front (m).
PLATE_X = (CUP_INNER + CUP_WALL) * np.sqrt(2) + 0.004
#: Yaw of the marker about z (rad): its faces square to the fingers' closing axis at home.
MARKER_YAW = np.pi / 4
#: Height of the marker body's centre above the table when it stands in the cup.
MARKER_REST_Z = CUP_FLOOR + NIB_RADIUS + NIB_OFFSET + MARKER_HALF[2]
#: The end-effector site sits this far below the marker's top when it holds the marker (m).
GRIP_BELOW_TOP = 0.025
#: Distance from the end-effector site to the nib centre along the hand axis (uncompressed).
SITE_TO_NIB = MARKER_HALF[2] * 2 - GRIP_BELOW_TOP + NIB_OFFSET

MARKER = "marker"
NIB = "marker_nib"
BOARD = "board"
CAMERAS = ("front", "side", "board")


def board_rotation(tilt: float = BOARD_TILT) -> np.ndarray:
    """Rotation (3, 3) whose columns are the board axes ``u`` (−y), ``v`` (up the slope), ``n``.

    .. math:: u = (0, -1, 0), \\quad v = (\\cos\\theta, 0, \\sin\\theta), \\quad
              n = u \\times v = (-\\sin\\theta, 0, \\cos\\theta)
    """
    u = np.array([0.0, -1.0, 0.0])
    v = np.array([np.cos(tilt), 0.0, np.sin(tilt)])
    return np.column_stack([u, v, np.cross(u, v)])


BOARD_R = board_rotation()
#: Board orientation as a quaternion x y z w.
BOARD_QUAT = quaternion_from_rotation_matrix(BOARD_R)

# -- configurations ---------------------------------------------------------------------------


@dataclass(frozen=True)
class WhiteboardConfig:
    """Where the board, its checkboxes and the marker holder are, and how fast to demonstrate.

    Parameters
    ----------
    board : (x, y, z)
        Centre of the board's surface, metres, robot base frame.
    boxes : mapping box name ("male", "female", "robot") -> (u, v)
        Centre of each checkbox in board coordinates, metres.
    holder : (x, y)
        Centre of the holder cup on the table, metres.
    speed : float
        Demonstrator speed factor (phase durations are divided by it).
    name : str
    """

    board: tuple[float, float, float]
    boxes: dict[str, tuple[float, float]]
    holder: tuple[float, float]
    speed: float = 1.0
    name: str = ""

    def __post_init__(self) -> None:
        for attr, size in (("board", 3), ("holder", 2)):
            xy = np.asarray(getattr(self, attr), dtype=float)
            if xy.shape != (size,) or not np.all(np.isfinite(xy)):
                raise SimulationError(
                    f"whiteboard configuration {self.name!r}: {attr} must be {size} numbers "
                    f"(metres); got {getattr(self, attr)!r}"
                )
            object.__setattr__(self, attr, tuple(float(v) for v in xy))
        if not isinstance(self.boxes, dict) or set(self.boxes) != set(BOX_NAMES):
            raise SimulationError(
                f"whiteboard configuration {self.name!r}: boxes must map each of "
                f"{', '.join(BOX_NAMES)} to (u, v); got {self.boxes!r}"
            )
        boxes = {}
        for box in BOX_NAMES:
            uv = np.asarray(self.boxes[box], dtype=float)
            if uv.shape != (2,) or not np.all(np.isfinite(uv)):
                raise SimulationError(
                    f"whiteboard configuration {self.name!r}: box {box!r} must be (u, v); "
                    f"got {self.boxes[box]!r}"
                )
            boxes[box] = (float(uv[0]), float(uv[1]))
        object.__setattr__(self, "boxes", boxes)
        if not np.isfinite(self.speed) or self.speed <= 0:
            raise SimulationError(
                f"whiteboard configuration {self.name!r}: speed must be > 0; got {self.speed!r}"
            )

    def board_point(self, uv: Sequence[float], height: float = 0.0) -> np.ndarray:
        """Base-frame point (3,) at board coordinates ``uv``, ``height`` above the surface."""
        return np.asarray(self.board) + BOARD_R @ np.array([uv[0], uv[1], height])

    def box_fiducial_uv(self, box: str) -> np.ndarray:
        """Board coordinates (2,) of the fiducial one inch left of box ``box``'s left edge."""
        u, v = self.boxes[box]
        return np.array([u - BOX_SIZE / 2 - FIDUCIAL_OFFSET, v])

    def holder_fiducial(self) -> np.ndarray:
        """Base-frame centre (3,) of the fiducial on the holder's front face."""
        return np.array([self.holder[0] - PLATE_X - 0.0025, self.holder[1], CUP_HEIGHT / 2])

    def scene(self) -> Scene:
        """The perceived fiducials as a :class:`~demoskill.demo.Scene` (quaternions x y z w)."""
        objects = {HOLDER: ObjectPose(self.holder_fiducial(), np.array([0.0, 0.0, 0.0, 1.0]))}
        for box, name in zip(BOX_NAMES, BOX_OBJECTS, strict=True):
            point = self.board_point(self.box_fiducial_uv(box), 0.0005)
            objects[name] = ObjectPose(point, BOARD_QUAT)
        return Scene(objects)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "board": list(self.board),
            "boxes": {k: list(v) for k, v in self.boxes.items()},
            "holder": list(self.holder),
            "speed": self.speed,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> WhiteboardConfig:
        try:
            return cls(
                board=tuple(data["board"]),
                boxes={k: tuple(v) for k, v in dict(data["boxes"]).items()},
                holder=tuple(data["holder"]),
                speed=float(data.get("speed", 1.0)),
                name=str(data.get("name", "")),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise SimulationError(
                "a whiteboard configuration needs 'board' [x, y, z], 'boxes' {name: [u, v]} "
                f"and 'holder' [x, y] (optional 'speed', 'name'); got {data!r} ({exc})"
            ) from None


#: The three slots (u) checkboxes sit in along the board, and the default v, metres.
BOX_SLOTS = (-0.11, 0.0, 0.11)
#: The distribution of random configurations: board centre x, y, z ranges; box jitter (u, v)
#: half-ranges around its slot (small enough in u that no fiducial overlaps its neighbour box);
#: holder x, y ranges (metres).
RANDOM_BOARD = ((0.55, 0.60), (0.05, 0.12), (0.10, 0.14))
RANDOM_BOX_JITTER = (0.007, 0.04)
RANDOM_HOLDER = ((0.32, 0.40), (-0.32, -0.22))


def _config(board, order, v, holder, speed, name) -> WhiteboardConfig:
    boxes = {box: (BOX_SLOTS[slot], dv) for box, slot, dv in zip(BOX_NAMES, order, v, strict=True)}
    return WhiteboardConfig(board, boxes, holder, speed, name)


#: How the objects were put back before the second demonstration of each configuration (a
#: person re-setting the scene does not place things exactly): board (x, y, z) shift, per-box
#: (u, v) shifts in the order of :data:`BOX_NAMES`, holder (x, y) shift; metres.
REPLACEMENT_NUDGES = (
    ((0.01, -0.005, 0.0), ((0.012, -0.008), (-0.01, 0.012), (0.008, 0.014)), (0.015, -0.01)),
    ((-0.008, 0.01, 0.005), ((-0.012, 0.01), (0.01, -0.006), (-0.014, -0.01)), (-0.012, 0.012)),
    ((0.006, 0.008, -0.004), ((0.01, 0.012), (-0.012, -0.01), (0.012, -0.012)), (0.01, 0.014)),
)


def _nudged(config: WhiteboardConfig, nudge) -> WhiteboardConfig:
    board, boxes, holder = nudge
    return WhiteboardConfig(
        tuple(np.add(config.board, board)),
        {b: tuple(np.add(config.boxes[b], d)) for b, d in zip(BOX_NAMES, boxes, strict=True)},
        tuple(np.add(config.holder, holder)),
        config.speed,
        config.name,
    )


def demonstration_configurations() -> list[WhiteboardConfig]:
    """The paper's protocol: two demonstrations in each of three configurations, then one more
    (in the first configuration) that lifts the marker over the robot's head.

    The second demonstration of each configuration is 1.25× faster, with the objects put back
    a little differently (:data:`REPLACEMENT_NUDGES`, 1-2 cm): otherwise both demonstrations
    of a configuration would express a segment's end identically in every frame, and a skill
    seen only in them would get an arbitrary frame. Returns 7 configurations; the last is the
    over-head demonstration (name ``overhead``).
    """
    layouts = [
        ((0.56, 0.06, 0.12), (0, 1, 2), (0.02, -0.03, 0.0), (0.34, -0.24)),
        ((0.59, 0.11, 0.10), (2, 0, 1), (0.0, 0.03, -0.02), (0.38, -0.30)),
        ((0.57, 0.08, 0.14), (1, 2, 0), (-0.03, 0.0, 0.03), (0.33, -0.28)),
    ]
    configs = []
    for i, (board, order, v, holder) in enumerate(layouts):
        configs.append(_config(board, order, v, holder, 1.0, f"demo{2 * i + 1}"))
        again = _config(board, order, v, holder, 1.25, f"demo{2 * i + 2}")
        configs.append(_nudged(again, REPLACEMENT_NUDGES[i]))
    board, order, v, holder = layouts[0]
    configs.append(_config(board, order, v, holder, 1.0, "overhead"))
    return configs


def novel_configurations() -> list[WhiteboardConfig]:
    """The three fixed novel test configurations (none equal to a demonstration's)."""
    layouts = [
        ((0.58, 0.09, 0.11), (0, 2, 1), (0.03, 0.0, -0.03), (0.36, -0.26)),
        ((0.55, 0.12, 0.13), (2, 1, 0), (-0.02, 0.02, 0.01), (0.40, -0.23)),
        ((0.60, 0.05, 0.12), (1, 0, 2), (0.0, -0.02, 0.035), (0.32, -0.31)),
    ]
    return [_config(*layout, 1.0, f"novel{i + 1}") for i, layout in enumerate(layouts)]


def random_configurations(n: int, seed: SeedLike = None) -> list[WhiteboardConfig]:
    """``n`` random configurations from a stated distribution.

    Board centre uniform on the box :data:`RANDOM_BOARD` (x, y, z ranges); the three checkboxes
    in a uniformly random order of the slots :data:`BOX_SLOTS`, each moved by a uniform jitter
    within ±:data:`RANDOM_BOX_JITTER` (u, v); the holder uniform on :data:`RANDOM_HOLDER`. Speed
    1. The same seed gives the same configurations.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
        raise SimulationError(f"number of random configurations must be an integer >= 0; got {n!r}")
    rng = as_generator(seed)
    configs = []
    for i in range(int(n)):
        board = tuple(rng.uniform(*zip(*RANDOM_BOARD, strict=True)))
        order = rng.permutation(3)
        jitter = rng.uniform(-1.0, 1.0, size=(3, 2)) * np.array(RANDOM_BOX_JITTER)
        holder = tuple(rng.uniform(*zip(*RANDOM_HOLDER, strict=True)))
        boxes = {
            box: (BOX_SLOTS[order[k]] + jitter[k, 0], jitter[k, 1])
            for k, box in enumerate(BOX_NAMES)
        }
        configs.append(WhiteboardConfig(board, boxes, holder, 1.0, f"random{i + 1}"))
    return configs


def save_configurations(configs: Sequence[WhiteboardConfig], path: str | Path) -> None:
    """Write ``{"task": "whiteboard", "configurations": [...]}`` JSON atomically."""
    from demoskill._atomic import write_text_atomic

    data = {"task": "whiteboard", "configurations": [c.to_dict() for c in configs]}
    write_text_atomic(Path(path), json.dumps(data, indent=2) + "\n")


# -- the MuJoCo model -------------------------------------------------------------------------


def _box_outline(index: int) -> str:
    """Four thin visual bars outlining checkbox ``index`` (moved into place per run)."""
    h, w = BOX_SIZE / 2, 0.0015
    bars = [(0, h, h, w), (0, -h, h, w), (h, 0, w, h), (-h, 0, w, h)]
    return "".join(
        f'<geom type="box" pos="{x} {y} 0" size="{sx} {sy} 0.0004" rgba=".1 .1 .15 1" '
        f'contype="0" conaffinity="0"/>'
        for x, y, sx, sy in bars
    )


def _fiducial(rgba: str) -> str:
    """A square fiducial: a dark square with a light core (visual only)."""
    s = FIDUCIAL_SIZE / 2
    return (
        f'<geom type="box" size="{s} {s} 0.0004" rgba=".05 .05 .05 1" contype="0" '
        f'conaffinity="0"/><geom type="box" pos="0 0 0.0003" size="{s / 2} {s / 2} 0.0004" '
        f'rgba="{rgba}" contype="0" conaffinity="0"/>'
    )


_FIDUCIAL_COLOURS = {"male": ".2 .4 1 1", "female": "1 .4 .7 1", "robot": "1 .8 0 1"}


def _scene_xml() -> str:
    bu, bv, bt = BOARD_HALF
    mx, my, mz = MARKER_HALF
    inner, wall = CUP_INNER, CUP_WALL
    walls = "".join(
        f'<geom type="box" pos="{x} {y} {CUP_HEIGHT / 2}" size="{sx} {sy} {CUP_HEIGHT / 2}" '
        f'rgba=".3 .3 .35 1" friction="0.2 0.005 0.0001" priority="1"/>'
        for x, y, sx, sy in (
            (inner + wall / 2, 0, wall / 2, inner + wall),
            (-inner - wall / 2, 0, wall / 2, inner + wall),
            (0, inner + wall / 2, inner, wall / 2),
            (0, -inner - wall / 2, inner, wall / 2),
        )
    )
    boxes = "".join(
        f'<body name="box_{name}" mocap="true">{_box_outline(i)}</body>'
        f'<body name="fiducial_{name}" mocap="true">{_fiducial(_FIDUCIAL_COLOURS[name])}</body>'
        for i, name in enumerate(BOX_NAMES)
    )
    return f"""
<mujoco model="demoskill_whiteboard">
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
    <camera name="front" pos="1.6 -0.1 0.9" xyaxes="0.1 1 0 -0.45 0.05 0.9" fovy="50"/>
    <camera name="side" pos="0.45 -1.4 0.7" xyaxes="1 0 0 0 0.45 0.9" fovy="50"/>
    <camera name="board" pos="0.3 0.08 0.75" xyaxes="0 -1 0 0.94 0 0.34" fovy="45"/>
    {panda_fragment("chain.xml")}
    <body name="{BOARD}" mocap="true">
      <geom name="{BOARD}" type="box" pos="0 0 {-bt}" size="{bu} {bv} {bt}" rgba=".96 .96 .96 1"
            friction="0.1 0.005 0.0001"/>
    </body>
    {boxes}
    <body name="{HOLDER}" mocap="true">
      <body euler="0 0 {np.rad2deg(MARKER_YAW)}">
        <geom type="box" pos="0 0 {CUP_FLOOR / 2}" size="{inner} {inner} {CUP_FLOOR / 2}"
              rgba=".3 .3 .35 1"/>
        {walls}
      </body>
      <geom type="box" pos="{-PLATE_X} 0 {CUP_HEIGHT / 2}" size="0.002 0.015 {CUP_HEIGHT / 2}"
            rgba=".3 .3 .35 1"/>
      <body pos="{-PLATE_X - 0.0025} 0 {CUP_HEIGHT / 2}" euler="0 -90 0">
        {_fiducial(".2 .9 .3 1")}
      </body>
    </body>
    <body name="{MARKER}" pos="0.35 -0.25 {MARKER_REST_Z}" euler="0 0 {np.rad2deg(MARKER_YAW)}">
      <freejoint name="{MARKER}"/>
      <geom name="{MARKER}" type="box" size="{mx} {my} {mz}" mass="{MARKER_MASS}"
            rgba=".85 .1 .1 1" friction="1.5 0.02 0.002" condim="4"/>
      <geom type="box" pos="0 0 {mz - 0.012}" size="{mx + 0.0005} {my + 0.0005} 0.012"
            rgba=".15 .15 .15 1" contype="0" conaffinity="0" mass="0"/>
      <body name="{NIB}" pos="0 0 {-mz - NIB_OFFSET}">
        <joint name="{NIB}" type="slide" axis="0 0 1" range="0 {NIB_TRAVEL}" limited="true"
               stiffness="{NIB_STIFFNESS}" damping="{NIB_DAMPING}" springref="0"/>
        <geom name="{NIB}" type="sphere" size="{NIB_RADIUS}" mass="{NIB_MASS}" rgba=".8 0 0 1"
              friction="0.1 0.005 0.0001" condim="3"/>
        <geom type="cylinder" pos="0 0 {NIB_OFFSET / 2}" size="0.003 {NIB_OFFSET / 2}"
              rgba=".9 .9 .9 1" contype="0" conaffinity="0" mass="0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


@functools.cache
def build_model():  # -> mujoco.MjModel
    """Compile the whiteboard scene (cached per process, shared read-only).

    The board, checkboxes, fiducials and holder are mocap bodies placed per run by
    :func:`reset_data`; the marker is a free body. The arm is set up as in the pick-and-place
    scene (gravity compensation, the same joint damping).
    """
    return compile_panda_scene(_scene_xml())


@dataclass(frozen=True)
class WhiteboardIndex:
    """Addresses in the whiteboard model."""

    arm_qpos: np.ndarray
    arm_dof: np.ndarray
    arm_ctrl: np.ndarray
    finger_qpos: np.ndarray
    finger_ctrl: np.ndarray
    site: int
    marker_qpos: int
    nib_qpos: int
    nib_geom: int
    board_geom: int
    mocap: dict[str, int]
    arm_feedforward: np.ndarray


@functools.cache
def model_index() -> WhiteboardIndex:
    """Addresses in the model from :func:`build_model`."""
    mujoco = require_mujoco()
    model = build_model()
    joints = [model.joint(name) for name in ARM_JOINTS]
    arm_ctrl = np.array([model.actuator(name.split(":")[1]).id for name in ARM_JOINTS])
    arm_dof = np.array([int(j.dofadr[0]) for j in joints])
    mocap_bodies = [BOARD, HOLDER, *(f"box_{b}" for b in BOX_NAMES)]
    mocap_bodies += [f"fiducial_{b}" for b in BOX_NAMES]
    return WhiteboardIndex(
        arm_qpos=np.array([int(j.qposadr[0]) for j in joints]),
        arm_dof=arm_dof,
        arm_ctrl=arm_ctrl,
        finger_qpos=np.array([int(model.joint(n).qposadr[0]) for n in FINGER_JOINTS]),
        finger_ctrl=np.array([model.actuator(n).id for n in FINGER_ACTUATORS]),
        site=int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, EE_SITE)),
        marker_qpos=int(model.joint(MARKER).qposadr[0]),
        nib_qpos=int(model.joint(NIB).qposadr[0]),
        nib_geom=int(model.geom(NIB).id),
        board_geom=int(model.geom(BOARD).id),
        mocap={b: int(model.body(b).mocapid[0]) for b in mocap_bodies},
        arm_feedforward=model.dof_damping[arm_dof] / model.actuator_gainprm[arm_ctrl, 0],
    )


def _wxyz(q_xyzw: np.ndarray) -> np.ndarray:
    return np.array([q_xyzw[3], q_xyzw[0], q_xyzw[1], q_xyzw[2]])


def marker_rest_pose(config: WhiteboardConfig) -> tuple[np.ndarray, np.ndarray]:
    """Marker body centre (3,) and orientation (4,) w x y z standing in the holder."""
    half = MARKER_YAW / 2
    return (
        np.array([config.holder[0], config.holder[1], MARKER_REST_Z]),
        np.array([np.cos(half), 0.0, 0.0, np.sin(half)]),
    )


def reset_data(model, data, config: WhiteboardConfig, q: np.ndarray | None = None) -> None:
    """Arm at ``q`` (default home), gripper open, board, boxes and holder placed, marker in it."""
    mujoco = require_mujoco()
    index = model_index()
    mujoco.mj_resetData(model, data)
    q = HOME_Q if q is None else np.asarray(q, dtype=float)
    data.qpos[index.arm_qpos] = q
    data.qpos[index.finger_qpos] = FINGER_OPEN
    board_wxyz = _wxyz(BOARD_QUAT)
    data.mocap_pos[index.mocap[BOARD]] = config.board
    data.mocap_quat[index.mocap[BOARD]] = board_wxyz
    for box in BOX_NAMES:
        for body, uv in (
            (f"box_{box}", config.boxes[box]),
            (f"fiducial_{box}", config.box_fiducial_uv(box)),
        ):
            data.mocap_pos[index.mocap[body]] = config.board_point(uv, 0.0005)
            data.mocap_quat[index.mocap[body]] = board_wxyz
    data.mocap_pos[index.mocap[HOLDER]] = (config.holder[0], config.holder[1], 0.0)
    data.mocap_quat[index.mocap[HOLDER]] = (1.0, 0.0, 0.0, 0.0)
    position, quaternion = marker_rest_pose(config)
    adr = index.marker_qpos
    data.qpos[adr : adr + 3] = position
    data.qpos[adr + 3 : adr + 7] = quaternion
    data.ctrl[index.arm_ctrl] = q
    data.ctrl[index.finger_ctrl] = FINGER_OPEN
    mujoco.mj_forward(model, data)


# -- the scripted demonstrator ----------------------------------------------------------------

#: Clearance of the pre-grasp pose above the grasp pose, and the lift height (metres).
APPROACH_HEIGHT = 0.10
LIFT_HEIGHT = 0.16
#: How far the nib's undeflected surface is pushed into the board while drawing (compressing
#: its spring), and its height above the board when hovering between strokes (metres).
PEN_DEPTH = 0.006
HOVER_HEIGHT = 0.025
#: Half the extent (u and v) of the X's strokes around the box centre (metres).
X_HALF = 0.018
#: The end-effector target of the over-head lift (metres): above the robot's shoulder.
OVERHEAD_POINT = (0.30, -0.10, 0.72)
#: While lifting the marker over its head the hand also turns about its own axis (radians),
#: as an arm raised overhead does; every other phase keeps the hand's orientation.
OVERHEAD_ROLL = np.pi / 2

#: The phases of the main task and their durations at speed 1 (seconds).
DRAW_PHASES: tuple[tuple[str, float], ...] = (
    ("reach", 2.0),
    ("descend", 1.0),
    ("grasp", 0.7),
    ("lift", 1.2),
    ("move_to_box", 2.5),
    ("pen_down_1", 0.6),
    ("stroke_1", 1.2),
    ("pen_up_1", 0.5),
    ("reposition", 0.8),
    ("pen_down_2", 0.6),
    ("stroke_2", 1.2),
    ("pen_up_2", 0.5),
    ("retreat", 1.0),
)
#: The phases of the over-head demonstration.
OVERHEAD_PHASES: tuple[tuple[str, float], ...] = (*DRAW_PHASES[:4], ("overhead", 5.0))
#: The paper's three main segments (Figure 6) and the over-head lift, as groups of phases.
TASK_STEPS: dict[str, tuple[str, ...]] = {
    "reach": ("reach",),
    "grasp_lift": ("descend", "grasp", "lift"),
    "draw": tuple(name for name, _ in DRAW_PHASES[4:]),
    "overhead": ("overhead",),
}
#: The frame each task step acts in.
STEP_FRAMES = {"reach": HOLDER, "grasp_lift": HOLDER, "draw": TARGET_BOX, "overhead": "robot"}


def is_overhead(config: WhiteboardConfig) -> bool:
    """Whether ``config`` is the over-head demonstration (its name starts with ``overhead``)."""
    return config.name.startswith("overhead")


def nib_target(config: WhiteboardConfig, uv: Sequence[float], height: float) -> np.ndarray:
    """End-effector site position (3,) that puts the undeflected nib ``height`` off the board.

    With the hand pointing down, the nib's centre is :data:`SITE_TO_NIB` below the site; its
    surface is ``height`` above the board at ``uv`` (negative: pushed in, compressing the
    spring):

    .. math:: p_{site} = p_{board}(u, v) + (r + h)\\, n + d\\, \\hat z
    """
    centre = config.board_point(uv, NIB_RADIUS + height)
    return centre + np.array([0.0, 0.0, SITE_TO_NIB])


def _waypoints(config: WhiteboardConfig, home: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """End position of the site and gripper command of every phase."""
    grasp = np.array([config.holder[0], config.holder[1], MARKER_REST_Z + MARKER_HALF[2]])
    grasp[2] -= GRIP_BELOW_TOP
    up = np.array([0.0, 0.0, 1.0])
    start = [
        (grasp + APPROACH_HEIGHT * up, 0.0),
        (grasp, 0.0),
        (grasp, 1.0),
        (grasp + LIFT_HEIGHT * up, 1.0),
    ]
    if is_overhead(config):
        return [*start, (np.array(OVERHEAD_POINT), 1.0)]
    centre = np.array(config.boxes["robot"])
    a, c = centre + np.array([-X_HALF, X_HALF]), centre + np.array([X_HALF, -X_HALF])
    b, d = centre + np.array([X_HALF, X_HALF]), centre + np.array([-X_HALF, -X_HALF])
    retreat = nib_target(config, d, HOVER_HEIGHT) + 0.06 * up
    return [
        *start,
        (nib_target(config, a, HOVER_HEIGHT), 1.0),
        (nib_target(config, a, -PEN_DEPTH), 1.0),
        (nib_target(config, c, -PEN_DEPTH), 1.0),
        (nib_target(config, c, HOVER_HEIGHT), 1.0),
        (nib_target(config, b, HOVER_HEIGHT), 1.0),
        (nib_target(config, b, -PEN_DEPTH), 1.0),
        (nib_target(config, d, -PEN_DEPTH), 1.0),
        (nib_target(config, d, HOVER_HEIGHT), 1.0),
        (retreat, 1.0),
    ]


def _minimum_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk profile :math:`10 s^3 - 15 s^4 + 6 s^5` on ``s ∈ [0, 1]`` (Flash & Hogan)."""
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def scripted_plan(config: WhiteboardConfig, rate: float = 100.0):  # -> ScriptedPlan
    """The hand-coded path for ``config`` sampled at ``rate`` Hz (a ``ScriptedPlan``).

    Reach above the marker, descend, close the gripper, lift; then either move over the "robot"
    box and draw an X (two crossing diagonal strokes, pen down / stroke / pen up each) and
    retreat, or (the over-head demonstration) lift the marker over the robot's shoulder while
    turning the hand :data:`OVERHEAD_ROLL` about its axis. Every phase is a minimum-jerk move of
    the end-effector site with the hand pointing down (the home orientation; the over-head
    lift's roll follows the same profile); durations (:data:`DRAW_PHASES`,
    :data:`OVERHEAD_PHASES`) are divided by ``config.speed``; phases follow each other without
    pauses.
    """
    from demoskill.robot.panda import PandaKinematics
    from demoskill.sim.pickplace import Phase, ScriptedPlan

    home_position, home_quaternion = PandaKinematics().forward(HOME_Q)
    phases_spec = OVERHEAD_PHASES if is_overhead(config) else DRAW_PHASES
    position, gripper = home_position, 0.0
    times, positions, grippers, phases = [np.zeros(1)], [home_position[None]], [np.zeros(1)], []
    rolls = [np.zeros(1)]
    t = 0.0
    for (name, duration), (target, target_gripper) in zip(
        phases_spec, _waypoints(config, home_position), strict=True
    ):
        duration /= config.speed
        n = max(2, round(duration * rate))
        s = _minimum_jerk(np.arange(1, n + 1) / n)
        times.append(t + duration * np.arange(1, n + 1) / n)
        positions.append(position + s[:, None] * (target - position))
        grippers.append(gripper + s * (target_gripper - gripper))
        rolls.append(s * OVERHEAD_ROLL if name == "overhead" else np.zeros(n))
        phases.append(Phase(name, t, t + duration))
        t += duration
        position, gripper = target, target_gripper
    return ScriptedPlan(
        times=np.concatenate(times),
        positions=np.vstack(positions),
        quaternions=_rolled(home_quaternion, np.concatenate(rolls)),
        gripper=np.concatenate(grippers),
        phases=tuple(phases),
    )


def _rolled(quaternion: np.ndarray, angles: np.ndarray) -> np.ndarray:
    r"""``quaternion`` (x y z w) turned by each of ``angles`` (n,) about the hand's own z axis:
    :math:`q \otimes (0, 0, \sin(a/2), \cos(a/2))`; (n, 4)."""
    from demoskill.rotations import quaternion_multiply

    half = np.asarray(angles) / 2
    turns = np.column_stack([np.zeros_like(half), np.zeros_like(half), np.sin(half), np.cos(half)])
    return quaternion_multiply(np.broadcast_to(quaternion, turns.shape), turns)


# -- execution with physics and ink -----------------------------------------------------------

#: Seconds simulated after the last command.
HOLD_TIME = 0.5
#: Largest distance of the first command from the home pose (rad) accepted by :func:`execute`.
START_TOLERANCE = 0.1


@dataclass(frozen=True)
class DrawingCheck:
    """What the marker drew, judged: is there an X inside the "robot" box and no other ink?

    Attributes
    ----------
    success : bool
    reason : str
        ``"ok"`` or what failed.
    n_ink : int
        Ink points (control steps with the nib on the board).
    n_outside : int
        Ink points outside the "robot" box.
    strokes : list of (start, end) index ranges into the ink array, one per stroke.
    long_strokes : int
        Strokes at least :data:`MIN_STROKE_LENGTH` long.
    crossing : bool
        Whether two long strokes cross at an angle of at least :data:`MIN_CROSSING_ANGLE`.
    """

    success: bool
    reason: str
    n_ink: int
    n_outside: int
    strokes: tuple[tuple[int, int], ...]
    long_strokes: int
    crossing: bool

    def to_dict(self) -> dict[str, Any]:
        return {
            "success": self.success,
            "reason": self.reason,
            "n_ink": self.n_ink,
            "n_outside": self.n_outside,
            "strokes": [list(s) for s in self.strokes],
            "long_strokes": self.long_strokes,
            "crossing": self.crossing,
        }


@dataclass(frozen=True)
class ExecutionResult:
    """One physics run of a joint trajectory in a whiteboard configuration.

    Attributes
    ----------
    times : (n,) s; joints : (n, 7) rad, measured; gripper : (n,) command, 0 open, 1 closed;
    finger_width : (n,) m; marker_positions : (n, 3) m; marker_quaternions : (n, 4) x y z w;
    nib_compression : (n,) m, how far the nib's spring is pushed in.
    ink : (m, 3) ``t u v``: time (s) and board coordinates (m) of every nib contact.
    commands_end : s; check : DrawingCheck; wall_time_s : float.
    """

    times: np.ndarray
    joints: np.ndarray
    gripper: np.ndarray
    finger_width: np.ndarray
    marker_positions: np.ndarray
    marker_quaternions: np.ndarray
    nib_compression: np.ndarray
    ink: np.ndarray
    commands_end: float
    check: DrawingCheck
    wall_time_s: float

    @property
    def success(self) -> bool:
        return self.check.success

    def qpos(self, k: int) -> np.ndarray:
        """The simulator's ``qpos`` (nq,) at sample ``k`` (fingers split evenly), to render."""
        from demoskill.rotations import quaternion_wxyz_from_xyzw

        model, index = build_model(), model_index()
        qpos = np.zeros(model.nq)
        qpos[index.arm_qpos] = self.joints[k]
        qpos[index.finger_qpos] = self.finger_width[k] / 2.0
        adr = index.marker_qpos
        qpos[adr : adr + 3] = self.marker_positions[k]
        qpos[adr + 3 : adr + 7] = quaternion_wxyz_from_xyzw(self.marker_quaternions[k])
        qpos[index.nib_qpos] = self.nib_compression[k]
        return qpos


def _check_trajectory(trajectory: JointTrajectory) -> None:
    if trajectory.n_joints != len(HOME_Q) or trajectory.n_steps < 2:
        raise SimulationError(
            f"joint trajectory has {trajectory.n_joints} joints and {trajectory.n_steps} "
            f"steps; the Panda needs {len(HOME_Q)} joints and at least 2 steps"
        )
    gap = float(np.max(np.abs(trajectory.positions[0] - HOME_Q)))
    if gap > START_TOLERANCE:
        raise SimulationError(
            f"joint trajectory starts {gap:.3f} rad from the home pose (tolerance "
            f"{START_TOLERANCE} rad); runs start at home, so plan from the home pose"
        )


def _ink_point(data, index: WhiteboardIndex, config: WhiteboardConfig) -> np.ndarray | None:
    """Board coordinates (2,) of the nib's contact with the board, or None."""
    ncon = data.ncon
    if ncon == 0:
        return None
    geoms = data.contact.geom[:ncon]
    pair = ((geoms[:, 0] == index.nib_geom) & (geoms[:, 1] == index.board_geom)) | (
        (geoms[:, 1] == index.nib_geom) & (geoms[:, 0] == index.board_geom)
    )
    hits = np.flatnonzero(pair & (data.contact.dist[:ncon] <= 0.0))
    if hits.size == 0:
        return None
    point = data.contact.pos[hits[0]]
    return (BOARD_R.T @ (point - np.asarray(config.board)))[:2]


def execute(
    trajectory: JointTrajectory, config: WhiteboardConfig, hold: float = HOLD_TIME
) -> ExecutionResult:
    """Run joint commands with physics from home in ``config``, recording the ink.

    Each command is held for its control interval as the set-point of the arm's position servos
    with the velocity feed-forward ``q* + (d / k_p) q̇*`` (as in
    :func:`demoskill.sim.pickplace.execute`); the gripper command drives both fingers. After
    each interval a contact of the nib with the board adds an ink point. ``hold`` more seconds
    follow the last command; :func:`check_drawing` judges the ink.
    """
    _check_trajectory(trajectory)
    mujoco = require_mujoco()
    started = time.perf_counter()
    model, index = build_model(), model_index()
    data = mujoco.MjData(model)
    reset_data(model, data, config)
    command_times, arm_ctrl, fingers, gripper = held_commands(
        trajectory, hold, index.arm_feedforward
    )
    n = len(command_times)
    joints, width = np.empty((n, len(HOME_Q))), np.empty(n)
    marker, compression = np.empty((n, 7)), np.empty(n)
    ink: list[tuple[float, float, float]] = []
    times = command_times - command_times[0]
    adr = index.marker_qpos

    def record(k: int) -> None:
        joints[k] = data.qpos[index.arm_qpos]
        width[k] = data.qpos[index.finger_qpos].sum()
        marker[k] = data.qpos[adr : adr + 7]
        compression[k] = data.qpos[index.nib_qpos]
        point = _ink_point(data, index, config)
        if point is not None:
            ink.append((times[k], point[0], point[1]))

    run_commands(model, data, index, command_times, arm_ctrl, fingers, record)
    ink_array = np.array(ink, dtype=float).reshape(-1, 3)
    return ExecutionResult(
        times=times,
        joints=joints,
        gripper=gripper,
        finger_width=width,
        marker_positions=marker[:, :3],
        marker_quaternions=quaternion_xyzw_from_wxyz(marker[:, 3:]),
        nib_compression=compression,
        ink=ink_array,
        commands_end=float(times[len(trajectory.times) - 1]),
        check=check_drawing(ink_array, config),
        wall_time_s=time.perf_counter() - started,
    )


# -- the success check ------------------------------------------------------------------------

#: A stroke is a run of ink points without a gap longer than this (s) or a jump longer than
#: :data:`STROKE_JUMP` (m).
STROKE_GAP = 0.035
STROKE_JUMP = 0.005
#: A stroke of the X is at least this long (chord, metres): 40 % of the box side.
MIN_STROKE_LENGTH = 0.4 * BOX_SIZE
#: Smallest angle between the two strokes of an X (radians).
MIN_CROSSING_ANGLE = np.deg2rad(30.0)


def split_strokes(ink: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges ``(start, end)`` of the strokes of ``ink`` (m, 3) ``t u v``, in time order.

    A new stroke starts where consecutive points are more than :data:`STROKE_GAP` seconds or
    :data:`STROKE_JUMP` metres apart.
    """
    ink = np.asarray(ink, dtype=float).reshape(-1, 3)
    if len(ink) == 0:
        return []
    gaps = np.diff(ink[:, 0]) > STROKE_GAP
    jumps = np.linalg.norm(np.diff(ink[:, 1:], axis=0), axis=1) > STROKE_JUMP
    cuts = np.flatnonzero(gaps | jumps) + 1
    edges = [0, *cuts.tolist(), len(ink)]
    return list(itertools.pairwise(edges))


def _segments_cross(p1, p2, q1, q2) -> bool:
    """Whether segment p1-p2 and segment q1-q2 (2-D) properly intersect."""

    def orient(a, b, c) -> float:
        return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    return (orient(p1, p2, q1) * orient(p1, p2, q2) < 0) and (
        orient(q1, q2, p1) * orient(q1, q2, p2) < 0
    )


def _polylines_cross(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two polylines (k, 2) cross anywhere (each thinned to at most 40 points)."""
    a = a[np.linspace(0, len(a) - 1, min(len(a), 40)).round().astype(int)]
    b = b[np.linspace(0, len(b) - 1, min(len(b), 40)).round().astype(int)]
    return any(
        _segments_cross(a[i], a[i + 1], b[j], b[j + 1])
        for i in range(len(a) - 1)
        for j in range(len(b) - 1)
    )


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (rad, in [0, π/2]) between the chords of two strokes."""
    da, db = a[-1] - a[0], b[-1] - b[0]
    cos = abs(float(da @ db)) / max(float(np.linalg.norm(da) * np.linalg.norm(db)), 1e-12)
    return float(np.arccos(min(cos, 1.0)))


def check_drawing(ink: np.ndarray, config: WhiteboardConfig, box: str = "robot") -> DrawingCheck:
    """Is there an X inside checkbox ``box`` and no ink anywhere else?

    Success requires (1) every ink point inside the box square,
    :math:`|u - u_b| \\le s/2` and :math:`|v - v_b| \\le s/2` with ``s`` = :data:`BOX_SIZE`;
    (2) two strokes (:func:`split_strokes`) whose chords are at least :data:`MIN_STROKE_LENGTH`
    long, that cross each other, at an angle of at least :data:`MIN_CROSSING_ANGLE`.

    Parameters
    ----------
    ink : (m, 3) ``t u v``
        Time (s) and board coordinates (m) of the ink points, in time order.
    config : WhiteboardConfig
        Where the boxes are.
    box : str
        The checkbox the X belongs in (default "robot").
    """
    ink = np.asarray(ink, dtype=float).reshape(-1, 3)
    if box not in config.boxes:
        raise SimulationError(f"unknown checkbox {box!r}; expected one of {', '.join(BOX_NAMES)}")
    centre = np.array(config.boxes[box])
    outside = np.any(np.abs(ink[:, 1:] - centre) > BOX_SIZE / 2, axis=1)
    strokes = split_strokes(ink)
    points = [ink[s:e, 1:] for s, e in strokes]
    long = [p for p in points if np.linalg.norm(p[-1] - p[0]) >= MIN_STROKE_LENGTH]
    crossing = any(
        _angle(a, b) >= MIN_CROSSING_ANGLE and _polylines_cross(a, b)
        for i, a in enumerate(long)
        for b in long[i + 1 :]
    )
    if len(ink) == 0:
        reason = "no ink on the board"
    elif outside.any():
        reason = f"{int(outside.sum())} of {len(ink)} ink points outside the {box!r} box"
    elif len(long) < 2:
        reason = f"{len(long)} long stroke(s) in the {box!r} box; an X needs 2"
    elif not crossing:
        reason = "the strokes do not cross"
    else:
        reason = "ok"
    return DrawingCheck(
        reason == "ok",
        reason,
        len(ink),
        int(outside.sum()),
        tuple(strokes),
        len(long),
        bool(crossing),
    )


# -- recording demonstrations -----------------------------------------------------------------

#: Rate of joint commands and of the raw recording, Hz.
CONTROL_RATE = 100.0


@dataclass(frozen=True)
class DemonstrationRecording:
    """A scripted demonstration before conversion: the plan, its commands and the physics run."""

    config: WhiteboardConfig
    plan: Any
    trajectory: JointTrajectory
    execution: ExecutionResult
    timings: dict[str, float] = field(default_factory=dict)


def demonstrator_succeeded(
    config: WhiteboardConfig, execution: ExecutionResult
) -> tuple[bool, str]:
    """Whether the demonstrator did its task: an X in the "robot" box and no other ink, or, for
    the over-head demonstration, the marker held above the robot's shoulder and no ink."""
    if not is_overhead(config):
        return execution.success, execution.check.reason
    height = float(execution.marker_positions[-1, 2])
    if execution.check.n_ink:
        return False, f"the over-head lift left {execution.check.n_ink} ink points"
    if height < OVERHEAD_POINT[2] - 0.1:
        return False, f"the marker ended {height:.3f} m high; the lift should hold it up"
    return True, "ok"


def record_demonstration(
    config: WhiteboardConfig, control_rate: float = CONTROL_RATE
) -> DemonstrationRecording:
    """Run the scripted demonstrator in ``config`` with physics and record it.

    Raises
    ------
    SimulationError
        When the demonstrator fails its own task (the experiment would measure the wrong thing).
    """
    from demoskill.robot.panda import PandaKinematics

    started = time.perf_counter()
    plan = scripted_plan(config, rate=control_rate)
    trajectory = plan_to_joint_trajectory(plan, PandaKinematics(), rate=control_rate)
    planned = time.perf_counter()
    execution = execute(trajectory, config)
    ok, reason = demonstrator_succeeded(config, execution)
    if not ok:
        raise SimulationError(
            f"the scripted demonstrator failed in whiteboard configuration {config.name!r}: "
            f"{reason}"
        )
    timings = {"plan_ik_s": planned - started, "execute_s": execution.wall_time_s}
    return DemonstrationRecording(config, plan, trajectory, execution, timings)


def demonstration_from_recording(
    recording: DemonstrationRecording, rate: float = 10.0
) -> Demonstration:
    """The 8-D demonstration ``x y z qx qy qz qw gripper`` of a recording, at ``rate`` Hz.

    The measured joint angles go through forward kinematics of the end-effector site, then are
    resampled and smoothed as in the paper (:func:`demoskill.preprocess.preprocess_paper`).
    The scene is the fiducials' poses (:meth:`WhiteboardConfig.scene`). ``metadata`` holds the
    configuration and, for scoring only, the true phases (``"phases"``), the paper's task steps
    (``"task_steps"``) and the ink drawn; the learner must not read them.
    """
    from demoskill.preprocess import cartesian_from_joints, preprocess_paper
    from demoskill.robot.panda import PandaKinematics

    execution = recording.execution
    keep = execution.times <= execution.commands_end + 1e-9
    kinematics = PandaKinematics()
    phases = recording.plan.phases
    steps = []
    for step, names in TASK_STEPS.items():
        inside = [p for p in phases if p.name in names]
        if inside:
            steps.append({"name": step, "start": inside[0].start, "end": inside[-1].end})
    raw = Demonstration(
        times=execution.times[keep],
        values=np.column_stack([execution.joints[keep], execution.gripper[keep]]),
        channels=(*kinematics.joint_names, "gripper"),
        joints=execution.joints[keep],
        joint_names=kinematics.joint_names,
        scene=recording.config.scene(),
        name=recording.config.name or "whiteboard",
        metadata={
            "task": "whiteboard-overhead" if is_overhead(recording.config) else "whiteboard",
            "generator": "scripted demonstrator (demoskill.sim.whiteboard)",
            "config": recording.config.to_dict(),
            "speed": recording.config.speed,
            "phases": [{"name": p.name, "start": p.start, "end": p.end} for p in phases],
            "task_steps": steps,
            "ink_points": len(execution.ink),
            "gripper": "command: 0 open, 1 closed",
        },
    )
    cartesian = cartesian_from_joints(raw, kinematics, gripper_channel="gripper")
    return preprocess_paper(cartesian, rate=rate)[0]


def scripted_demonstration(
    config: WhiteboardConfig, control_rate: float = CONTROL_RATE, rate: float = 10.0
) -> Demonstration:
    """Record the scripted demonstrator in ``config`` and return its 8-D demonstration."""
    return demonstration_from_recording(record_demonstration(config, control_rate), rate)
