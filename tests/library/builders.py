"""Synthetic tasks for the library tests: piecewise VAR(1) demonstrations with known labels."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from demoskill.demo import Demonstration
from demoskill.library import SkillLibrary
from demoskill.segment.result import Segmentation

CHANNELS = ("x", "y", "z")


def make_demo(
    rng: np.random.Generator,
    skills: Sequence[int],
    steps_per_segment: int,
    name: str,
    joints: bool = False,
) -> tuple[Demonstration, np.ndarray]:
    """A demonstration whose segment ``j`` drifts towards a goal set by ``skills[j]``."""
    values, labels = [], []
    state = np.zeros(len(CHANNELS))
    for skill in skills:
        goal = np.array([np.cos(skill), np.sin(skill), 0.1 * skill])
        for _ in range(steps_per_segment):
            state = state + 0.2 * (goal - state) + 0.01 * rng.standard_normal(len(CHANNELS))
            values.append(state.copy())
            labels.append(skill)
    values = np.array(values)
    times = 0.1 * np.arange(len(values))
    extra = {}
    if joints:
        extra = {"joints": rng.standard_normal((len(values), 2)), "joint_names": ("j1", "j2")}
    demo = Demonstration(
        times,
        values,
        CHANNELS,
        scene={
            "cup": [0.5, 0.1, 0.0],
            "plate": {"position": [0.2, -0.3, 0.0], "orientation": [0, 0, 0, 1]},
        },
        name=name,
        metadata={"source": "synthetic", "steps": steps_per_segment},
        **extra,
    )
    return demo, np.array(labels)


def make_task(
    rng: np.random.Generator,
    skills: Sequence[int],
    n_demos: int = 2,
    steps_per_segment: int = 12,
    prefix: str = "d",
) -> tuple[list[Demonstration], Segmentation]:
    demos, labels = [], []
    for i in range(n_demos):
        demo, lab = make_demo(rng, skills, steps_per_segment, f"{prefix}{i}", joints=i == 0)
        demos.append(demo)
        labels.append(lab)
    segmentation = Segmentation.from_labels(labels, [d.name for d in demos], settings={"seed": 7})
    return demos, segmentation


def frames_for(segmentation: Segmentation, frame_of_skill: dict[int, str | None]) -> dict:
    """The dict form of a FrameAssignment giving every segment its skill's frame."""
    return {
        "schema_version": 1,
        "threshold": 0.05,
        "full_pose": False,
        "robot_frame": "robot",
        "frame_names": ["robot", "cup", "plate"],
        "demos": [
            {
                "name": d.name,
                "segments": [
                    {
                        "start": s.start,
                        "end": s.end,
                        "skill": s.skill,
                        "frame": frame_of_skill.get(s.skill),
                        "evidence": {"robot": 1, "cup": 2},
                    }
                    for s in d.segments
                ],
            }
            for d in segmentation.demos
        ],
    }


def make_library(seed: int, n_tasks: int = 2, normalised: bool = True) -> SkillLibrary:
    """A library of ``n_tasks`` tasks; the second and later reuse skill 0 of the first."""
    from demoskill.preprocess import DifferenceNormalizer  # scipy.signal: slow to import

    rng = np.random.default_rng(seed)
    first_demos, first_seg = make_task(rng, [3, 5, 8], prefix="a")
    normalizer = DifferenceNormalizer().fit(first_demos) if normalised else None
    library = SkillLibrary(CHANNELS, order=1, normalizer=normalizer)
    library.add_task(
        "task0",
        first_demos,
        first_seg,
        frames=frames_for(first_seg, {3: "cup", 5: "robot", 8: None}),
    )
    for t in range(1, n_tasks):
        demos, seg = make_task(rng, [1, 2, 1], prefix=f"t{t}-")
        library.add_task(
            f"task{t}", demos, seg, frames=frames_for(seg, {1: "plate", 2: "cup"}), skill_map={1: 0}
        )
    return library


def demos_equal(a: Demonstration, b: Demonstration) -> bool:
    """Every field bit-identical."""
    same_joints = (a.joints is None and b.joints is None) or (
        a.joints is not None
        and b.joints is not None
        and np.array_equal(a.joints, b.joints)
        and a.joints.dtype == b.joints.dtype
    )
    return (
        np.array_equal(a.times, b.times)
        and np.array_equal(a.values, b.values)
        and a.values.dtype == b.values.dtype
        and a.channels == b.channels
        and same_joints
        and a.joint_names == b.joint_names
        and a.scene == b.scene
        and a.name == b.name
        and dict(a.metadata) == dict(b.metadata)
    )


def libraries_equal(a: SkillLibrary, b: SkillLibrary) -> bool:
    """Same skills (statistics bit-identical), tasks, demos, labels, frames and settings."""
    if (a.channels, a.order, a.normalizer_dict) != (b.channels, b.order, b.normalizer_dict):
        return False
    if [s.id for s in a.skills] != [s.id for s in b.skills]:
        return False
    for sa, sb in zip(a.skills, b.skills, strict=True):
        if (sa.name, dict(sa.frames), sa.segments) != (sb.name, dict(sb.frames), sb.segments):
            return False
        if not sa.stats.equals(sb.stats):
            return False
    if [t.name for t in a.tasks] != [t.name for t in b.tasks]:
        return False
    for ta, tb in zip(a.tasks, b.tasks, strict=True):
        if len(ta.demos) != len(tb.demos) or dict(ta.skill_map) != dict(tb.skill_map):
            return False
        if not all(demos_equal(x, y) for x, y in zip(ta.demos, tb.demos, strict=True)):
            return False
        if ta.segmentation.to_dict() != tb.segmentation.to_dict():
            return False
        if (ta.frames and ta.frames.to_dict()) != (tb.frames and tb.frames.to_dict()):
            return False
    return True


def task_named(
    name: str, steps_per_segment: int = 2000
) -> tuple[list[Demonstration], Segmentation]:
    """A large task that is a pure function of its name (so a parent can rebuild it)."""
    seed = int.from_bytes(name.encode(), "little") % (2**32)
    return make_task(
        np.random.default_rng(seed),
        [1, 2, 1],
        steps_per_segment=steps_per_segment,
        prefix=f"{name}-",
    )
