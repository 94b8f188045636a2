"""Several ``demoskill learn`` processes into one library at once: every task lands.

Each trial starts 4 real processes together on a new library; each learns a task (its sampler
run is the window in which the others save) and adds it. The library must then hold all 4
tasks, each with its array file, and no file of a task that is not there.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from demoskill.demo import Demonstration
from demoskill.io import save_demonstration
from demoskill.library import SkillLibrary
from demoskill.segment.synthetic import sample_bparhmm

WRITER = Path(__file__).with_name("_writer.py")
N_WRITERS = 4


@pytest.fixture(scope="module")
def demo_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two short 3-channel demonstrations (two skills each) in a folder."""
    arrays, _, _ = sample_bparhmm(2, 80, 3, 2, seed=5)
    root = tmp_path_factory.mktemp("writers") / "demos"
    root.mkdir()
    for i, a in enumerate(arrays):
        demo = Demonstration(0.1 * np.arange(len(a)), a, ("x", "y", "z"), name=f"demo{i}")
        save_demonstration(demo, root / f"demo{i}.npz")
    return root


def run_writers(demo_folder: Path, trials: Path, n_trials: int) -> list[list[str]]:
    arguments = [str(N_WRITERS), str(demo_folder), str(trials), str(n_trials)]
    children = [
        subprocess.Popen(
            [sys.executable, str(WRITER), str(w), *arguments],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for w in range(N_WRITERS)
    ]
    outputs = []
    for child in children:
        out, err = child.communicate(timeout=120 + 60 * n_trials)
        assert child.returncode == 0, err
        outputs.append(out.split("\n"))
    return outputs


def check_trial(lib: Path) -> None:
    library = SkillLibrary.load(lib)
    names = sorted(task.name for task in library.tasks)
    assert names == [f"w{w}" for w in range(N_WRITERS)]
    # every skill's statistics count the rows of the tasks it names, and each task's skill
    # map points at skills the library has: no addition half-applied
    for task in library.tasks:
        for skill in set(task.skill_map.values()):
            assert task.name in library.skill(skill).tasks
    # one array file per task and the skills file: no file of a lost task remains
    on_disk = sorted(p.name for p in (lib / "arrays").iterdir())
    assert len(on_disk) == N_WRITERS + 1, on_disk


def concurrent_trials(demo_folder: Path, tmp_path: Path, n_trials: int) -> None:
    outputs = run_writers(demo_folder, tmp_path / "trials", n_trials)
    spans = np.zeros((n_trials, N_WRITERS, 2))
    for w, lines in enumerate(outputs):
        words = [line.split() for line in lines if line]
        assert [(int(x[1]), x[3]) for x in words] == [(k, "0") for k in range(n_trials)], lines
        spans[:, w] = [(float(x[5]), float(x[7])) for x in words]
    for k in range(n_trials):
        check_trial(tmp_path / "trials" / str(k) / "lib")
    # the runs of a trial overlapped in time (else the lock was never contended): the
    # latest start came before the earliest end
    overlapped = spans[:, :, 0].max(axis=1) < spans[:, :, 1].min(axis=1)
    print(f"{overlapped.sum()} of {n_trials} trials: all {N_WRITERS} learn runs overlapped")
    assert overlapped.mean() >= 0.5


def test_four_concurrent_learns_all_land(demo_folder: Path, tmp_path: Path) -> None:
    concurrent_trials(demo_folder, tmp_path, n_trials=1)


@pytest.mark.slow
def test_four_concurrent_learns_all_land_20_trials(demo_folder: Path, tmp_path: Path) -> None:
    concurrent_trials(demo_folder, tmp_path, n_trials=20)
