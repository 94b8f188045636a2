"""The whiteboard survey scene: configurations, fiducials, the ink check, the demonstrator."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from demoskill.demo import CARTESIAN_CHANNELS
from demoskill.exceptions import SimulationError
from demoskill.sim import whiteboard as wb
from demoskill.sim.drawing import split_strokes

pytestmark = pytest.mark.sim
TASK = wb.Whiteboard()


def _config():
    return TASK.demonstration_configurations()[0]


def check_drawing(ink, config):
    return wb.check_x(ink, config["box_robot"], wb.BOX_SIZE)


def _stroke(a, b, t0, n=40, dt=0.01) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)[:, None]
    uv = np.asarray(a) + s * (np.asarray(b) - np.asarray(a))
    return np.column_stack([t0 + dt * np.arange(n), uv])


def _x_ink(centre, half=0.018, angle_deg=90.0) -> np.ndarray:
    """Two strokes crossing at the box centre, the second turned ``angle_deg`` from the first."""
    c = np.asarray(centre)
    d1 = np.array([1.0, -1.0]) / np.sqrt(2) * half * np.sqrt(2)
    rot = np.deg2rad(angle_deg)
    r = np.array([[np.cos(rot), -np.sin(rot)], [np.sin(rot), np.cos(rot)]])
    d2 = r @ d1
    return np.vstack([_stroke(c - d1, c + d1, 0.0), _stroke(c - d2, c + d2, 1.0)])


# -- configurations and fiducials ------------------------------------------------------------
def test_protocol_has_three_configurations_twice_and_an_overhead_demo():
    configs = TASK.demonstration_configurations()
    assert [c.name for c in configs] == [*(f"demo{i}" for i in range(1, 7)), "overhead"]
    assert [wb.is_overhead(c) for c in configs] == [False] * 6 + [True]
    robot_boxes = [np.round(wb.board_point(c, c["box_robot"]), 2) for c in configs[:6:2]]
    assert len({tuple(p) for p in robot_boxes}) == 3  # three distinct configurations
    for first, second in zip(configs[0:6:2], configs[1:6:2], strict=True):
        assert second.speed > first.speed
        moved = np.linalg.norm(first["holder"] - second["holder"])
        assert 0.005 < moved < 0.03  # put back roughly, not identically


def test_scene_holds_the_fiducials_one_inch_left_of_each_box():
    config = _config()
    scene = TASK.scene(config)
    assert set(scene.names) == {"holder", "box_male", "box_female", "box_robot"}
    for box in wb.BOX_NAMES:
        fiducial = scene.position(f"box_{box}")
        centre = wb.board_point(config, config[f"box_{box}"])
        uv = (wb.BOARD_R.T @ (fiducial - centre))[:2]
        # left of the box (−u) by half the box plus one inch, at the box's height
        np.testing.assert_allclose(uv, [-(wb.BOX_SIZE / 2 + 0.0254), 0.0], atol=1e-9)
        normal = wb.BOARD_R[:, 2]
        assert normal @ (fiducial - config["board"]) == pytest.approx(0.0005)
        assert abs(scene[f"box_{box}"].orientation @ wb.BOARD_QUAT) == pytest.approx(1.0)
    holder = scene.position("holder")
    assert holder[0] < config["holder"][0] - wb.CUP_INNER  # on the front, facing the robot
    assert holder[1] == pytest.approx(config["holder"][1])
    np.testing.assert_allclose(scene["holder"].orientation, [0, 0, 0, 1], atol=1e-12)


def test_board_rotation_is_a_right_handed_frame_tilted_towards_the_robot():
    r = wb.board_rotation(np.deg2rad(20.0))
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    assert r[2, 2] == pytest.approx(np.cos(np.deg2rad(20.0)))  # normal 20° from vertical
    assert r[0, 2] < 0  # leaning towards the robot (−x)


def test_random_configurations_follow_the_stated_distribution():
    a = TASK.random_configurations(40, seed=3)
    assert a == TASK.random_configurations(40, seed=3)
    assert a != TASK.random_configurations(40, seed=4)
    slots_of_robot = set()
    for c in a:
        for value, (low, high) in zip(c["board"], wb.RANDOM_BOARD, strict=True):
            assert low <= value <= high
        for value, (low, high) in zip(c["holder"], wb.RANDOM_HOLDER, strict=True):
            assert low <= value <= high
        us = sorted(c[box][0] for box in wb.BOX_OBJECTS)
        gap = wb.BOX_SIZE + wb.FIDUCIAL_OFFSET + wb.FIDUCIAL_SIZE / 2
        assert np.all(np.diff(us) >= gap)  # no fiducial overlaps its neighbour box
        slots_of_robot.add(int(np.argmin(np.abs(np.subtract(wb.BOX_SLOTS, c["box_robot"][0])))))
    assert slots_of_robot == {0, 1, 2}


def test_configuration_round_trip_and_bad_input():
    config = _config()
    assert TASK.configuration_from_dict(config.to_dict()) == config
    with pytest.raises(SimulationError, match="missing box_female, box_male"):
        TASK.configuration({"board": (0.5, 0, 0.1), "holder": (0.3, -0.2), "box_robot": (0, 0)})
    with pytest.raises(SimulationError, match="holder must be 2 numbers"):
        TASK.configuration(config.placements | {"holder": (0.3,)})
    with pytest.raises(SimulationError, match="integer >= 0"):
        TASK.random_configurations(-1)
    again = TASK.configuration_from_scene(TASK.scene(config))  # the board centre is not seen
    np.testing.assert_allclose(again["holder"], config["holder"], atol=1e-12)
    for box in wb.BOX_OBJECTS:
        np.testing.assert_allclose(
            wb.board_point(again, again[box]), wb.board_point(config, config[box]), atol=1e-12
        )


# -- the ink check on constructed ink --------------------------------------------------------
def test_an_x_inside_the_robot_box_succeeds():
    config = _config()
    check = check_drawing(_x_ink(config["box_robot"]), config)
    assert check.success and check.reason == "ok"
    assert check.details["long_strokes"] == 2 and check.details["crossing"]
    assert check.details["n_outside"] == 0 and check.details["strokes"] == [[0, 40], [40, 80]]


@pytest.mark.parametrize(
    ("make", "reason"),
    [
        (lambda c: np.zeros((0, 3)), "no ink on the board"),
        (lambda c: _x_ink(c["box_robot"])[:40], "1 long stroke"),
        (lambda c: _x_ink(c["box_robot"], angle_deg=20.0), "do not cross"),
        (lambda c: _x_ink(c["box_female"]), "80 of 80 ink points outside"),
        (lambda c: _x_ink(c["box_robot"] + (0.02, 0.0)), "outside the 'robot' box"),
        (
            lambda c: np.vstack([_x_ink(c["box_robot"]), [[3.0, *(c["box_male"] + 0.01)]]]),
            "1 of 81 ink points outside",
        ),
    ],
)
def test_the_ink_check_rejects(make, reason):
    config = _config()
    check = check_drawing(make(config), config)
    assert not check.success
    assert reason in check.reason


def test_parallel_strokes_are_not_an_x():
    config = _config()
    u, v = config["box_robot"]
    ink = np.vstack(
        [
            _stroke((u - 0.02, v - 0.01), (u + 0.02, v - 0.01), 0),
            _stroke((u - 0.02, v + 0.01), (u + 0.02, v + 0.01), 1),
        ]
    )
    check = check_drawing(ink, config)
    assert check.details["long_strokes"] == 2 and not check.details["crossing"]
    assert not check.success


def test_strokes_split_at_time_gaps_and_jumps():
    ink = np.vstack(
        [_stroke((0, 0), (0.01, 0), 0.0, n=5), _stroke((0.011, 0), (0.02, 0), 0.2, n=5)]
    )
    assert split_strokes(ink) == [(0, 5), (5, 10)]
    jump = np.vstack(
        [_stroke((0, 0), (0.01, 0), 0.0, n=5), _stroke((0.03, 0), (0.04, 0), 0.05, n=5)]
    )
    assert split_strokes(jump) == [(0, 5), (5, 10)]
    assert split_strokes(np.zeros((0, 3))) == []


# -- the scripted demonstrator with physics --------------------------------------------------
def test_model_has_no_welds_and_a_free_marker():
    import mujoco

    model = TASK.model()
    assert model.neq == 0
    assert model.jnt_type[model.joint(wb.MARKER).id] == mujoco.mjtJoint.mjJNT_FREE


def test_demonstrator_draws_an_x_in_the_robot_box_holding_the_marker_by_friction():
    config = _config()
    recording = TASK.record_demonstration(config)
    run = recording.run
    assert run.success, run.check.reason
    assert run.check.details["long_strokes"] == 2 and run.check.details["n_outside"] == 0
    # the marker travelled with the hand from the holder to the board
    assert np.linalg.norm(run.object_positions[wb.MARKER][-1, :2] - config["holder"]) > 0.15
    # the nib's spring was pressed while drawing and stayed within its travel
    nib = TASK.model().joint(wb.NIB).qposadr[0]
    assert 0.002 < run.qpos[:, nib].max() < wb.NIB_TRAVEL
    demo = TASK.demonstration(recording)
    assert demo.channels == CARTESIAN_CHANNELS
    assert demo.rate == pytest.approx(100.0)
    assert demo.metadata["ink_points"] == len(run.sensed) > 50
    assert set(demo.scene.names) == {"holder", "box_male", "box_female", "box_robot"}
    steps = [s["name"] for s in demo.metadata["task_steps"]]
    assert steps == ["reach", "grasp_lift", "draw"]
    gripper = demo.channel("gripper")
    assert gripper[0] == pytest.approx(0.0, abs=1e-6) and gripper[-1] == pytest.approx(1.0)


def test_overhead_demonstrator_lifts_the_marker_without_ink():
    config = TASK.demonstration_configurations()[-1]
    recording = TASK.record_demonstration(config)
    assert len(recording.run.sensed) == 0
    assert recording.run.object_positions[wb.MARKER][-1, 2] > 0.6
    # the hand turned about its own axis while lifting: the end orientation is the home one
    # rolled by OVERHEAD_ROLL (|<q_home, q_end>| = cos(roll / 2))
    q = recording.plan.quaternions
    assert abs(float(q[0] @ q[-1])) == pytest.approx(np.cos(wb.OVERHEAD_ROLL / 2), abs=1e-9)
    from demoskill.robot.panda import PandaKinematics

    _, reached = PandaKinematics().forward(recording.run.joints[-1])
    assert abs(float(reached @ q[-1])) > np.cos(0.05)
    demo = TASK.demonstration(recording)
    assert demo.metadata["task"] == "whiteboard-overhead"
    assert [s["name"] for s in demo.metadata["task_steps"]] == ["reach", "grasp_lift", "overhead"]


@pytest.mark.slow
def test_demonstrator_succeeds_in_every_configuration():
    configs = [
        *TASK.demonstration_configurations(),
        *TASK.novel_configurations(),
        *TASK.random_configurations(30, seed=0),
    ]
    failures = []
    for config in configs:
        try:
            TASK.record_demonstration(config)
        except SimulationError as exc:
            failures.append(str(exc))
    assert failures == []
