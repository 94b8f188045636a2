"""RobotModel on the URDFs robots come with (UR5, PR2, Panda) and the Panda MJCF: forward
kinematics against MuJoCo's own reading of the same file, IK round trips over random reachable
poses (position and angle error, joint limits, continuous joints), and the errors."""

from __future__ import annotations

import numpy as np
import pytest
from robotfiles import (
    PANDA,
    PR2,
    UR5,
    mujoco_from_urdf,
    mujoco_pose,
    panda_mjcf,
    robot_file,
    tiny_urdf,
)
from scipy.spatial.transform import Rotation

pytest.importorskip("pinocchio")

from demoskill.exceptions import KinematicsError
from demoskill.robot.kinematics import Kinematics
from demoskill.robot.model import RobotModel

#: (file, end effector, base) of the arms under test.
ARMS = {
    "ur5": (UR5, "tool0", None),
    "pr2_left": (PR2, "l_gripper_tool_frame", "torso_lift_link"),
    "panda": (PANDA, "panda_hand", None),
}


@pytest.fixture(scope="module", params=sorted(ARMS))
def arm(request: pytest.FixtureRequest) -> RobotModel:
    relative, ee, base = ARMS[request.param]
    return RobotModel(robot_file(relative), ee=ee, base=base)


def _random_q(robot: RobotModel, rng: np.random.Generator, n: int) -> np.ndarray:
    lower, upper = robot.joint_limits
    lower = np.where(np.isfinite(lower), lower, -3 * np.pi)  # continuous: several turns
    upper = np.where(np.isfinite(upper), upper, 3 * np.pi)
    return rng.uniform(lower, upper, size=(n, robot.n_joints))


def _angle(q1: np.ndarray, q2: np.ndarray) -> float:
    return float(2 * np.arccos(min(1.0, abs(float(np.dot(q1, q2))))))


def test_chain_joints_and_limits():
    ur5 = RobotModel(robot_file(UR5), ee="tool0")
    assert isinstance(ur5, Kinematics)
    assert ur5.base == "world"
    assert ur5.joint_names == (
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
        "wrist_1_joint",
        "wrist_2_joint",
        "wrist_3_joint",
    )
    np.testing.assert_allclose(ur5.velocity_limits, [3.15, 3.15, 3.15, 3.2, 3.2, 3.2])
    assert not ur5.continuous.any()
    pr2 = RobotModel(robot_file(PR2), ee="l_gripper_tool_frame", base="torso_lift_link")
    assert pr2.n_joints == 7 and pr2.joint_names[0] == "l_shoulder_pan_joint"
    assert [n for n, c in zip(pr2.joint_names, pr2.continuous, strict=True) if c] == [
        "l_forearm_roll_joint",
        "l_wrist_roll_joint",
    ]
    lower, upper = pr2.joint_limits
    assert np.all(np.isinf(lower[pr2.continuous])) and np.all(np.isinf(upper[pr2.continuous]))
    assert np.all(np.isfinite(lower[~pr2.continuous]))
    # from the robot's root the torso lift is on the chain; holding it removes it again
    whole = RobotModel(robot_file(PR2), ee="l_gripper_tool_frame")
    assert whole.base == "base_footprint" and whole.joint_names[0] == "torso_lift_joint"
    held = RobotModel(robot_file(PR2), ee="l_gripper_tool_frame", fixed={"torso_lift_joint": 0.1})
    assert held.joint_names == pr2.joint_names and held.held == {"torso_lift_joint": 0.1}


def test_fk_agrees_with_mujoco_reading_the_same_urdf(arm, rng):
    """MuJoCo's URDF importer and FK are an independent implementation of the same file."""
    _, ee, base = ARMS[next(k for k, v in ARMS.items() if v[1] == arm.ee)]
    model = mujoco_from_urdf(arm.path)
    for q in _random_q(arm, rng, 20):
        position, quaternion = arm.forward(q)
        expected_p, expected_r = mujoco_pose(model, list(arm.joint_names), q, ee, base)
        np.testing.assert_allclose(position, expected_p, atol=1e-9)
        np.testing.assert_allclose(
            Rotation.from_quat(quaternion).as_matrix(), expected_r, atol=1e-9
        )


def test_base_frame_is_the_torso_for_the_pr2(rng):
    """Poses in torso_lift_link are the root-frame poses seen from the torso."""
    in_torso = RobotModel(robot_file(PR2), ee="l_gripper_tool_frame", base="torso_lift_link")
    lift = 0.2
    in_root = RobotModel(
        robot_file(PR2), ee="l_gripper_tool_frame", fixed={"torso_lift_joint": lift}
    )
    torso = RobotModel(robot_file(PR2), ee="torso_lift_link")  # the torso's pose in the root
    torso_p, torso_q = torso.forward(np.array([lift]))
    turn = Rotation.from_quat(torso_q)
    for q in _random_q(in_torso, rng, 5):
        p_torso, q_torso = in_torso.forward(q)
        p_root, q_root = in_root.forward(q)
        np.testing.assert_allclose(turn.apply(p_torso) + torso_p, p_root, atol=1e-12)
        np.testing.assert_allclose(
            (turn * Rotation.from_quat(q_torso)).as_matrix(),
            Rotation.from_quat(q_root).as_matrix(),
            atol=1e-12,
        )


