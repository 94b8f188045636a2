"""Experiment 3 of Niekum et al. (2012) as a simulated task: the whiteboard survey.

The robot picks a marker out of its holder and draws an X in the checkbox labelled "robot" on a
tilted whiteboard, leaving the "male" and "female" boxes alone (paper section V-C).

Scene (robot base frame, metres; the table top is ``z = 0``, the Panda at the origin facing +x):

- a whiteboard, a 2 cm thick slab tilted :data:`BOARD_TILT` about the y axis (rising away from
  the robot, like a drafting table). Its surface frame has ``u`` to the reader's right (−y),
  ``v`` up the slope and ``n`` the outward normal; board coordinates ``(u, v)`` are measured
  from the centre of its surface;
- three checkboxes drawn on it, :data:`BOX_SIZE` square, named by :data:`BOX_NAMES`; each has a
  fiducial :data:`FIDUCIAL_OFFSET` (one inch) to the left of its left edge (``−u``);
- a marker holder on the table: a cup turned 45° about z (square to the gripper's fingers at
  home) with a plate in front carrying its fiducial (facing −x, towards the robot), and a
  marker standing in the cup. The marker is a free body gripped by friction only (no welds);
  its nib is a sphere on a spring-loaded slide along the marker's axis, like a spring-loaded
  pen, so it keeps a light, nearly constant pressure on the board while the arm follows its
  path. Every control step where the nib touches the board adds an ink point (board
  coordinates, :meth:`Whiteboard.sense`).

A configuration places the board (``board``: centre of its surface, x y z), the boxes
(``box_male``, ``box_female``, ``box_robot``: centres in board coordinates u v) and the holder
(``holder``: x y on the table). The perceived :class:`~demoskill.demo.Scene` holds the fiducials
only: ``holder``, ``box_male``, ``box_female``, ``box_robot``; the board pose itself is not
perceived, and its tilt is the same in every configuration.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np

from demoskill._random import SeedLike, as_generator
from demoskill.exceptions import SimulationError
from demoskill.rotations import quaternion_from_rotation_matrix
from demoskill.sim.drawing import check_x
from demoskill.sim.task import Check, Configuration, Move, Run, SimTask, random_count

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
#: Side of a (square) fiducial, and how far its centre sits off the board's surface (metres).
FIDUCIAL_SIZE = 0.02
FIDUCIAL_LIFT = 0.0005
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


def board_point(config: Configuration, uv: Sequence[float], height: float = 0.0) -> np.ndarray:
    """Base-frame point (3,) at board coordinates ``uv``, ``height`` above the surface."""
    return config["board"] + BOARD_R @ np.array([uv[0], uv[1], height])


def fiducial_uv(config: Configuration, box: str) -> np.ndarray:
    """Board coordinates (2,) of the fiducial one inch left of box ``box``'s left edge."""
    u, v = config[f"box_{box}"]
    return np.array([u - BOX_SIZE / 2 - FIDUCIAL_OFFSET, v])


# -- the demonstrator -------------------------------------------------------------------------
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
#: The paper's three main segments (Figure 6) and the over-head lift, as runs of phases.
_DRAW_PHASES = (
    "move_to_box", "pen_down_1", "stroke_1", "pen_up_1", "reposition", "pen_down_2", "stroke_2",
    "pen_up_2", "retreat",
)  # fmt: skip
STEPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("reach", ("reach",)),
    ("grasp_lift", ("descend", "grasp", "lift")),
    ("draw", _DRAW_PHASES),
    ("overhead", ("overhead",)),
)
#: The frame each task step acts in.
STEP_FRAMES = {"reach": HOLDER, "grasp_lift": HOLDER, "draw": TARGET_BOX, "overhead": "robot"}


def is_overhead(config: Configuration) -> bool:
    """Whether ``config`` is the over-head demonstration (its name starts with ``overhead``)."""
    return config.name.startswith("overhead")


