"""Robot model files for the tests: the URDFs of example-robot-data, the Panda MJCF of
gymnasium-robotics, a tiny hand-written URDF, and MuJoCo's own reading of a URDF (the
independent reference for forward kinematics). Imported by the tests of this folder."""

from __future__ import annotations

import importlib.metadata
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest

#: Where the example-robot-data wheel installs its robots (it ships no Python module).
ROBOTS_SUBDIR = Path("cmeel.prefix", "share", "example-robot-data", "robots")

UR5 = "ur_description/urdf/ur5_robot.urdf"
PR2 = "pr2_description/urdf/pr2.urdf"
PANDA = "panda_description/urdf/panda.urdf"


def robot_file(relative: str) -> Path:
    """A file of example-robot-data, or skip the test when the extra is not installed."""
    pytest.importorskip("pinocchio")
    try:
        distribution = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed (the [robots] extra)")
    path = Path(str(distribution.locate_file(ROBOTS_SUBDIR / relative)))
    if not path.is_file():
        pytest.skip(f"example-robot-data has no {relative}")
    return path


def mujoco_from_urdf(path: Path) -> Any:
    """MuJoCo's model of a URDF: meshes, transmissions and Gazebo tags dropped, fixed links
    kept as bodies (``fusestatic="false"``) so every link's frame can be compared."""
    mujoco = pytest.importorskip("mujoco")
    root = ET.parse(path).getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    for tag in ("transmission", "gazebo"):
        for element in root.findall(tag):
            root.remove(element)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(
        extension,
        "compiler",
        fusestatic="false",
        balanceinertia="true",
        boundmass="0.001",
        boundinertia="0.0001",
    )
    return mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))


def mujoco_pose(model: Any, names: list[str], q: np.ndarray, body: str, base: str | None) -> Any:
    """Position and rotation matrix of ``body`` in ``base`` (None: the world) by MuJoCo."""
    mujoco = pytest.importorskip("mujoco")
    data = mujoco.MjData(model)
    for name, value in zip(names, q, strict=True):
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = value
    mujoco.mj_kinematics(model, data)
    p, r = data.xpos[model.body(body).id], data.xmat[model.body(body).id].reshape(3, 3)
    if base is None:
        return p.copy(), r.copy()
    pb, rb = data.xpos[model.body(base).id], data.xmat[model.body(base).id].reshape(3, 3)
    return rb.T @ (p - pb), rb.T @ r


def panda_mjcf(folder: Path, include: bool = False) -> Path:
    """The gymnasium-robotics Panda as one MJCF file: its fragments inlined (or included)."""
    pytest.importorskip("mujoco")
    from demoskill.robot.panda_model import panda_asset_dir
    from demoskill.robot.panda_model import panda_mjcf as panda_parts

    assets = panda_asset_dir()
    path = folder / ("panda_include.xml" if include else "panda.xml")
    if include:
        body = (
            f'<include file="{assets / "assets.xml"}"/>'
            f'<compiler meshdir="{assets / "meshes"}"/>'
            f'<worldbody><include file="{assets / "chain.xml"}"/></worldbody>'
        )
    else:
        parts = panda_parts()
        head = parts.head.replace(
            'meshdir="franka_assets/meshes"', f'meshdir="{assets / "meshes"}"'
        )
        body = f"{head}<worldbody>{parts.body}</worldbody>"
    path.write_text(f'<mujoco model="panda">{body}</mujoco>')
    return path


#: A two-link arm with a continuous wrist: base -> shoulder (revolute z) -> upper -> elbow
#: (revolute y) -> fore -> wrist (continuous x) -> hand -> tool (fixed).
TINY_URDF = """<?xml version="1.0"?>
<robot name="tiny">
  <link name="base"/><link name="upper"/><link name="fore"/><link name="hand"/><link name="tool"/>
  <link name="camera"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" velocity="1.5"
    effort="1"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="0.5" velocity="2"
    effort="1"/></joint>
  <joint name="wrist" type="continuous"><parent link="fore"/><child link="hand"/>
    <origin xyz="0.3 0 0"/><axis xyz="1 0 0"/><limit velocity="3" effort="1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="hand"/><child link="tool"/>
    <origin xyz="0.1 0 0.05"/></joint>
  <joint name="camera_joint" type="{camera_type}"><parent link="base"/><child link="camera"/>
    <origin xyz="0 0 1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="1"
    effort="1"/></joint>
</robot>
"""


def tiny_urdf(folder: Path, camera_type: str = "revolute") -> Path:
    path = folder / f"tiny_{camera_type}.urdf"
    path.write_text(TINY_URDF.replace("{camera_type}", camera_type))
    return path