def test_panda_urdf_matches_published_dh_parameters(rng):
    """Franka's modified DH table (a, d, alpha), flange 0.107 m beyond link 7, hand -45° about z."""
    a = (0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088)
    d = (0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0)
    alpha = (0.0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2)

    def craig(a_, d_, alpha_, theta):
        ca, sa, ct, st = np.cos(alpha_), np.sin(alpha_), np.cos(theta), np.sin(theta)
        return np.array(
            [
                [ct, -st, 0, a_],
                [st * ca, ct * ca, -sa, -d_ * sa],
                [st * sa, ct * sa, ca, d_ * ca],
                [0, 0, 0, 1],
            ]
        )

    panda = RobotModel(robot_file(PANDA), ee="panda_link8")
    for q in _random_q(panda, rng, 10):
        transform = np.eye(4)
        for i in range(7):
            transform = transform @ craig(a[i], d[i], alpha[i], q[i])
        transform = transform @ craig(0.0, 0.107, 0.0, 0.0)
        position, quaternion = panda.forward(q)
        np.testing.assert_allclose(position, transform[:3, 3], atol=1e-9)
        np.testing.assert_allclose(
            Rotation.from_quat(quaternion).as_matrix(), transform[:3, :3], atol=1e-9
        )


@pytest.mark.sim
def test_panda_mjcf_fk_agrees_with_mujoco(tmp_path, rng):
    mujoco = pytest.importorskip("mujoco")
    path = panda_mjcf(tmp_path)
    panda = RobotModel(path, ee="end_effector")
    assert panda.base == "world" and panda.n_joints == 7
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    site = model.site("end_effector").id
    for q in _random_q(panda, rng, 20):
        data.qpos[:7] = q
        mujoco.mj_kinematics(model, data)
        position, quaternion = panda.forward(q)
        np.testing.assert_allclose(position, data.site_xpos[site], atol=1e-9)
        np.testing.assert_allclose(
            Rotation.from_quat(quaternion).as_matrix(),
            data.site_xmat[site].reshape(3, 3),
            atol=1e-9,
        )
    # an MJCF made of <include>s (which pinocchio's parser does not follow) is flattened first
    included = RobotModel(panda_mjcf(tmp_path, include=True), ee="end_effector")
    q = _random_q(panda, rng, 1)[0]
    np.testing.assert_allclose(included.forward(q)[0], panda.forward(q)[0], atol=1e-12)
    # a keyframe named home is the home (the fingers' entries belong to locked joints)
    home = [0.1, 0.2, 0.3, -1.0, 0.5, 1.0, 0.7]
    keyed = path.read_text().replace(
        "</mujoco>",
        f'<keyframe><key name="home" qpos="{" ".join(map(str, home))} 0.01 0.02"/></keyframe>'
        "</mujoco>",
    )
    (tmp_path / "keyed.xml").write_text(keyed)
    np.testing.assert_allclose(RobotModel(tmp_path / "keyed.xml", ee="end_effector").home, home)
    assert panda.home[3] == pytest.approx((-3.0718 - 0.4) / 2)  # else the middle of the limits


def test_ik_round_trip_on_random_reachable_poses(arm, rng):
    """From the home pose, IK reaches FK(q) of random q within the limits: every pose to
    1 mm and 0.01 rad, most to the polish tolerance (10 µm, 1e-4 rad)."""
    lower, upper = arm.joint_limits
    position_errors, angle_errors = [], []
    for q in _random_q(arm, rng, 25):
        position, quaternion = arm.forward(q)
        solution = arm.inverse(position, quaternion)
        assert np.all(solution >= lower) and np.all(solution <= upper)
        reached_p, reached_q = arm.forward(solution)
        position_errors.append(np.linalg.norm(reached_p - position))
        angle_errors.append(_angle(reached_q, quaternion))
    assert max(position_errors) <= 1e-3 and max(angle_errors) <= 1e-2
    assert np.median(position_errors) <= 2e-5 and np.median(angle_errors) <= 2e-4