def _grasp_moves() -> list[Move]:
    """Reach above the marker, descend, close the gripper, lift (in the holder's frame: its
    fiducial on the cup's front, at half the cup's height)."""
    grasp = (
        PLATE_X + 0.0025,
        0.0,
        MARKER_REST_Z + MARKER_HALF[2] - GRIP_BELOW_TOP - CUP_HEIGHT / 2,
    )
    up = np.array([0.0, 0.0, 1.0])
    return [
        Move("reach", 2.0, HOLDER, tuple(grasp + APPROACH_HEIGHT * up), 0.0),
        Move("descend", 1.0, HOLDER, grasp, 0.0),
        Move("grasp", 0.7, HOLDER, grasp, 1.0),
        Move("lift", 1.2, HOLDER, tuple(grasp + LIFT_HEIGHT * up), 1.0),
    ]


def _nib(du: float, dv: float, height: float, rise: float = 0.0) -> tuple[float, float, float]:
    """The site target, in the "robot" box fiducial's frame, that puts the undeflected nib
    ``height`` off the board at ``(du, dv)`` from the box centre (``rise`` more straight up).

    With the hand pointing down, the nib's centre is :data:`SITE_TO_NIB` below the site:

    .. math:: p_{site} = p_{board}(u, v) + (r + h)\\, n + (d + \\text{rise})\\, \\hat z
    """
    u = BOX_SIZE / 2 + FIDUCIAL_OFFSET + du
    local = np.array([u, dv, NIB_RADIUS + height - FIDUCIAL_LIFT])
    return tuple(local + BOARD_R.T @ np.array([0.0, 0.0, SITE_TO_NIB + rise]))


def _draw_moves() -> list[Move]:
    """Move over the "robot" box, draw two crossing diagonal strokes, retreat."""
    a, c, b, d = (-X_HALF, X_HALF), (X_HALF, -X_HALF), (X_HALF, X_HALF), (-X_HALF, -X_HALF)
    hover, down = HOVER_HEIGHT, -PEN_DEPTH
    steps = [
        ("move_to_box", 2.5, a, hover), ("pen_down_1", 0.6, a, down), ("stroke_1", 1.2, c, down),
        ("pen_up_1", 0.5, c, hover), ("reposition", 0.8, b, hover), ("pen_down_2", 0.6, b, down),
        ("stroke_2", 1.2, d, down), ("pen_up_2", 0.5, d, hover),
    ]  # fmt: skip
    moves = [Move(name, t, TARGET_BOX, _nib(*uv, h), 1.0) for name, t, uv, h in steps]
    return [*moves, Move("retreat", 1.0, TARGET_BOX, _nib(*d, hover, rise=0.06), 1.0)]


# -- the scene --------------------------------------------------------------------------------
_FIDUCIAL_COLOURS = {"male": ".2 .4 1 1", "female": "1 .4 .7 1", "robot": "1 .8 0 1"}
_OFF = 'contype="0" conaffinity="0"'


def _box_outline() -> str:
    """Four thin visual bars outlining a checkbox."""
    h, w = BOX_SIZE / 2, 0.0015
    bars = [(0, h, h, w), (0, -h, h, w), (h, 0, w, h), (-h, 0, w, h)]
    return "".join(
        f'<geom type="box" pos="{x} {y} 0" size="{sx} {sy} 0.0004" rgba=".1 .1 .15 1" {_OFF}/>'
        for x, y, sx, sy in bars
    )


def _fiducial(rgba: str) -> str:
    """A square fiducial: a dark square with a light core (visual only)."""
    s = FIDUCIAL_SIZE / 2
    return (
        f'<geom type="box" size="{s} {s} 0.0004" rgba=".05 .05 .05 1" {_OFF}/>'
        f'<geom type="box" pos="0 0 0.0003" size="{s / 2} {s / 2} 0.0004" rgba="{rgba}" {_OFF}/>'
    )


