"""The skill library in memory: skills, the tasks they came from, adding and merging.

Niekum et al. (2012), section V-B: a robot builds a library of skills over time and recognises
known skills in a new demonstration. A skill is kept as the VAR sufficient statistics of every
time step it explained (:mod:`demoskill.library.stats`), the frames its segments were seen in,
optional DMP weights per frame, and references to its segments. The statistics have a fixed size
per skill, so using the library as known features costs in the number of skills, not in the raw
data that built it.

All statistics are in the library's normalised coordinates (:attr:`SkillLibrary.normalizer`, a
:class:`~demoskill.preprocess.DifferenceNormalizer`); the demonstrations are stored as given.
Every task's segmentation is stored relabelled with library skill ids.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any, NamedTuple

import numpy as np

from demoskill.demo import Demonstration, check_same_channels
from demoskill.exceptions import DemoskillError, LibraryError
from demoskill.library.stats import SkillStats, var_sufficient_stats
from demoskill.segment.result import DemoSegmentation, Segmentation


class SkillSegment(NamedTuple):
    """Rows ``start:end`` (end exclusive) of demonstration ``demo`` of task ``task``."""

    task: str
    demo: str
    start: int
    end: int


class KnownFeatureStats(NamedTuple):
    """Stacked statistics of every library skill, in id order, for the sampler.

    Shapes: ``ids (K,)``, ``Sxx (K, D*r, D*r)``, ``Syx (K, D, D*r)``, ``Syy (K, D, D)``,
    ``n (K,)``.
    """

    ids: np.ndarray
    Sxx: np.ndarray
    Syx: np.ndarray
    Syy: np.ndarray
    n: np.ndarray


@dataclass(frozen=True, eq=False)
class LibrarySkill:
    """One skill of the library.

    Attributes
    ----------
    id : int
        Unique in the library, never reused after a merge.
    name : str
        A readable name (default ``skill<id>``).
    stats : SkillStats
        VAR sufficient statistics of every step the skill explained, normalised coordinates.
    frames : mapping of str to int
        Frame name -> number of the skill's segments assigned that frame.
    dmp_weights : mapping of str to ndarray
        Frame name -> DMP weights learned for the skill in that frame (any shape).
    segments : tuple of SkillSegment
        Where the skill was performed.
    """

    id: int
    name: str
    stats: SkillStats
    frames: Mapping[str, int] = field(default_factory=dict)
    dmp_weights: Mapping[str, np.ndarray] = field(default_factory=dict)
    segments: tuple[SkillSegment, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "id", int(self.id))
        object.__setattr__(
            self, "frames", MappingProxyType({str(k): int(v) for k, v in dict(self.frames).items()})
        )
        weights = {}
        for frame, value in dict(self.dmp_weights).items():
            array = np.array(value, dtype=np.float64, copy=True)
            array.flags.writeable = False
            weights[str(frame)] = array
        object.__setattr__(self, "dmp_weights", MappingProxyType(weights))
        object.__setattr__(self, "segments", tuple(SkillSegment(*s) for s in self.segments))

    @property
    def n_segments(self) -> int:
        return len(self.segments)

    @property
    def n_steps(self) -> int:
        """Number of time steps explained (``stats.n``)."""
        return self.stats.n

    @property
    def demonstrations(self) -> tuple[tuple[str, str], ...]:
        """Distinct ``(task, demo)`` pairs the skill was performed in, in first-seen order."""
        return tuple(dict.fromkeys((s.task, s.demo) for s in self.segments))

    @property
    def tasks(self) -> tuple[str, ...]:
        """Distinct task names, in first-seen order."""
        return tuple(dict.fromkeys(s.task for s in self.segments))


@dataclass(frozen=True, eq=False)
class Task:
    """A task as the library keeps it.

    Attributes
    ----------
    name : str
        Unique in the library.
    demos : tuple of Demonstration
        As given (not normalised); names unique within the task.
    segmentation : Segmentation
        Labels are **library** skill ids.
    frames : FrameAssignment, mapping or None
        The frame assignment (its skills relabelled to library ids), if any.
    skill_map : mapping of int to int
        Skill id of the original segmentation -> library id.
    """

    name: str
    demos: tuple[Demonstration, ...]
    segmentation: Segmentation
    frames: Any = None
    skill_map: Mapping[int, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "demos", tuple(self.demos))
        object.__setattr__(
            self, "skill_map", MappingProxyType({int(k): int(v) for k, v in self.skill_map.items()})
        )

    @property
    def frames_dict(self) -> dict[str, Any] | None:
        """The JSON form of :attr:`frames` (``None`` without frames)."""
        return _frames_to_dict(self.frames)


class SkillLibrary:
    """A persistent, growing library of skills (Niekum et al. 2012, section V-B).

    Parameters
    ----------
    channels : sequence of str
        Channel names every demonstration and skill shares (``D = len(channels)``).
    order : int
        AR order ``r`` of the skills' VAR models (default 1, the paper's).
    normalizer : DifferenceNormalizer, mapping or None
        The normalisation the statistics are expressed in (its ``to_dict`` form is stored).
        ``None``: statistics in the raw coordinates.

    Notes
    -----
    Save and load with :meth:`save` and :meth:`load` (see ``docs/library.md``).
    """

    def __init__(self, channels: Sequence[str], order: int = 1, normalizer: Any = None) -> None:
        self.channels: tuple[str, ...] = tuple(str(c) for c in channels)
        if not self.channels or len(set(self.channels)) != len(self.channels):
            raise LibraryError(f"library channels must be unique names; got {self.channels}")
        if int(order) != order or order < 1:
            raise LibraryError(f"AR order must be an integer >= 1; got {order!r}")
        self.order = int(order)
        self.normalizer = _as_normalizer(normalizer, len(self.channels))
        self._skills: dict[int, LibrarySkill] = {}
        self._tasks: dict[str, Task] = {}

    # -- queries -------------------------------------------------------------------------
    @property
    def skills(self) -> list[LibrarySkill]:
        """The skills, in id order."""
        return [self._skills[k] for k in sorted(self._skills)]

    @property
    def tasks(self) -> list[Task]:
        """The tasks, in the order they were added."""
        return list(self._tasks.values())

    @property
    def skill_ids(self) -> tuple[int, ...]:
        return tuple(sorted(self._skills))

    @property
    def n_dims(self) -> int:
        return len(self.channels)

    @property
    def normalizer_dict(self) -> dict[str, Any] | None:
        """JSON form of :attr:`normalizer` (``None`` when there is none)."""
        return None if self.normalizer is None else dict(self.normalizer.to_dict())

    def skill(self, skill_id: int) -> LibrarySkill:
        """The skill with id ``skill_id``; raises :class:`LibraryError` naming the known ids."""
        try:
            return self._skills[int(skill_id)]
        except (KeyError, TypeError, ValueError):
            raise LibraryError(
                f"the library has no skill {skill_id!r} (ids: {list(self.skill_ids)})"
            ) from None

    def task(self, name: str) -> Task:
        """The task called ``name``."""
        try:
            return self._tasks[name]
        except KeyError:
            raise LibraryError(
                f"the library has no task {name!r} (tasks: {list(self._tasks)})"
            ) from None

    def known_feature_stats(self) -> KnownFeatureStats:
        """Every skill's statistics stacked in id order (the sampler's known features)."""
        skills = self.skills
        k = self.n_dims * self.order
        d = self.n_dims
        if not skills:
            return KnownFeatureStats(
                np.zeros(0, np.int64),
                np.zeros((0, k, k)),
                np.zeros((0, d, k)),
                np.zeros((0, d, d)),
                np.zeros(0, np.int64),
            )
        return KnownFeatureStats(
            np.array([s.id for s in skills], dtype=np.int64),
            np.stack([s.stats.Sxx for s in skills]),
            np.stack([s.stats.Syx for s in skills]),
            np.stack([s.stats.Syy for s in skills]),
            np.array([s.stats.n for s in skills], dtype=np.int64),
        )

    def normalize(self, demo: Demonstration) -> np.ndarray:
        """``demo.values`` in the library's normalised coordinates, shape (T, D)."""
        values = np.asarray(demo.values, dtype=np.float64)
        return values if self.normalizer is None else self.normalizer.transform(values)

    def __len__(self) -> int:
        return len(self._skills)

    def __repr__(self) -> str:
        return (
            f"SkillLibrary({len(self._skills)} skills, {len(self._tasks)} tasks, "
            f"channels={' '.join(self.channels)!r}, order={self.order})"
        )

    # -- growing -------------------------------------------------------------------------
    def add_task(
        self,
        name: str,
        demos: Sequence[Demonstration],
        segmentation: Segmentation,
        frames: Any = None,
        skill_map: Mapping[int, int] | None = None,
        stats: Mapping[int, Any] | None = None,
        skill_names: Mapping[int, str] | None = None,
    ) -> dict[int, int]:
        """Add the result of a task: demonstrations, their segmentation and frames.

        Parameters
        ----------
        name : str
            Task name, unique in the library.
        demos : sequence of Demonstration
            With the library's channels, one per segmentation entry.
        segmentation : Segmentation
            One label per row of each demonstration.
        frames : FrameAssignment or its dict, optional
            Per demonstration, per segment, the frame (see :mod:`demoskill.frames`).
        skill_map : mapping of int to int, optional
            Segmentation skill -> existing library id, for skills recognised as known; their
            statistics, frames and segments are added to the library skill. Other skills become
            new library skills. Two segmentation skills may not map to the same library id.
        stats : mapping of int to statistics, optional
            Segmentation skill -> its sufficient statistics (``SkillStats`` or anything with
            ``Sxx Syx Syy n``), in the library's normalised coordinates. Computed from the demos
            with :func:`~demoskill.library.stats.var_sufficient_stats` for skills not given.
        skill_names : mapping of int to str, optional
            Names of new skills (by segmentation skill); default ``skill<id>``.

        Returns
        -------
        dict of int to int
            Segmentation skill -> library id, for every skill of the segmentation.
        """
        task = self._prepare_task(name, demos, segmentation, frames, skill_map or {})
        new_stats = self._task_stats(task, stats or {})
        names = dict(skill_names or {})
        segments: dict[int, list[SkillSegment]] = {k: [] for k in task.skill_map.values()}
        counts: dict[int, dict[str, int]] = {k: {} for k in task.skill_map.values()}
        for (segment, lib_id), frame in _iter_frames(task):
            segments[lib_id].append(segment)
            if frame is not None:
                counts[lib_id][frame] = counts[lib_id].get(frame, 0) + 1
        for seg_skill, lib_id in task.skill_map.items():
            addition = LibrarySkill(
                lib_id,
                str(names.get(seg_skill, f"skill{lib_id}")),
                new_stats[seg_skill],
                counts[lib_id],
                {},
                segments[lib_id],
            )
            self._skills[lib_id] = _combine(self._skills.get(lib_id), addition)
        self._tasks[task.name] = task
        return dict(task.skill_map)

    def set_dmp_weights(self, skill_id: int, frame: str, weights: np.ndarray) -> None:
        """Store DMP weights (any shape) for skill ``skill_id`` in frame ``frame``."""
        skill = self.skill(skill_id)
        weights_by_frame = dict(skill.dmp_weights)
        weights_by_frame[str(frame)] = np.asarray(weights, dtype=np.float64)
        self._skills[skill.id] = replace(skill, dmp_weights=weights_by_frame)

    def rename_skill(self, skill_id: int, name: str) -> None:
        """Give skill ``skill_id`` a new readable name."""
        skill = self.skill(skill_id)
        self._skills[skill.id] = replace(skill, name=str(name))

    def merge(
        self, other: SkillLibrary, skill_map: Mapping[int, int] | None = None
    ) -> SkillLibrary:
        """A new library with the skills and tasks of ``self`` and ``other``.

        ``self``'s skills keep their ids; ``other``'s skills get fresh ids after
        ``max(self ids)`` in id order, except those in ``skill_map`` (other id -> self id),
        which are combined with the named skill of ``self`` (statistics added, frames counted
        together, segments joined). Tasks are kept, relabelled to the new ids.

        Raises
        ------
        LibraryError
            Different channels, AR order or normalisation; a task name in both; a
            ``skill_map`` naming an unknown skill.
        """
        _check_compatible(self, other)
        skill_map = {int(k): int(v) for k, v in (skill_map or {}).items()}
        for other_id, self_id in skill_map.items():
            other.skill(other_id)
            self.skill(self_id)
        clash = sorted(set(self._tasks) & set(other._tasks))
        if clash:
            raise LibraryError(f"cannot merge: both libraries have tasks named {clash}")
        remap = dict(skill_map)
        next_id = max(self._skills, default=-1) + 1
        for other_id in other.skill_ids:
            if other_id not in remap:
                remap[other_id] = next_id
                next_id += 1
        merged = SkillLibrary(self.channels, self.order, self.normalizer)
        merged._skills = dict(self._skills)
        for other_id in other.skill_ids:
            skill = other.skill(other_id)
            name = f"skill{remap[other_id]}" if skill.name == f"skill{other_id}" else skill.name
            moved = replace(skill, id=remap[other_id], name=name)
            merged._skills[moved.id] = _combine(merged._skills.get(moved.id), moved)
        merged._tasks = dict(self._tasks)
        for task in other.tasks:
            merged._tasks[task.name] = _relabel_task(task, remap)
        return merged

    # -- persistence -----------------------------------------------------------------------
    def save(self, path: Any) -> None:
        """Write the library to directory ``path`` atomically (see ``docs/library.md``)."""
        from demoskill.library.store import save_library

        save_library(self, path)

    @classmethod
    def load(cls, path: Any) -> SkillLibrary:
        """Read a library saved with :meth:`save`, checking every file."""
        from demoskill.library.store import load_library

        return load_library(path)

    # -- internals -------------------------------------------------------------------------
    def _prepare_task(
        self,
        name: str,
        demos: Sequence[Demonstration],
        segmentation: Segmentation,
        frames: Any,
        skill_map: Mapping[int, int],
    ) -> Task:
        if not isinstance(name, str) or not name:
            raise LibraryError(f"a task name must be a non-empty string; got {name!r}")
        if name in self._tasks:
            raise LibraryError(f"the library already has a task named {name!r}")
        demos = list(demos)
        try:
            channels = check_same_channels(demos)
            segmentation.check_matches(demos)
        except DemoskillError as exc:
            raise LibraryError(f"task {name!r}: {exc}") from None
        if channels != self.channels:
            raise LibraryError(
                f"task {name!r} has channels ({' '.join(channels)}); the library has "
                f"({' '.join(self.channels)})"
            )
        demos = _named_demos(name, demos, segmentation)
        mapping = self._skill_mapping(name, segmentation, skill_map)
        relabelled = _relabel_segmentation(segmentation, mapping, [d.name for d in demos])
        frames_dict = _frames_to_dict(frames)
        if frames_dict is not None:
            _check_frames(name, frames_dict, segmentation)
            frames_dict = _relabel_frames_dict(frames_dict, mapping)
        return Task(name, tuple(demos), relabelled, _frames_from_dict(frames_dict), mapping)

    def _skill_mapping(
        self, name: str, segmentation: Segmentation, skill_map: Mapping[int, int]
    ) -> dict[int, int]:
        seg_skills = segmentation.skills
        for seg_skill, lib_id in skill_map.items():
            if int(seg_skill) not in seg_skills:
                raise LibraryError(
                    f"task {name!r}: skill_map names skill {seg_skill}, which the segmentation "
                    f"does not use (skills: {list(seg_skills)})"
                )
            if int(lib_id) not in self._skills:
                raise LibraryError(
                    f"task {name!r}: skill_map maps skill {seg_skill} to library id {lib_id}, "
                    f"which does not exist (ids: {list(self.skill_ids)})"
                )
        targets = [int(v) for v in skill_map.values()]
        if len(set(targets)) != len(targets):
            raise LibraryError(
                f"task {name!r}: skill_map maps two segmentation skills to the same library "
                f"skill ({dict(skill_map)}); relabel the segmentation first"
            )
        mapping = {int(k): int(v) for k, v in skill_map.items()}
        next_id = max(self._skills, default=-1) + 1
        for seg_skill in seg_skills:
            if seg_skill not in mapping:
                mapping[seg_skill] = next_id
                next_id += 1
        return mapping

    def _task_stats(self, task: Task, given: Mapping[int, Any]) -> dict[int, SkillStats]:
        out: dict[int, SkillStats] = {}
        for seg_skill in task.skill_map:
            if seg_skill in given:
                stats = SkillStats.from_any(given[seg_skill], f"stats[{seg_skill}]")
                expected = (self.n_dims, self.n_dims * self.order)
                if stats.Syx.shape != expected:
                    raise LibraryError(
                        f"task {task.name!r}: stats[{seg_skill}] has Syx of shape "
                        f"{stats.Syx.shape}; expected {expected} (D={self.n_dims}, "
                        f"order {self.order})"
                    )
                out[seg_skill] = stats
        missing = [k for k in task.skill_map if k not in out]
        if missing:
            inverse = {v: k for k, v in task.skill_map.items()}
            computed = {k: SkillStats.zeros(self.n_dims, self.order) for k in missing}
            for demo, seg in zip(task.demos, task.segmentation.demos, strict=True):
                per_skill = var_sufficient_stats(self.normalize(demo), seg.labels, self.order)
                for lib_id, stats in per_skill.items():
                    seg_skill = inverse[lib_id]
                    if seg_skill in computed:
                        computed[seg_skill] = computed[seg_skill] + stats
            out.update(computed)
        return out


