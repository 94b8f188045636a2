"""The MuJoCo scene: assets, model, gravity compensation, rendering."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

import mujoco

from demoskill.exceptions import SimulationError
from demoskill.sim import assets, scene

pytestmark = pytest.mark.sim


def test_missing_sim_extra_is_a_clear_error(monkeypatch):
    assets.panda_asset_dir.cache_clear()
    monkeypatch.setattr(assets.importlib.util, "find_spec", lambda name: None)
    try:
        with pytest.raises(SimulationError, match=r"demoskill\[sim\]"):
            assets.panda_asset_dir()
    finally:
        monkeypatch.undo()
        assets.panda_asset_dir.cache_clear()


def test_model_contents():
    model = scene.build_model()
    assert model.opt.timestep == scene.TIMESTEP
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    index = scene.model_index()
    assert len(index.arm_qpos) == 7 and len(index.finger_ctrl) == 2
    for name in ("panda0_link1", "panda0_link7", "panda0_leftfinger"):
        assert model.body_gravcomp[model.body(name).id] == 1.0
    red = model.geom(scene.RED_BLOCK)
    green = model.geom(scene.GREEN_BLOCK)
    np.testing.assert_allclose(red.size, scene.RED_SIZE / 2)
    np.testing.assert_allclose(green.size, scene.GREEN_SIZE / 2)
    assert model.geom_type[red.id] == mujoco.mjtGeom.mjGEOM_BOX
    assert {model.camera(i).name for i in range(model.ncam)} == set(scene.CAMERAS)


def test_arm_holds_home_and_blocks_rest():
    """Gravity compensation + servos: the arm stays at home, blocks stay where put."""
    model, index = scene.build_model(), scene.model_index()
    data = mujoco.MjData(model)
    red_xy, green_xy = np.array([0.5, 0.1]), np.array([0.45, -0.15])
    scene.reset_data(model, data, red_xy, green_xy)
    mujoco.mj_step(model, data, nstep=int(1.0 / scene.TIMESTEP))
    np.testing.assert_allclose(data.qpos[index.arm_qpos], scene.HOME_Q, atol=2e-3)
    red = data.qpos[index.block_qpos[scene.RED_BLOCK] : index.block_qpos[scene.RED_BLOCK] + 3]
    np.testing.assert_allclose(red, scene.block_centre(scene.RED_BLOCK, red_xy), atol=1e-3)
    np.testing.assert_allclose(data.qpos[index.finger_qpos], scene.FINGER_OPEN, atol=1e-3)


def test_finger_command_mapping():
    np.testing.assert_allclose(
        scene.finger_command(np.array([0.0, 0.5, 1.0, 1.3])), [0.04, 0.02, 0.0, 0.0]
    )


def test_render_shows_the_blocks(tmp_path):
    from demoskill.sim.render import render_state, save_png

    rgb = render_state(
        red=np.array([0.5, 0.1]), green=np.array([0.5, -0.1]), camera="top", width=160, height=120
    )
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
    with pytest.raises(SimulationError, match="unknown camera"):
        render_state(camera="nowhere")