def _site(name: str, pos: str = "0 0 0") -> str:
    """An invisible site: where perception reports the object ``name``."""
    return f'<site name="{name}" pos="{pos}" size="0.004" rgba="0 0 0 0"/>'


def _holder_xml() -> str:
    inner, wall, half = CUP_INNER, CUP_WALL, CUP_HEIGHT / 2
    walls = "".join(
        f'<geom type="box" pos="{x} {y} {half}" size="{sx} {sy} {half}" rgba=".3 .3 .35 1" '
        'friction="0.2 0.005 0.0001" priority="1"/>'
        for x, y, sx, sy in (
            (inner + wall / 2, 0, wall / 2, inner + wall),
            (-inner - wall / 2, 0, wall / 2, inner + wall),
            (0, inner + wall / 2, inner, wall / 2),
            (0, -inner - wall / 2, inner, wall / 2),
        )
    )
    return f"""
    <body name="{HOLDER}" mocap="true">
      <body euler="0 0 {np.rad2deg(MARKER_YAW)}">
        <geom type="box" pos="0 0 {CUP_FLOOR / 2}" size="{inner} {inner} {CUP_FLOOR / 2}"
              rgba=".3 .3 .35 1"/>
        {walls}
      </body>
      <geom type="box" pos="{-PLATE_X} 0 {half}" size="0.002 0.015 {half}" rgba=".3 .3 .35 1"/>
      <body pos="{-PLATE_X - 0.0025} 0 {half}" euler="0 -90 0">{_fiducial(".2 .9 .3 1")}</body>
      {_site(HOLDER, f"{-PLATE_X - 0.0025} 0 {half}")}
    </body>"""


def _marker_xml() -> str:
    mx, my, mz = MARKER_HALF
    return f"""
    <body name="{MARKER}" pos="0.35 -0.25 {MARKER_REST_Z}" euler="0 0 {np.rad2deg(MARKER_YAW)}">
      <freejoint name="{MARKER}"/>
      <geom name="{MARKER}" type="box" size="{mx} {my} {mz}" mass="{MARKER_MASS}"
            rgba=".85 .1 .1 1" friction="1.5 0.02 0.002" condim="4"/>
      <geom type="box" pos="0 0 {mz - 0.012}" size="{mx + 0.0005} {my + 0.0005} 0.012"
            rgba=".15 .15 .15 1" {_OFF} mass="0"/>
      <body name="{NIB}" pos="0 0 {-mz - NIB_OFFSET}">
        <joint name="{NIB}" type="slide" axis="0 0 1" range="0 {NIB_TRAVEL}" limited="true"
               stiffness="{NIB_STIFFNESS}" damping="{NIB_DAMPING}" springref="0"/>
        <geom name="{NIB}" type="sphere" size="{NIB_RADIUS}" mass="{NIB_MASS}" rgba=".8 0 0 1"
              friction="0.1 0.005 0.0001" condim="3"/>
        <geom type="cylinder" pos="0 0 {NIB_OFFSET / 2}" size="0.003 {NIB_OFFSET / 2}"
              rgba=".9 .9 .9 1" {_OFF} mass="0"/>
      </body>
    </body>"""


