"""Adding tasks to a library and merging libraries."""

from __future__ import annotations

import numpy as np
import pytest

from demoskill.exceptions import LibraryError
from demoskill.frames import FrameAssignment
from demoskill.library import SkillLibrary, SkillSegment, SkillStats, var_sufficient_stats
from demoskill.preprocess import DifferenceNormalizer

from .builders import CHANNELS, frames_for, make_library, make_task


def direct_skill_stats(library: SkillLibrary, skill_id: int) -> SkillStats:
    """Statistics of one library skill recomputed from every task's stored labels."""
    total = SkillStats.zeros(library.n_dims, library.order)
    for task in library.tasks:
        for demo, seg in zip(task.demos, task.segmentation.demos, strict=True):
            per_skill = var_sufficient_stats(library.normalize(demo), seg.labels, library.order)
            if skill_id in per_skill:
                total = total + per_skill[skill_id]
    return total


def test_add_task_creates_skills_with_fresh_ids(rng: np.random.Generator) -> None:
    demos, seg = make_task(rng, [3, 5, 8])
    library = SkillLibrary(CHANNELS, normalizer=DifferenceNormalizer().fit(demos))
    mapping = library.add_task("pick", demos, seg, frames=frames_for(seg, {3: "cup", 5: "robot"}))
    assert mapping == {3: 0, 5: 1, 8: 2}
    assert library.skill_ids == (0, 1, 2)
    task = library.task("pick")
    # the stored segmentation is in library ids, frames too (rebuilt as FrameAssignment)
    np.testing.assert_array_equal(task.segmentation.demos[0].labels, np.repeat([0, 1, 2], 12))
    assert isinstance(task.frames, FrameAssignment)
    assert [s.skill for s in task.frames.demos[1].segments] == [0, 1, 2]
    assert dict(library.skill(0).frames) == {"cup": 2}
    assert dict(library.skill(1).frames) == {"robot": 2}
    assert dict(library.skill(2).frames) == {}
    assert library.skill(1).segments == (
        SkillSegment("pick", "d0", 12, 24),
        SkillSegment("pick", "d1", 12, 24),
    )
    assert library.skill(0).demonstrations == (("pick", "d0"), ("pick", "d1"))
    # skill 0 starts each demo: its first step is conditioning only
    assert library.skill(0).stats.n == 2 * 11
    assert library.skill(1).stats.n == 2 * 12


def test_skill_map_adds_to_known_skills(seed: int) -> None:
    library = make_library(seed, n_tasks=3)
    # task1 and task2 mapped their skill 1 onto library skill 0; their skill 2 became new
    assert library.skill_ids == (0, 1, 2, 3, 4)
    assert dict(library.task("task1").skill_map) == {1: 0, 2: 3}
    assert dict(library.task("task2").skill_map) == {1: 0, 2: 4}
    skill = library.skill(0)
    assert skill.tasks == ("task0", "task1", "task2")
    assert skill.n_segments == 2 + 4 + 4
    assert dict(skill.frames) == {"cup": 2, "plate": 8}
    for skill_id in library.skill_ids:
        expected = direct_skill_stats(library, skill_id)
        found = library.skill(skill_id).stats
        np.testing.assert_allclose(found.Sxx, expected.Sxx, rtol=1e-12)
        np.testing.assert_allclose(found.Syy, expected.Syy, rtol=1e-12)
        assert found.n == expected.n


def test_given_stats_are_used(rng: np.random.Generator) -> None:
    demos, seg = make_task(rng, [0, 1])
    library = SkillLibrary(CHANNELS)
    given = SkillStats(np.eye(3), np.ones((3, 3)), 2 * np.eye(3), 99)
    library.add_task("t", demos, seg, stats={1: given})
    assert library.skill(1).stats.equals(given)
    assert library.skill(0).stats.n == 2 * 11  # computed
    with pytest.raises(LibraryError, match=r"stats\[0\] has Syx of shape \(2, 2\)"):
        library.add_task("u", demos, seg, stats={0: SkillStats.zeros(2, 1)})
    assert [t.name for t in library.tasks] == ["t"]  # a failed add changes nothing


def test_known_feature_stats_stacks_in_id_order(seed: int) -> None:
    library = make_library(seed, n_tasks=2)
    known = library.known_feature_stats()
    ids, Sxx, Syx, Syy, n = known
    np.testing.assert_array_equal(ids, [0, 1, 2, 3])
    assert Sxx.shape == (4, 3, 3) and Syx.shape == (4, 3, 3) and Syy.shape == (4, 3, 3)
    for k, skill_id in enumerate(ids):
        assert np.array_equal(Sxx[k], library.skill(skill_id).stats.Sxx)
        assert n[k] == library.skill(skill_id).stats.n
    empty = SkillLibrary(CHANNELS, order=2).known_feature_stats()
    assert empty.Sxx.shape == (0, 6, 6) and empty.Syx.shape == (0, 3, 6) and empty.ids.size == 0


