"""Task replay (paper section IV-D) on a synthetic point-robot task, without the simulator.

The task: reach object A, return home, reach object B, return home. Five demonstrations with A
and B moved around the table; the segmentation comes from the construction. Replay in random new
scenes must end every segment within 1 cm of where its object now is (or of home).
"""

from __future__ import annotations

import json
from types import SimpleNamespace

import hypothesis.strategies as st
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from demoskill.demo import CARTESIAN_CHANNELS, Demonstration, Scene
from demoskill.exceptions import ReplayError
from demoskill.frames import (
    FrameAssignment,
    detect_frames,
)
from demoskill.replay import (
    Plan,
    check_frames_match,
    default_dmp_factory,
    fit_segment_dmps,
    nearest_demonstration,
    replay,
    scene_distance,
    shift_goal,
)
from demoskill.segment.result import Segmentation
from demoskill.task import Task
from synthetic_tasks import (
    HOME,
    RATE,
    TASK_FRAMES,
    known_frames,
    pick_place_task,
    random_scene,
    reach_offset,
)


def _have_pose_dmp() -> bool:
    try:
        from demoskill.dmp import PoseDMP  # noqa: F401
    except ImportError:
        return False
    return True


HAVE_POSE_DMP = _have_pose_dmp()


class MinimumJerkPrimitive:
    """A stand-in movement primitive with the DMP interface: min-jerk from start to goal over the
    demonstrated duration (componentwise, quaternions renormalised by replay)."""

    def fit(self, times: np.ndarray, values: np.ndarray, name=None) -> MinimumJerkPrimitive:
        self.duration_ = float(times[-1] - times[0])
        return self

    def plan(self, start, goal, tau=None, dt=0.1):
        tau = self.duration_ if tau is None else tau
        times = np.arange(0.0, tau + 0.5 * dt, dt)
        u = np.clip(times / tau, 0.0, 1.0)
        s = 10 * u**3 - 15 * u**4 + 6 * u**5
        positions = np.asarray(start) + s[:, None] * (np.asarray(goal) - np.asarray(start))
        return SimpleNamespace(times=times, positions=positions, velocities=None)


def pose_dmp_factory(orientation: str = "quaternion"):
    from demoskill.dmp import PoseDMP

    return PoseDMP(orientation=orientation)


needs_pose_dmp = pytest.mark.skipif(not HAVE_POSE_DMP, reason="demoskill.dmp.PoseDMP not there")

PRIMITIVES = [
    pytest.param(MinimumJerkPrimitive, id="min-jerk"),
    pytest.param(
        lambda: pose_dmp_factory("componentwise"), id="PoseDMP-componentwise", marks=needs_pose_dmp
    ),
    pytest.param(pose_dmp_factory, id="PoseDMP-quaternion", marks=needs_pose_dmp),
]


def expected_ends(scene: Scene, full_pose: bool = False) -> list[np.ndarray]:
    return [
        reach_offset(scene, "A", full_pose)[0],
        HOME,
        reach_offset(scene, "B", full_pose)[0],
        HOME,
    ]


def fitted_task(demos, seg, frames, factory=None) -> Task:
    """A :class:`Task` of the given parts, one DMP of ``factory`` per frame segment."""
    factory = factory or default_dmp_factory()
    dmps = [
        fit_segment_dmps(d, frames.demos[i].segments, factory, index=i) for i, d in enumerate(demos)
    ]
    return Task("test", demos, seg, frames, dmps)


def segment_end_errors(plan: Plan, scene: Scene, full_pose: bool = False) -> np.ndarray:
    ends = [plan.positions[plan.segment_end(k)] for k in range(plan.n_segments)]
    return np.linalg.norm(np.array(ends) - np.array(expected_ends(scene, full_pose)), axis=1)


