"""A process killed (SIGKILL) while saving leaves the previous or the new library, intact."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from demoskill.library import SkillLibrary

from .builders import CHANNELS, demos_equal, task_named

CHILD = Path(__file__).with_name("_save_loop.py")


@pytest.fixture
def library_dir(tmp_path: Path) -> Path:
    """A saved library with tasks t0, t1 (skill 0 shared by every task)."""
    library = SkillLibrary(CHANNELS)
    for k in range(2):
        demos, seg = task_named(f"t{k}")
        library.add_task(f"t{k}", demos, seg, skill_map={1: 0} if k else None)
    library.save(tmp_path / "lib")
    return tmp_path / "lib"


def start_child(path: Path, first: int, *args: str) -> subprocess.Popen:
    if sys.platform == "win32":  # pragma: no cover
        pytest.skip("needs SIGKILL")
    return subprocess.Popen(
        [sys.executable, str(CHILD), str(path), str(first), *args],
        stdout=subprocess.PIPE,
        text=True,
    )


def read_until(child: subprocess.Popen, prefix: str) -> list[str]:
    lines = []
    while True:
        line = child.stdout.readline()
        if not line:
            raise AssertionError(f"child ended before printing {prefix!r}: {lines}")
        lines.append(line.strip())
        if line.startswith(prefix):
            return lines


def kill(child: subprocess.Popen) -> list[str]:
    """SIGKILL the child; return what it printed and was not read yet."""
    os.kill(child.pid, signal.SIGKILL)
    child.wait(timeout=30)
    rest = child.stdout.read().split("\n")
    child.stdout.close()
    assert child.returncode == -signal.SIGKILL
    return [line.strip() for line in rest if line.strip()]


def check_intact(path: Path) -> int:
    """Load the library, check every task against its rebuilt demos; return the task count."""
    library = SkillLibrary.load(path)
    names = [t.name for t in library.tasks]
    assert names == [f"t{k}" for k in range(len(names))]
    for task in library.tasks:
        demos, _ = task_named(task.name)
        assert all(demos_equal(a, b) for a, b in zip(demos, task.demos, strict=True))
        assert len(task.demos) == len(demos)
    # skill 0 holds every task's skill 1: 2 demos x 2 segments of 2000 steps, minus the first
    # step of each demo (which only conditions the AR model)
    assert library.skill(0).stats.n == len(names) * 2 * (2 * 2000 - 1)
    assert library.skill(0).tasks == tuple(names)
    return len(names)


@pytest.mark.parametrize(
    ("step", "survivor"),
    [("array", "previous"), ("arrays", "previous"), ("manifest", "previous"), ("committed", "new")],
)
def test_kill_at_each_step_of_save(library_dir: Path, step: str, survivor: str) -> None:
    child = start_child(library_dir, 2, "phase", step)
    read_until(child, f"at {step}")
    kill(child)
    n_tasks = check_intact(library_dir)
    assert n_tasks == (2 if survivor == "previous" else 3)


def test_kill_at_random_moments(library_dir: Path, seed: int) -> None:
    rng = np.random.default_rng(seed)
    n_tasks = 2
    outcomes = []
    for _ in range(5):
        child = start_child(library_dir, n_tasks, "slow")
        lines = read_until(child, "saving")  # the child loaded the library and is saving
        time.sleep(rng.uniform(0.0, 0.4))  # a save takes ~0.1 s here: 0 to a few complete
        lines += kill(child)
        saved = [int(line.split()[1]) for line in lines if line.startswith("saved")]
        found = check_intact(library_dir)
        # after "saved k" the library holds t0..tk; a kill after the commit but before the
        # print leaves one task more than the last report
        reported = saved[-1] + 1 if saved else n_tasks
        assert found in (reported, reported + 1), (lines, found)
        outcomes.append(found - n_tasks)
        n_tasks = found
    print("tasks added per round:", outcomes)
    # the kills landed at different points: the library grew across the rounds
    assert n_tasks > 2, outcomes
    # a later save cleans every file the killed saves left behind
    library = SkillLibrary.load(library_dir)
    library.save(library_dir)
    on_disk = sorted(p.name for p in (library_dir / "arrays").iterdir())
    assert len(on_disk) == n_tasks + 1  # one file per task and the skills file
    assert not list(library_dir.glob(".manifest.json.*"))


def test_load_while_another_process_saves(library_dir: Path) -> None:
    child = start_child(library_dir, 2, "slow")
    try:
        read_until(child, "saving")
        counts = []
        deadline = time.monotonic() + 20
        while len(set(counts)) < 3 and time.monotonic() < deadline:
            library = SkillLibrary.load(library_dir)  # never sees a half-written library
            names = [t.name for t in library.tasks]
            assert names == [f"t{k}" for k in range(len(names))]
            counts.append(len(names))
    finally:
        kill(child)
    assert len(set(counts)) >= 3, counts  # the loads overlapped several saves
    assert counts == sorted(counts)