def test_add_task_rejects_bad_input(rng: np.random.Generator) -> None:
    demos, seg = make_task(rng, [0, 1])
    library = SkillLibrary(CHANNELS)
    library.add_task("t", demos, seg)
    with pytest.raises(LibraryError, match="already has a task named 't'"):
        library.add_task("t", demos, seg)
    with pytest.raises(LibraryError, match="library id 9, which does not exist"):
        library.add_task("u", demos, seg, skill_map={0: 9})
    with pytest.raises(LibraryError, match="names skill 5, which the segmentation does not use"):
        library.add_task("u", demos, seg, skill_map={5: 0})
    with pytest.raises(LibraryError, match="two segmentation skills to the same library"):
        library.add_task("u", demos, seg, skill_map={0: 0, 1: 0})
    other = SkillLibrary(("a", "b", "c"))
    with pytest.raises(LibraryError, match=r"channels \(x y z\); the library has \(a b c\)"):
        other.add_task("u", demos, seg)
    with pytest.raises(
        LibraryError,
        match=r"task 'u': demos\[0\] \('d0'\) has 24 rows but the segmentation has 12 labels",
    ):
        library.add_task("u", demos, seg.__class__.from_labels([[0] * 12, [0] * 24]))
    bad_frames = frames_for(seg, {})
    bad_frames["demos"][0]["segments"] = bad_frames["demos"][0]["segments"][:1]
    with pytest.raises(LibraryError, match=r"frames demos\[0\] lists segments"):
        library.add_task("u", demos, seg, frames=bad_frames)
    assert [t.name for t in library.tasks] == ["t"]
    with pytest.raises(LibraryError, match=r"no skill 7 \(ids: \[0, 1\]\)"):
        library.skill(7)


def test_merge_remaps_ids_and_keeps_tasks(seed: int) -> None:
    a = make_library(seed, n_tasks=2)
    b = SkillLibrary(a.channels, a.order, a.normalizer)
    rng = np.random.default_rng(seed + 1)
    demos, seg = make_task(rng, [0, 1], prefix="b")
    b.add_task("other", demos, seg, frames=frames_for(seg, {0: "cup"}))
    before = [s.stats.n for s in a.skills]
    merged = a.merge(b, skill_map={1: 2})  # b's skill 1 is a's skill 2
    assert [s.stats.n for s in a.skills] == before  # inputs unchanged
    assert merged.skill_ids == (0, 1, 2, 3, 4)  # b's skill 0 -> 4 (a had 0..3)
    assert [t.name for t in merged.tasks] == ["task0", "task1", "other"]
    task = merged.task("other")
    np.testing.assert_array_equal(np.unique(task.segmentation.demos[0].labels), [2, 4])
    assert dict(task.skill_map) == {0: 4, 1: 2}
    assert [s.skill for s in task.frames.demos[0].segments] == [4, 2]
    combined = merged.skill(2)
    assert combined.stats.n == a.skill(2).stats.n + b.skill(1).stats.n
    assert combined.tasks == ("task0", "other")
    assert merged.skill(4).stats.equals(b.skill(0).stats)
    assert merged.skill(4).name == "skill4"  # default names follow the new id
    assert dict(merged.skill(4).frames) == {"cup": 2}
    assert merged.skill(4).segments[0] == SkillSegment("other", "b0", 0, 12)


def test_merge_rejects_incompatible_libraries(seed: int) -> None:
    a = make_library(seed, n_tasks=1)
    with pytest.raises(LibraryError, match="channels"):
        a.merge(SkillLibrary(("p", "q", "r"), 1, None))
    with pytest.raises(LibraryError, match="AR order 1 and 2"):
        a.merge(SkillLibrary(a.channels, 2, a.normalizer))
    with pytest.raises(LibraryError, match="different normalisations"):
        a.merge(SkillLibrary(a.channels, 1, None))
    other_norm = {"scale": [1.0, 1.0, 1.0], "mean": [0.0, 0.0, 0.0], "orientation": "paper"}
    with pytest.raises(LibraryError, match="different normalisations"):
        a.merge(SkillLibrary(a.channels, 1, other_norm))
    with pytest.raises(LibraryError, match=r"tasks named \['task0'\]"):
        a.merge(make_library(seed, n_tasks=1))
    with pytest.raises(LibraryError, match="no skill 9"):
        a.merge(SkillLibrary(a.channels, 1, a.normalizer), skill_map={9: 0})