# -- helpers ------------------------------------------------------------------------------------
def _as_normalizer(normalizer: Any, n_dims: int) -> Any:
    if normalizer is None:
        return None
    if isinstance(normalizer, Mapping):
        from demoskill.preprocess import DifferenceNormalizer

        try:
            normalizer = DifferenceNormalizer.from_dict(normalizer)
        except DemoskillError as exc:
            raise LibraryError(f"library normalizer: {exc}") from None
    if not (hasattr(normalizer, "to_dict") and hasattr(normalizer, "transform")):
        raise LibraryError(
            "the library normalizer needs to_dict() and transform() (a DifferenceNormalizer); "
            f"got {type(normalizer).__name__}"
        )
    try:
        size = len(normalizer.to_dict()["scale"])
    except (DemoskillError, KeyError, TypeError) as exc:
        raise LibraryError(f"library normalizer is not usable: {exc!r}") from None
    if size != n_dims:
        raise LibraryError(f"the normalizer has {size} dimensions; the library has {n_dims}")
    return normalizer


def _named_demos(
    task: str, demos: list[Demonstration], segmentation: Segmentation
) -> list[Demonstration]:
    """Demonstrations with a non-empty unique name (the segmentation's name when empty)."""
    named = []
    for i, (demo, seg) in enumerate(zip(demos, segmentation.demos, strict=True)):
        name = demo.name or seg.name or f"demo{i}"
        named.append(demo if name == demo.name else demo.replace(name=name))
    names = [d.name for d in named]
    if len(set(names)) != len(names):
        raise LibraryError(f"task {task!r}: demonstration names must be unique; got {names}")
    return named


