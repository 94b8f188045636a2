"""The skill library in memory: skills, the tasks they came from, adding and merging.

Niekum et al. (2012), section V-B: a robot builds a library of skills over time and recognises
known skills in a new demonstration. A skill is kept as the VAR sufficient statistics of every
time step it explained (:mod:`demoskill.library.stats`), the frames its segments were seen in,
and references to its segments; the tasks (:class:`~demoskill.task.Task`, with their DMPs) are
kept whole. The statistics have a fixed size
per skill, so using the library as known features costs in the number of skills, not in the raw
data that built it.

All statistics are in the library's normalised coordinates (:attr:`SkillLibrary.normalizer`, a
:class:`~demoskill.preprocess.DifferenceNormalizer`); the demonstrations are stored as given.
Every task's segmentation is stored relabelled with library skill ids.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from demoskill.demo import Demonstration
from demoskill.exceptions import DemoskillError, LibraryError
from demoskill.library.stats import SkillStats, var_sufficient_stats
from demoskill.segment.result import Segmentation
from demoskill.task import Task

if TYPE_CHECKING:
    from demoskill.segment.known import KnownSkills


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
    segments : tuple of SkillSegment
        Where the skill was performed.
    """

    id: int
    name: str
    stats: SkillStats
    frames: Mapping[str, int] = field(default_factory=dict)
    segments: tuple[SkillSegment, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "id", int(self.id))
        object.__setattr__(
            self, "frames", MappingProxyType({str(k): int(v) for k, v in dict(self.frames).items()})
        )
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


