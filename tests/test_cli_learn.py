"""``demoskill learn`` end to end on small synthetic input: create a library, then grow it."""

from __future__ import annotations

import numpy as np
import pytest

from demoskill.cli import main
from demoskill.demo import Demonstration
from demoskill.io import save_demonstration
from demoskill.library import SkillLibrary
from demoskill.segment.synthetic import sample_bparhmm

#: demos 0-1 are the first task (skills 0-2); demo 2 reuses 0 and 1 and adds skill 3
OWNERSHIP = np.array([[1, 1, 1, 0], [1, 1, 1, 0], [1, 1, 0, 1]], dtype=bool)


@pytest.fixture(scope="module")
def demo_files(tmp_path_factory):
    arrays, labels, _ = sample_bparhmm(3, 250, 3, 4, ownership=OWNERSHIP, seed=11)
    root = tmp_path_factory.mktemp("learn")
    paths = []
    for i, a in enumerate(arrays):
        demo = Demonstration(0.1 * np.arange(len(a)), a, ("x", "y", "z"), name=f"demo{i}")
        path = root / f"demo{i}.npz"
        save_demonstration(demo, path)
        paths.append(str(path))
    return root, paths, labels


def _majority(labels, true, skill):
    values, counts = np.unique(labels[true == skill], return_counts=True)
    return int(values[np.argmax(counts)])


@pytest.mark.filterwarnings("ignore::demoskill.dmp.DMPWarning")  # short segments of noise
def test_learn_creates_then_grows_the_library(demo_files, capsys):
    root, paths, true = demo_files
    lib_dir = root / "library"
    args = ["--library", str(lib_dir), "--chains", "2", "--seed", "1", "--quiet"]
    assert main(["learn", *paths[:2], "--task", "first", "--iters", "40", *args]) == 0
    first = SkillLibrary.load(lib_dir)
    assert [t.name for t in first.tasks] == ["first"]
    labels0 = first.task("first").segmentation.demos[0].labels
    true_ids = {k: _majority(labels0, true[0], k) for k in (0, 1, 2)}
    assert len(set(true_ids.values())) == 3  # three distinct skills found
    task = first.task("first")
    # a DMP per segment of every demonstration, planned from the library as learned
    assert [len(d) for d in task.dmps] == [len(task.dmp_segments(i)) for i in range(2)]
    assert all(set(s.frames) <= {"robot"} for s in first.skills)  # no objects: robot frame

    capsys.readouterr()
    assert main(["learn", paths[2], "--task", "second", "--iters", "40",
                 "--library", str(lib_dir), "--chains", "2", "--seed", "2"]) == 0  # fmt: skip
    printed = capsys.readouterr().out
    grown = SkillLibrary.load(lib_dir)
    labels2 = grown.task("second").segmentation.demos[0].labels  # library ids
    assert _majority(labels2, true[2], 0) == true_ids[0]
    assert _majority(labels2, true[2], 1) == true_ids[1]
    new_id = _majority(labels2, true[2], 3)
    assert new_id not in first.skill_ids  # the new motion is a new library skill
    recognised = grown.skill(true_ids[0])
    assert recognised.stats.n > first.skill(true_ids[0]).stats.n  # new steps were added
    assert "task 'second'" in printed and "recognised library skills" in printed
    assert f"library {lib_dir}: {len(first)} -> {len(grown)} skills" in printed


@pytest.mark.filterwarnings("ignore::demoskill.dmp.DMPWarning")
def test_learn_refuses_other_channels(demo_files, tmp_path, capsys):
    _, paths, _ = demo_files
    lib_dir = tmp_path / "lib"
    assert main(["learn", paths[0], "--library", str(lib_dir), "--chains", "1",
                 "--iters", "3", "--seed", "0", "--quiet"]) == 0  # fmt: skip
    other = Demonstration(0.1 * np.arange(50), np.zeros((50, 2)), ("a", "b"), name="other")
    save_demonstration(other, tmp_path / "other.npz")
    status = main(["learn", str(tmp_path / "other.npz"), "--library", str(lib_dir),
                   "--chains", "1", "--iters", "1", "--quiet"])  # fmt: skip
    assert status == 2
    assert "channels (a b); the library has (x y z)" in capsys.readouterr().err


@pytest.mark.filterwarnings("ignore::demoskill.dmp.DMPWarning")
def test_learn_on_a_cluster_stores_the_local_task(demo_files, tmp_path, dask_client):
    """``--scheduler`` reaches the sampler through ``demoskill.learn(client=...)``."""
    _, paths, _ = demo_files
    args = ["learn", *paths[:2], "--chains", "2", "--iters", "4", "--seed", "3", "--quiet"]
    address = dask_client.scheduler.address
    assert main([*args, "--library", str(tmp_path / "local")]) == 0
    assert main([*args, "--library", str(tmp_path / "dask"), "--scheduler", address]) == 0
    local, remote = (SkillLibrary.load(tmp_path / n).tasks[0] for n in ("local", "dask"))
    for a, b in zip(local.segmentation.demos, remote.segmentation.demos, strict=True):
        np.testing.assert_array_equal(a.labels, b.labels)
    chains = [[c.to_dict() for c in t.segmentation.chains] for t in (local, remote)]
    assert chains[0] == chains[1]