def _relabel_segmentation(
    segmentation: Segmentation, mapping: Mapping[int, int], names: Sequence[str]
) -> Segmentation:
    demos = []
    for seg, name in zip(segmentation.demos, names, strict=True):
        labels = np.array([mapping[int(k)] for k in seg.labels], dtype=np.int64)
        demos.append(DemoSegmentation(name, labels))
    return Segmentation(
        tuple(demos), segmentation.chains, segmentation.best_chain, dict(segmentation.settings)
    )


def _frames_to_dict(frames: Any) -> dict[str, Any] | None:
    if frames is None:
        return None
    if isinstance(frames, Mapping):
        return dict(frames)
    if hasattr(frames, "to_dict"):
        return frames.to_dict()
    raise LibraryError(
        f"frames must be a FrameAssignment or its dict form; got {type(frames).__name__}"
    )


def _frames_from_dict(data: Mapping[str, Any] | None, source: str = "frames") -> Any:
    """A :class:`~demoskill.frames.FrameAssignment` when that class exists, else the dict."""
    if data is None:
        return None
    try:
        from demoskill.frames import FrameAssignment
    except ImportError:
        return dict(data)
    try:
        return FrameAssignment.from_dict(data, source=source)
    except DemoskillError as exc:
        raise LibraryError(str(exc)) from None


