"""Coordinate-frame detection (paper section IV-C) on constructed cases with known answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from demoskill.demo import CARTESIAN_CHANNELS, Demonstration, Scene
from demoskill.exceptions import InvalidDemonstrationError, SegmentationError
from demoskill.frames import (
    DEFAULT_THRESHOLD_FRACTION,
    FrameAssignment,
    default_threshold,
    detect_frames,
)
from demoskill.segment.result import Segmentation

HOME = np.array([0.3, 0.0, 0.35])
ABOVE = np.array([0.0, 0.0, 0.05])
DOWN = np.array([1.0, 0.0, 0.0, 0.0])  # gripper pointing down, x y z w


def min_jerk(a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
    """n rows from just after ``a`` to exactly ``b`` (minimum-jerk profile)."""
    u = np.arange(1, n + 1) / n
    s = 10 * u**3 - 15 * u**4 + 6 * u**5
    return a + s[:, None] * (b - a)


def waypoint_demo(
    waypoints: list[np.ndarray], labels: list[int], scene: Scene, name: str, n: int = 15
) -> tuple[Demonstration, np.ndarray]:
    """A point-robot demonstration from HOME through ``waypoints``; one segment per waypoint."""
    rows = [HOME[None, :]]
    row_labels = [labels[0]]
    previous = HOME
    for point, label in zip(waypoints, labels, strict=True):
        rows.append(min_jerk(previous, point, n))
        row_labels += [label] * n
        previous = point
    xyz = np.concatenate(rows)
    values = np.column_stack([xyz, np.tile(DOWN, (len(xyz), 1)), np.zeros(len(xyz))])
    times = np.arange(len(xyz)) / 10.0
    demo = Demonstration(times, values, CARTESIAN_CHANNELS, scene=scene, name=name)
    return demo, np.array(row_labels)


def random_scene(rng: np.random.Generator, names: tuple[str, ...] = ("A", "B")) -> Scene:
    """Objects placed on the table at least 15 cm apart."""
    while True:
        xy = rng.uniform([0.45, -0.3], [0.75, 0.3], size=(len(names), 2))
        if len(names) < 2 or np.min(np.linalg.norm(xy[:, None] - xy[None], axis=2)[
            np.triu_indices(len(names), 1)
        ]) > 0.15:  # fmt: skip
            break
    return Scene({n: np.append(p, 0.02) for n, p in zip(names, xy, strict=True)})


def pick_place_task(rng: np.random.Generator, n_demos: int = 5, noise: float = 0.002):
    """Reach A (skill 0), home (1), reach B (skill 0 again), home (1)."""
    demos, labels = [], []
    for d in range(n_demos):
        scene = random_scene(rng)
        jitter = rng.normal(0.0, noise, size=(4, 3))
        points = [
            scene.position("A") + ABOVE + jitter[0],
            HOME + jitter[1],
            scene.position("B") + ABOVE + jitter[2],
            HOME + jitter[3],
        ]
        demo, lab = waypoint_demo(points, [0, 1, 0, 1], scene, f"demo{d}")
        demos.append(demo)
        labels.append(lab)
    return demos, Segmentation.from_labels(labels, names=[d.name for d in demos])


def test_object_and_robot_frames_are_found(rng: np.random.Generator) -> None:
    demos, seg = pick_place_task(rng)
    frames = detect_frames(seg, demos)
    for d in range(5):
        assert frames.frames_of(d) == ("A", "robot", "B", "robot")
        assert frames.is_complete(d)
        # every reach of A clusters with the other four in A's frame, every return home with
        # the other nine in the robot frame
        assert frames.demos[d].segments[0].evidence["A"] == 5
        assert frames.demos[d].segments[2].evidence["B"] == 5
        assert frames.demos[d].segments[1].evidence["robot"] == 10
    assert frames.frame("demo3", 2) == "B"
    assert frames.frame_names == ("robot", "A", "B")


def test_skill_seen_once_stays_unassigned(rng: np.random.Generator) -> None:
    demos, seg = pick_place_task(rng)
    # demo 1 gets an extra, unique skill (a wave to a random place) before its last return home
    scene = demos[1].scene
    points = [
        scene.position("A") + ABOVE,
        HOME,
        scene.position("B") + ABOVE,
        np.array([0.2, 0.4, 0.5]),
        HOME,
    ]
    demos[1], labels = waypoint_demo(points, [0, 1, 0, 7, 1], scene, "demo1")
    all_labels = seg.labels
    all_labels[1] = labels
    seg = Segmentation.from_labels(all_labels, names=[d.name for d in demos])
    frames = detect_frames(seg, demos)
    assert frames.frames_of(1) == ("A", "robot", "B", None, "robot")
    assert dict(frames.demos[1].segments[3].evidence) == {"robot": 1, "A": 1, "B": 1}
    assert frames.demos[1].unassigned == (3,)
    assert not frames.is_complete(1)
    assert all(frames.is_complete(d) for d in (0, 2, 3, 4))


def test_largest_cluster_wins_over_a_smaller_one(rng: np.random.Generator) -> None:
    demos, seg = pick_place_task(rng, noise=0.0)

    # Put A at the same place in demos 0 and 1: their reaches of A now also form a cluster of
    # two in the robot frame, which must lose to the cluster of five in A's frame. Likewise B at
    # the same place in demos 3 and 4 makes their four returns home cluster in B's frame
    # (size 4), which must lose to the robot frame (size 10).
    def with_scene(d: int, **moved: np.ndarray) -> None:
        objects = {n: demos[d].scene.position(n) for n in demos[d].scene.names} | moved
        scene = Scene(objects)
        points = [
            scene.position("A") + ABOVE,
            HOME,
            scene.position("B") + ABOVE,
            HOME,
        ]
        demos[d] = waypoint_demo(points, [0, 1, 0, 1], scene, f"demo{d}")[0]

    with_scene(1, A=demos[0].scene.position("A"))
    with_scene(4, B=demos[3].scene.position("B"))
    frames = detect_frames(seg, demos)
    assert frames.demos[0].segments[0].evidence["robot"] == 2
    assert frames.demos[0].segments[0].evidence["A"] == 5
    assert frames.frame(0, 0) == "A" and frames.frame(1, 0) == "A"
    assert frames.demos[3].segments[3].evidence["B"] == 4
    assert frames.frame(3, 3) == "robot" and frames.frame(4, 3) == "robot"


def test_ties_go_to_the_tighter_cluster_then_the_robot_frame(rng: np.random.Generator) -> None:
    # Object C always sits 10 cm from A, object D never moves. Reaching A (with 1 mm scatter):
    # A's and C's clusters both hold all five endpoints; C's positions carry extra 5 mm
    # scatter, so A's cluster is tighter and wins.
    demos, labels = [], []
    for d in range(5):
        scene = random_scene(rng, ("A", "B"))
        a = scene.position("A")
        c = a + np.array([0.1, 0.0, 0.0]) + rng.normal(0, 0.005, 3)
        scene = Scene({"A": a, "B": scene.position("B"), "C": c, "D": [0.9, 0.5, 0.0]})
        points = [a + ABOVE + rng.normal(0, 0.001, 3), HOME]
        demo, lab = waypoint_demo(points, [0, 1], scene, f"demo{d}")
        demos.append(demo)
        labels.append(lab)
    seg = Segmentation.from_labels(labels)
    frames = detect_frames(seg, demos)
    assert all(frames.frame(d, 0) == "A" for d in range(5))
    assert frames.demos[0].segments[0].evidence["C"] == 5
    # Returning exactly home: the robot frame and the fixed object D see identical clusters of
    # five (zero spread): the exact tie goes to the robot frame.
    assert frames.demos[0].segments[1].evidence["D"] == 5
    assert frames.demos[0].segments[1].evidence["robot"] == 5
    assert all(frames.frame(d, 1) == "robot" for d in range(5))


def test_default_threshold_is_a_fraction_of_the_workspace_and_scales(
    rng: np.random.Generator,
) -> None:
    demos, seg = pick_place_task(rng)
    xyz = np.concatenate([d.values[:, :3] for d in demos])
    extent = np.linalg.norm(xyz.max(axis=0) - xyz.min(axis=0))
    assert default_threshold(demos) == pytest.approx(DEFAULT_THRESHOLD_FRACTION * extent)
    frames = detect_frames(seg, demos)
    assert frames.threshold == pytest.approx(DEFAULT_THRESHOLD_FRACTION * extent)

    # the same task in millimetres gives the same frames and a threshold 1000 times larger
    def in_mm(demo: Demonstration) -> Demonstration:
        values = demo.values.copy()
        values[:, :3] *= 1000
        scene = Scene({n: 1000 * demo.scene.position(n) for n in demo.scene.names})
        return demo.replace(values=values, scene=scene)

    frames_mm = detect_frames(seg, [in_mm(d) for d in demos])
    assert frames_mm.threshold == pytest.approx(1000 * frames.threshold)
    assert [d.frames for d in frames_mm.demos] == [d.frames for d in frames.demos]
    # a threshold below the 2 mm scatter of the goals leaves everything unassigned
    tiny = detect_frames(seg, demos, threshold=1e-5)
    assert all(f is None for d in tiny.demos for f in d.frames)


def test_full_pose_frames_follow_object_orientation(rng: np.random.Generator) -> None:
    # The goal is 6 cm along each object's own x axis: it rotates with the object, so only the
    # full-pose frame makes the endpoints coincide.
    offset = np.array([0.06, 0.0, 0.03])
    demos, labels = [], []
    yaws = np.linspace(0, 2 * np.pi, 5, endpoint=False) + rng.uniform(0, 0.3)
    for d in range(5):
        base = random_scene(rng, ("A",))
        q = Rotation.from_euler("z", yaws[d]).as_quat()
        scene = Scene({"A": {"position": base.position("A"), "orientation": q}})
        goal = base.position("A") + Rotation.from_quat(q).apply(offset)
        demo, lab = waypoint_demo([goal, HOME], [0, 1], scene, f"demo{d}")
        demos.append(demo)
        labels.append(lab)
    seg = Segmentation.from_labels(labels)
    full = detect_frames(seg, demos, full_pose=True)
    assert full.full_pose
    assert [full.frame(d, 0) for d in range(5)] == ["A"] * 5
    assert full.demos[0].segments[0].evidence["A"] == 5
    # position-only: the goals lie on a 6 cm circle round A at 72 degree steps (7 cm apart),
    # farther apart than the threshold, so nothing clusters in A's frame
    plain = detect_frames(seg, demos)
    assert plain.threshold < 0.07
    assert all(plain.demos[d].segments[0].evidence["A"] == 1 for d in range(5))


def test_round_trip_and_summary(rng: np.random.Generator, tmp_path) -> None:
    demos, seg = pick_place_task(rng)
    frames = detect_frames(seg, demos)
    again = FrameAssignment.from_dict(frames.to_dict())
    assert again.to_dict() == frames.to_dict()
    frames.save(tmp_path / "frames.json")
    loaded = FrameAssignment.load(tmp_path / "frames.json")
    assert [d.frames for d in loaded.demos] == [d.frames for d in frames.demos]
    assert loaded.threshold == frames.threshold
    text = frames.summary()
    lines = text.splitlines()
    assert len(lines) == 2 + 5 * 4  # title, header, one row per segment
    assert lines[1].split() == ["demo", "seg", "rows", "skill", "frame", "robot", "A", "B"]
    assert lines[2].split()[:5] == ["demo0", "0", "0:16", "0", "A"]
    assert lines[2].split()[6] == "5"


def test_bad_input_is_reported(rng: np.random.Generator) -> None:
    demos, seg = pick_place_task(rng)
    renamed = [d.replace(scene=Scene({"robot": d.scene.position("A")})) for d in demos]
    with pytest.raises(InvalidDemonstrationError, match="object named 'robot'"):
        detect_frames(seg, renamed)
    assert detect_frames(seg, renamed, robot_frame="torso").frame(0, 1) == "torso"
    with pytest.raises(InvalidDemonstrationError, match="no orientation"):
        detect_frames(seg, demos, full_pose=True)
    with pytest.raises(InvalidDemonstrationError, match="positive"):
        detect_frames(seg, demos, threshold=0.0)
    short = demos[0].replace(times=demos[0].times[:-1], values=demos[0].values[:-1])
    with pytest.raises(SegmentationError, match="rows"):
        detect_frames(seg, [short, *demos[1:]])
    no_xyz = [d.replace(channels=tuple(f"c{j}" for j in range(8))) for d in demos]
    with pytest.raises(InvalidDemonstrationError, match="no x y z"):
        detect_frames(seg, no_xyz)
    with pytest.raises(SegmentationError, match=r"field 'demos\[0\]\.segments' is missing"):
        FrameAssignment.from_dict({"demos": [{"name": "x"}]})


def test_an_object_missing_from_one_demonstration(rng: np.random.Generator) -> None:
    demos, seg = pick_place_task(rng)
    demos[4] = demos[4].replace(scene=Scene({"A": demos[4].scene.position("A")}))
    frames = detect_frames(seg, demos)
    assert "B" not in frames.demos[4].segments[2].evidence
    assert frames.demos[0].segments[2].evidence["B"] == 4
    assert [frames.frame(d, 2) for d in range(4)] == ["B"] * 4
    # demo 4's reach of B has no frame to cluster in but the robot's and A's
    assert frames.frame(4, 2) is None


def test_identical_scenes_tie_goes_to_the_robot_frame_not_to_rounding(
    rng: np.random.Generator,
) -> None:
    # Every demonstration has the same scene, so each skill's endpoints make the same clusters
    # in every frame, with spreads equal up to rounding of p - p_o. The documented rule must
    # decide (robot frame first, then alphabetical), never the last bits of the spreads.
    for _ in range(20):
        scene = Scene({"B": rng.uniform(0.3, 0.7, 3), "A": rng.uniform(0.3, 0.7, 3)})
        goal = rng.uniform(0.2, 0.8, 3)
        demos, labels = [], []
        for d in range(2):
            demo, lab = waypoint_demo([goal + rng.normal(0, 0.003, 3)], [0], scene, f"d{d}")
            demos.append(demo)
            labels.append(lab)
        frames = detect_frames(Segmentation.from_labels(labels), demos)
        evidence = frames.demos[0].segments[0].evidence
        assert evidence == {"robot": 2, "A": 2, "B": 2}
        assert frames.frame(0, 0) == "robot" and frames.frame(1, 0) == "robot"


def test_absorb_unassigned_joins_each_frameless_segment_to_the_next():
    from demoskill.frames import DemoFrames, FrameAssignment, SegmentFrame, absorb_unassigned

    segs = (
        SegmentFrame(0, 5, 0, None),
        SegmentFrame(5, 9, 1, "red"),
        SegmentFrame(9, 10, 2, None),
        SegmentFrame(10, 20, 3, "robot"),
        SegmentFrame(20, 22, 4, None),
    )
    lonely = (SegmentFrame(0, 4, 0, None),)
    frames = FrameAssignment(
        (DemoFrames("a", segs), DemoFrames("b", lonely)), ("robot", "red"), 0.05
    )
    out = absorb_unassigned(frames)
    got = [(s.start, s.end, s.skill, s.frame) for s in out.demos[0].segments]
    assert got == [(0, 9, 1, "red"), (9, 22, 3, "robot")]
    assert out.is_complete(0)
    # nothing to join a demonstration's segments to: left unassigned
    assert out.demos[1].segments[0].frame is None and not out.is_complete(1)


def test_frames_for_replay_keeps_the_paper_rule_when_a_demo_is_complete():
    from demoskill.frames import DemoFrames, FrameAssignment, SegmentFrame, frames_for_replay

    partial = DemoFrames("a", (SegmentFrame(0, 3, 0, None), SegmentFrame(3, 6, 1, "red")))
    complete = DemoFrames("b", (SegmentFrame(0, 6, 1, "red"),))
    both = FrameAssignment((partial, complete), ("robot", "red"), 0.05)
    assert frames_for_replay(both) is both
    only_partial = FrameAssignment((partial,), ("robot", "red"), 0.05)
    absorbed = frames_for_replay(only_partial)
    assert [(s.start, s.end, s.frame) for s in absorbed.demos[0].segments] == [(0, 6, "red")]
