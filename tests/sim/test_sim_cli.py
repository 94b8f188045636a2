"""``demoskill sim collect TASK``."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("mujoco")

from demoskill.cli import main
from demoskill.demo import CARTESIAN_CHANNELS
from demoskill.io import load_demonstration
from demoskill.sim.pickplace import PickPlace

pytestmark = pytest.mark.sim


def test_collect_random_configuration(tmp_path, capsys):
    out = tmp_path / "demos"
    code = main(
        [
            "sim",
            "collect",
            "pick-place",
            "--configs",
            "random:1",
            "--seed",
            "4",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert code == 0
    task = PickPlace()
    configs = task.load_configurations(out / "configs.json")
    assert configs == task.random_configurations(1, seed=4)
    demo = load_demonstration(out / "random1.npz")
    assert demo.channels == CARTESIAN_CHANNELS
    assert demo.rate == pytest.approx(100.0)  # raw, as a robot records it
    np.testing.assert_allclose(demo.scene.position("red_block")[:2], configs[0]["red_block"])
    assert len(demo.metadata["phases"]) == 10
    summary = json.loads((out / "summary.json").read_text())
    assert [s["file"] for s in summary] == ["random1.npz"]


def test_collect_from_a_configs_file(tmp_path):
    path = tmp_path / "mine.json"
    task = PickPlace()
    task.save_configurations(
        [task.arrangement([(0.5, 0.12), (0.42, -0.1)], "mine", speed=1.2)], path
    )
    out = tmp_path / "out"
    assert (
        main(
            [
                "sim",
                "collect",
                "pick-place",
                "--configs",
                str(path),
                "--out",
                str(out),
                "--format",
                "json",
                "--quiet",
            ]
        )
        == 0
    )
    demo = load_demonstration(out / "mine.json")
    assert demo.n_dims == 8
    assert demo.joints.shape == (demo.n_steps, 7)
    assert demo.duration == pytest.approx(13.2 / 1.2, abs=0.01)


@pytest.mark.parametrize("option", ["random:x", "no-such-file.json"])
def test_bad_configs_option_is_one_line_error(tmp_path, capsys, option):
    code = main(["sim", "collect", "pick-place", "--configs", option, "--out", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err
    assert "--configs" in err and len(err.strip().splitlines()) == 1


def test_empty_configs_and_unwritable_out_are_one_line_errors(tmp_path, capsys):
    empty = tmp_path / "none.json"
    empty.write_text(json.dumps({"configurations": []}))
    code = main(
        ["sim", "collect", "pick-place", "--configs", str(empty), "--out", str(tmp_path / "o")]
    )
    (line,) = capsys.readouterr().err.splitlines()
    assert code == 2 and line.endswith("no configurations to record")
    assert not (tmp_path / "o").exists()
    code = main(["sim", "collect", "pick-place", "--configs", "demo", "--out", str(empty)])
    (line,) = capsys.readouterr().err.splitlines()
    assert code == 2 and line.endswith(f"--out {empty}: cannot create the folder (File exists)")
