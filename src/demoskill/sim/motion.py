"""The scripted demonstrator's motion: minimum-jerk moves of the hand, one per phase.

A scripted demonstration is a sequence of phases; in each the end effector moves from where the
previous phase ended to the phase's target (position, gripper command and roll of the hand
about its own axis) along the minimum-jerk profile of Flash & Hogan (1985). Phases follow each
other without pauses. :func:`minimum_jerk_plan` samples such a path into a
:class:`ScriptedPlan`, the shape :func:`demoskill.robot.trajectory.plan_to_joint_trajectory`
reads.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from demoskill.rotations import quaternion_multiply
from demoskill.sim.scene import CONTROL_RATE


@dataclass(frozen=True)
class Phase:
    """One phase of a scripted demonstration: ``name`` over ``[start, end)`` seconds, acting
    in ``frame`` (the object its target is fixed to, or ``"robot"``)."""

    name: str
    start: float
    end: float
    frame: str = "robot"

    def to_dict(self) -> dict[str, float | str]:
        return {"name": self.name, "start": self.start, "end": self.end, "frame": self.frame}


@dataclass(frozen=True)
class Waypoint:
    """Where one phase ends: the hand's position, gripper command and roll, and how long the
    phase takes at speed 1.

    Attributes
    ----------
    name : str
    duration : float, seconds at speed 1
    position : (3,) end-effector position at the end of the phase, metres, base frame
    gripper : float, gripper command at the end (0 open, 1 closed)
    roll : float, the hand's turn about its own axis at the end, relative to the start
        orientation (radians)
    frame : str, the object the target is fixed to (``"robot"``: the base frame)
    """

    name: str
    duration: float
    position: np.ndarray
    gripper: float
    roll: float = 0.0
    frame: str = "robot"


@dataclass(frozen=True)
class ScriptedPlan:
    """The demonstrator's Cartesian plan.

    Attributes
    ----------
    times : (n,) s; positions : (n, 3) m; quaternions : (n, 4) x y z w; gripper : (n,)
        command, 0 open, 1 closed; phases : the phases in order.
    """

    times: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray
    gripper: np.ndarray
    phases: tuple[Phase, ...]


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk profile :math:`10 s^3 - 15 s^4 + 6 s^5` on ``s ∈ [0, 1]`` (Flash & Hogan)."""
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def rolled(quaternion: np.ndarray, angles: np.ndarray) -> np.ndarray:
    r"""``quaternion`` (x y z w) turned by each of ``angles`` (n,) about the hand's own z axis:
    :math:`q \otimes (0, 0, \sin(a/2), \cos(a/2))`; (n, 4)."""
    half = np.asarray(angles, dtype=float) / 2
    turns = np.column_stack([np.zeros_like(half), np.zeros_like(half), np.sin(half), np.cos(half)])
    return quaternion_multiply(np.broadcast_to(quaternion, turns.shape), turns)


def minimum_jerk_plan(
    waypoints: Sequence[Waypoint],
    start: np.ndarray,
    quaternion: np.ndarray,
    speed: float = 1.0,
    rate: float = CONTROL_RATE,
) -> ScriptedPlan:
    """A path through ``waypoints``, one minimum-jerk move per phase, sampled at ``rate`` Hz.

    Phase ``k`` moves the position (m), the gripper command and the roll from the end of phase
    ``k - 1`` (``start``, gripper 0 and roll 0 for the first) to ``waypoints[k]`` in
    ``duration / speed`` seconds along :func:`minimum_jerk`:

    .. math:: x(t) = x_0 + (x_1 - x_0)\\,(10 s^3 - 15 s^4 + 6 s^5), \\quad s = t / T.

    The orientation is ``quaternion`` (x y z w) turned by the roll about the hand's axis
    (:func:`rolled`); the first sample is ``start`` at t = 0.
    """
    position, gripper, roll = np.asarray(start, dtype=float), 0.0, 0.0
    times, positions, grippers, rolls = [np.zeros(1)], [position[None]], [np.zeros(1)], [[0.0]]
    phases, t = [], 0.0
    for waypoint in waypoints:
        duration = waypoint.duration / speed
        n = max(2, round(duration * rate))
        s = minimum_jerk(np.arange(1, n + 1) / n)
        target = np.asarray(waypoint.position, dtype=float)
        times.append(t + duration * np.arange(1, n + 1) / n)
        positions.append(position + s[:, None] * (target - position))
        grippers.append(gripper + s * (waypoint.gripper - gripper))
        rolls.append(roll + s * (waypoint.roll - roll))
        phases.append(Phase(waypoint.name, t, t + duration, waypoint.frame))
        t += duration
        position, gripper, roll = target, waypoint.gripper, waypoint.roll
    return ScriptedPlan(
        times=np.concatenate(times),
        positions=np.vstack(positions),
        quaternions=rolled(quaternion, np.concatenate(rolls)),
        gripper=np.concatenate(grippers),
        phases=tuple(phases),
    )
