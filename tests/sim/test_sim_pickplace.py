"""Pick and place in MuJoCo: configurations, scripted demonstrator, execution, success check."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

pytest.importorskip("mujoco")

from demoskill.demo import CARTESIAN_CHANNELS
from demoskill.exceptions import SimulationError
from demoskill.sim import pickplace as pp
from demoskill.sim.scene import (
    GREEN_BLOCK,
    GREEN_SIZE,
    HOME_Q,
    RED_BLOCK,
    RED_SIZE,
    TABLE_REGION,
)

pytestmark = pytest.mark.sim


# -- configurations ------------------------------------------------------------------------
def test_paper_protocol_configurations():
    demos = pp.demonstration_configurations()
    novel = pp.novel_configurations()
    assert len(demos) == 5 and len(novel) == 5
    assert (demos[4].red, demos[4].green) == (demos[0].red, demos[0].green)
    assert demos[4].speed > demos[0].speed == 1.0
    layouts = {(c.red, c.green) for c in demos}
    assert len(layouts) == 4
    assert not layouts & {(c.red, c.green) for c in novel}
    for config in demos + novel:
        assert np.linalg.norm(np.subtract(config.red, config.green)) >= pp.MIN_SEPARATION


def test_random_configurations_follow_the_stated_distribution():
    configs = pp.random_configurations(300, seed=7)
    assert configs == pp.random_configurations(300, seed=7)
    assert configs != pp.random_configurations(300, seed=8)
    points = np.array([c.red for c in configs] + [c.green for c in configs])
    (x0, x1), (y0, y1) = TABLE_REGION
    assert np.all((points[:, 0] >= x0) & (points[:, 0] <= x1))
    assert np.all((points[:, 1] >= y0) & (points[:, 1] <= y1))
    separation = [np.linalg.norm(np.subtract(c.red, c.green)) for c in configs]
    assert min(separation) >= pp.MIN_SEPARATION
    # Uniform over the rectangle: the means sit near its centre (600 draws, se ~ 4 mm).
    np.testing.assert_allclose(points.mean(axis=0), [(x0 + x1) / 2, (y0 + y1) / 2], atol=0.02)


def test_configuration_round_trip_and_errors(tmp_path):
    configs = pp.random_configurations(3, seed=1) + pp.demonstration_configurations()
    path = tmp_path / "configs.json"
    pp.save_configurations(configs, path)
    assert pp.load_configurations(path) == configs
    scene = configs[0].scene()
    np.testing.assert_allclose(scene.position(RED_BLOCK), [*configs[0].red, RED_SIZE / 2])
    np.testing.assert_allclose(scene.position(GREEN_BLOCK), [*configs[0].green, GREEN_SIZE / 2])
    assert pp.PickPlaceConfig.from_scene(scene, name=configs[0].name) == configs[0]
    with pytest.raises(SimulationError, match="green_block"):
        pp.PickPlaceConfig.from_scene(scene.__class__({RED_BLOCK: [0.5, 0.0, 0.02]}))
    with pytest.raises(SimulationError, match="red"):
        pp.PickPlaceConfig.from_dict({"green": [0.5, 0.0]})
    with pytest.raises(SimulationError, match="speed"):
        pp.PickPlaceConfig((0.5, 0.1), (0.5, -0.1), speed=0.0)
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(SimulationError, match=r"bad\.json"):
        pp.load_configurations(tmp_path / "bad.json")
    with pytest.raises(SimulationError, match=r"unknown key.*'blue'"):
        pp.PickPlaceConfig.from_dict({"red": [0.5, 0.1], "green": [0.4, 0.0], "blue": [0, 0]})
    with pytest.raises(SimulationError, match="must be a JSON object"):
        pp.PickPlaceConfig.from_dict([0.5, 0.1])
    with pytest.raises(SimulationError, match=r"red must be \(x, y\)"):
        pp.PickPlaceConfig("ab", (0.5, -0.1))
    with pytest.raises(SimulationError, match="speed must be > 0"):
        pp.PickPlaceConfig((0.5, 0.1), (0.5, -0.1), speed="fast")
    assert pp.PickPlaceConfig((0.5, 0.1), (0.5, -0.1), speed=np.int64(2)).speed == 2.0
    (tmp_path / "third.json").write_text(
        json.dumps({"configurations": [c.to_dict() for c in configs[:2]] + [{"red": "ab"}]})
    )
    with pytest.raises(SimulationError, match=r"third\.json: configurations\[2\]: "):
        pp.load_configurations(tmp_path / "third.json")


# -- the scripted plan -----------------------------------------------------------------------
@pytest.mark.parametrize("speed", [1.0, 1.5])
def test_scripted_plan_phases(speed):
    config = pp.PickPlaceConfig((0.45, 0.15), (0.55, -0.12), speed)
    plan = pp.scripted_plan(config)
    names = [p.name for p in plan.phases]
    assert names == [name for name, _ in pp.PHASES]
    durations = [p.end - p.start for p in plan.phases]
    np.testing.assert_allclose(durations, [d / speed for _, d in pp.PHASES])
    assert plan.phases[0].start == 0.0
    for before, after in zip(plan.phases, plan.phases[1:], strict=False):
        assert after.start == before.end  # no pauses between phases
    assert plan.times[-1] == pytest.approx(plan.phases[-1].end)
    np.testing.assert_allclose(plan.positions[0], plan.positions[-1], atol=1e-12)  # home
    # Continuous path: no step larger than the fastest phase could make in one sample.
    assert np.max(np.linalg.norm(np.diff(plan.positions, axis=0), axis=1)) < 0.01 * speed
    grasp = next(p for p in plan.phases if p.name == "grasp")
    release = next(p for p in plan.phases if p.name == "release")
    closed = plan.gripper[np.searchsorted(plan.times, grasp.end)]
    assert closed == pytest.approx(1.0)
    assert plan.gripper[np.searchsorted(plan.times, release.end)] == pytest.approx(0.0)
    assert np.all(plan.gripper[plan.times <= grasp.start] == 0.0)
    # The grasp pose is above the red block's centre.
    at_grasp = plan.positions[np.searchsorted(plan.times, grasp.start)]
    np.testing.assert_allclose(at_grasp, [*config.red, RED_SIZE / 2 + pp.GRASP_OFFSET], atol=1e-9)


# -- success check on constructed runs ---------------------------------------------------------
def _constructed_run(red_offset, drift=0.0):
    times = np.linspace(0.0, 2.0, 201)
    joints = np.tile(HOME_Q, (len(times), 1))
    green = np.tile([0.5, 0.0, GREEN_SIZE / 2], (len(times), 1))
    red = green + np.asarray(red_offset)
    red[:, 0] += drift * times / times[-1]
    identity = np.tile([0.0, 0.0, 0.0, 1.0], (len(times), 1))
    positions = {RED_BLOCK: red, GREEN_BLOCK: green}
    quaternions = {RED_BLOCK: identity, GREEN_BLOCK: identity}
    return pp.check_success(times, joints, positions, quaternions, commands_end=1.0)


ON_TOP = (GREEN_SIZE + RED_SIZE) / 2


@pytest.mark.parametrize(
    ("offset", "drift", "success", "reason"),
    [
        ((0.0, 0.0, ON_TOP), 0.0, True, "ok"),
        ((0.03, -0.03, ON_TOP), 0.0, True, "ok"),  # near the edge, still inside
        ((0.04, 0.0, ON_TOP), 0.0, False, "footprint"),
        ((0.0, 0.0, ON_TOP + 0.02), 0.0, False, "top face"),  # hovering (still held)
        ((0.2, 0.0, RED_SIZE / 2 - GREEN_SIZE / 2), 0.0, False, "footprint"),  # on the table
        ((0.0, 0.0, ON_TOP), 0.02, False, "moved"),  # sliding off
    ],
)
def test_check_success_on_constructed_states(offset, drift, success, reason):
    check = _constructed_run(offset, drift)
    assert check.success is success
    assert reason in check.reason
    assert check.home_error < 1e-9


# -- physics -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def recording():
    return pp.record_demonstration(pp.demonstration_configurations()[0])


def test_recorded_demonstration(recording):
    demo = pp.demonstration_from_recording(recording)
    assert demo.channels == CARTESIAN_CHANNELS
    assert demo.rate == pytest.approx(10.0)
    assert demo.duration == pytest.approx(sum(d for _, d in pp.PHASES), abs=0.1)
    assert demo.joints.shape == (demo.n_steps, 7)
    config = recording.config
    np.testing.assert_allclose(
        demo.scene.position(RED_BLOCK), [*config.red, RED_SIZE / 2], atol=2e-3
    )
    np.testing.assert_allclose(
        demo.scene.position(GREEN_BLOCK), [*config.green, GREEN_SIZE / 2], atol=2e-3
    )
    boundaries = demo.metadata["phase_boundaries"]
    assert len(boundaries) == 9 and np.all(np.diff(boundaries) > 0)
    assert [p["name"] for p in demo.metadata["phases"]] == [n for n, _ in pp.PHASES]
    paper = demo.metadata["paper_boundaries"]
    np.testing.assert_allclose(paper, [boundaries[i] for i in (0, 3, 4, 8)])
    assert [s["name"] for s in demo.metadata["paper_segments"]] == [
        "reach_red",
        "pick",
        "home",
        "place",
        "home",
    ]
    # The hand reaches down to the red block during the grasp, and is home at both ends.
    grasp = demo.metadata["phases"][2]
    during = (demo.times >= grasp["start"]) & (demo.times <= grasp["end"])
    xyz = demo.select(["x", "y", "z"])
    np.testing.assert_allclose(xyz[during][:, :2].mean(axis=0), config.red, atol=0.01)
    np.testing.assert_allclose(xyz[0], xyz[-1], atol=0.01)
    gripper = demo.channel("gripper")
    assert gripper[0] == 0.0 and gripper.max() == pytest.approx(1.0) and gripper[-1] < 0.05
    # The recording is the physics: the block was lifted by friction, then put on green.
    red_z = recording.execution.object_positions[RED_BLOCK][:, 2]
    assert red_z.max() > RED_SIZE / 2 + 0.08


def test_executing_the_demonstrators_trajectory_succeeds(recording):
    result = pp.execute(recording.trajectory, recording.config)
    assert result.success, result.check.reason
    assert result.times[-1] == pytest.approx(
        recording.trajectory.times[-1] + pp.HOLD_TIME, abs=0.02
    )
    # Deterministic physics: the same commands give the same run.
    np.testing.assert_allclose(result.joints, recording.execution.joints, atol=1e-9)


def test_render_execution_frame_shows_the_block_lifted(recording):
    from demoskill.sim.render import render_execution_frame

    def red_rows(t):
        image = render_execution_frame(recording.execution, t, "front", width=320, height=240)
        r, g, b = (image[..., i].astype(int) for i in range(3))
        rows = np.nonzero((r > g + 60) & (r > b + 60))[0]
        assert image.shape == (240, 320, 3) and len(rows) > 3
        return rows.mean()

    lift = next(p for p in recording.plan.phases if p.name == "lift_red")
    assert red_rows(lift.end) < red_rows(0.0) - 5  # higher in the image once lifted


def test_execution_without_closing_the_gripper_fails(recording):
    open_hand = dataclasses.replace(
        recording.trajectory, gripper=np.zeros(recording.trajectory.n_steps)
    )
    result = pp.execute(open_hand, recording.config)
    assert not result.success
    np.testing.assert_allclose(
        result.object_positions[RED_BLOCK][-1][:2], recording.config.red, atol=0.02
    )


def test_execution_must_start_at_home(recording):
    trajectory = recording.trajectory
    shifted = dataclasses.replace(trajectory, positions=trajectory.positions + 0.3)
    with pytest.raises(SimulationError, match="home"):
        pp.execute(shifted, recording.config)


def test_demonstrator_succeeds_in_5_random_configurations():
    for config in pp.random_configurations(5, seed=2012):
        recording = pp.record_demonstration(config)  # raises if the task fails
        assert recording.execution.success
        final = recording.execution.check.offset
        assert np.all(np.abs(final[:2]) < 0.01)  # placed near the centre of the green top


@pytest.mark.slow
def test_demonstrator_succeeds_in_100_random_configurations():
    failures = []
    for config in pp.random_configurations(100, seed=6):
        try:
            pp.record_demonstration(config)
        except SimulationError as exc:
            failures.append(str(exc))
    assert failures == []


def test_demonstrator_succeeds_at_the_faster_speed():
    demo = pp.scripted_demonstration(pp.demonstration_configurations()[4])
    assert demo.metadata["speed"] == 1.5
    assert demo.duration == pytest.approx(sum(d for _, d in pp.PHASES) / 1.5, abs=0.1)
