"""The simulated Panda recorded as a real robot is (ROS 1 and ROS 2 bags of shuffled joint
states, a gripper controller state, a world model of AR markers by id and visibility, split
into parts), read back through the robot's own model file: the same demonstration as the
simulator's in-memory recording; and (slow) the user's commands end to end with physics."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("pinocchio")

from demoskill.exceptions import SimulationError
from demoskill.experiments.robot_bags import (
    EE,
    FORMATS,
    MARKER_IDS,
    recording_arrays,
    run_robot_bags,
    trajectory_for_sim,
    write_mapping,
    write_panda_model,
    write_recording_bags,
)
from demoskill.io import load_demonstrations, load_joint_trajectory
from demoskill.preprocess import cartesian_from_joints, preprocess_paper
from demoskill.robot import RobotModel
from demoskill.robot.panda import PandaKinematics
from demoskill.robot.panda_model import ARM_JOINTS, HOME_Q
from demoskill.robot.trajectory import JointTrajectory

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def recorded():
    """The scripted demonstrator's first demonstration, with physics (about 10 s)."""
    from demoskill.sim.pickplace import PickPlace

    task = PickPlace()
    recording = task.record_demonstration(task.demonstration_configurations()[0])
    return task, recording, task.demonstration(recording)


def test_the_written_model_is_the_simulated_arm(tmp_path):
    import mujoco

    path = write_panda_model(tmp_path)
    model = RobotModel(path, ee=EE)
    assert model.joint_names == ARM_JOINTS
    np.testing.assert_array_equal(model.home, HOME_Q)  # the home keyframe: the IK's posture
    reference = PandaKinematics()
    rng = np.random.default_rng(3)
    low, high = reference.joint_limits
    for q in rng.uniform(low, high, size=(20, 7)):
        (p, o), (p_ref, o_ref) = model.forward(q), reference.forward(q)
        np.testing.assert_allclose(p, p_ref, atol=1e-12)
        assert abs(abs(np.dot(o, o_ref)) - 1) < 1e-12
    # the file is complete on its own: MuJoCo compiles it with the meshes written beside it
    assert mujoco.MjModel.from_xml_path(str(path)).nmesh > 0


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_bags_read_back_as_the_in_memory_recording(recorded, tmp_path, fmt):
    """Through the mapping, --join and the MJCF (what ``demoskill learn --robot`` reads): the
    poses of the recorded joints row by row, the gripper command, the scene at the start from
    the first visible marker poses, and the same 10 Hz rows after preprocessing."""
    task, recording, memory = recorded
    ros2 = FORMATS[fmt]
    arrays = recording_arrays(task, recording)
    # the red marker is hidden (flagged, zero pose) while the hand is over it and carries it,
    # seen at the start and at the end; the green marker is missing from the first messages
    t, hidden = arrays["times"], ~arrays["object_visible"][:, 0]
    (carry,) = [p for p in memory.metadata["phases"] if p["name"] == "home_1"]
    assert np.all(hidden[(t >= carry["start"]) & (t <= carry["end"])])
    assert not hidden[0] and not hidden[-1]
    assert np.all(arrays["object_positions"][hidden, 0] == 0)
    assert not arrays["object_present"][0, 1] and arrays["object_present"][-1, 1]
    name = "demo1" + ("" if ros2 else ".bag")
    bags = write_recording_bags(arrays, tmp_path / "parts" / name, ros2, parts=3, seed=5)
    assert len(bags) == 3
    mapping = write_mapping(tmp_path, ros2)
    robot = RobotModel(write_panda_model(tmp_path / "robot"), ee=EE)
    (raw,) = load_demonstrations(tmp_path / "parts", mapping=mapping, join=True)
    assert raw.name == "demo1" and len(raw.joint_names) == 9
    demo = cartesian_from_joints(raw, robot)
    rows = np.round(demo.times * 100).astype(int)
    assert demo.n_steps >= memory.n_steps - 6  # a sample or two between parts not recorded
    np.testing.assert_allclose(demo.times, memory.times[rows], atol=1e-9)
    np.testing.assert_allclose(demo.values[:, :3], memory.values[rows, :3], atol=1e-9)
    dots = np.abs(np.sum(demo.values[:, 3:7] * memory.values[rows, 3:7], axis=1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-9)
    # the 50 Hz controller state at 100 Hz: exact on its own stamps, interpolated between
    np.testing.assert_allclose(demo.channel("gripper"), memory.channel("gripper")[rows], atol=2e-3)
    assert demo.scene.names == memory.scene.names
    for obj in memory.scene.names:  # the green block settles by 0.1 mm before it is seen
        np.testing.assert_allclose(demo.scene.position(obj), memory.scene.position(obj), atol=5e-4)
    # what learn segments: the same 10 Hz rows (the bags end up to 40 ms earlier: the last
    # joint states after the last 50 Hz gripper state are outside the common time base)
    (learned,), (reference,) = preprocess_paper([demo]), preprocess_paper([memory])
    assert reference.n_steps - 1 <= learned.n_steps <= reference.n_steps
    n = learned.n_steps
    np.testing.assert_allclose(learned.times, reference.times[:n], atol=1e-9)
    np.testing.assert_allclose(learned.values[:, :3], reference.values[:n, :3], atol=1e-3)
    np.testing.assert_allclose(learned.channel("gripper"), reference.channel("gripper")[:n],
                               atol=2e-3)  # fmt: skip


def test_plan_joints_are_taken_by_name():
    rng = np.random.default_rng(0)
    order = [6, 2, 0, 5, 1, 3, 4]
    positions = rng.normal(size=(5, 7))
    trajectory = JointTrajectory(
        times=np.arange(5) / 100,
        positions=positions[:, order],
        gripper=np.linspace(0, 1, 5),
        velocities=2 * positions[:, order],
        joint_names=tuple(ARM_JOINTS[i] for i in order),
    )
    sim = trajectory_for_sim(trajectory)
    assert sim.joint_names == ARM_JOINTS
    np.testing.assert_array_equal(sim.positions, positions)
    np.testing.assert_array_equal(sim.velocities, 2 * positions)
    short = JointTrajectory(
        trajectory.times,
        positions[:, :6],
        trajectory.gripper,
        positions[:, :6],
        ARM_JOINTS[:6],
    )
    with pytest.raises(SimulationError, match=r"lacks the arm joint\(s\) robot:panda0_joint7"):
        trajectory_for_sim(short)


@pytest.mark.slow
def test_the_users_commands_end_to_end(tmp_path):
    """3 random scenes: the learn and replay commands through the CLI, the plan bags executed
    with physics. ROS 1 and ROS 2 bags hold the same numbers, so they learn the same task and
    give the same joint commands; the red block ends on the green one in most scenes."""
    results = run_robot_bags(tmp_path, scenes=3, chains=2, iters=200, jobs=2, progress=False)
    ros1, ros2 = results["formats"]["ros1"], results["formats"]["ros2"]
    for r in (ros1, ros2):
        assert r["trials"] == 3 and r["successes"] >= 2
        assert r["commands"]["learn"].startswith(
            "demoskill learn parts/ --mapping mapping.yaml --join --robot ../robot/panda.xml "
            "--ee end_effector --library library"
        )
    assert [t["success"] for t in ros1["records"]] == [t["success"] for t in ros2["records"]]
    for record in ros1["records"]:
        a = load_joint_trajectory(tmp_path / "ros1" / "plans" / f"{record['scene']}.bag")
        b = load_joint_trajectory(tmp_path / "ros2" / "plans" / record["scene"])
        np.testing.assert_array_equal(a.positions, b.positions)
        np.testing.assert_array_equal(a.gripper, b.gripper)
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["formats"]["ros1"]["successes"] == ros1["successes"]
    assert saved["robot"]["marker_ids"] == MARKER_IDS
    assert ros1["commands"]["replay"] in (tmp_path / "commands.sh").read_text()