class Whiteboard(SimTask):
    """Pick the marker from its holder, draw an X in the "robot" box (the module docstring)."""

    name = "whiteboard"
    layout: ClassVar[dict[str, int]] = {"board": 3, "holder": 2} | {b: 2 for b in BOX_OBJECTS}
    perceived = (HOLDER, *BOX_OBJECTS)
    cameras: ClassVar[dict[str, str]] = {
        "front": 'pos="1.6 -0.1 0.9" xyaxes="0.1 1 0 -0.45 0.05 0.9" fovy="50"',
        "side": 'pos="0.45 -1.4 0.7" xyaxes="1 0 0 0 0.45 0.9" fovy="50"',
        "board": 'pos="0.3 0.08 0.75" xyaxes="0 -1 0 0.94 0 0.34" fovy="45"',
    }
    steps = STEPS
    hold_time = 0.5

    def objects_xml(self) -> str:
        bu, bv, bt = BOARD_HALF
        boxes = "".join(
            f'<body name="outline_{name}" mocap="true">{_box_outline()}</body>'
            f'<body name="fiducial_{name}" mocap="true">'
            f"{_fiducial(_FIDUCIAL_COLOURS[name])}{_site(f'box_{name}')}</body>"
            for name in BOX_NAMES
        )
        board = (
            f'<body name="{BOARD}" mocap="true"><geom name="{BOARD}" type="box" pos="0 0 {-bt}" '
            f'size="{bu} {bv} {bt}" rgba=".96 .96 .96 1" friction="0.1 0.005 0.0001"/></body>'
        )
        return board + boxes + _holder_xml() + _marker_xml()

    def place(self, data: Any, config: Configuration) -> None:
        """Board, boxes and holder (mocap bodies) placed; the marker standing in the cup."""
        model = self.model()
        board_wxyz = np.roll(BOARD_QUAT, 1)

        def put(body: str, position: np.ndarray, wxyz: np.ndarray) -> None:
            mocap = model.body(body).mocapid[0]
            data.mocap_pos[mocap], data.mocap_quat[mocap] = position, wxyz

        put(BOARD, config["board"], board_wxyz)
        for box in BOX_NAMES:
            for body, uv in (
                ("outline", config[f"box_{box}"]),
                ("fiducial", fiducial_uv(config, box)),
            ):
                put(f"{body}_{box}", board_point(config, uv, FIDUCIAL_LIFT), board_wxyz)
        put(HOLDER, np.array([*config["holder"], 0.0]), np.array([1.0, 0.0, 0.0, 0.0]))
        adr = self.free_bodies()[MARKER]
        data.qpos[adr : adr + 3] = (*config["holder"], MARKER_REST_Z)
        data.qpos[adr + 3 : adr + 7] = (np.cos(MARKER_YAW / 2), 0.0, 0.0, np.sin(MARKER_YAW / 2))

    def moves(self, config: Configuration) -> list[Move]:
        """Grasp and lift the marker; then draw an X in the "robot" box and retreat, or (the
        over-head demonstration) lift the marker over the robot's shoulder while turning the
        hand :data:`OVERHEAD_ROLL` about its axis."""
        if is_overhead(config):
            overhead = Move("overhead", 5.0, offset=OVERHEAD_POINT, gripper=1.0, roll=OVERHEAD_ROLL)
            return [*_grasp_moves(), overhead]
        return [*_grasp_moves(), *_draw_moves()]

    def sense(self, data: Any, config: Configuration) -> tuple[float, float] | None:
        """Board coordinates (u, v) where the nib touches the board at this step, or None."""
        ncon = data.ncon
        if ncon == 0:
            return None
        nib, board = _geoms(self.model())
        geoms = data.contact.geom[:ncon]
        pair = ((geoms[:, 0] == nib) & (geoms[:, 1] == board)) | (
            (geoms[:, 1] == nib) & (geoms[:, 0] == board)
        )
        hits = np.flatnonzero(pair & (data.contact.dist[:ncon] <= 0.0))
        if hits.size == 0:
            return None
        u, v, _ = BOARD_R.T @ (data.contact.pos[hits[0]] - config["board"])
        return float(u), float(v)

    def check(self, run: Run) -> Check:
        """An X inside the "robot" box and no other ink (:func:`~demoskill.sim.drawing.check_x`)."""
        return check_x(run.sensed, run.config[TARGET_BOX], BOX_SIZE)

    def demonstrator_check(self, run: Run) -> Check:
        """The drawing check, or for the over-head demonstration: the marker held above the
        robot's shoulder and no ink."""
        if not is_overhead(run.config):
            return run.check
        height = float(run.object_positions[MARKER][-1, 2])
        if len(run.sensed):
            return Check(False, f"the over-head lift left {len(run.sensed)} ink points")
        if height < OVERHEAD_POINT[2] - 0.1:
            return Check(False, f"the marker ended {height:.3f} m high; the lift should hold it up")
        return Check(True, "ok")

    def truth(self, recording: Any) -> dict[str, Any]:
        overhead = is_overhead(recording.config)
        return {
            "task": "whiteboard-overhead" if overhead else "whiteboard",
            "ink_points": len(recording.run.sensed),
        }

    def configuration_from_scene(self, scene: Any, name: str = "") -> Configuration:
        """The configuration whose fiducials are where ``scene`` has them: each box centre one
        inch and half a box right of its fiducial, the board's centre at the boxes' mean (the
        board pose is not perceived; its tilt is the same in every configuration), the holder
        behind its fiducial."""
        missing = [k for k in self.perceived if k not in scene]
        if missing:
            raise SimulationError(f"a whiteboard scene needs {', '.join(missing)}")
        step = BOARD_R @ np.array([BOX_SIZE / 2 + FIDUCIAL_OFFSET, 0.0, -FIDUCIAL_LIFT])
        centres = {box: scene.position(box) + step for box in BOX_OBJECTS}
        board = np.mean(list(centres.values()), axis=0)
        placements = {box: (BOARD_R.T @ (c - board))[:2] for box, c in centres.items()}
        holder = scene.position(HOLDER)[:2] + np.array([PLATE_X + 0.0025, 0.0])
        return self.configuration(placements | {"board": board, "holder": holder}, name=name)

    # -- configurations ----------------------------------------------------------------------
    def layout_configuration(self, board, order, v, holder, speed=1.0, name="") -> Configuration:
        """The board centre, the boxes in slots ``order`` at heights ``v``, the holder."""
        boxes = {
            f"box_{box}": (BOX_SLOTS[slot], dv)
            for box, slot, dv in zip(BOX_NAMES, order, v, strict=True)
        }
        return self.configuration({"board": board, "holder": holder} | boxes, speed, name)

    def demonstration_configurations(self) -> list[Configuration]:
        """The paper's protocol: two demonstrations in each of three configurations, then one
        more (in the first configuration) that lifts the marker over the robot's head.

        The second demonstration of each configuration is 1.25× faster, with the objects put
        back a little differently (:data:`REPLACEMENT_NUDGES`, 1-2 cm): otherwise both
        demonstrations of a configuration would express a segment's end identically in every
        frame, and a skill seen only in them would get an arbitrary frame. Returns 7
        configurations; the last is the over-head demonstration (name ``overhead``).
        """
        configs = []
        for i, layout in enumerate(DEMO_LAYOUTS):
            configs.append(self.layout_configuration(*layout, 1.0, f"demo{2 * i + 1}"))
            again = self.layout_configuration(*layout, 1.25, f"demo{2 * i + 2}")
            configs.append(self._nudged(again, REPLACEMENT_NUDGES[i]))
        return [*configs, self.layout_configuration(*DEMO_LAYOUTS[0], 1.0, "overhead")]

    def _nudged(self, config: Configuration, nudge) -> Configuration:
        board, boxes, holder = nudge
        placements = {"board": np.add(config["board"], board)}
        placements |= {
            f"box_{b}": np.add(config[f"box_{b}"], d) for b, d in zip(BOX_NAMES, boxes, strict=True)
        }
        placements["holder"] = np.add(config["holder"], holder)
        return self.configuration(placements, config.speed, config.name)

    def novel_configurations(self) -> list[Configuration]:
        """The three fixed novel test configurations (none equal to a demonstration's)."""
        return [
            self.layout_configuration(*layout, 1.0, f"novel{i + 1}")
            for i, layout in enumerate(NOVEL_LAYOUTS)
        ]

    def random_configurations(self, n: int, seed: SeedLike = None) -> list[Configuration]:
        """``n`` random configurations from a stated distribution.

        Board centre uniform on the box :data:`RANDOM_BOARD` (x, y, z ranges); the three
        checkboxes in a uniformly random order of the slots :data:`BOX_SLOTS`, each moved by a
        uniform jitter within ±:data:`RANDOM_BOX_JITTER` (u, v); the holder uniform on
        :data:`RANDOM_HOLDER`. Speed 1. The same seed gives the same configurations.
        """
        rng = as_generator(seed)
        configs = []
        for i in range(random_count(n)):
            board = rng.uniform(*zip(*RANDOM_BOARD, strict=True))
            order = rng.permutation(3)
            jitter = rng.uniform(-1.0, 1.0, size=(3, 2)) * np.array(RANDOM_BOX_JITTER)
            holder = rng.uniform(*zip(*RANDOM_HOLDER, strict=True))
            boxes = {
                f"box_{box}": (BOX_SLOTS[order[k]] + jitter[k, 0], jitter[k, 1])
                for k, box in enumerate(BOX_NAMES)
            }
            placements = {"board": board, "holder": holder} | boxes
            configs.append(self.configuration(placements, name=f"random{i + 1}"))
        return configs


