"""The task framework: configurations, moves in object frames, minimum-jerk plans, recordings."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("mujoco")

from demoskill.demo import CARTESIAN_CHANNELS, Scene
from demoskill.exceptions import SimulationError
from demoskill.robot.panda_model import ARM_JOINTS, HOME_Q
from demoskill.sim.motion import Waypoint, minimum_jerk, minimum_jerk_plan, rolled
from demoskill.sim.pickplace import PickPlace
from demoskill.sim.stack import Stack
from demoskill.sim.task import CONTROL_RATE, Configuration, Move, task_steps
from demoskill.sim.tasks import TASKS, get_task, task_for_scene

pytestmark = pytest.mark.sim


# -- configurations ------------------------------------------------------------------------
def test_configuration_checks_its_placements_against_the_layout():
    task = PickPlace()
    config = task.configuration({"red_block": (0.5, 0.1), "green_block": [0.4, -0.1]}, 2, "c")
    assert config.speed == 2.0 and config.placements["green_block"] == (0.4, -0.1)
    np.testing.assert_array_equal(config["red_block"], [0.5, 0.1])
    assert task.configuration_from_dict(config.to_dict()) == config
    with pytest.raises(SimulationError, match="missing green_block"):
        task.configuration({"red_block": (0.5, 0.1)})
    with pytest.raises(SimulationError, match=r"unknown key\(s\) 'blue'"):
        task.configuration({"red_block": (0.5, 0.1), "green_block": (0, 0), "blue": (0, 0)})
    with pytest.raises(SimulationError, match="red_block must be 2 numbers"):
        task.configuration({"red_block": (0.5, 0.1, 0.0), "green_block": (0, 0)})
    with pytest.raises(SimulationError, match="red_block must be finite numbers"):
        task.configuration({"red_block": "ab", "green_block": (0, 0)})
    with pytest.raises(SimulationError, match="speed must be > 0"):
        Configuration({"a": (1.0,)}, speed="fast")
    with pytest.raises(SimulationError, match="must be a JSON object"):
        task.configuration_from_dict([0.5, 0.1])


def test_configuration_files_round_trip_and_name_the_bad_entry(tmp_path):
    task = PickPlace()
    configs = task.random_configurations(3, seed=1) + task.demonstration_configurations()
    task.save_configurations(configs, tmp_path / "c.json")
    assert task.load_configurations(tmp_path / "c.json") == configs
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(SimulationError, match=r"bad\.json"):
        task.load_configurations(tmp_path / "bad.json")
    items = [c.to_dict() for c in configs[:2]] + [{"red_block": "ab"}]
    (tmp_path / "third.json").write_text(json.dumps({"configurations": items}))
    with pytest.raises(SimulationError, match=r"third\.json: configurations\[2\]: "):
        task.load_configurations(tmp_path / "third.json")
    (tmp_path / "other.json").write_text(json.dumps({"task": "stack", "configurations": []}))
    with pytest.raises(SimulationError, match="configurations of 'stack', not 'pick-place'"):
        task.load_configurations(tmp_path / "other.json")


def test_random_arrangements_keep_every_pair_apart_and_are_uniform():
    configs = Stack().random_configurations(400, seed=5)
    points = np.array([[c[k] for k in Stack.layout] for c in configs])  # (400, 3, 2)
    for i, j in ((0, 1), (0, 2), (1, 2)):
        assert np.min(np.linalg.norm(points[:, i] - points[:, j], axis=1)) >= 0.15
    assert np.all((points[..., 0] >= 0.35) & (points[..., 0] <= 0.65))
    # uniform over the rectangle (conditioned on separation, still symmetric): means at the
    # centre within ~4 standard errors (1200 draws per coordinate)
    np.testing.assert_allclose(points.reshape(-1, 2).mean(axis=0), [0.5, 0.0], atol=0.02)


# -- the demonstrator's motion -----------------------------------------------------------------
def test_minimum_jerk_profile_has_the_textbook_values():
    s = np.array([0.0, 0.25, 0.5, 1.0])
    np.testing.assert_allclose(minimum_jerk(s), [0.0, 0.103515625, 0.5, 1.0])
    # zero velocity and acceleration at both ends: 30 s^2 (1 - s)^2 and 60 s (1 - s)(1 - 2 s)
    h = 1e-5
    for end in (0.0, 1.0):
        slope = (minimum_jerk(np.array([end + h])) - minimum_jerk(np.array([end - h]))) / (2 * h)
        assert abs(slope[0]) < 1e-8


def test_minimum_jerk_plan_moves_phase_by_phase_and_rolls_the_hand():
    q = np.array([1.0, 0.0, 0.0, 0.0])  # the hand pointing down
    waypoints = [
        Waypoint("a", 1.0, np.array([0.1, 0.0, 0.0]), 1.0),
        Waypoint("b", 0.5, np.array([0.1, 0.2, 0.0]), 1.0, roll=np.pi / 2),
    ]
    plan = minimum_jerk_plan(waypoints, np.zeros(3), q, speed=2.0, rate=100.0)
    assert [(p.name, p.start, p.end) for p in plan.phases] == [("a", 0, 0.5), ("b", 0.5, 0.75)]
    assert len(plan.times) == 1 + 50 + 25 and plan.times[-1] == pytest.approx(0.75)
    np.testing.assert_allclose(plan.positions[50], [0.1, 0.0, 0.0])
    np.testing.assert_allclose(plan.positions[-1], [0.1, 0.2, 0.0])
    np.testing.assert_allclose(plan.positions[25], [0.05, 0.0, 0.0])  # halfway in time and path
    assert plan.gripper[0] == 0.0 and plan.gripper[50] == 1.0
    np.testing.assert_array_equal(plan.quaternions[:51], np.tile(q, (51, 1)))
    np.testing.assert_allclose(plan.quaternions[-1], rolled(q, np.array([np.pi / 2]))[0])
    assert abs(plan.quaternions[-1] @ q) == pytest.approx(np.cos(np.pi / 4))


def test_moves_resolve_in_their_object_frames():
    task = PickPlace()
    config = task.arrangement([(0.45, 0.15), (0.55, -0.12)])
    home = np.array([0.3, -0.2, 0.5])
    points = {w.name: w for w in task.waypoints(config, home)}
    np.testing.assert_allclose(points["descend_red"].position, [0.45, 0.15, 0.02 + 0.038])
    np.testing.assert_allclose(points["reach_red"].position, [0.45, 0.15, 0.02 + 0.138])
    np.testing.assert_allclose(points["home_1"].position, home)
    release = 0.035 + 0.035 + 0.02 + 0.005 + 0.038
    np.testing.assert_allclose(points["release"].position, [0.55, -0.12, release])
    assert [points[n].gripper for n in ("descend_red", "grasp", "home_1", "release")] == [
        0.0,
        1.0,
        1.0,
        0.0,
    ]
    assert Move("m", 1.0).offset is None  # a move without an offset goes home


def test_task_steps_span_their_phases():
    from demoskill.sim.motion import Phase

    phases = [Phase("a", 0, 1), Phase("b", 1, 2), Phase("c", 2, 4), Phase("d", 4, 5)]
    steps = (("first", ("a", "b")), ("home", ("c",)), ("home", ("d",)), ("never", ("z",)))
    assert task_steps(phases, steps) == [
        {"name": "first", "start": 0, "end": 2},
        {"name": "home", "start": 2, "end": 4},
        {"name": "home", "start": 4, "end": 5},
    ]


# -- the registry ----------------------------------------------------------------------------
def test_every_task_is_found_by_name_and_by_its_scene():
    assert set(TASKS) == {"pick-place", "stack", "whiteboard"}
    for name in TASKS:
        task = get_task(name)
        assert task.name == name
        config = task.novel_configurations()[0]
        scene = task.scene(config)
        assert set(scene.names) == set(task.perceived)
        assert task_for_scene(scene).name == name
        again = task.configuration_from_scene(scene)
        np.testing.assert_allclose(  # the same perceived scene, whatever the reconstruction
            [task.scene(again)[k].position for k in task.perceived],
            [scene[k].position for k in task.perceived],
            atol=1e-12,
        )
    with pytest.raises(SimulationError, match="unknown task 'juggle'"):
        get_task("juggle")
    with pytest.raises(SimulationError, match="no simulated task has the objects cup"):
        task_for_scene(Scene({"cup": [0.5, 0.0, 0.0]}))


# -- a recording is raw, like a real robot's ---------------------------------------------------
def test_the_recording_is_raw_at_the_control_rate_with_its_true_phases(pick_place_recording):
    task, recording = pick_place_recording
    demo = task.demonstration(recording)
    assert demo.channels == CARTESIAN_CHANNELS and demo.joint_names == ARM_JOINTS
    assert demo.rate == pytest.approx(CONTROL_RATE)
    assert demo.times[-1] == pytest.approx(recording.run.commands_end)  # no hold window
    np.testing.assert_allclose(demo.joints[0], HOME_Q, atol=1e-9)
    # the pose is the forward kinematics of the measured joints, row by row (not smoothed)
    from demoskill.robot.panda import PandaKinematics

    k = PandaKinematics()
    for row in (0, 400, len(demo.times) - 1):
        position, quaternion = k.forward(demo.joints[row])
        np.testing.assert_allclose(demo.values[row, :3], position, atol=1e-12)
        assert abs(demo.values[row, 3:7] @ quaternion) == pytest.approx(1.0, abs=1e-12)
    phases = demo.metadata["phases"]
    assert [p["name"] for p in phases] == [m.name for m in task.moves(recording.config)]
    assert [s["name"] for s in demo.metadata["task_steps"]] == [
        "pick_red",
        "home",
        "place_green",
        "home",
    ]
    assert demo.scene == task.scene(recording.config)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pick-place", "stack"])
def test_demonstrator_succeeds_in_100_random_configurations(name):
    task = get_task(name)
    failures = []
    for config in task.random_configurations(100, seed=6):
        try:
            task.record_demonstration(config)
        except SimulationError as exc:
            failures.append(str(exc))
    assert failures == []
