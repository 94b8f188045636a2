"""Learning a task into a skill library: segment (with the library's skills), frames, DMPs, add.

The pipeline of ``demoskill learn`` (Niekum et al. 2012, sections IV and V-B):

1. segment the demonstrations with the BP-AR-HMM; when the library has skills they are the
   known features of the sampler (:mod:`demoskill.segment.known`), so a known motion gets the
   library's skill and only new motion gets a new one;
2. detect every segment's coordinate frame (:func:`demoskill.frames.detect_frames`), when the
   demonstrations have ``x y z`` channels;
3. fit one DMP per (library skill, frame) on all the segments of that skill in that frame
   (:class:`~demoskill.dmp.PoseDMP` for ``x y z qx qy qz qw [gripper]`` demonstrations, a
   :class:`~demoskill.dmp.DMP` of every channel otherwise) and store its weights;
4. add the task to the library (statistics of the new steps added to the known skills).

A new library takes its normalisation from the first task's demonstrations. The demonstrations
stored are the ones segmented (after ``preprocess`` when given), so the skills' statistics and
the stored segments refer to the same rows.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from demoskill._random import SeedLike
from demoskill.demo import CARTESIAN_CHANNELS, Demonstration, check_same_channels
from demoskill.dmp import DMP, DMPWarning, PoseDMP
from demoskill.exceptions import DemoskillError, LibraryError
from demoskill.library.model import SkillLibrary
from demoskill.segment.result import Segmentation, merge_short_segments

POSE_CHANNELS = CARTESIAN_CHANNELS[:7]


@dataclass(frozen=True, eq=False)
class LearnedTask:
    """What :func:`learn_task` did.

    Attributes
    ----------
    library : SkillLibrary
        The library with the task added (a new object when the library was new).
    task : str
    segmentation : Segmentation
        Of the segmented demonstrations, labels as the sampler reported them.
    skill_map : dict of int to int
        Segmentation label -> library id, for every label.
    recognised : dict of int to int
        The labels that were existing library skills -> their ids.
    frames : FrameAssignment or None
    dmps : dict of (int, str) to int
        (library id, frame) -> number of segments its DMP was fitted on.
    """

    library: SkillLibrary
    task: str
    segmentation: Segmentation
    skill_map: dict[int, int]
    recognised: dict[int, int]
    frames: Any
    dmps: dict[tuple[int, str], int]


def learn_task(
    demos: Sequence[Demonstration],
    library: SkillLibrary | None = None,
    task: str | None = None,
    chains: int = 10,
    iters: int = 1000,
    seed: SeedLike = None,
    jobs: int = 1,
    progress: bool | Callable[[int, int], None] = False,
    equalize_speed: bool = False,
) -> LearnedTask:
    """Segment ``demos`` (with ``library``'s skills if it has any) and add them as a task.

    Parameters
    ----------
    demos : sequence of Demonstration
        Same channels (those of ``library`` when given).
    library : SkillLibrary, optional
        Modified in place; default a new library with the demos' channels.
    task : str, optional
        Task name, default ``task<n>`` with ``n`` the number of tasks already there.
    chains, iters, seed, jobs, progress
        As :meth:`demoskill.segment.estimator.BPARHMM.fit`.
    equalize_speed : bool
        As :class:`~demoskill.segment.estimator.BPARHMM`; only for a new library (the sampler
        refuses it with known skills). The skills' statistics are then still taken from the
        demonstrations at their recorded rate.

    Returns
    -------
    LearnedTask
    """
    from demoskill.segment.estimator import BPARHMM

    demos = list(demos)
    if not demos:
        raise DemoskillError("no demonstrations to learn from")
    channels = check_same_channels(demos)
    model = BPARHMM(equalize_speed=equalize_speed)
    if library is not None and len(library):
        if tuple(channels) != library.channels:
            raise LibraryError(
                f"the demonstrations have channels ({' '.join(channels)}); the library has "
                f"({' '.join(library.channels)})"
            )
        seg = model.fit(demos, chains, iters, seed, jobs, progress, library=library)
        recognised = {int(k): int(v) for k, v in seg.settings["known_skills"].items()}
    else:
        seg = model.fit(demos, chains, iters, seed, jobs, progress)
        if library is None:
            library = SkillLibrary(channels, model.order, model.normalizer_)
        recognised = {}
    # one-row segments are boundary artefacts and cannot carry a DMP
    seg = merge_short_segments(seg)
    name = task if task is not None else f"task{len(library.tasks)}"
    frames = _frames(seg, demos)
    skill_map = library.add_task(name, demos, seg, frames, skill_map=recognised)
    dmps = _fit_dmps(library, demos, seg, frames, skill_map)
    return LearnedTask(library, name, seg, skill_map, recognised, frames, dmps)


def _frames(seg: Segmentation, demos: Sequence[Demonstration]) -> Any:
    if not {"x", "y", "z"} <= set(demos[0].channels):
        return None
    from demoskill.frames import detect_frames

    return detect_frames(seg, demos)


def _fit_dmps(
    library: SkillLibrary,
    demos: Sequence[Demonstration],
    seg: Segmentation,
    frames: Any,
    skill_map: dict[int, int],
) -> dict[tuple[int, str], int]:
    """One DMP per (library skill, frame) on all its segments; weights into the library."""
    groups: dict[tuple[int, str], list[tuple[np.ndarray, np.ndarray]]] = {}
    pose = set(POSE_CHANNELS) <= set(demos[0].channels)
    for i, demo in enumerate(demos):
        for j, s in enumerate(seg.segments(i)):
            if s.end - s.start < 2:
                continue
            frame = None if frames is None else frames.demos[i].segments[j].frame
            key = (skill_map[s.skill], frame or "none")
            times = demo.times[s.start : s.end]
            values = _dmp_values(demo, pose)[s.start : s.end]
            groups.setdefault(key, []).append((times - times[0], values))
    for (skill, frame), pieces in groups.items():
        dmp = _dmp(pose)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DMPWarning)  # short segments; weights still kept
            dmp.fit([t for t, _ in pieces], [v for _, v in pieces])
        library.set_dmp_weights(skill, frame, dmp.weights_)
    return {k: len(v) for k, v in groups.items()}


def _dmp_values(demo: Demonstration, pose: bool) -> np.ndarray:
    if not pose:
        return np.asarray(demo.values, dtype=float)
    names = [*POSE_CHANNELS, *(["gripper"] if "gripper" in demo.channels else [])]
    return np.column_stack([demo.channel(n) for n in names])


def _dmp(pose: bool) -> DMP | PoseDMP:
    return PoseDMP() if pose else DMP()