class SkillLibrary:
    """A persistent, growing library of skills (Niekum et al. 2012, section V-B).

    Parameters
    ----------
    channels : sequence of str, optional
        Channel names every demonstration and skill shares (``D = len(channels)``). Default:
        those of the first task added.
    order : int
        AR order ``r`` of the skills' VAR models (default 1, the paper's; a library without
        channels takes the first task's).
    normalizer : DifferenceNormalizer, TabletopNormalizer, mapping or None
        The normalisation the statistics are expressed in (its ``to_dict`` form is stored); a
        :class:`~demoskill.segment.tabletop.TabletopNormalizer` for skills learned in the
        tabletop view.
        ``None``: statistics in the raw coordinates, or, for a library without channels, the
        first task's normaliser.

    Notes
    -----
    :meth:`open` binds a library to a folder: :meth:`add` then adds a task to the folder's
    current content under its lock, so concurrent writers all land. :meth:`save` and
    :meth:`load` write and read a whole library (see ``docs/library.md``).
    """

    def __init__(
        self, channels: Sequence[str] | None = None, order: int = 1, normalizer: Any = None
    ) -> None:
        if int(order) != order or order < 1:
            raise LibraryError(f"AR order must be an integer >= 1; got {order!r}")
        self.order = int(order)
        self.channels: tuple[str, ...] = ()
        self.normalizer: Any = None
        if channels is not None:
            self._configure(channels, order, normalizer)
        elif normalizer is not None:
            raise LibraryError("a library's normalizer needs its channels")
        self.path: Path | None = None
        self._skills: dict[int, LibrarySkill] = {}
        self._tasks: dict[str, Task] = {}

    def _configure(self, channels: Sequence[str], order: int, normalizer: Any) -> None:
        channels = tuple(str(c) for c in channels)
        if not channels or len(set(channels)) != len(channels):
            raise LibraryError(f"library channels must be unique names; got {channels}")
        self.channels = channels
        self.order = int(order)
        self.normalizer = _as_normalizer(normalizer, channels)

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
        """``D`` of the skills' statistics: the normaliser's output (the tabletop view has
        other channels than the recorded ones), or the channels."""
        if self.normalizer is not None and hasattr(self.normalizer, "n_dims_"):
            return int(self.normalizer.n_dims_)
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

    def last_task(self) -> Task:
        """The task added last; raises :class:`LibraryError` when there is none."""
        if not self._tasks:
            where = f" {self.path}" if self.path is not None else ""
            raise LibraryError(f"the library{where} has no tasks")
        return list(self._tasks.values())[-1]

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

    def known_skills(self) -> KnownSkills:
        """The skills as the sampler's known features (``BPARHMM(known_skills=...)``).

        ``m_k`` counts the distinct ``(task, demo)`` pairs of skill ``k``'s segments and
        ``N_lib`` the library's demonstrations (see :mod:`demoskill.segment.known`); the
        channels, AR order and normaliser are the library's, and the library's demonstrations
        with their labels (library ids) come along, for skills with reference frames
        (:func:`~demoskill.segment.known.framed_known_skills`).
        """
        from demoskill.segment.known import KnownSkills

        stats = self.known_feature_stats()
        counts = np.array([max(1, len(s.demonstrations)) for s in self.skills], dtype=np.int64)
        n_demos = sum(len(t.demos) for t in self.tasks)
        n_demos = max(n_demos, int(counts.max()) if counts.size else 0)
        return KnownSkills(
            ids=np.asarray(stats.ids, dtype=np.int64),
            Sxx=np.asarray(stats.Sxx, dtype=float),
            Syx=np.asarray(stats.Syx, dtype=float),
            Syy=np.asarray(stats.Syy, dtype=float),
            n=np.asarray(stats.n, dtype=float),
            demo_counts=counts,
            n_library_demos=int(n_demos),
            channels=self.channels,
            order=self.order,
            normalizer=self.normalizer,
            library_demos=tuple(d for t in self.tasks for d in t.demos),
            library_labels=tuple(
                np.asarray(s.labels, dtype=np.int64)
                for t in self.tasks
                for s in t.segmentation.demos
            ),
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
    @classmethod
    def open(cls, path: str | os.PathLike[str]) -> SkillLibrary:
        """The library in folder ``path`` (an empty one if there is none yet), bound to it.

        :meth:`add` on the result adds to the folder: under the folder's lock it reads the
        current library (other writers may have added tasks since), adds the task and saves.
        """
        from demoskill.library.store import holds_library, load_library

        root = Path(path)
        library = load_library(root) if holds_library(root) else cls()
        library.path = root
        return library

    def add(self, task: Task, name: str | None = None) -> Task:
        """Add a learned task; returns it as the library keeps it (labels = library ids).

        Skills the task recognised (learned with ``library=...``, see
        :attr:`~demoskill.task.Task.recognised`) add their statistics, frames and segments to
        those library skills; the others become new skills. The task's name is ``name``, else
        its own, else the first free ``task<n>``. A library without channels takes the task's
        channels, AR order and normaliser. For a library from :meth:`open` the addition is
        saved (under the folder's lock, on top of what other writers saved meanwhile).

        Raises
        ------
        LibraryError
            Other channels or AR order, a name the library has, a recognised skill the library
            does not have.
        """
        from demoskill.task import Task as TaskType

        if not isinstance(task, TaskType):
            raise LibraryError(f"add takes a Task (demoskill.learn); got {type(task).__name__}")
        if self.path is None:
            return self._add(task, name, dict(task.recognised))
        from demoskill.library.store import update_library

        def addition(current: SkillLibrary) -> Task:
            return current._add(task, name, dict(task.recognised))

        current, stored = update_library(self.path, addition)
        self._adopt(current)
        return stored

    def _adopt(self, other: SkillLibrary) -> None:
        path = self.path
        self.__dict__.update(other.__dict__)
        self.path = path

    def _add(
        self,
        task: Task,
        name: str | None,
        skill_map: Mapping[int, int],
        stats: Mapping[int, Any] | None = None,
        skill_names: Mapping[int, str] | None = None,
    ) -> Task:
        if not self.channels:
            order = int(task.segmentation.settings.get("order", 1))
            self._configure(task.channels, order, task.normalizer)
        name = name or task.name or self._free_name()
        stored = self._prepare_task(name, task, skill_map)
        self._register(stored, stats or {}, skill_names or {})
        return stored

    def _free_name(self) -> str:
        n = len(self._tasks)
        while f"task{n}" in self._tasks:
            n += 1
        return f"task{n}"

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
        from demoskill.frames import FrameAssignment
        from demoskill.task import Task as TaskType

        frames_dict = _frames_to_dict(frames)
        if frames_dict is not None:
            _check_frames(name, frames_dict, segmentation)
        if not self.channels:
            raise LibraryError("add_task needs a library with channels; use add(task)")
        try:
            task = TaskType(
                name,
                tuple(demos),
                segmentation,
                None if frames_dict is None else FrameAssignment.from_dict(frames_dict),
                None,
                {},
                self.normalizer,
            )
        except DemoskillError as exc:
            raise LibraryError(str(exc)) from None
        stored = self._add(task, name, skill_map or {}, stats, skill_names)
        return dict(stored.skill_map)

    def _register(
        self, task: Task, stats: Mapping[int, Any], skill_names: Mapping[int, str]
    ) -> None:
        """Add ``task`` (labels already library ids) to the skills' statistics and keep it."""
        new_stats = self._task_stats(task, stats)
        segments: dict[int, list[SkillSegment]] = {k: [] for k in task.skill_map.values()}
        counts: dict[int, dict[str, int]] = {k: {} for k in task.skill_map.values()}
        for (segment, lib_id), frame in _iter_frames(task):
            segments[lib_id].append(segment)
            if frame is not None:
                counts[lib_id][frame] = counts[lib_id].get(frame, 0) + 1
        for seg_skill, lib_id in task.skill_map.items():
            addition = LibrarySkill(
                lib_id,
                str(skill_names.get(seg_skill, f"skill{lib_id}")),
                new_stats[seg_skill],
                counts[lib_id],
                segments[lib_id],
            )
            self._skills[lib_id] = _combine(self._skills.get(lib_id), addition)
        self._tasks[task.name] = task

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
    def _prepare_task(self, name: str, task: Task, skill_map: Mapping[int, int]) -> Task:
        """``task`` named ``name`` and relabelled to library ids, after every check."""
        from demoskill.task import relabel_task

        if not isinstance(name, str) or not name:
            raise LibraryError(f"a task name must be a non-empty string; got {name!r}")
        if name in self._tasks:
            raise LibraryError(f"the library already has a task named {name!r}")
        if task.channels != self.channels:
            raise LibraryError(
                f"task {name!r} has channels ({' '.join(task.channels)}); the library has "
                f"({' '.join(self.channels)})"
            )
        order = int(task.segmentation.settings.get("order", self.order))
        if order != self.order:
            raise LibraryError(
                f"task {name!r} was segmented with AR order {order}; the library's skills have "
                f"order {self.order}"
            )
        demos = _named_demos(name, list(task.demos), task.segmentation)
        task = replace(task, demos=tuple(demos))
        mapping = self._skill_mapping(name, task.segmentation, skill_map)
        return relabel_task(task, mapping, name)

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
def _as_normalizer(normalizer: Any, channels: tuple[str, ...]) -> Any:
    if normalizer is None:
        return None
    from demoskill.segment.tabletop import check_reads, input_dims, normalizer_from_dict

    if isinstance(normalizer, Mapping):
        try:
            normalizer = normalizer_from_dict(normalizer)
        except DemoskillError as exc:
            raise LibraryError(f"library normalizer: {exc}") from None
    if not (hasattr(normalizer, "to_dict") and hasattr(normalizer, "transform")):
        raise LibraryError(
            "the library normalizer needs to_dict() and transform() (a DifferenceNormalizer); "
            f"got {type(normalizer).__name__}"
        )
    try:
        size = input_dims(normalizer)
    except (DemoskillError, KeyError, TypeError) as exc:
        raise LibraryError(f"library normalizer is not usable: {exc!r}") from None
    if size != len(channels):
        raise LibraryError(f"the normalizer has {size} dimensions; the library has {len(channels)}")
    try:
        check_reads(normalizer, channels)
    except DemoskillError as exc:
        raise LibraryError(f"library normalizer: {exc}") from None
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


def _iter_frames(task: Task) -> Iterable[tuple[tuple[SkillSegment, int], str | None]]:
    """Every segment of ``task`` with its library skill and its frame (``None`` if none)."""
    for i, (demo, seg) in enumerate(zip(task.demos, task.segmentation.demos, strict=True)):
        for j, s in enumerate(seg.segments):
            frame = None if task.frames is None else task.frames.demos[i].segments[j].frame
            yield (SkillSegment(task.name, demo.name, s.start, s.end), s.skill), frame


def _combine(old: LibrarySkill | None, new: LibrarySkill) -> LibrarySkill:
    """``new`` added to ``old`` (same id): statistics summed, frame counts and segments joined."""
    if old is None:
        return new
    frames = dict(old.frames)
    for frame, count in new.frames.items():
        frames[frame] = frames.get(frame, 0) + count
    return replace(
        old, stats=old.stats + new.stats, frames=frames, segments=old.segments + new.segments
    )


def _relabel_task(task: Task, remap: Mapping[int, int]) -> Task:
    """A kept task with its library ids renamed by ``remap`` (when libraries merge)."""
    from demoskill.task import relabel_task

    moved = relabel_task(task, remap, task.name or "")
    return replace(moved, skill_map={k: remap[v] for k, v in task.skill_map.items()})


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
