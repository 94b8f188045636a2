"""Robot kinematics: the :class:`Kinematics` interface, damped least-squares IK, and the step
from a Cartesian plan to smooth joint commands (:func:`plan_to_joint_trajectory`).

:class:`~demoskill.robot.panda.PandaKinematics` needs the ``[sim]`` extra (MuJoCo) and is
imported on first use.
"""

from __future__ import annotations

from typing import Any

from demoskill.robot.ik import IKResult, IKSettings, solve_damped_least_squares
from demoskill.robot.kinematics import Kinematics
from demoskill.robot.planar import PlanarArm
from demoskill.robot.trajectory import JointTrajectory, plan_to_joint_trajectory, solve_plan_ik

__all__ = [
    "IKResult",
    "IKSettings",
    "JointTrajectory",
    "Kinematics",
    "PandaKinematics",
    "PlanarArm",
    "plan_to_joint_trajectory",
    "solve_damped_least_squares",
    "solve_plan_ik",
]


def __getattr__(name: str) -> Any:
    if name == "PandaKinematics":
        from demoskill.robot.panda import PandaKinematics

        return PandaKinematics
    raise AttributeError(f"module 'demoskill.robot' has no attribute {name!r}")