# -- the must-show: 100 random scenes -------------------------------------------------------
@pytest.mark.parametrize("factory", PRIMITIVES)
def test_replay_reaches_moved_objects_in_100_scenes(seed: int, factory) -> None:
    demos, seg = pick_place_task(seed)
    replayer = fitted_task(demos, seg, known_frames(seg), factory)
    rng = np.random.default_rng(seed + 1)
    worst = 0.0
    for _ in range(100):
        scene = random_scene(rng)
        plan = replayer.plan(scene)
        assert plan.frames == TASK_FRAMES
        assert plan.demo_index == int(np.argmin([scene_distance(scene, d.scene) for d in demos]))
        worst = max(worst, float(segment_end_errors(plan, scene).max()))
    print(f"worst segment-end error over 100 scenes: {worst * 1000:.2f} mm")
    assert worst < 0.01


@pytest.mark.parametrize("factory", PRIMITIVES)
def test_detected_frames_feed_replay_end_to_end(seed: int, factory) -> None:
    demos, seg = pick_place_task(seed)
    frames = detect_frames(seg, demos)
    assert [d.frames for d in frames.demos] == [TASK_FRAMES] * 5
    replayer = fitted_task(demos, seg, frames, factory)
    rng = np.random.default_rng(seed + 2)
    for _ in range(10):
        scene = random_scene(rng)
        plan = replayer.plan(scene)
        assert segment_end_errors(plan, scene).max() < 0.01


@pytest.mark.parametrize("factory", PRIMITIVES)
def test_full_pose_goals_rotate_with_their_objects(seed: int, factory) -> None:
    demos, seg = pick_place_task(seed, full_pose=True)
    frames = detect_frames(seg, demos, full_pose=True)
    assert [d.frames for d in frames.demos] == [TASK_FRAMES] * 5
    replayer = fitted_task(demos, seg, frames, factory)
    # the same frames, position only
    plain = fitted_task(demos, seg, known_frames(seg), factory)
    rng = np.random.default_rng(seed + 3)
    plain_worst = 0.0
    for _ in range(10):
        scene = random_scene(rng, yaw=True)
        plan = replayer.plan(scene)
        assert segment_end_errors(plan, scene, full_pose=True).max() < 0.01
        for k, name in [(0, "A"), (2, "B")]:
            yaw = reach_offset(scene, name, True)[1]
            want = Rotation.from_euler("z", yaw) * Rotation.from_euler("x", np.pi)
            got = Rotation.from_quat(plan.quaternions[plan.segment_end(k)])
            # 3 degrees: the DMPs stop within 1 % of each channel's range of the goal
            assert (want.inv() * got).magnitude() < 0.05
        plan_plain = plain.plan(scene)
        plain_worst = max(plain_worst, segment_end_errors(plan_plain, scene, True).max())
    # translating alone misses the rotated approach point (4 cm from the object's centre)
    assert plain_worst > 0.02


# -- choosing the demonstration ------------------------------------------------------------
def test_nearest_complete_demonstration_is_chosen(seed: int) -> None:
    demos, seg = pick_place_task(seed)
    frames = known_frames(seg)
    for d in range(5):
        assert nearest_demonstration(demos, frames, demos[d].scene) == d
    # demo 2 with an unassigned segment is never chosen, even in its own scene
    partial = known_frames(seg).to_dict()
    partial["demos"][2]["segments"][1]["frame"] = None
    partial = FrameAssignment.from_dict(partial)
    others = [scene_distance(demos[2].scene, demos[d].scene) for d in (0, 1, 3, 4)]
    assert (
        nearest_demonstration(demos, partial, demos[2].scene)
        == [0, 1, 3, 4][int(np.argmin(others))]
    )
    plan = replay(demos, seg, partial, demos[2].scene, dmp_factory=MinimumJerkPrimitive)
    assert plan.demo_index != 2
    # a demonstration that shares no object with the scene is not "at distance 0"
    robot_only = known_frames(seg, ("robot",) * 4)
    demos[0] = demos[0].replace(scene=Scene())
    assert nearest_demonstration(demos, robot_only, demos[3].scene) == 3
    assert nearest_demonstration(demos, robot_only, Scene()) == 0


