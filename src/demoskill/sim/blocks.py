"""Blocks on the table: the props of the block tasks and the demonstrator's moves with them.

A :class:`Block` is a cube, a free body moved only by physics (the gripper holds it by
friction, no welds), with a site at its centre that perception reports. :class:`BlockTask` is
the base of the tasks whose objects are blocks on the table (configurations: each block's
``(x, y)``). :func:`pick` and :func:`put_down` are the demonstrator's hand-coded controllers
(the paper's): reach above a block, descend, close the gripper, lift; reach above a place,
descend, open, lift. Every target is in an object's frame (:class:`~demoskill.sim.task.Move`).
:func:`resting_on` checks that one block rests on another's top face.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from demoskill._random import SeedLike, as_generator
from demoskill.sim.scene import TABLE_CAMERAS, TABLE_REGION
from demoskill.sim.task import Check, Configuration, Move, Run, SimTask, random_count

#: Height of the end-effector site above a grasped block's centre (fingertips ~1 cm above its
#: bottom), metres.
GRASP_OFFSET = 0.038
#: Clearance of the approach/lift poses above the grasp or release pose, metres.
APPROACH_HEIGHT = 0.10
#: Gap left under a block when it is released over another, metres.
RELEASE_GAP = 0.005
#: A block's bottom may be this far from the face it rests on (metres).
CONTACT_TOLERANCE = 0.005
#: Largest drift of a placed block during the hold window (metres).
DRIFT_TOLERANCE = 0.005
#: Largest distance of the end effector from home when the commands end (metres).
HOME_TOLERANCE = 0.02
#: Phase durations at speed 1 (seconds): reach, descend, close or open the gripper, lift.
PICK_DURATIONS = (2.0, 1.0, 0.7, 1.0)
PUT_DOWN_DURATIONS = (2.0, 1.0, 0.5, 1.0)
#: A return home (seconds at speed 1).
HOME_DURATION = 2.0


@dataclass(frozen=True)
class Block:
    """A cube on the table.

    Attributes
    ----------
    name : str
        Body, free joint, geom and centre site name (the perceived object).
    size : float
        Edge length, metres.
    mass : float
        kg.
    rgba : str
        Colour, MJCF ``rgba``.
    """

    name: str
    size: float
    mass: float
    rgba: str

    def xml(self) -> str:
        """The block's MJCF body (placed by :meth:`place`)."""
        h = self.size / 2
        return f"""
    <body name="{self.name}" pos="0.5 0 {h}">
      <freejoint name="{self.name}"/>
      <geom name="{self.name}" type="box" size="{h} {h} {h}" mass="{self.mass}"
            rgba="{self.rgba}" friction="1 0.01 0.001" condim="4"/>
      <site name="{self.name}" size="0.005" rgba="0 0 0 0"/>
    </body>"""

    def centre(self, xy: Sequence[float]) -> np.ndarray:
        """Centre (3,) of the block resting on the table at ``xy``."""
        return np.array([xy[0], xy[1], self.size / 2])

    def place(self, data: Any, qpos_address: int, xy: Sequence[float]) -> None:
        """Put the block upright on the table at ``xy`` (its free joint at ``qpos_address``)."""
        data.qpos[qpos_address : qpos_address + 3] = self.centre(xy)
        data.qpos[qpos_address + 3 : qpos_address + 7] = (1.0, 0.0, 0.0, 0.0)


#: Smallest distance between two block centres in generated configurations, metres.
MIN_SEPARATION = 0.15
#: The block set: a small red and blue cube, a larger green one.
RED = Block("red_block", 0.04, 0.05, ".85 .1 .1 1")
GREEN = Block("green_block", 0.07, 0.3, ".1 .7 .2 1")
BLUE = Block("blue_block", 0.04, 0.05, ".15 .3 .9 1")


class BlockTask(SimTask):
    """A task whose objects are :attr:`blocks` on the table: a configuration holds each
    block's centre ``(x, y)``; perception reports each block's centre and orientation."""

    #: The task's blocks (set by a subclass).
    blocks: ClassVar[tuple[Block, ...]] = ()
    cameras: ClassVar[Mapping[str, str]] = TABLE_CAMERAS

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.layout = {b.name: 2 for b in cls.blocks}
        cls.perceived = tuple(b.name for b in cls.blocks)

    def objects_xml(self) -> str:
        return "".join(b.xml() for b in self.blocks)

    def place(self, data: Any, config: Configuration) -> None:
        bodies = self.free_bodies()
        for block in self.blocks:
            block.place(data, bodies[block.name], config[block.name])

    def arrangement(self, centres: Sequence[Sequence[float]], name: str = "", speed=1.0):
        """The configuration with the blocks (in :attr:`blocks` order) at ``centres``."""
        return self.configuration(dict(zip(self.layout, centres, strict=True)), speed, name)

    def random_configurations(
        self, n: int, seed: SeedLike = None, accept: Callable[[dict], bool] | None = None
    ) -> list[Configuration]:
        """``n`` configurations: every block centre independent and uniform on
        :data:`~demoskill.sim.scene.TABLE_REGION`, every two at least
        :data:`MIN_SEPARATION` apart, and ``accept(centres)`` true if given (rejection
        sampling; ``centres``: name -> (2,)). Speed 1; the same seed, the same draws."""
        rng = as_generator(seed)
        (x0, x1), (y0, y1) = TABLE_REGION
        low, high = np.array([x0, y0]), np.array([x1, y1])
        configs: list[Configuration] = []
        while len(configs) < random_count(n):
            draw = {name: rng.uniform(low, high) for name in self.layout}
            points = list(draw.values())
            apart = all(
                np.linalg.norm(a - b) >= MIN_SEPARATION
                for i, a in enumerate(points)
                for b in points[i + 1 :]
            )
            if (accept is None or accept(draw)) and apart:
                configs.append(self.configuration(draw, name=f"random{len(configs) + 1}"))
        return configs


