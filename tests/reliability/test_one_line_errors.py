"""The issue's tracebacks, now one line on standard error and exit status 2, through
:func:`demoskill.cli.main` (and a real pipe for the broken-pipe cases)."""

from __future__ import annotations

import io
import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import demoskill
from demoskill.cli import main
from demoskill.demo import Demonstration
from demoskill.io import save_demonstration
from synthetic_tasks import pick_place_task

from .fuzz import build_library, edited, run_cli, scene_file, write_json


@pytest.fixture(scope="module")
def library(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_library(tmp_path_factory.mktemp("errors") / "library")


def one_line(status: int, err: str) -> str:
    assert status == 2, err
    line = err.strip()
    assert line and "\n" not in line and "Traceback" not in line, err
    return line


def test_nan_in_an_npz_names_the_row_and_column(tmp_path, capsys) -> None:
    values = np.zeros((20, 3))
    values[7, 2] = np.nan
    buffer = io.BytesIO()
    np.savez(buffer, times=np.arange(20.0), values=values)
    (tmp_path / "nan.npz").write_bytes(buffer.getvalue())
    line = one_line(main(["info", str(tmp_path / "nan.npz")]), capsys.readouterr().err)
    assert "array 'values': row 7 is not finite (column 2: nan)" in line
    assert str(tmp_path / "nan.npz") in line


def test_replay_on_a_binary_scene(library, tmp_path, capsys) -> None:
    (tmp_path / "scene.json").write_bytes(bytes(range(256)))
    argv = ["replay", "--library", str(library), "--scene", str(tmp_path / "scene.json")]
    line = one_line(main(argv), capsys.readouterr().err)
    assert "scene.json: not a text file" in line


@pytest.mark.parametrize("seed", ["-5", "x"])
def test_a_bad_seed_is_one_argparse_error(library, capsys, seed) -> None:
    with pytest.raises(SystemExit) as stop:
        main(["learn", "x.npz", "--library", str(library), "--seed", seed])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert (
        err.strip()
        .splitlines()[-1]
        .endswith(
            f"argument --seed: expected an integer >= 0; "
            f"got {int(seed) if seed != 'x' else repr(seed)}"
        )
    )


def test_a_bad_plot_suffix_fails_before_segmenting(tmp_path, capsys, monkeypatch) -> None:
    demos, _ = pick_place_task(1, n_demos=1)
    save_demonstration(demos[0], tmp_path / "d.npz")

    def no_sampling(*args, **kwargs):
        raise AssertionError("the sampler ran")

    monkeypatch.setattr("demoskill.segment.estimator.run_chains", no_sampling)
    argv = ["segment", str(tmp_path / "d.npz"), "--plot", str(tmp_path / "x.xyz"), "--quiet"]
    line = one_line(main(argv), capsys.readouterr().err)
    assert "xyz" in line


@pytest.mark.parametrize("command", ["library", "info"])
def test_a_closed_pipe_is_not_an_error(library, tmp_path, command) -> None:
    """``demoskill library show L | head -n 1`` (and ``info``): the first line, no traceback."""
    if command == "library":
        argv = ["library", "show", "--library", str(library)]
    else:
        demos, _ = pick_place_task(1, n_demos=3)
        for demo in demos:
            save_demonstration(demo, tmp_path / f"{demo.name}.npz")
        argv = ["info", str(tmp_path)]
    shell = f"{sys.executable} -m demoskill.cli {' '.join(argv)} | head -c 1"
    out = subprocess.run(
        ["bash", "-o", "pipefail", "-c", shell], capture_output=True, text=True, timeout=300
    )
    assert out.stderr == "" and len(out.stdout) == 1, out.stderr
    assert out.returncode == 0


def test_a_single_row_demonstration_names_its_file(tmp_path, capsys) -> None:
    one = Demonstration([0.0], [[0.0, 1.0, 2.0]], ("x", "y", "z"), name="one")
    save_demonstration(one, tmp_path / "one.npz")
    for command in ("segment", "learn"):
        argv = [command, str(tmp_path / "one.npz"), "--chains", "1", "--iters", "1", "--quiet"]
        if command == "learn":
            argv += ["--library", str(tmp_path / "lib")]
        line = one_line(main(argv), capsys.readouterr().err)
        assert "one.npz" in line and "1 row" in line, line


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (("tasks", 0, "demos", 0, "scene", "objects", "A", "orientation"), "zz", "orientation"),
        (
            ("tasks", 0, "segmentation", "chains", 0, "n_skills_trace"),
            [10**30],
            "n_skills_trace[0]' is 1000000000...(31 digits); expected a value in",
        ),
        (("tasks", 0, "frames", "demos", 0, "segments"), [None], "segments[0]' has type null"),
    ],
)
def test_the_issues_manifest_edits(library, tmp_path, path, value, message) -> None:
    """Three of the 86 manifest edits that gave tracebacks (all of them: the fuzz tests)."""
    work = tmp_path / "lib"
    shutil.copytree(library, work)
    manifest = json.loads((work / "manifest.json").read_text())
    write_json(work / "manifest.json", edited(manifest, path, value))
    scene = str(scene_file(tmp_path / "s.json"))
    for argv in (
        ["library", "show", "--library", str(work)],
        ["replay", "--library", str(work), "--scene", scene],
    ):
        line = one_line(*run_cli(argv))
        assert "manifest.json" in line and message in line, line


def test_a_scene_with_a_bad_orientation(tmp_path) -> None:
    (tmp_path / "scene.json").write_text('{"objects": {"A": {"position": [0, 0, 0], '
                                         '"orientation": "zz"}}}')  # fmt: skip
    with pytest.raises(
        demoskill.exceptions.DemoskillError, match=r"scene.json: .*'A'.*orientation"
    ):
        demoskill.Scene.load(tmp_path / "scene.json")


def test_a_damaged_plan_names_the_file_and_field(tmp_path) -> None:
    demos, seg = pick_place_task(2, n_demos=2)
    plan = demoskill.learn(demos, segmentation=seg).plan(demos[0].scene)
    plan.save(tmp_path / "plan.npz")
    loaded = demoskill.replay.Plan.load(tmp_path / "plan.npz")
    np.testing.assert_array_equal(loaded.positions, plan.positions)
    with zipfile.ZipFile(tmp_path / "plan.npz") as archive:
        arrays = {n.removesuffix(".npy"): np.load(archive.open(n)) for n in archive.namelist()}
    meta = json.loads(str(arrays["meta"]))
    meta["demo_index"] = "zz"
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(
        demoskill.exceptions.ReplayError, match=r"bad.npz \(meta\): field 'demo_index'"
    ):
        demoskill.replay.Plan.load(tmp_path / "bad.npz")
