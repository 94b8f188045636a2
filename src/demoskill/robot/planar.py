"""A planar toy arm: revolute joints about the base z axis, links in the x-y plane.

Its reachable poses have ``z = 0`` and orientations that are rotations about z only, so any
other pose is unreachable; that makes it a small, exact test bed for the IK and trajectory code.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from demoskill.exceptions import KinematicsError
from demoskill.robot.ik import IKSettings, inverse_or_raise


class PlanarArm:
    """A serial arm of revolute joints about z, implementing :class:`~.kinematics.Kinematics`.

    Parameters
    ----------
    link_lengths : sequence of float
        Link lengths in metres, base to tip.
    limit : float
        Symmetric joint limit ``[-limit, limit]`` in radians (default 2.8).
    home : sequence of float, optional
        Home configuration; default a bent elbow, 0.5 rad at every joint but the first.
    ik_settings : IKSettings, optional

    Notes
    -----
    Forward kinematics, with :math:`\\theta_i = \\sum_{j \\le i} q_j`:

    .. math:: p = \\sum_i l_i (\\cos\\theta_i, \\sin\\theta_i, 0), \\qquad
              R = R_z(\\theta_n)
    """

    def __init__(
        self,
        link_lengths: Sequence[float] = (0.4, 0.3, 0.2),
        limit: float = 2.8,
        home: Sequence[float] | None = None,
        ik_settings: IKSettings | None = None,
    ) -> None:
        self.link_lengths = np.asarray(link_lengths, dtype=float)
        if (
            self.link_lengths.ndim != 1
            or len(self.link_lengths) < 1
            or np.any(self.link_lengths <= 0)
        ):
            raise KinematicsError(f"link_lengths must be positive numbers; got {link_lengths!r}")
        n = len(self.link_lengths)
        self._lower = np.full(n, -float(limit))
        self._upper = np.full(n, float(limit))
        default_home = np.r_[0.0, np.full(n - 1, 0.5)]
        self._home = np.asarray(default_home if home is None else home, dtype=float)
        self.ik_settings = ik_settings or IKSettings()

    @property
    def n_joints(self) -> int:
        return len(self.link_lengths)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(f"joint{i + 1}" for i in range(self.n_joints))

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        return self._lower.copy(), self._upper.copy()

    @property
    def home(self) -> np.ndarray:
        return self._home.copy()

    def _pose_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        theta = np.cumsum(q)
        links = self.link_lengths[:, None] * np.stack([np.cos(theta), np.sin(theta)], axis=1)
        joints = np.vstack([np.zeros(2), np.cumsum(links, axis=0)])
        tip = joints[-1]
        jacobian = np.zeros((6, self.n_joints))
        lever = tip - joints[:-1]
        jacobian[0] = -lever[:, 1]
        jacobian[1] = lever[:, 0]
        jacobian[5] = 1.0
        rotation = Rotation.from_rotvec([0.0, 0.0, theta[-1]]).as_matrix()
        return np.r_[tip, 0.0], rotation, jacobian

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n_joints,):
            raise KinematicsError(f"q must have shape ({self.n_joints},); got {q.shape}")
        position, rotation, _ = self._pose_and_jacobian(q)
        return position, Rotation.from_matrix(rotation).as_quat()

    def inverse(
        self, position: np.ndarray, quaternion_xyzw: np.ndarray, q_init: np.ndarray
    ) -> np.ndarray:
        lower, upper = self.joint_limits
        return inverse_or_raise(
            self._pose_and_jacobian,
            position,
            quaternion_xyzw,
            q_init,
            lower,
            upper,
            posture=self._home,
            settings=self.ik_settings,
        )