def test_replay_errors_name_what_is_missing(seed: int) -> None:
    demos, seg = pick_place_task(seed)
    frames = known_frames(seg, ("A", "robot", None, "robot"))
    with pytest.raises(ReplayError, match=r"no demonstration has a frame.*demos\[0\] \('demo0'\): "
                       r"segment\(s\) 2 \(skill 0\)"):  # fmt: skip
        replay(demos, seg, frames, demos[0].scene, dmp_factory=MinimumJerkPrimitive)
    only_a = Scene({"A": [0.5, 0.0, 0.02], "C": [0.6, 0.1, 0.02]})
    with pytest.raises(ReplayError, match=r"lacks an object.*'B'.*objects in the scene: A, C"):
        replay(demos, seg, known_frames(seg), only_a, dmp_factory=MinimumJerkPrimitive)
    with pytest.raises(ReplayError, match="other segments"):
        check_frames_match(demos[::-1], Segmentation.from_labels(seg.labels[::-1]), frames)
    with pytest.raises(ReplayError, match="full-pose replay needs"):
        replay(
            demos,
            seg,
            known_frames(seg, full_pose=True),
            random_scene(np.random.default_rng(seed)),
            dmp_factory=MinimumJerkPrimitive,
        )


# -- goals, plan structure, files, figure --------------------------------------------------
def test_shift_goal_follows_the_frame() -> None:
    goal = np.array([0.6, 0.1, 0.1, 0.0, 0.0, 0.0, 1.0, 0.5])
    q90 = Rotation.from_euler("z", 90, degrees=True).as_quat()
    old = Scene({"A": {"position": [0.5, 0.0, 0.0], "orientation": [0, 0, 0, 1]}})
    new = Scene({"A": {"position": [0.0, 0.5, 0.0], "orientation": q90}})
    assert np.array_equal(shift_goal(goal, "robot", old, new), goal)
    np.testing.assert_allclose(shift_goal(goal, "A", old, new), [0.1, 0.6, 0.1, 0, 0, 0, 1, 0.5])
    full = shift_goal(goal, "A", old, new, full_pose=True)
    # 10 cm along x of A, turned 90 degrees: 10 cm along y of the base, from A's new place
    np.testing.assert_allclose(full[:3], [-0.1, 0.6, 0.1], atol=1e-12)
    np.testing.assert_allclose(full[3:7], q90, atol=1e-12)
    assert full[7] == 0.5


@settings(max_examples=50, deadline=None)
@given(
    arrays(np.float64, 3, elements=st.floats(-1, 1)),
    arrays(np.float64, 3, elements=st.floats(-1, 1)),
    arrays(np.float64, 3, elements=st.floats(-1, 1)),
    st.integers(0, 2**32 - 1),
)
def test_full_pose_shift_keeps_the_goal_fixed_in_the_object(p_old, p_new, p_goal, seed) -> None:
    rotations = Rotation.random(3, random_state=seed).as_quat()
    old = Scene({"A": {"position": p_old, "orientation": rotations[0]}})
    new = Scene({"A": {"position": p_new, "orientation": rotations[1]}})
    goal = np.concatenate([p_goal, rotations[2], [0.3]])
    moved = shift_goal(goal, "A", old, new, full_pose=True)
    # the goal's pose relative to the object is the same before and after
    r_old, r_new = Rotation.from_quat(rotations[0]), Rotation.from_quat(rotations[1])
    np.testing.assert_allclose(
        r_new.inv().apply(moved[:3] - p_new), r_old.inv().apply(p_goal - p_old), atol=1e-9
    )
    before = r_old.inv() * Rotation.from_quat(rotations[2])
    after = r_new.inv() * Rotation.from_quat(moved[3:7])
    assert (before.inv() * after).magnitude() < 1e-9
    # and shifting back returns it
    back = shift_goal(moved, "A", new, old, full_pose=True)
    np.testing.assert_allclose(back[:3], goal[:3], atol=1e-9)
    assert abs(abs(np.dot(back[3:7], goal[3:7])) - 1.0) < 1e-9
    assert back[7] == 0.3


