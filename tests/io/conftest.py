"""Fixtures of the reader tests: a robot recording as a ROS 1 or ROS 2 bag."""

from __future__ import annotations

from pathlib import Path

import pytest
from bagtools import write_robot_bag


@pytest.fixture
def robot_bag(tmp_path: Path, request: pytest.FixtureRequest) -> Path:
    """A ROS 1 or ROS 2 robot recording (parametrise indirectly with "ros1" / "ros2")."""
    ros2 = getattr(request, "param", "ros1") == "ros2"
    return write_robot_bag(tmp_path / ("robot" if ros2 else "robot.bag"), ros2)
