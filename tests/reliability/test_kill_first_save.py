"""A process killed (SIGKILL) during the *first* save into a new library folder: the folder
is a new library again, and the next ``learn`` into it works and cleans up after the kill."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

import demoskill
from demoskill.cli import main
from demoskill.io import save_demonstration
from demoskill.library import SkillLibrary
from demoskill.task import Task
from synthetic_tasks import pick_place_task

CHILD = Path(__file__).with_name("_first_save.py")


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A saved task (for the killed child) and a folder of its demonstrations (for learn)."""
    root = tmp_path_factory.mktemp("first-save")
    demos, seg = pick_place_task(4, n_demos=2)
    demoskill.learn(demos, segmentation=seg, name="killed").save(root / "task")
    (root / "demos").mkdir()
    for demo in demos:
        save_demonstration(demo, root / "demos" / f"{demo.name}.npz")
    return root / "task", root / "demos"


def kill_at(task_dir: Path, library_dir: Path, step: str) -> None:
    if sys.platform == "win32":  # pragma: no cover
        pytest.skip("needs SIGKILL")
    child = subprocess.Popen(
        [sys.executable, str(CHILD), str(task_dir), str(library_dir), step],
        stdout=subprocess.PIPE,
        text=True,
    )
    line = child.stdout.readline().strip()
    os.kill(child.pid, signal.SIGKILL)
    child.wait(timeout=30)
    child.stdout.close()
    assert line == f"at {step}"
    assert child.returncode == -signal.SIGKILL


@pytest.mark.parametrize("step", ["array", "arrays", "manifest"])
def test_learn_recovers_a_killed_first_save(
    inputs: tuple[Path, Path], tmp_path: Path, step: str
) -> None:
    task_dir, demos_dir = inputs
    lib = tmp_path / "lib"
    kill_at(task_dir, lib, step)
    left = sorted(p.name for p in lib.iterdir())
    assert "manifest.json" not in left and ".lock" in left and "arrays" in left, left
    if step == "manifest":  # killed between writing the new manifest and renaming it
        assert any(name.startswith(".manifest.json.") for name in left), left
    assert len(SkillLibrary.open(lib)) == 0  # a new, empty library
    if step == "manifest":  # the command line, as in the issue
        argv = ["learn", str(demos_dir), "--library", str(lib), "--task", "after"]
        assert main([*argv, "--chains", "1", "--iters", "3", "--jobs", "1", "--quiet"]) == 0
    else:
        SkillLibrary.open(lib).add(Task.load(task_dir), name="after")
    library = SkillLibrary.load(lib)
    assert [task.name for task in library.tasks] == ["after"]
    # what the killed save left is gone: one array file for the task, one for the skills
    assert len(list((lib / "arrays").iterdir())) == 2
    assert sorted(p.name for p in lib.iterdir()) == [".lock", "arrays", "manifest.json"]
