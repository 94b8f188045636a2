"""Stacking three blocks: configurations, the demonstrator with physics, the success check."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("mujoco")

from demoskill.sim.blocks import BLUE, GREEN, MIN_SEPARATION, RED
from demoskill.sim.scene import TABLE_REGION
from demoskill.sim.stack import Stack

pytestmark = pytest.mark.sim
TASK = Stack()


def _separations(config) -> list[float]:
    points = [config[b.name] for b in Stack.blocks]
    return [np.linalg.norm(a - b) for i, a in enumerate(points) for b in points[i + 1 :]]


def test_configurations_keep_the_blocks_apart_on_the_table():
    demos = TASK.demonstration_configurations()
    assert [c.name for c in demos] == [f"demo{i}" for i in range(1, 6)]
    assert demos == TASK.demonstration_configurations()  # a fixed default seed
    assert demos != TASK.demonstration_configurations(seed=1)
    # the shared random sampler is tested in test_sim_task.py; here the fixed arrangements
    configs = [*demos, *TASK.novel_configurations()]
    (x0, x1), (y0, y1) = TABLE_REGION
    for config in configs:
        assert min(_separations(config)) >= MIN_SEPARATION
        for block in Stack.blocks:
            x, y = config[block.name]
            assert x0 <= x <= x1 and y0 <= y <= y1
    # the demonstrations are not in one arrangement: the red block is left of the green one in
    # some and right of it in others (seed 2012)
    sides = {bool(c["red_block"][1] > c["green_block"][1]) for c in demos}
    assert sides == {True, False}


def test_the_demonstrator_stacks_the_blocks_by_physics():
    config = TASK.novel_configurations()[0]
    recording = TASK.record_demonstration(config)  # raises if the check fails
    run = recording.run
    details = run.check.details
    assert run.success and set(details["offsets"]) == {"red_block", "blue_block"}
    for offset in details["offsets"].values():  # placed near the centre below
        assert np.all(np.abs(offset[:2]) < 0.01)
    top = GREEN.size + RED.size + BLUE.size / 2
    assert run.object_positions["blue_block"][-1, 2] == pytest.approx(top, abs=0.003)
    demo = TASK.demonstration(recording)
    assert [s["name"] for s in demo.metadata["task_steps"]] == [
        "pick_red", "home", "place_red", "home", "pick_blue", "home", "place_blue", "home",
    ]  # fmt: skip
    # without closing the gripper on the blue block, the red one is stacked but the blue is not
    trajectory = recording.trajectory
    grasp_blue = next(p for p in recording.plan.phases if p.name == "grasp_blue")
    gripper = np.where(trajectory.times >= grasp_blue.start, 0.0, trajectory.gripper)
    failed = TASK.execute(dataclasses.replace(trajectory, gripper=gripper), config)
    assert not failed.success and failed.check.reason.startswith("blue block not")
