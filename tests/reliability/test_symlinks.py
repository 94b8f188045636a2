"""Nothing outside a library folder (or a saved task folder) is read or removed: links are
refused, never followed."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

import demoskill
from demoskill.exceptions import DemoskillError, LibraryError
from demoskill.library import SkillLibrary, store
from demoskill.segment.result import Segmentation
from synthetic_tasks import pick_place_task

from .fuzz import build_library


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("links")
    demos, seg = pick_place_task(5, n_demos=2)
    task = demoskill.learn(demos, segmentation=seg, name="linked")
    task.save(root / "task")
    return {"library": build_library(root / "library"), "task": root / "task"}


def outside_folder(tmp_path: Path) -> tuple[Path, dict[str, bytes]]:
    """A folder of files named like a library's own, which a save would otherwise clean."""
    other = tmp_path / "elsewhere"
    other.mkdir()
    files = {"task-0123456789abcdef.npz": b"not yours", ".x.tmp": b"not yours either"}
    for name, data in files.items():
        (other / name).write_bytes(data)
    return other, files


def test_arrays_folder_as_a_link_is_refused_and_nothing_there_removed(saved, tmp_path) -> None:
    other, files = outside_folder(tmp_path)
    lib = tmp_path / "lib"
    shutil.copytree(saved["library"], lib)
    for entry in (lib / "arrays").iterdir():
        shutil.copy(entry, other / entry.name)
    shutil.rmtree(lib / "arrays")
    (lib / "arrays").symlink_to(other)
    with pytest.raises(LibraryError, match="arrays: is a symbolic link"):
        SkillLibrary.load(lib)
    with pytest.raises(LibraryError, match="arrays: is a symbolic link"):
        SkillLibrary.open(lib)
    with pytest.raises(LibraryError, match="arrays: is a symbolic link"):
        store.update_library(lib, lambda library: None)
    with pytest.raises(LibraryError, match="arrays: is a symbolic link"):
        store.save_library(SkillLibrary.load(saved["library"]), lib)
    for name, data in files.items():
        assert (other / name).read_bytes() == data


def test_an_array_file_linked_outside_is_not_read(saved, tmp_path) -> None:
    lib = tmp_path / "lib"
    shutil.copytree(saved["library"], lib)
    victim = next(p for p in (lib / "arrays").iterdir() if p.name.startswith("task-"))
    outside = tmp_path / "outside.npz"
    shutil.move(victim, outside)  # the very bytes, so only the link can be the problem
    victim.symlink_to(outside)
    with pytest.raises(LibraryError, match=f"{victim.name}: is a symbolic link"):
        SkillLibrary.load(lib)
    before = outside.read_bytes()
    # a save puts its own file in place of the link and leaves the target alone
    lib2 = tmp_path / "lib2"
    shutil.copytree(saved["library"], lib2)
    link = lib2 / "arrays" / victim.name
    link.unlink()
    link.symlink_to(outside)
    clean = SkillLibrary.load(saved["library"])
    store.save_library(clean, lib2)
    assert not link.is_symlink()  # replaced by a file, or removed as unreferenced
    assert all(p.is_file() and not p.is_symlink() for p in (lib2 / "arrays").iterdir())
    assert outside.read_bytes() == before
    assert len(SkillLibrary.load(lib2).tasks) == 2


def test_a_linked_manifest_or_lock_is_refused(saved, tmp_path) -> None:
    lib = tmp_path / "lib"
    shutil.copytree(saved["library"], lib)
    (tmp_path / "manifest.json").write_bytes((lib / "manifest.json").read_bytes())
    (lib / "manifest.json").unlink()
    (lib / "manifest.json").symlink_to(tmp_path / "manifest.json")
    with pytest.raises(LibraryError, match=r"manifest\.json: is a symbolic link"):
        SkillLibrary.load(lib)
    lib2 = tmp_path / "lib2"
    shutil.copytree(saved["library"], lib2)
    (lib2 / ".lock").unlink(missing_ok=True)
    (lib2 / ".lock").symlink_to(tmp_path / "some-file")
    task = SkillLibrary.load(saved["library"]).task("first")
    with pytest.raises(LibraryError, match="lock"):
        SkillLibrary.open(lib2).add(task, name="again")
    assert not (tmp_path / "some-file").exists()


@pytest.mark.parametrize("which", ["task.json", "arrays"])
def test_a_saved_task_reads_no_link(saved, tmp_path, which) -> None:
    folder = tmp_path / "task"
    shutil.copytree(saved["task"], folder)
    name = which if which == "task.json" else next(p.name for p in folder.glob("arrays-*"))
    shutil.move(folder / name, tmp_path / name)
    (folder / name).symlink_to(tmp_path / name)
    with pytest.raises(DemoskillError, match=f"{name}: is a symbolic link"):
        demoskill.Task.load(folder)


def test_a_symlink_loop_is_named(tmp_path, capsys) -> None:
    (tmp_path / "a.npz").symlink_to(tmp_path / "b.npz")
    (tmp_path / "b.npz").symlink_to(tmp_path / "a.npz")
    assert os.path.islink(tmp_path / "a.npz")
    status = demoskill.cli.main(["info", str(tmp_path / "a.npz")])
    err = capsys.readouterr().err.strip()
    assert status == 2 and "\n" not in err and "a.npz" in err and "symbolic link loop" in err


def test_a_known_skill_merged_away_does_not_break_the_addition(tmp_path) -> None:
    """The seed-dependent "skill_map names skill 4, which the segmentation does not use":
    a recognised library skill covering one row is merged into its neighbour; the task is
    added without it."""
    library = SkillLibrary.open(tmp_path / "lib")
    demos, seg = pick_place_task(1, n_demos=2)
    library.add(demoskill.learn(demos, segmentation=seg, name="first"))
    demos, seg = pick_place_task(2, n_demos=2)
    labels = [lab.copy() for lab in seg.labels]
    labels[0][5] = 4  # one row of label 4, "recognised" as library skill 1
    noisy = Segmentation.from_labels(labels, [d.name for d in demos])
    noisy = Segmentation(noisy.demos, settings={"known_skills": {"4": 1, "0": 0}})
    task = demoskill.learn(demos, segmentation=noisy, name="second")
    assert 4 not in task.segmentation.skills and task.recognised == {0: 0}
    stored = library.add(task)
    assert stored.skill_map[0] == 0 and 4 not in stored.skill_map
    assert [t.name for t in SkillLibrary.load(tmp_path / "lib").tasks] == ["first", "second"]