def pick(block: Block, label: str, grasp: str = "grasp") -> list[Move]:
    """Reach above ``block``, descend, close the gripper, lift (targets in its frame).

    Phases ``reach_<label>``, ``descend_<label>``, ``<grasp>``, ``lift_<label>``.
    """
    at, above = (0.0, 0.0, GRASP_OFFSET), (0.0, 0.0, GRASP_OFFSET + APPROACH_HEIGHT)
    reach, descend, close, lift = PICK_DURATIONS
    return [
        Move(f"reach_{label}", reach, block.name, above, 0.0),
        Move(f"descend_{label}", descend, block.name, at, 0.0),
        Move(grasp, close, block.name, at, 1.0),
        Move(f"lift_{label}", lift, block.name, above, 1.0),
    ]


def put_down(frame: str, height: float, label: str, release: str = "release") -> list[Move]:
    """Carry the held block above ``frame``, lower it until its centre is ``height`` above the
    frame's origin (plus :data:`RELEASE_GAP`), open the gripper, lift.

    Phases ``reach_<label>``, ``descend_<label>``, ``<release>``, ``lift_<label>``.
    """
    z = height + RELEASE_GAP + GRASP_OFFSET
    at, above = (0.0, 0.0, z), (0.0, 0.0, z + APPROACH_HEIGHT)
    reach, descend, open_, lift = PUT_DOWN_DURATIONS
    return [
        Move(f"reach_{label}", reach, frame, above, 1.0),
        Move(f"descend_{label}", descend, frame, at, 1.0),
        Move(release, open_, frame, at, 0.0),
        Move(f"lift_{label}", lift, frame, above, 0.0),
    ]


def home(name: str, gripper: float) -> Move:
    """Return to the home position with the gripper at ``gripper``."""
    return Move(name, HOME_DURATION, gripper=gripper)


def resting_on(run: Run, top: Block, bottom: Block) -> tuple[str | None, np.ndarray, float]:
    """Does ``top`` rest on ``bottom``'s top face, inside its footprint, and stay there?

    Over the hold window (``times >= commands_end``), at every instant: the top block's centre
    in the bottom block's frame within the footprint (``|dx|, |dy| <= bottom.size / 2``) and at
    the height of resting on its top face (``|dz - (bottom.size + top.size) / 2| <=``
    :data:`CONTACT_TOLERANCE`), and the top block moving less than :data:`DRIFT_TOLERANCE`.

    Returns ``(failure or None, offset (3,) at the end in the bottom block's frame, drift m)``.
    """
    from scipy.spatial.transform import Rotation

    window = run.times >= run.commands_end - 1e-9
    upper = run.object_positions[top.name][window]
    lower = run.object_positions[bottom.name][window]
    rotation = Rotation.from_quat(run.object_quaternions[bottom.name][window])
    offsets = rotation.inv().apply(upper - lower)
    drift = float(np.max(np.linalg.norm(upper - upper[0], axis=1)))
    resting = (bottom.size + top.size) / 2
    a, b = top.name.replace("_", " "), bottom.name.replace("_", " ")
    if not np.all(np.abs(offsets[:, :2]) <= bottom.size / 2):
        failure = f"{a} not over the {b}'s footprint"
    elif not np.all(np.abs(offsets[:, 2] - resting) <= CONTACT_TOLERANCE):
        failure = f"{a} not resting on the {b}'s top face"
    elif drift > DRIFT_TOLERANCE:
        failure = f"{a} moved {drift * 1e3:.1f} mm after the arm was home"
    else:
        failure = None
    return failure, offsets[-1], drift


def stacked(run: Run, pairs: Sequence[tuple[Block, Block]]) -> Check:
    """Success when every ``(top, bottom)`` pair rests stacked for the hold window
    (:func:`resting_on`) and the arm is within :data:`HOME_TOLERANCE` of home when the commands
    end. ``details``: ``offsets`` (top block name -> its offset in the bottom block's frame at
    the end, m), ``drift`` (the largest, m), ``home_error`` (m)."""
    failures, offsets, drifts = [], {}, []
    for top, bottom in pairs:
        failure, offsets[top.name], drift = resting_on(run, top, bottom)
        failures.append(failure)
        drifts.append(drift)
    error = home_error(run)
    failure = next((f for f in failures if f is not None), None)
    if failure is None and error > HOME_TOLERANCE:
        failure = f"arm ended {error * 1e3:.0f} mm from home"
    details = {
        "offsets": {k: v.tolist() for k, v in offsets.items()},
        "drift": max(drifts),
        "home_error": error,
    }
    return Check(failure is None, failure or "ok", details)


def home_error(run: Run) -> float:
    """Distance (m) of the end effector from its home position when the commands end."""
    from demoskill.robot.panda import PandaKinematics
    from demoskill.robot.panda_model import HOME_Q

    kinematics = PandaKinematics()
    home_position, _ = kinematics.forward(HOME_Q)
    end_position, _ = kinematics.forward(run.joints[run.sample(run.commands_end)])
    return float(np.linalg.norm(end_position - home_position))
