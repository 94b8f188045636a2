"""Kinematics of the Franka Panda on its MuJoCo model (the robot alone, no scene).

Forward kinematics and the site Jacobian come from MuJoCo (``mj_kinematics``, ``mj_comPos``,
``mj_jacSite``) on a private ``MjData`` of :func:`~demoskill.robot.panda_model.panda_xml`; the
inverse is the damped least-squares solver of
:mod:`demoskill.robot.ik` with the home pose as null-space posture. Quaternions are x y z w at
this interface (MuJoCo's w x y z stays inside).
"""

from __future__ import annotations

import functools

import numpy as np

from demoskill.exceptions import KinematicsError
from demoskill.robot.ik import IKSettings, inverse_or_raise
from demoskill.robot.panda_model import (
    ARM_JOINTS,
    HOME_Q,
    RobotIndex,
    compile_with_panda,
    panda_xml,
    require_mujoco,
)
from demoskill.rotations import make_quaternions_continuous, quaternion_from_rotation_matrix

#: Null-space posture weights: the base yaw (joint 1) and the wrist roll (joint 7) are set by
#: the target's direction and orientation; pulling them to home would swing them through the
#: shoulder singularity (joint 2 = 0), so only the elbow and wrist joints prefer home.
POSTURE_WEIGHTS = np.array([0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0])


@functools.cache
def _robot_model():  # -> mujoco.MjModel
    """The robot alone, compiled once per process (shared read-only)."""
    return compile_with_panda(panda_xml())


class PandaKinematics:
    """The Panda's end-effector site kinematics, implementing :class:`~.kinematics.Kinematics`.

    Parameters
    ----------
    ik_settings : IKSettings, optional
        Tolerances default to 1 mm and 0.01 rad.
    posture : (7,), optional
        Null-space posture of the IK; default the home pose.

    Attributes
    ----------
    max_joint_speed : float
        5 rad/s, about twice the Panda's joint speed limits (2.2–2.6 rad/s):
        :func:`~demoskill.robot.trajectory.plan_to_joint_trajectory` reports knots further apart
        than this as an IK branch jump rather than commanding them.

    Notes
    -----
    Not thread-safe (one scratch ``MjData``); make one instance per thread or process.
    """

    def __init__(self, ik_settings: IKSettings | None = None, posture: np.ndarray | None = None):
        self._mujoco = require_mujoco()
        self._model = _robot_model()
        self._data = self._mujoco.MjData(self._model)
        index = RobotIndex.of(self._model)
        self._qpos, self._dof, self._site = index.arm_qpos, index.arm_dof, index.site
        self._lower, self._upper = index.arm_limits[:, 0], index.arm_limits[:, 1]
        self.ik_settings = ik_settings or IKSettings()
        self.max_joint_speed = 5.0
        self.posture = HOME_Q.copy() if posture is None else np.asarray(posture, dtype=float)
        self._jacp = np.zeros((3, self._model.nv))
        self._jacr = np.zeros((3, self._model.nv))

    @property
    def n_joints(self) -> int:
        return len(ARM_JOINTS)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return ARM_JOINTS

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        return self._lower.copy(), self._upper.copy()

    @property
    def home(self) -> np.ndarray:
        return HOME_Q.copy()

    def _set(self, q: np.ndarray) -> None:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n_joints,):
            raise KinematicsError(f"q must have shape ({self.n_joints},); got {q.shape}")
        self._data.qpos[self._qpos] = q
        self._mujoco.mj_kinematics(self._model, self._data)

    def _pose_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        self._set(q)
        self._mujoco.mj_comPos(self._model, self._data)
        self._mujoco.mj_jacSite(self._model, self._data, self._jacp, self._jacr, self._site)
        jacobian = np.vstack([self._jacp[:, self._dof], self._jacr[:, self._dof]])
        position = self._data.site_xpos[self._site].copy()
        rotation = self._data.site_xmat[self._site].reshape(3, 3).copy()
        return position, rotation, jacobian

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self._set(q)
        position = self._data.site_xpos[self._site].copy()
        rotation = self._data.site_xmat[self._site].reshape(3, 3)
        return position, quaternion_from_rotation_matrix(rotation)

    def forward_many(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics of ``(n, 7)`` joint vectors: positions (n, 3), quaternions (n, 4).

        Quaternions are x y z w, made sign-continuous along the sequence.
        """
        q = np.asarray(q, dtype=float)
        positions = np.empty((len(q), 3))
        rotations = np.empty((len(q), 3, 3))
        for i, row in enumerate(q):
            self._set(row)
            positions[i] = self._data.site_xpos[self._site]
            rotations[i] = self._data.site_xmat[self._site].reshape(3, 3)
        return positions, make_quaternions_continuous(quaternion_from_rotation_matrix(rotations))

    def inverse(
        self, position: np.ndarray, quaternion_xyzw: np.ndarray, q_init: np.ndarray
    ) -> np.ndarray:
        return inverse_or_raise(
            self._pose_and_jacobian,
            position,
            quaternion_xyzw,
            q_init,
            self._lower,
            self._upper,
            posture=self.posture,
            settings=self.ik_settings,
            posture_weights=POSTURE_WEIGHTS,
        )
