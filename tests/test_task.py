"""``demoskill.learn`` and ``Task``: the one public path, its decisions, and saving a task."""

from __future__ import annotations

import io
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import demoskill
from demoskill._archive import load_arrays, write_named_archive
from demoskill.dmp import DMP, PoseDMP
from demoskill.exceptions import DemoskillError, LibraryError, ReplayError
from demoskill.io import save_demonstration
from demoskill.preprocess import RESAMPLE_ABOVE
from demoskill.replay import Plan
from demoskill.segment.result import Segmentation
from synthetic_tasks import HOME, TASK_FRAMES, pick_place_task, random_scene, reach_offset

README = Path(__file__).resolve().parents[1] / "README.md"


def _ends(plan: Plan) -> np.ndarray:
    return np.array([plan.positions[plan.segment_end(k)] for k in range(plan.n_segments)])


def _expected_ends(scene) -> np.ndarray:
    return np.array([reach_offset(scene, "A", False)[0], HOME, reach_offset(scene, "B", False)[0],
                     HOME])  # fmt: skip


def _plans_equal(a: Plan, b: Plan, skills: bool = True) -> bool:
    """Bit-identical plans (``skills=False``: the skill ids may differ, as in a library)."""
    keys = [k for k in Plan._ARRAYS if skills or k != "skill"]
    same = all(np.array_equal(getattr(a, k), getattr(b, k)) for k in keys)
    return same and (a.frames, a.demo_name) == (b.frames, b.demo_name)


@pytest.fixture(scope="module")
def given_task():
    """The synthetic task learned from its true segmentation (no sampling)."""
    demos, seg = pick_place_task(7)
    return demos, seg, demoskill.learn(demos, segmentation=seg, name="pp")


def test_a_learned_task_reaches_moved_objects(given_task) -> None:
    demos, _, task = given_task
    assert [d.frames for d in task.frames.demos] == [TASK_FRAMES] * len(demos)
    assert [len(d) for d in task.dmps] == [4] * len(demos)
    assert all(isinstance(dmp, PoseDMP) for row in task.dmps for dmp in row)
    rng = np.random.default_rng(3)
    for _ in range(10):
        scene = random_scene(rng)
        plan = task.plan(scene)
        assert plan.frames == TASK_FRAMES
        assert np.linalg.norm(_ends(plan) - _expected_ends(scene), axis=1).max() < 0.01


def test_plan_uses_the_stored_dmps_and_never_fits(given_task, monkeypatch) -> None:
    _, _, task = given_task

    def refuse(*_args, **_kwargs):
        raise AssertionError("plan refitted a DMP")

    monkeypatch.setattr(PoseDMP, "fit", refuse)
    scene = random_scene(np.random.default_rng(5))
    plan = task.plan(scene)
    assert plan.n_segments == 4


def test_a_saved_task_plans_identically(given_task, tmp_path: Path) -> None:
    _, _, task = given_task
    task.save(tmp_path / "task")
    loaded = demoskill.Task.load(tmp_path / "task")
    assert loaded.name == "pp" and loaded.decisions == task.decisions
    assert loaded.settings["segmenter"] is None  # given, not sampled
    assert loaded.segmentation.to_dict() == task.segmentation.to_dict()
    rng = np.random.default_rng(11)
    for _ in range(3):
        scene = random_scene(rng)
        assert _plans_equal(task.plan(scene), loaded.plan(scene))
    # saving again over it keeps one array file (named by its checksum)
    task.save(tmp_path / "task")
    assert len(list((tmp_path / "task").glob("arrays-*.npz"))) == 1


