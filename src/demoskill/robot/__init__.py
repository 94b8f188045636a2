"""Robot kinematics: the :class:`Kinematics` interface, robot models from URDF and MJCF files
(:class:`RobotModel`, through pinocchio), damped least-squares IK, and the step from a Cartesian
plan to smooth joint commands (:func:`plan_to_joint_trajectory`, :func:`track_plan`).

:class:`RobotModel` needs the ``[robots]`` extra (pinocchio);
:class:`~demoskill.robot.panda.PandaKinematics` needs the ``[sim]`` extra (MuJoCo) and is
imported on first use.
"""

from __future__ import annotations

from typing import Any

from demoskill.robot.ik import IKResult, IKSettings, solve_damped_least_squares
from demoskill.robot.kinematics import Kinematics
from demoskill.robot.model import RobotModel
from demoskill.robot.planar import PlanarArm
from demoskill.robot.trajectory import (
    InfeasiblePoint,
    JointTrajectory,
    PlanIK,
    plan_to_joint_trajectory,
    solve_plan_ik,
    track_plan,
)

__all__ = [
    "IKResult",
    "IKSettings",
    "InfeasiblePoint",
    "JointTrajectory",
    "Kinematics",
    "PandaKinematics",
    "PlanIK",
    "PlanarArm",
    "RobotModel",
    "plan_to_joint_trajectory",
    "solve_damped_least_squares",
    "solve_plan_ik",
    "track_plan",
]


def __getattr__(name: str) -> Any:
    if name == "PandaKinematics":
        from demoskill.robot.panda import PandaKinematics

        return PandaKinematics
    raise AttributeError(f"module 'demoskill.robot' has no attribute {name!r}")
