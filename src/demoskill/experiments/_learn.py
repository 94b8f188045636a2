"""Interim stand-in for ``demoskill.learn`` and ``Task.plan`` until they land on main.

The experiments call :func:`learn` and replay through the returned task's ``plan(scene)``,
the public path of :mod:`demoskill.task`; this module does the same steps with today's
pieces (preprocessing of raw recordings, BP-AR-HMM, merging one-row segments, frames, replay
through frames_for_replay) and is removed when the public path is merged.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from demoskill.demo import Demonstration, Scene
from demoskill.frames import FrameAssignment, detect_frames, frames_for_replay
from demoskill.preprocess import preprocess_paper
from demoskill.replay import Plan, replay
from demoskill.segment.result import Segmentation, merge_short_segments


@dataclass(frozen=True)
class LearnedTask:
    demos: tuple[Demonstration, ...]
    segmentation: Segmentation
    frames: FrameAssignment

    def plan(self, scene: Scene) -> Plan:
        return replay(list(self.demos), self.segmentation, frames_for_replay(self.frames), scene)

    def __reduce__(self) -> tuple[Any, ...]:  # the frames' evidence is a mapping proxy
        parts = (self.demos, self.segmentation.to_dict(), self.frames.to_dict())
        return (_from_parts, parts)


def _from_parts(demos: Any, seg: dict, frames: dict) -> LearnedTask:
    return LearnedTask(demos, Segmentation.from_dict(seg), FrameAssignment.from_dict(frames))


def preprocessed(demos: Sequence[Demonstration]) -> list[Demonstration]:
    """The demonstrations as learn segments them: raw recordings resampled to 10 Hz, smoothed."""
    return [preprocess_paper(d)[0] if d.rate > 10.5 else d for d in demos]


def learn(
    demos: Sequence[Demonstration],
    chains: int = 10,
    iters: int = 1000,
    seed: Any = None,
    jobs: int | None = None,
    progress: bool = False,
    equalize_speed: bool = False,
    segmentation: Segmentation | None = None,
    library: Any = None,
) -> LearnedTask:
    demos = preprocessed(demos)
    if segmentation is None:
        from demoskill.segment.estimator import BPARHMM

        model = BPARHMM(equalize_speed=equalize_speed)
        raw = model.fit(demos, chains=chains, iters=iters, seed=seed, jobs=jobs,
                        progress=progress, library=library)  # fmt: skip
        segmentation = raw if library is not None else merge_short_segments(raw)
    return LearnedTask(tuple(demos), segmentation, detect_frames(segmentation, demos))