@functools.cache
def _geoms(model: Any) -> tuple[int, int]:
    """Ids of the nib's and the board's geoms."""
    return int(model.geom(NIB).id), int(model.geom(BOARD).id)


#: The three slots (u) checkboxes sit in along the board, metres.
BOX_SLOTS = (-0.11, 0.0, 0.11)
#: The demonstrations' three layouts: board centre, box slot order, box v, holder (x, y).
DEMO_LAYOUTS = (
    ((0.56, 0.06, 0.12), (0, 1, 2), (0.02, -0.03, 0.0), (0.34, -0.24)),
    ((0.59, 0.11, 0.10), (2, 0, 1), (0.0, 0.03, -0.02), (0.38, -0.30)),
    ((0.57, 0.08, 0.14), (1, 2, 0), (-0.03, 0.0, 0.03), (0.33, -0.28)),
)
NOVEL_LAYOUTS = (
    ((0.58, 0.09, 0.11), (0, 2, 1), (0.03, 0.0, -0.03), (0.36, -0.26)),
    ((0.55, 0.12, 0.13), (2, 1, 0), (-0.02, 0.02, 0.01), (0.40, -0.23)),
    ((0.60, 0.05, 0.12), (1, 0, 2), (0.0, -0.02, 0.035), (0.32, -0.31)),
)
#: How the objects were put back before the second demonstration of each configuration (a
#: person re-setting the scene does not place things exactly): board (x, y, z) shift, per-box
#: (u, v) shifts in the order of :data:`BOX_NAMES`, holder (x, y) shift; metres.
REPLACEMENT_NUDGES = (
    ((0.01, -0.005, 0.0), ((0.012, -0.008), (-0.01, 0.012), (0.008, 0.014)), (0.015, -0.01)),
    ((-0.008, 0.01, 0.005), ((-0.012, 0.01), (0.01, -0.006), (-0.014, -0.01)), (-0.012, 0.012)),
    ((0.006, 0.008, -0.004), ((0.01, 0.012), (-0.012, -0.01), (0.012, -0.012)), (0.01, 0.014)),
)
#: The distribution of random configurations: board centre x, y, z ranges; box jitter (u, v)
#: half-ranges around its slot (small enough in u that no fiducial overlaps its neighbour box);
#: holder x, y ranges (metres).
RANDOM_BOARD = ((0.55, 0.60), (0.05, 0.12), (0.10, 0.14))
RANDOM_BOX_JITTER = (0.007, 0.04)
RANDOM_HOLDER = ((0.32, 0.40), (-0.32, -0.22))
