"""Saving and loading: exact round trips, and one clear error for every kind of damage."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from demoskill.exceptions import LibraryError
from demoskill.frames import FrameAssignment
from demoskill.library import SCHEMA_VERSION, SkillLibrary, save_library
from demoskill.preprocess import DifferenceNormalizer

from .builders import libraries_equal, make_library, make_task


@pytest.fixture
def saved(tmp_path: Path, seed: int) -> tuple[SkillLibrary, Path]:
    library = make_library(seed, n_tasks=3)
    path = tmp_path / "lib"
    library.save(path)
    return library, path


def manifest_of(path: Path) -> dict:
    return json.loads((path / "manifest.json").read_text())


def array_files(path: Path) -> list[str]:
    return sorted(p.name for p in (path / "arrays").iterdir())


def test_round_trip_is_exact(saved: tuple[SkillLibrary, Path]) -> None:
    library, path = saved
    loaded = SkillLibrary.load(path)
    assert libraries_equal(library, loaded)
    assert isinstance(loaded.normalizer, DifferenceNormalizer)
    assert np.array_equal(loaded.normalizer.scale_, library.normalizer.scale_)
    assert isinstance(loaded.task("task0").frames, FrameAssignment)
    # joints, their names and int64 labels survive too
    demo = loaded.task("task0").demos[0]
    assert demo.joints is not None and demo.joint_names == ("j1", "j2")
    assert loaded.task("task0").segmentation.demos[0].labels.dtype == np.int64
    # saving the loaded library again writes byte-identical array files under the same names
    before = {p: (path / "arrays" / p).read_bytes() for p in array_files(path)}
    loaded.save(path)
    assert {p: (path / "arrays" / p).read_bytes() for p in array_files(path)} == before
    assert libraries_equal(library, SkillLibrary.load(path))


def test_empty_library_round_trip(tmp_path: Path) -> None:
    empty = SkillLibrary(("a", "b"), order=2)
    empty.save(tmp_path / "empty")
    loaded = SkillLibrary.load(tmp_path / "empty")
    assert loaded.channels == ("a", "b") and loaded.order == 2 and len(loaded) == 0
    assert loaded.known_feature_stats().Sxx.shape == (0, 4, 4)


def test_resave_removes_unreferenced_files(saved: tuple[SkillLibrary, Path]) -> None:
    library, path = saved
    old_files = set(manifest_of(path)["files"])
    stray = path / "arrays" / ".task-0123456789abcdef.npz.abc.tmp"
    stray.write_bytes(b"left by a killed save")
    keep = path / "notes.txt"
    keep.write_text("a user's file")
    library.rename_skill(2, "renamed")
    library.save(path)
    new_files = set(manifest_of(path)["files"])
    assert new_files == old_files  # the arrays did not change: none rewritten or removed
    assert not stray.exists()  # a killed save's temporary file is removed
    assert sorted(f"arrays/{p}" for p in array_files(path)) == sorted(new_files)
    assert keep.read_text() == "a user's file"  # not ours: never removed
    assert SkillLibrary.load(path).skill(2).name == "renamed"


def expect_error(path: Path, *fragments: str) -> str:
    with pytest.raises(LibraryError) as info:
        SkillLibrary.load(path)
    message = str(info.value)
    for fragment in fragments:
        assert fragment in message, message
    assert "\n" not in message
    return message


def test_truncated_manifest(saved: tuple[SkillLibrary, Path]) -> None:
    _, path = saved
    text = (path / "manifest.json").read_text()
    (path / "manifest.json").write_text(text[: len(text) // 2])
    expect_error(path, str(path / "manifest.json"), "not valid JSON", "truncated")


@pytest.mark.parametrize(
    ("edit", "field", "what"),
    [
        (lambda m: m.pop("channels"), "'channels'", "is missing"),
        (lambda m: m["tasks"][1].pop("file"), "'tasks[1].file'", "is missing"),
        (lambda m: m.update(order="1"), "'order'", "has type string; expected integer"),
        (lambda m: m["skills"][0].update(frames=[1]), "'skills[0].frames'", "expected object"),
        (lambda m: m["tasks"][0]["demos"][1].pop("scene"), "'tasks[0].demos[1].scene'", "missing"),
        (lambda m: m.pop("schema_version"), "'schema_version'", "is missing"),
        (lambda m: m.update(schema_version=True), "'schema_version'", "expected integer"),
        (lambda m: m["channels"].append(3), "'channels[3]'", "expected string"),
    ],
)
def test_edited_manifest(saved: tuple[SkillLibrary, Path], edit, field: str, what: str) -> None:
    _, path = saved
    manifest = manifest_of(path)
    edit(manifest)
    (path / "manifest.json").write_text(json.dumps(manifest))
    expect_error(path, str(path / "manifest.json"), f"field {field}", what)


def test_missing_array_file(saved: tuple[SkillLibrary, Path]) -> None:
    _, path = saved
    name = manifest_of(path)["tasks"][2]["file"]
    (path / name).unlink()
    expect_error(path, str(path / name), "array file is missing")


def test_altered_array_file(saved: tuple[SkillLibrary, Path]) -> None:
    _, path = saved
    name = manifest_of(path)["stats_file"]
    data = bytearray((path / name).read_bytes())
    data[len(data) // 2] ^= 0x01  # one bit
    (path / name).write_bytes(bytes(data))
    expect_error(path, str(path / name), "corrupted", "sha256")


def test_newer_schema_version(saved: tuple[SkillLibrary, Path]) -> None:
    _, path = saved
    manifest = manifest_of(path)
    manifest["schema_version"] = SCHEMA_VERSION + 1
    manifest.pop("tasks")  # the version is checked before anything else
    (path / "manifest.json").write_text(json.dumps(manifest))
    expect_error(
        path,
        str(path / "manifest.json"),
        f"schema_version {SCHEMA_VERSION + 1}",
        "newer",
        f"supports ({SCHEMA_VERSION})",
    )


def test_older_schema_version_is_refused_by_name(saved: tuple[SkillLibrary, Path]) -> None:
    _, path = saved
    manifest = manifest_of(path)
    manifest["schema_version"] = SCHEMA_VERSION - 1
    (path / "manifest.json").write_text(json.dumps(manifest))
    expect_error(path, f"schema_version {SCHEMA_VERSION - 1}", "older demoskill", "learn")


def test_not_a_library(tmp_path: Path) -> None:
    expect_error(tmp_path / "nowhere", "no such library directory")
    tmp_path.joinpath("empty").mkdir()
    expect_error(tmp_path / "empty", "not a skill library", "manifest.json")
    (tmp_path / "file").write_text("x")
    with pytest.raises(LibraryError, match="not a directory"):
        save_library(SkillLibrary(("a",)), tmp_path / "file")
    expect_error(tmp_path / "file", "not a directory")  # loading names it too
    with pytest.raises(LibraryError, match="cannot create the library folder"):
        save_library(SkillLibrary(("a",)), tmp_path / "file" / "lib")  # its parent is a file
    assert (tmp_path / "file").read_text() == "x"


def test_manifest_cannot_point_outside_the_library(saved: tuple[SkillLibrary, Path]) -> None:
    _, path = saved
    manifest = manifest_of(path)
    name = manifest["stats_file"]
    manifest["files"]["../escape.npz"] = manifest["files"].pop(name)
    manifest["stats_file"] = "../escape.npz"
    (path / "manifest.json").write_text(json.dumps(manifest))
    expect_error(path, "field 'files.../escape.npz'", "not an array file of this library")


def test_unserialisable_metadata_is_refused_before_writing(tmp_path: Path, seed: int) -> None:
    library = make_library(seed, n_tasks=1)
    library.save(tmp_path / "lib")
    before = (tmp_path / "lib" / "manifest.json").read_bytes()
    task = library.task("task0")
    demo = task.demos[0].replace(metadata={"bad": object()})
    library._tasks["task0"] = dataclasses.replace(task, demos=(demo, *task.demos[1:]))
    with pytest.raises(LibraryError, match="metadata is not JSON-serialisable"):
        library.save(tmp_path / "lib")
    assert (tmp_path / "lib" / "manifest.json").read_bytes() == before


def test_growing_save_writes_only_what_changed(saved: tuple[SkillLibrary, Path], seed) -> None:
    _, path = saved
    loaded = SkillLibrary.load(path)
    before = {p: (path / "arrays" / p).stat().st_mtime_ns for p in array_files(path)}
    old_stats = manifest_of(path)["stats_file"]
    demos, seg = make_task(np.random.default_rng(seed), [1, 9], prefix="new")
    loaded.add_task("new", demos, seg, skill_map={1: 0})
    loaded.save(path)
    after = {p: (path / "arrays" / p).stat().st_mtime_ns for p in array_files(path)}
    added = sorted(set(after) - set(before))
    assert [p.split("-")[0] for p in added] == ["skills", "task"]
    assert sorted(set(before) - set(after)) == [old_stats.removeprefix("arrays/")]
    assert all(after[p] == before[p] for p in set(before) & set(after))  # tasks untouched
    assert libraries_equal(loaded, SkillLibrary.load(path))