def _check_frames(task: str, frames: Mapping[str, Any], segmentation: Segmentation) -> None:
    """The frame assignment must list the segmentation's segments, demo by demo."""
    demos = frames.get("demos")
    if not isinstance(demos, list) or len(demos) != len(segmentation.demos):
        raise LibraryError(
            f"task {task!r}: frames must have 'demos' with one entry per demonstration "
            f"({len(segmentation.demos)})"
        )
    for i, (entry, seg) in enumerate(zip(demos, segmentation.demos, strict=True)):
        expected = [(s.start, s.end, s.skill) for s in seg.segments]
        try:
            found = [(int(s["start"]), int(s["end"]), int(s["skill"])) for s in entry["segments"]]
        except (KeyError, TypeError, ValueError) as exc:
            raise LibraryError(f"task {task!r}: frames demos[{i}] is malformed ({exc!r})") from None
        if found != expected:
            raise LibraryError(
                f"task {task!r}: frames demos[{i}] lists segments {found}; the segmentation has "
                f"{expected}"
            )


def _relabel_frames_dict(frames: Mapping[str, Any], mapping: Mapping[int, int]) -> dict[str, Any]:
    out = dict(frames)
    out["demos"] = [
        {
            **entry,
            "segments": [{**s, "skill": mapping[int(s["skill"])]} for s in entry["segments"]],
        }
        for entry in frames["demos"]
    ]
    return out