def test_continuous_joints_stay_near_the_start_and_unwrap():
    pr2 = RobotModel(robot_file(PR2), ee="l_gripper_tool_frame", base="torso_lift_link")
    q = pr2.home + 0.3
    position, quaternion = pr2.forward(q)
    turns = np.where(pr2.continuous, 4 * np.pi, 0.0)
    # two whole turns on the continuous joints is the same pose: IK stays there
    start = q + turns
    np.testing.assert_allclose(pr2.forward(start)[0], position, atol=1e-12)
    solution = pr2.inverse(position, quaternion, start)
    np.testing.assert_allclose(solution, start, atol=1e-6)
    # a recorded wrist roll that wraps at ±π becomes continuous, the other joints unchanged
    t = np.linspace(0.0, 1.0, 50)
    rows = np.tile(pr2.home, (50, 1))
    rows[:, pr2.continuous] = np.angle(np.exp(1j * (6.0 * t)))[:, None]
    unwrapped = pr2.unwrap(rows)
    np.testing.assert_allclose(unwrapped[:, pr2.continuous], np.column_stack([6.0 * t] * 2))
    np.testing.assert_array_equal(unwrapped[:, ~pr2.continuous], rows[:, ~pr2.continuous])


def test_for_recording_holds_the_joints_a_recording_lacks():
    pr2 = RobotModel(robot_file(PR2), ee="l_gripper_tool_frame")
    recorded = pr2.joint_names[1:]  # no torso lift
    model = pr2.for_recording(recorded)
    assert model.joint_names == recorded and model.held == {"torso_lift_joint": 0.0}
    q = model.home
    np.testing.assert_allclose(model.forward(q)[0], pr2.forward(np.r_[0.0, q])[0], atol=1e-12)
    assert pr2.for_recording(pr2.joint_names) is pr2
    with pytest.raises(KinematicsError, match="none of the joints that move"):
        pr2.for_recording(["r_shoulder_pan_joint"])


def test_unreachable_pose_names_the_residual():
    ur5 = RobotModel(robot_file(UR5), ee="tool0", ik_restarts=2)
    with pytest.raises(
        KinematicsError, match=r"tool0: pose position \[3\.0, 0\.0, 0\.5\].*not reached"
    ):
        ur5.inverse(np.array([3.0, 0.0, 0.5]), np.array([0.0, 0.0, 0.0, 1.0]))
    result = ur5.solve(np.array([3.0, 0.0, 0.5]), np.array([0.0, 0.0, 0.0, 1.0]))
    assert not result.converged and result.position_error > 1.0


def test_tiny_urdf_continuous_joint_and_fixed_tool(tmp_path):
    robot = RobotModel(tiny_urdf(tmp_path), ee="tool", fixed={"camera_joint": 0.5})
    assert robot.joint_names == ("shoulder", "elbow", "wrist")
    np.testing.assert_array_equal(robot.continuous, [False, False, True])
    np.testing.assert_allclose(robot.velocity_limits, [1.5, 2.0, 3.0])
    np.testing.assert_allclose(robot.home, [0.0, -1.0, 0.0])  # middle of the limits; 0 if none
    position, _ = robot.forward(np.zeros(3))
    np.testing.assert_allclose(position, [0.8, 0.0, 0.35], atol=1e-12)
    # poses seen from the camera, which the arm's joints do not move
    seen = RobotModel(tiny_urdf(tmp_path), ee="tool", base="camera")
    np.testing.assert_allclose(seen.forward(np.zeros(3))[0], [0.8, 0.0, -0.65], atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"ee": "tol"}, r"no link or frame 'tol' for the end effector \(ee\); did you mean 'tool'"),
        ({"ee": "tool", "base": "basse"}, "no link or frame 'basse' for the base; did you mean"),
        ({"ee": "tool", "fixed": {"elbw": 0.0}}, "fixed joint 'elbw' is not in the model; did you"),
        (
            {"ee": "tool", "fixed": {"elbow": 1.0}},
            r"fixed joint elbow=1.0 is outside its limits \[-2.5, 0.5\]",
        ),
        ({"ee": "tool", "fixed": {"elbow": "x"}}, "fixed joint 'elbow': 'x' is not a number"),
        ({"ee": "base"}, "no joint moves base relative to base"),
        ({"ee": "tool", "home": [0.0, 1.0, 0.0]}, r"home: joint elbow = 1 is outside its limits"),
    ],
)
def test_model_errors_name_the_fix(tmp_path, kwargs, message):
    with pytest.raises(KinematicsError, match=message):
        RobotModel(tiny_urdf(tmp_path), **kwargs)


def test_file_errors(tmp_path):
    with pytest.raises(KinematicsError, match="no such robot model file"):
        RobotModel(tmp_path / "missing.urdf", ee="tool")
    with pytest.raises(KinematicsError, match=r"unknown robot model format '\.sdf'"):
        RobotModel(tmp_path / "robot.sdf", ee="tool")
    (tmp_path / "bad.urdf").write_text("<robot name='x'><link name='a'/><joint")
    with pytest.raises(KinematicsError, match=r"bad\.urdf: not a readable URDF model"):
        RobotModel(tmp_path / "bad.urdf", ee="a")
    floating = tiny_urdf(tmp_path, camera_type="floating")
    with pytest.raises(KinematicsError, match="joint 'camera_joint' between base and camera is a"):
        RobotModel(floating, ee="camera")
