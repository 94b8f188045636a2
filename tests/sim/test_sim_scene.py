"""The shared scene: the robot included from robot/, the table, the servos, rendering."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

import mujoco

from demoskill.exceptions import SimulationError
from demoskill.robot import panda_model
from demoskill.robot.panda import PandaKinematics
from demoskill.robot.panda_model import RobotIndex
from demoskill.rotations import quaternion_from_rotation_matrix
from demoskill.sim.blocks import GREEN, RED
from demoskill.sim.pickplace import PickPlace
from demoskill.sim.scene import TIMESTEP

pytestmark = pytest.mark.sim
TASK = PickPlace()


def test_missing_sim_extra_is_a_clear_error(monkeypatch):
    panda_model.panda_asset_dir.cache_clear()
    monkeypatch.setattr(panda_model.importlib.util, "find_spec", lambda name: None)
    try:
        with pytest.raises(SimulationError, match=r"demoskill\[sim\]"):
            panda_model.panda_asset_dir()
    finally:
        monkeypatch.undo()
        panda_model.panda_asset_dir.cache_clear()


def test_model_contents():
    model = TASK.model()
    assert model.opt.timestep == TIMESTEP
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    index = RobotIndex.of(model)
    assert len(index.arm_qpos) == 7 and len(index.finger_ctrl) == 2
    for name in ("panda0_link1", "panda0_link7", "panda0_leftfinger"):
        assert model.body_gravcomp[model.body(name).id] == 1.0
    np.testing.assert_allclose(model.dof_damping[index.arm_dof], panda_model.ARM_DAMPING)
    assert model.geom_type[model.geom("red_block").id] == mujoco.mjtGeom.mjGEOM_BOX
    np.testing.assert_allclose(model.geom("red_block").size, RED.size / 2)
    np.testing.assert_allclose(model.geom("green_block").size, GREEN.size / 2)
    assert {model.camera(i).name for i in range(model.ncam)} == set(TASK.cameras)
    assert set(TASK.free_bodies()) == {"red_block", "green_block"}


def test_the_robot_alone_is_the_same_arm():
    robot = panda_model.compile_with_panda(panda_model.panda_xml())
    scene = TASK.model()
    assert robot.nq == 9 and robot.nu == scene.nu == 9  # 7 arm joints and 2 fingers, no objects
    for name in panda_model.ARM_JOINTS:
        np.testing.assert_array_equal(robot.joint(name).range, scene.joint(name).range)
    alone, placed = RobotIndex.of(robot), RobotIndex.of(scene)
    np.testing.assert_array_equal(alone.arm_limits, placed.arm_limits)
    np.testing.assert_array_equal(
        alone.arm_limits, [robot.joint(n).range for n in panda_model.ARM_JOINTS]
    )
    np.testing.assert_array_equal(alone.arm_feedforward, placed.arm_feedforward)
    assert robot.nbody == scene.nbody - 2  # the scene adds the two blocks


def test_the_kinematics_and_the_scene_address_the_arm_alike():
    """PandaKinematics (the robot alone) and the simulator (a scene) read the arm through one
    RobotIndex: the same joints put the hand at the same place, within the same limits."""
    scene = TASK.model()
    index = RobotIndex.of(scene)
    panda = PandaKinematics()
    data = mujoco.MjData(scene)
    q = panda_model.HOME_Q + np.linspace(-0.3, 0.3, 7)
    data.qpos[index.arm_qpos] = q
    mujoco.mj_kinematics(scene, data)
    position, quaternion = panda.forward(q)
    np.testing.assert_allclose(data.site_xpos[index.site], position, atol=1e-12)
    np.testing.assert_allclose(
        quaternion_from_rotation_matrix(data.site_xmat[index.site].reshape(3, 3)),
        quaternion,
        atol=1e-12,
    )
    np.testing.assert_array_equal(np.column_stack(panda.joint_limits), index.arm_limits)


def test_arm_holds_home_and_blocks_rest():
    """Gravity compensation + servos: the arm stays at home, blocks stay where put."""
    model, index = TASK.model(), TASK.robot_index()
    data = mujoco.MjData(model)
    config = TASK.arrangement([(0.5, 0.1), (0.45, -0.15)])
    TASK.reset(data, config)
    mujoco.mj_step(model, data, nstep=int(1.0 / TIMESTEP))
    np.testing.assert_allclose(data.qpos[index.arm_qpos], panda_model.HOME_Q, atol=2e-3)
    adr = TASK.free_bodies()["red_block"]
    np.testing.assert_allclose(data.qpos[adr : adr + 3], [0.5, 0.1, RED.size / 2], atol=1e-3)
    np.testing.assert_allclose(data.qpos[index.finger_qpos], panda_model.FINGER_OPEN, atol=1e-3)


def test_finger_command_mapping():
    np.testing.assert_allclose(
        panda_model.finger_command(np.array([0.0, 0.5, 1.0, 1.3])), [0.04, 0.02, 0.0, 0.0]
    )


def test_render_shows_the_blocks(tmp_path):
    from demoskill.sim.render import render_states, save_png

    config = TASK.arrangement([(0.5, 0.1), (0.5, -0.1)])
    (rgb,) = render_states(TASK, config, camera="top", width=160, height=120)
    assert rgb.shape == (120, 160, 3) and rgb.dtype == np.uint8
    r, g, b = (rgb[..., i].astype(int) for i in range(3))
    red = (r > g + 60) & (r > b + 60)
    green = (g > r + 40) & (g > b + 20)
    assert red.sum() > 5 and green.sum() > red.sum()
    # Top camera: image x runs along −y, so the red block (y = +0.1) is left of the green one.
    assert np.mean(np.nonzero(red)[1]) < np.mean(np.nonzero(green)[1])
    path = save_png(rgb, tmp_path / "top.png")
    import matplotlib.image

    np.testing.assert_array_equal((matplotlib.image.imread(path)[..., :3] * 255).round(), rgb)
    with pytest.raises(SimulationError, match="unknown camera 'nowhere'"):
        render_states(TASK, config, camera="nowhere")
    with pytest.raises(SimulationError, match=r"states\[0\] has shape \(3,\)"):
        render_states(TASK, config, [np.zeros(3)])


def test_render_run_shows_the_block_lifted(pick_place_recording):
    from demoskill.sim.render import render_run

    task, recording = pick_place_recording
    lift = next(p for p in recording.plan.phases if p.name == "lift_red")
    images = render_run(task, recording.run, [0.0, lift.end], "front", width=320, height=240)

    def red_rows(image):
        r, g, b = (image[..., i].astype(int) for i in range(3))
        rows = np.nonzero((r > g + 60) & (r > b + 60))[0]
        assert len(rows) > 3
        return rows.mean()

    assert red_rows(images[1]) < red_rows(images[0]) - 5  # higher in the image once lifted