def test_plan_structure_and_start(seed: int) -> None:
    demos, seg = pick_place_task(seed)
    scene = random_scene(np.random.default_rng(seed))
    start = demos[0].values[0] + np.array([0.02, -0.01, 0.0, 0, 0, 0, 0, 0])
    plan = replay(
        demos, seg, known_frames(seg), scene, dmp_factory=MinimumJerkPrimitive, start=start
    )
    assert np.all(np.diff(plan.times) > 0)
    assert np.array_equal(np.unique(plan.segment), [0, 1, 2, 3])
    assert np.all(np.diff(plan.segment) >= 0)
    np.testing.assert_array_equal(plan.skill, np.array([0, 1, 0, 1])[plan.segment])
    np.testing.assert_allclose(np.linalg.norm(plan.quaternions, axis=1), 1.0)
    np.testing.assert_allclose(plan.positions[0], start[:3])
    # the demonstrated rate is kept, and segments join without a jump
    np.testing.assert_allclose(np.diff(plan.times), 1 / RATE)
    assert np.max(np.linalg.norm(np.diff(plan.positions, axis=0), axis=1)) < 0.08
    np.testing.assert_allclose(plan.goals[1, :3], demos[plan.demo_index].values[
        seg.segments(plan.demo_index)[1].end - 1, :3])  # fmt: skip
    assert plan.values.shape == (plan.n_steps, 8)


def test_plan_save_load_round_trip(seed: int, tmp_path) -> None:
    demos, seg = pick_place_task(seed)
    scene = random_scene(np.random.default_rng(seed))
    plan = replay(demos, seg, known_frames(seg), scene, dmp_factory=MinimumJerkPrimitive)
    plan.save(tmp_path / "plan.npz")
    assert [p.name for p in tmp_path.iterdir()] == ["plan.npz"]  # no temporary file left
    loaded = Plan.load(tmp_path / "plan.npz")
    for name in Plan._ARRAYS:
        np.testing.assert_array_equal(getattr(loaded, name), getattr(plan, name))
    assert loaded.frames == plan.frames and loaded.scene == scene
    assert (loaded.demo_index, loaded.demo_name) == (plan.demo_index, plan.demo_name)
    (tmp_path / "bad.npz").write_bytes(b"not a plan")
    with pytest.raises(ReplayError, match=r"bad\.npz"):
        Plan.load(tmp_path / "bad.npz")