def test_a_damaged_task_is_one_clear_error(given_task, tmp_path: Path) -> None:
    _, _, task = given_task
    root = tmp_path / "task"
    task.save(root)
    document = json.loads((root / "task.json").read_text())
    with pytest.raises(DemoskillError, match=r"task\.json is missing"):
        demoskill.Task.load(tmp_path / "nothing")
    broken = dict(document)
    broken["demos"] = [{**document["demos"][0], "scene": 3}, *document["demos"][1:]]
    (root / "task.json").write_text(json.dumps(broken))
    with pytest.raises(DemoskillError, match=r"field 'demos\[0\]\.scene' has type integer"):
        demoskill.Task.load(root)
    (root / "task.json").write_text(json.dumps({**document, "schema_version": 99}))
    with pytest.raises(DemoskillError, match="schema_version 99"):
        demoskill.Task.load(root)
    (root / "task.json").write_text(json.dumps(document))
    array_file = next(root.glob("arrays-*.npz"))
    data = bytearray(array_file.read_bytes())
    data[len(data) // 2] ^= 1
    array_file.write_bytes(bytes(data))
    with pytest.raises(DemoskillError, match="corrupted"):
        demoskill.Task.load(root)


def test_stored_dmps_are_checked_field_by_field_without_planning(
    given_task, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _, _, task = given_task
    root = tmp_path / "task"
    task.save(root)
    document = json.loads((root / "task.json").read_text())

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("loading a task planned a movement")

    monkeypatch.setattr(DMP, "plan_batch", refuse)  # every DMP plan goes through these
    monkeypatch.setattr(PoseDMP, "plan_batch", refuse)
    assert demoskill.Task.load(root).dmps[0][1].tau_ == task.dmps[0][1].tau_
    zero = json.loads(json.dumps(document))
    zero["dmps"][0][1]["children"]["position_dmp_"]["values"]["tau_"] = 0
    (root / "task.json").write_text(json.dumps(zero))
    field = r"dmps\[0\]\[1\]\.children\.position_dmp_\.values\.tau_"
    with pytest.raises(DemoskillError, match=rf"task\.json: field '{field}' is 0\.0; expected a"):
        demoskill.Task.load(root)
    arrays = load_arrays(io.BytesIO((root / document["arrays"]["file"]).read_bytes()))
    arrays["dmp_0_1/orientation_dmp_/_weights"][2, 1] = np.nan
    nan = {**document, "arrays": write_named_archive(root, "arrays", arrays)}
    (root / "task.json").write_text(json.dumps(nan))
    with pytest.raises(DemoskillError) as caught:
        demoskill.Task.load(root)
    assert str(caught.value) == (
        f"{root / nan['arrays']['file']}: array 'dmp_0_1/orientation_dmp_/_weights' holds "
        "values that are not finite"
    )
    # finite weights that overflow: nothing a field check sees, refused when planned
    arrays["dmp_0_1/orientation_dmp_/_weights"][2, 1] = 0.0
    for key in [k for k in arrays if k.endswith("_1/position_dmp_/_weights")]:
        arrays[key] = np.full_like(arrays[key], 1e307)  # their sum overflows
    huge = {**document, "arrays": write_named_archive(root, "arrays", arrays)}
    (root / "task.json").write_text(json.dumps(huge))
    monkeypatch.undo()
    loaded = demoskill.Task.load(root)
    with pytest.raises(ReplayError, match="segment 1 planned a movement that is not finite"):
        loaded.plan(random_scene(np.random.default_rng(3)))


@pytest.mark.filterwarnings("ignore::demoskill.dmp.DMPWarning")  # 5 sweeps: short segments
def test_preprocessing_is_decided_from_the_rate() -> None:
    """A 100 Hz recording is segmented at 10 Hz; a 10 Hz one at its rate; both smoothed."""
    demos, seg = pick_place_task(2, n_demos=3)
    fast = [d.replace(times=d.times / 10.0) for d in demos]  # the same rows at 100 Hz
    assert fast[0].rate > RESAMPLE_ABOVE
    task = demoskill.learn(fast, chains=1, iters=5, seed=0)
    assert "resampled to 10 Hz" in task.decisions["preprocess"]
    assert abs(task.demos[0].rate - 10.0) < 1e-9
    assert task.demos[0].n_steps == pytest.approx(fast[0].duration * 10 + 1, abs=1)
    kept = demoskill.learn(demos, segmentation=seg)
    assert "kept at that rate and smoothed" in kept.decisions["preprocess"]
    assert kept.demos[0].n_steps == demos[0].n_steps
    np.testing.assert_array_equal(kept.demos[0].times, demos[0].times)
    assert not np.allclose(kept.demos[0].values, demos[0].values)  # smoothed
    raw = demoskill.learn(demos, segmentation=seg, preprocess="none")
    np.testing.assert_array_equal(raw.demos[0].values, demos[0].values)


def test_learn_refuses_what_it_cannot_use() -> None:
    demos, seg = pick_place_task(2, n_demos=2)
    with pytest.raises(DemoskillError, match="no demonstrations"):
        demoskill.learn([])
    with pytest.raises(DemoskillError, match="not a Demonstration"):
        demoskill.learn([demos[0].values])
    with pytest.raises(DemoskillError, match="preprocess must be one of"):
        demoskill.learn(demos, preprocess="sometimes")
    with pytest.raises(DemoskillError, match="segmentation has 1 demonstrations; 2 were"):
        demoskill.learn(demos, segmentation=Segmentation.from_labels([seg.labels[0]]))
    with pytest.raises(DemoskillError, match=r"segmenter must be a BPARHMM .* got str"):
        demoskill.learn(demos, segmenter="paper")


@pytest.fixture(scope="module")
def sampled_task():
    """The synthetic task segmented by the default sampler (2 chains x 30 sweeps)."""
    demos, _ = pick_place_task(2, n_demos=3)
    return demos, demoskill.learn(demos, chains=2, iters=30, seed=0, jobs=1)


def test_learn_uses_the_defaults_and_records_them(sampled_task) -> None:
    """Without a segmenter, ``learn`` segments with ``BPARHMM()``'s settings: no frames, the
    noise prior from the first differences, S0 factor 2.5, the posterior rule."""
    from demoskill.segment.estimator import BPARHMM

    _, task = sampled_task
    default = BPARHMM()
    assert (default.frames, default.prior_scale, default.s0_factor) == ("none", "differences", 2.5)
    settings = task.segmentation.settings
    assert settings["prior_scale"] == "differences" and settings["s0_factor"] == 2.5
    assert settings["select"] == "posterior" and settings["frames"] == []
    recorded = task.settings["segmenter"]
    assert recorded == BPARHMM(n_chains=2, n_iter=30, equalize_speed="auto").model_settings()
    assert (task.settings["chains"], task.settings["iters"], task.settings["seed"]) == (2, 30, 0)


@pytest.mark.filterwarnings("ignore::demoskill.dmp.DMPWarning")  # 6 sweeps: short segments
def test_learn_segments_with_a_copy_of_the_segmenter_and_its_arguments_win() -> None:
    from demoskill.segment.estimator import BPARHMM

    demos, _ = pick_place_task(2, n_demos=3)
    segmenter = BPARHMM.paper(n_chains=3, n_iter=50, random_state=7, n_jobs=2)
    before = segmenter.get_params()
    task = demoskill.learn(demos, iters=6, seed=1, jobs=1, segmenter=segmenter)
    assert segmenter.get_params() == before and not hasattr(segmenter, "segmentation_")
    # learn's given arguments win (iters, seed); the others are the segmenter's (3 chains)
    assert (task.settings["chains"], task.settings["iters"], task.settings["seed"]) == (3, 6, 1)
    assert len(task.segmentation.chains) == 3
    paper = BPARHMM.paper(n_chains=3, n_iter=6, equalize_speed="auto").model_settings()
    assert task.settings["segmenter"] == paper
    settings = task.segmentation.settings
    assert settings["frames"] == [] and settings["prior_scale"] == "differences"
    assert (settings["s0_factor"], settings["select"]) == (0.75, "likelihood")
    # the same as naming those settings in learn's arguments
    same = demoskill.learn(demos, chains=3, iters=6, seed=1, jobs=2, segmenter=BPARHMM.paper())
    assert same.segmentation.to_dict() == task.segmentation.to_dict()


def test_a_sampled_task_keeps_its_segmenter_settings_and_plans_identically(
    tmp_path: Path,
) -> None:
    from demoskill.segment.estimator import BPARHMM

    demos, _ = pick_place_task(2, n_demos=3)
    task = demoskill.learn(demos, chains=2, iters=30, seed=0, jobs=1, segmenter=BPARHMM.framed())
    task.save(tmp_path / "task")
    loaded = demoskill.Task.load(tmp_path / "task")
    assert loaded.settings["segmenter"] == task.settings["segmenter"]
    assert loaded.settings["segmenter"]["frames"] == "auto"
    scene = random_scene(np.random.default_rng(1))
    assert _plans_equal(task.plan(scene), loaded.plan(scene))


def test_a_task_without_cartesian_channels_says_how_to_replay() -> None:
    demos, seg = pick_place_task(2, n_demos=2)
    joints = [d.replace(channels=tuple(f"j{k}" for k in range(8))) for d in demos]
    task = demoskill.learn(joints, segmentation=seg)
    assert task.frames is None and "no x y z" in task.decisions["frames"]
    with pytest.raises(ReplayError, match=r"lacks the channel\(s\) x y z .* --robot"):
        task.plan(demos[0].scene)


def test_library_add_relabels_and_open_adds_under_the_lock(given_task, tmp_path: Path) -> None:
    _, _, task = given_task
    library = demoskill.SkillLibrary()
    stored = library.add(task)
    assert stored.name == "pp" and library.channels == task.channels
    assert stored.skill_map == {0: 0, 1: 1} and len(library) == 2
    with pytest.raises(LibraryError, match="already has a task named 'pp'"):
        library.add(task)
    # two handles on one folder: the second sees the first's task and keeps it
    first = demoskill.SkillLibrary.open(tmp_path / "lib")
    second = demoskill.SkillLibrary.open(tmp_path / "lib")
    first.add(task, name="a")
    second.add(task, name="b")
    on_disk = demoskill.SkillLibrary.load(tmp_path / "lib")
    assert [t.name for t in on_disk.tasks] == ["a", "b"]
    assert [t.name for t in second.tasks] == ["a", "b"] and second.path == tmp_path / "lib"
    scene = random_scene(np.random.default_rng(2))
    assert _plans_equal(on_disk.task("b").plan(scene), task.plan(scene), skills=False)
    assert on_disk.task("b").plan(scene).segment_skills == (2, 3, 2, 3)  # library ids


def test_a_recognised_skill_merged_away_is_not_mapped(given_task) -> None:
    """A known skill that covered one row vanishes in the merge and leaves the map with it."""
    demos, seg, _ = given_task
    labels = [lab.copy() for lab in seg.labels]
    labels[0][5] = 7  # one row of "skill 7", a library skill
    noisy = Segmentation.from_labels(labels, [d.name for d in demos])
    noisy = Segmentation(noisy.demos, settings={"known_skills": {"7": 3, "0": 0}})
    task = demoskill.learn(demos, segmentation=noisy)
    assert 7 not in task.segmentation.skills
    assert task.recognised == {0: 0}


def _readme_python() -> str:
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) == 1, "the README has one Python example"
    return blocks[0]


def _write_inputs(folder: Path) -> None:
    demos, _ = pick_place_task(4)
    (folder / "demos").mkdir()
    for demo in demos:
        save_demonstration(demo, folder / "demos" / f"{demo.name}.npz")
    random_scene(np.random.default_rng(8)).save(folder / "scene.json")


def test_readme_example_and_the_cli_make_the_same_plan(tmp_path: Path) -> None:
    """The README's Python example, run as written, and ``demoskill learn && demoskill
    replay`` with their default settings give the same plan for the same seed."""
    code = _readme_python()
    assert len([line for line in code.splitlines() if line.strip()]) <= 6
    _write_inputs(tmp_path)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, check=True)
    cli = [sys.executable, "-m", "demoskill.cli"]
    subprocess.run([*cli, "learn", "demos", "--library", "lib", "--quiet"], cwd=tmp_path,
                   env=env, check=True)  # fmt: skip
    subprocess.run([*cli, "replay", "--library", "lib", "--scene", "scene.json", "--out",
                    "plan-cli.npz", "--quiet"], cwd=tmp_path, env=env, check=True)  # fmt: skip
    python_plan = Plan.load(tmp_path / "plan.npz")
    cli_plan = Plan.load(tmp_path / "plan-cli.npz")
    assert _plans_equal(python_plan, cli_plan)
    task = demoskill.Task.load(tmp_path / "task")
    assert _plans_equal(task.plan(Plan.load(tmp_path / "plan.npz").scene), cli_plan)
