"""Fixtures of the simulator tests: one scripted demonstration per session, shared."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def pick_place_recording():
    """``(task, recording)``: the pick-and-place demonstrator in its first configuration."""
    pytest.importorskip("mujoco")
    from demoskill.sim.pickplace import PickPlace

    task = PickPlace()
    return task, task.record_demonstration(task.demonstration_configurations()[0])
