"""The kinematics interface every robot model implements.

Poses are the end effector's position (metres, robot base frame) and orientation as a unit
quaternion in **x y z w** order. Joint vectors are ``(n_joints,)`` in radians (or metres for
prismatic joints).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Kinematics(Protocol):
    """Forward and inverse kinematics of a serial arm's end effector.

    Implementations: :class:`demoskill.robot.model.RobotModel` (any serial arm of a URDF or
    MJCF file), :class:`demoskill.robot.planar.PlanarArm` (a toy arm for tests) and
    :class:`demoskill.robot.panda.PandaKinematics` (the Franka Panda in MuJoCo). A model may
    also have ``velocity_limits`` (n_joints,), which the trajectory code then respects.
    """

    @property
    def n_joints(self) -> int:
        """Number of actuated arm joints."""
        ...

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names, in the order of joint vectors."""
        ...

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)``, each ``(n_joints,)``."""
        ...

    @property
    def home(self) -> np.ndarray:
        """The home joint configuration ``(n_joints,)``."""
        ...

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-effector ``(position (3,), quaternion_xyzw (4,))`` at joint vector ``q``."""
        ...

    def inverse(
        self, position: np.ndarray, quaternion_xyzw: np.ndarray, q_init: np.ndarray
    ) -> np.ndarray:
        """A joint vector reaching the pose, searched from ``q_init``.

        Raises :class:`~demoskill.exceptions.KinematicsError` when the pose is not reached to
        the solver's tolerance (unreachable, or outside the joint limits).
        """
        ...
