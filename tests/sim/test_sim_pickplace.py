"""Pick and place in MuJoCo: configurations, the scripted demonstrator, physics, success."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("mujoco")

from demoskill.exceptions import SimulationError
from demoskill.robot.panda_model import HOME_Q
from demoskill.sim.blocks import GRASP_OFFSET, GREEN, MIN_SEPARATION, RED
from demoskill.sim.pickplace import PickPlace
from demoskill.sim.scene import TABLE_REGION
from demoskill.sim.task import Run

pytestmark = pytest.mark.sim
TASK = PickPlace()


# -- configurations ------------------------------------------------------------------------
def test_paper_protocol_configurations():
    demos, novel = TASK.demonstration_configurations(), TASK.novel_configurations()
    assert len(demos) == 5 and len(novel) == 5
    assert demos[4].placements == demos[0].placements
    assert demos[4].speed > demos[0].speed == 1.0
    layouts = {tuple(c.placements.values()) for c in demos}
    assert len(layouts) == 4
    assert not layouts & {tuple(c.placements.values()) for c in novel}
    for config in demos:  # the demonstrations keep one arrangement: red to the left of green
        assert config["red_block"][1] > config["green_block"][1]
    for config in demos + novel:
        assert np.linalg.norm(config["red_block"] - config["green_block"]) >= MIN_SEPARATION


def test_random_configurations_follow_the_stated_distribution():
    configs = TASK.random_configurations(300, seed=7)
    assert configs == TASK.random_configurations(300, seed=7)
    assert configs != TASK.random_configurations(300, seed=8)
    points = np.array([c["red_block"] for c in configs] + [c["green_block"] for c in configs])
    (x0, x1), (y0, y1) = TABLE_REGION
    assert np.all((points[:, 0] >= x0) & (points[:, 0] <= x1))
    assert np.all((points[:, 1] >= y0) & (points[:, 1] <= y1))
    separation = [np.linalg.norm(c["red_block"] - c["green_block"]) for c in configs]
    assert min(separation) >= MIN_SEPARATION
    # Uniform over the rectangle: the means sit near its centre (600 draws, se ~ 4 mm).
    np.testing.assert_allclose(points.mean(axis=0), [(x0 + x1) / 2, (y0 + y1) / 2], atol=0.02)
    left = TASK.random_configurations(50, seed=7, red_left_of_green=True)
    assert all(c["red_block"][1] > c["green_block"][1] for c in left)
    with pytest.raises(SimulationError, match="integer >= 0"):
        TASK.random_configurations(-1)


def test_scene_is_the_blocks_centres_upright():
    config = TASK.arrangement([(0.5, 0.1), (0.45, -0.15)])
    scene = TASK.scene(config)
    np.testing.assert_allclose(scene.position("red_block"), [0.5, 0.1, RED.size / 2])
    np.testing.assert_allclose(scene.position("green_block"), [0.45, -0.15, GREEN.size / 2])
    np.testing.assert_allclose(scene["red_block"].orientation, [0, 0, 0, 1])
    assert TASK.configuration_from_scene(scene) == config


# -- the scripted plan -----------------------------------------------------------------------
@pytest.mark.parametrize("speed", [1.0, 1.5])
def test_scripted_plan_phases(speed):
    config = TASK.arrangement([(0.45, 0.15), (0.55, -0.12)], speed=speed)
    plan = TASK.scripted_plan(config)
    moves = TASK.moves(config)
    assert [p.name for p in plan.phases] == [m.name for m in moves]
    np.testing.assert_allclose(
        [p.end - p.start for p in plan.phases], [m.duration / speed for m in moves]
    )
    for before, after in zip(plan.phases, plan.phases[1:], strict=False):
        assert after.start == before.end  # no pauses between phases
    assert plan.times[-1] == pytest.approx(plan.phases[-1].end)
    np.testing.assert_allclose(plan.positions[0], plan.positions[-1], atol=1e-12)  # home
    # Continuous path: no step larger than the fastest phase could make in one sample.
    assert np.max(np.linalg.norm(np.diff(plan.positions, axis=0), axis=1)) < 0.01 * speed
    grasp = next(p for p in plan.phases if p.name == "grasp")
    release = next(p for p in plan.phases if p.name == "release")
    assert plan.gripper[np.searchsorted(plan.times, grasp.end)] == pytest.approx(1.0)
    assert plan.gripper[np.searchsorted(plan.times, release.end)] == pytest.approx(0.0)
    assert np.all(plan.gripper[plan.times <= grasp.start] == 0.0)
    at_grasp = plan.positions[np.searchsorted(plan.times, grasp.start)]
    np.testing.assert_allclose(at_grasp, [0.45, 0.15, RED.size / 2 + GRASP_OFFSET], atol=1e-9)


# -- success check on constructed runs ---------------------------------------------------------
ON_TOP = (GREEN.size + RED.size) / 2


def _constructed_run(red_offset, drift=0.0) -> Run:
    times = np.linspace(0.0, 2.0, 201)
    green = np.tile([0.5, 0.0, GREEN.size / 2], (len(times), 1))
    red = green + np.asarray(red_offset)
    red[:, 0] += drift * times / times[-1]
    identity = np.tile([0.0, 0.0, 0.0, 1.0], (len(times), 1))
    config = TASK.arrangement([(0.5, 0.2), (0.5, 0.0)])
    return Run(config, times, np.zeros((len(times), 1)), np.tile(HOME_Q, (len(times), 1)),
               np.zeros(len(times)), np.zeros(len(times)),
               {"red_block": red, "green_block": green},
               {"red_block": identity, "green_block": identity},
               np.zeros((0, 1)), 1.0, None, 0.0)  # fmt: skip


@pytest.mark.parametrize(
    ("offset", "drift", "success", "reason"),
    [
        ((0.0, 0.0, ON_TOP), 0.0, True, "ok"),
        ((0.03, -0.03, ON_TOP), 0.0, True, "ok"),  # near the edge, still inside
        ((0.04, 0.0, ON_TOP), 0.0, False, "footprint"),
        ((0.0, 0.0, ON_TOP + 0.02), 0.0, False, "top face"),  # hovering (still held)
        ((0.2, 0.0, RED.size / 2 - GREEN.size / 2), 0.0, False, "footprint"),  # on the table
        ((0.0, 0.0, ON_TOP), 0.02, False, "moved"),  # sliding off
    ],
)
def test_check_on_constructed_states(offset, drift, success, reason):
    check = TASK.check(_constructed_run(offset, drift))
    assert check.success is success
    assert reason in check.reason
    assert check.details["home_error"] < 1e-9


# -- physics -----------------------------------------------------------------------------------
def test_recorded_demonstration(pick_place_recording):
    _, recording = pick_place_recording
    demo = TASK.demonstration(recording)
    assert demo.duration == pytest.approx(sum(m.duration for m in TASK.moves(recording.config)))
    config = recording.config
    # The hand reaches down to the red block during the grasp, and is home at both ends.
    grasp = next(p for p in demo.metadata["phases"] if p["name"] == "grasp")
    during = (demo.times >= grasp["start"]) & (demo.times <= grasp["end"])
    xyz = demo.select(["x", "y", "z"])
    np.testing.assert_allclose(xyz[during][:, :2].mean(axis=0), config["red_block"], atol=0.01)
    np.testing.assert_allclose(xyz[0], xyz[-1], atol=0.01)
    gripper = demo.channel("gripper")
    assert gripper[0] == 0.0 and gripper.max() == pytest.approx(1.0) and gripper[-1] < 0.05
    # The recording is the physics: the block was lifted by friction, then put on green.
    red_z = recording.run.object_positions["red_block"][:, 2]
    assert red_z.max() > RED.size / 2 + 0.08
    assert recording.run.check.success
    assert np.all(np.abs(recording.run.check.details["offsets"]["red_block"][:2]) < 0.01)


def test_executing_the_demonstrators_trajectory_again_gives_the_same_run(pick_place_recording):
    _, recording = pick_place_recording
    run = TASK.execute(recording.trajectory, recording.config)
    assert run.success, run.check.reason
    assert run.times[-1] == pytest.approx(recording.trajectory.times[-1] + TASK.hold_time, abs=0.02)
    np.testing.assert_allclose(run.joints, recording.run.joints, atol=1e-9)  # deterministic


def test_execution_without_closing_the_gripper_fails(pick_place_recording):
    _, recording = pick_place_recording
    trajectory = recording.trajectory
    open_hand = dataclasses.replace(trajectory, gripper=np.zeros(trajectory.n_steps))
    run = TASK.execute(open_hand, recording.config)
    assert not run.success and "footprint" in run.check.reason
    np.testing.assert_allclose(
        run.object_positions["red_block"][-1][:2], recording.config["red_block"], atol=0.02
    )


def test_execution_must_start_at_home(pick_place_recording):
    _, recording = pick_place_recording
    trajectory = recording.trajectory
    shifted = dataclasses.replace(trajectory, positions=trajectory.positions + 0.3)
    with pytest.raises(SimulationError, match="home"):
        TASK.execute(shifted, recording.config)


def test_demonstrator_succeeds_at_the_faster_speed():
    recording = TASK.record_demonstration(TASK.demonstration_configurations()[4])
    demo = TASK.demonstration(recording)
    assert demo.metadata["speed"] == 1.5
    assert demo.duration == pytest.approx(13.2 / 1.5, abs=0.01)