def _iter_frames(task: Task) -> Iterable[tuple[tuple[SkillSegment, int], str | None]]:
    """Every segment of ``task`` with its library skill and its frame (``None`` if none)."""
    frames = task.frames_dict
    for i, (demo, seg) in enumerate(zip(task.demos, task.segmentation.demos, strict=True)):
        for j, s in enumerate(seg.segments):
            frame = None
            if frames is not None:
                frame = frames["demos"][i]["segments"][j].get("frame")
            yield (SkillSegment(task.name, demo.name, s.start, s.end), s.skill), frame


def _combine(old: LibrarySkill | None, new: LibrarySkill) -> LibrarySkill:
    """``new`` added to ``old`` (same id): statistics summed, frame counts and segments joined."""
    if old is None:
        return new
    frames = dict(old.frames)
    for frame, count in new.frames.items():
        frames[frame] = frames.get(frame, 0) + count
    weights = {**new.dmp_weights, **old.dmp_weights}
    return replace(
        old,
        stats=old.stats + new.stats,
        frames=frames,
        dmp_weights=weights,
        segments=old.segments + new.segments,
    )


def _relabel_task(task: Task, remap: Mapping[int, int]) -> Task:
    names = [d.name for d in task.segmentation.demos]
    segmentation = _relabel_segmentation(task.segmentation, remap, names)
    frames = task.frames_dict
    if frames is not None:
        frames = _relabel_frames_dict(frames, remap)
    skill_map = {k: remap[v] for k, v in task.skill_map.items()}
    return Task(task.name, task.demos, segmentation, _frames_from_dict(frames), skill_map)


def _check_compatible(a: SkillLibrary, b: SkillLibrary) -> None:
    if a.channels != b.channels:
        raise LibraryError(
            f"cannot merge libraries with channels ({' '.join(a.channels)}) and "
            f"({' '.join(b.channels)})"
        )
    if a.order != b.order:
        raise LibraryError(f"cannot merge libraries of AR order {a.order} and {b.order}")
    if not _same_normalizer(a.normalizer_dict, b.normalizer_dict):
        raise LibraryError(
            "cannot merge libraries whose statistics are in different normalisations "
            f"({a.normalizer_dict} and {b.normalizer_dict})"
        )


def _same_normalizer(a: Mapping[str, Any] | None, b: Mapping[str, Any] | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    if set(a) != set(b):
        return False
    return all(np.array_equal(np.asarray(a[k]), np.asarray(b[k])) for k in a)