def test_plot_plan_draws_every_segment(seed: int, tmp_path) -> None:
    from demoskill.viz.plan import plot_plan

    demos, seg = pick_place_task(seed)
    scene = random_scene(np.random.default_rng(seed))
    plan = replay(demos, seg, known_frames(seg), scene, dmp_factory=MinimumJerkPrimitive)
    fig = plot_plan(plan, demos, path=tmp_path / "plan.png")
    assert (tmp_path / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ax3d, top = fig.axes
    assert len(ax3d.lines) == 1 + plan.n_segments
    assert len(top.lines) == 1 + plan.n_segments  # the demonstration and one line per segment
    labels = [t.get_text() for t in top.texts]
    assert labels == ["0", "1,3", "2", "A", "B"]  # goals (segments 1 and 3 both end home), objects
    legend = [t.get_text() for t in ax3d.get_legend().get_texts()]
    assert legend[1:] == ["0: skill 0 (A)", "1: skill 1 (robot)", "2: skill 0 (B)",
                          "3: skill 1 (robot)"]  # fmt: skip
    np.testing.assert_allclose(top.lines[1].get_xydata(), plan.positions[plan.segment == 0, :2])


# -- the command line ------------------------------------------------------------------------
def write_library(seed: int, path) -> list[Demonstration]:
    from demoskill.library import SkillLibrary
    from demoskill.task import learn

    demos, seg = pick_place_task(seed)
    library = SkillLibrary(CARTESIAN_CHANNELS)
    library.add_task("other", demos[:2], Segmentation.from_labels(seg.labels[:2]))
    library.add(learn(demos, segmentation=seg), name="pick-place")
    library.save(path)
    return demos


def write_scene(path, scene: Scene) -> None:
    path.write_text(json.dumps(scene.to_dict()))


def test_cli_reports_a_missing_object_in_one_line(seed: int, tmp_path, capsys) -> None:
    from demoskill.cli import main

    write_library(seed, tmp_path / "lib")
    write_scene(tmp_path / "scene.json", Scene({"A": [0.5, 0.0, 0.02]}))
    code = main(["replay", "--library", str(tmp_path / "lib"), "--scene",
                 str(tmp_path / "scene.json"), "--out", str(tmp_path / "plan.npz")])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "'B'" in err[0] and "objects in the scene: A" in err[0]
    assert not (tmp_path / "plan.npz").exists()
    # the other task was given as a segmentation, without DMPs: asking for it says so
    code = main(["replay", "--library", str(tmp_path / "lib"), "--scene",
                 str(tmp_path / "scene.json"), "--task", "other"])  # fmt: skip
    assert code == 2 and "has no DMPs" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text("{not json")
    code = main(["replay", "--library", str(tmp_path / "lib"), "--scene",
                 str(tmp_path / "bad.json")])  # fmt: skip
    assert code == 2 and "bad.json: not valid JSON" in capsys.readouterr().err
    # output problems are one line too, and a bad figure format fails before the plan is made
    scene = tmp_path / "full.json"
    write_scene(scene, random_scene(np.random.default_rng(seed)))
    code = main(["replay", "--library", str(tmp_path / "lib"), "--scene", str(scene), "--out",
                 str(tmp_path / "plan.npz"), "--plot", str(tmp_path / "plan.bmp")])  # fmt: skip
    (line,) = capsys.readouterr().err.splitlines()
    assert code == 2 and f"{tmp_path / 'plan.bmp'}: cannot write a figure as 'bmp'" in line
    assert not (tmp_path / "plan.npz").exists()
    (tmp_path / "taken.npz").mkdir()
    code = main(["replay", "--library", str(tmp_path / "lib"), "--scene", str(scene),
                 "--out", str(tmp_path / "taken.npz"), "--quiet"])  # fmt: skip
    (line,) = capsys.readouterr().err.splitlines()
    assert code == 2
    assert line.endswith(f"{tmp_path / 'taken.npz'}: cannot replace it (Is a directory)")


@needs_pose_dmp
def test_cli_writes_plan_and_figure(seed: int, tmp_path, capsys) -> None:
    from demoskill.cli import main

    write_library(seed, tmp_path / "lib")
    scene = random_scene(np.random.default_rng(seed + 5))
    write_scene(tmp_path / "scene.json", scene)
    code = main(["replay", "--library", str(tmp_path / "lib"), "--scene",
                 str(tmp_path / "scene.json"), "--out", str(tmp_path / "plan.npz"),
                 "--plot", str(tmp_path / "plan.png")])  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0
    assert "task 'pick-place'" in out and out.count("frame robot") == 2
    plan = Plan.load(tmp_path / "plan.npz")
    assert plan.frames == TASK_FRAMES and plan.scene == scene
    assert segment_end_errors(plan, scene).max() < 0.01
    assert (tmp_path / "plan.png").stat().st_size > 1000


def test_spurious_boundaries_are_absorbed_and_replay_still_reaches_the_objects(seed) -> None:
    from demoskill.frames import absorb_unassigned

    demos, seg = pick_place_task(seed)
    # Cut every demonstration's first reach in two at a different point: the first pieces end
    # mid-air, cluster in no frame, and leave no demonstration complete.
    labels = []
    for d, lab in enumerate(seg.labels):
        lab = lab.copy() + 1
        first_end = seg.segments(d)[0].end
        lab[: first_end // 2 - d] = 0
        labels.append(lab)
    cut = Segmentation.from_labels(labels, names=[d.name for d in demos])
    frames = detect_frames(cut, demos)
    assert not any(frames.is_complete(i) for i in range(len(demos)))
    with pytest.raises(ReplayError, match="no demonstration has a frame for every segment"):
        replay(demos, cut, frames, random_scene(np.random.default_rng(seed)))
    absorbed = absorb_unassigned(frames)
    assert all(absorbed.is_complete(i) for i in range(len(demos)))
    replayer = fitted_task(demos, cut, absorbed)
    rng = np.random.default_rng(seed + 3)
    for _ in range(10):
        scene = random_scene(rng)
        plan = replayer.plan(scene)
        assert plan.n_segments == 4
        assert segment_end_errors(plan, scene).max() < 0.01
