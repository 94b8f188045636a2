"""A learned task: the pipeline of Niekum et al. (2012) in one call, and its replay.

:func:`learn` turns a few continuous demonstrations into a :class:`Task`:

1. *preprocess*, decided from the data (:func:`~demoskill.preprocess.decide_preprocessing`):
   recordings faster than 15 Hz are resampled to the paper's 10 Hz, and every recording is
   smoothed with the same window in seconds, so the rate a motion was recorded at does not
   change what the sampler sees;
2. *segment* all demonstrations jointly with the BP-AR-HMM
   (:class:`~demoskill.segment.BPARHMM`, the best of ``chains`` chains), with a library's skills
   as known features when a library is given, and with the demonstrations resampled to one
   speed when their speeds differ (:func:`~demoskill.segment.speed.speeds_differ`);
3. merge segments too short to carry a DMP into a neighbour;
4. detect every segment's coordinate frame (:func:`~demoskill.frames.detect_frames`) when the
   demonstrations have ``x y z`` channels; when no demonstration has a frame for every segment,
   frameless segments are replayed as part of the next one
   (:func:`~demoskill.frames.frames_for_replay`);
5. fit one DMP per (replay) segment of every demonstration: a
   :class:`~demoskill.dmp.PoseDMP` for ``x y z qx qy qz qw [gripper]`` demonstrations, a
   :class:`~demoskill.dmp.DMP` of every channel otherwise.

:meth:`Task.plan` replays the task in a new scene with those stored DMPs (section IV-D: the
nearest complete demonstration, each goal shifted by its frame, the DMPs planned in sequence);
a task saved with :meth:`Task.save` and read with :meth:`Task.load` plans identically. Every
decision :func:`learn` made is recorded, with its reason, in ``Task.settings["decisions"]``.
"""

from __future__ import annotations

import functools
import io
import json
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from demoskill import __version__
from demoskill._archive import (
    ArchiveError,
    load_arrays,
    read_own_file,
    sha256_hex,
    write_named_archive,
)
from demoskill._atomic import write_text_atomic
from demoskill._fields import INT64_MAX, INT64_MIN, Fields, join
from demoskill._json import jsonable
from demoskill._progress import ProgressLike
from demoskill._random import SeedLike
from demoskill.demo import (
    CARTESIAN_CHANNELS,
    POSITION_CHANNELS,
    Demonstration,
    Scene,
    check_same_channels,
)
from demoskill.dmp import DMP, min_segment_rows
from demoskill.dmp.state import dmp_from_state, dmp_to_state
from demoskill.exceptions import DemoskillError, LibraryError, ReplayError
from demoskill.frames import FrameAssignment, detect_frames, frames_for_replay
from demoskill.preprocess import (
    decide_preprocessing,
    preprocess_auto,
    preprocess_paper,
)
from demoskill.replay import (
    Plan,
    default_dmp_factory,
    fit_segment_dmps,
    nearest_demonstration,
    plan_demonstration,
)
from demoskill.segment.result import Segmentation, merge_short_segments
from demoskill.segment.tabletop import check_reads, normalizer_from_dict

if TYPE_CHECKING:
    from demoskill.library.model import SkillLibrary
    from demoskill.segment.estimator import BPARHMM
    from demoskill.segment.known import KnownSkills

TASK_FORMAT = "demoskill-task"
#: Version of the task format this code writes and reads.
TASK_SCHEMA_VERSION = 1
#: The description file of a saved task folder.
TASK_FILE = "task.json"

#: The name of a saved task's array file.
_TASK_ARRAYS = re.compile(r"arrays-[0-9a-f]{16}\.npz")

#: The fewest rows of one demonstration :func:`learn` accepts: a DMP and the normaliser
#: need at least one step (two rows).
MIN_DEMO_ROWS = 2

#: The pose channels that make a demonstration's DMPs :class:`~demoskill.dmp.PoseDMP` s.
POSE_CHANNELS = CARTESIAN_CHANNELS[:7]

PREPROCESS_OPTIONS = ("auto", "paper", "none")


@dataclass(frozen=True, eq=False)
class Task:
    """One learned task: demonstrations, segmentation, frames and a DMP per segment.

    Made by :func:`learn`; plan it with :meth:`plan`, keep it with :meth:`save`.

    Attributes
    ----------
    name : str or None
        The task's name (a library gives one when it has none).
    demos : tuple of Demonstration
        The demonstrations as segmented (after preprocessing).
    segmentation : Segmentation
        One label per row of every demonstration.
    frames : FrameAssignment or None
        The frame of every segment (``None`` without ``x y z`` channels).
    dmps : tuple of tuple of DMP, or None
        ``dmps[i][k]``: the DMP fitted on segment ``k`` of demonstration ``i``, the segments
        being those of :attr:`replay_frames` (or of the segmentation without frames). ``None``
        for a task a library was given as parts (:meth:`SkillLibrary.add_task`), which
        cannot be planned.
    settings : mapping
        What :func:`learn` was asked and decided (``settings["decisions"]``).
    normalizer : DifferenceNormalizer, TabletopNormalizer or None
        The normalisation the segmenter used (a library's, when learned with one).
    skill_map : mapping of int to int
        For a task kept in a library: the label :func:`learn` gave -> library skill id (the
        segmentation and frames then carry library ids). Empty otherwise.
    """

    name: str | None
    demos: tuple[Demonstration, ...]
    segmentation: Segmentation
    frames: FrameAssignment | None
    dmps: tuple[tuple[Any, ...], ...] | None
    settings: Mapping[str, Any] = field(default_factory=dict)
    normalizer: Any = None
    skill_map: Mapping[int, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "demos", tuple(self.demos))
        if self.dmps is not None:
            object.__setattr__(self, "dmps", tuple(tuple(d) for d in self.dmps))
        object.__setattr__(self, "settings", MappingProxyType(dict(self.settings)))
        object.__setattr__(
            self, "skill_map", MappingProxyType({int(k): int(v) for k, v in self.skill_map.items()})
        )
        who = f"task {self.name!r}" if self.name else "task"
        try:
            self.segmentation.check_matches(self.demos)
        except DemoskillError as exc:
            raise DemoskillError(f"{who}: {exc}") from None
        if self.dmps is None:
            return
        if len(self.dmps) != len(self.demos):
            raise DemoskillError(
                f"{who}: {len(self.dmps)} lists of DMPs for {len(self.demos)} demonstrations"
            )
        for i in range(len(self.demos)):
            n = len(self.dmp_segments(i))
            if len(self.dmps[i]) != n:
                raise DemoskillError(
                    f"{who}: demonstration {i} has {n} segments but {len(self.dmps[i])} DMPs"
                )

    # -- queries -------------------------------------------------------------------------
    @property
    def channels(self) -> tuple[str, ...]:
        return self.demos[0].channels

    @functools.cached_property
    def replay_frames(self) -> FrameAssignment | None:
        """The frames replay follows (:func:`~demoskill.frames.frames_for_replay`)."""
        return None if self.frames is None else frames_for_replay(self.frames)

    def dmp_segments(self, demo: int) -> tuple[Any, ...]:
        """The segments ``dmps[demo]`` were fitted on (objects with ``start end skill``)."""
        if self.replay_frames is not None:
            return self.replay_frames.demos[demo].segments
        return self.segmentation.segments(demo)

    @property
    def decisions(self) -> dict[str, str]:
        """What :func:`learn` decided from the data, and why (step -> sentence)."""
        return {str(k): str(v) for k, v in dict(self.settings.get("decisions", {})).items()}

    @property
    def recognised(self) -> dict[int, int]:
        """Labels that are skills of the library the task was learned with -> their ids."""
        known = self.segmentation.settings.get("known_skills", {}) or {}
        return {int(k): int(v) for k, v in dict(known).items()}

    # -- replay --------------------------------------------------------------------------
    def plan(self, scene: Scene, start: Any = None, dt: float | None = None) -> Plan:
        """Plan the task in ``scene`` with the stored DMPs (Niekum et al. 2012, IV-D).

        Parameters
        ----------
        scene : Scene
            The new object configuration, in the robot base frame.
        start : array-like (8,), optional
            Where the robot is now (x y z qx qy qz qw gripper); default the start of the
            chosen demonstration.
        dt : float, optional
            Planning step in seconds; default the chosen demonstration's sampling period.

        Returns
        -------
        Plan

        Raises
        ------
        ReplayError
            The task has no frames or not the Cartesian channels, no demonstration has a frame
            for every segment, or the scene lacks an object a frame needs.
        """
        if not isinstance(scene, Scene):
            raise ReplayError(f"plan needs a Scene; got {type(scene).__name__}")
        missing = [c for c in CARTESIAN_CHANNELS if c not in self.channels]
        if missing:
            raise ReplayError(
                f"task {self.name!r} cannot be replayed: it lacks the channel(s) "
                f"{' '.join(missing)} (channels: {' '.join(self.channels)}); joint recordings "
                "need the robot's model to compute the end-effector pose (learn(..., "
                "robot=...), demoskill learn --robot ARM.urdf --ee LINK)"
            )
        if self.dmps is None:
            raise ReplayError(
                f"task {self.name!r} has no DMPs (it was added to a library as a segmentation); "
                "learn it with demoskill.learn to replay it"
            )
        if self.replay_frames is None:
            raise ReplayError(
                f"task {self.name!r} has no coordinate frames; learn it with demoskill.learn, "
                "which detects them"
            )
        frames = self.replay_frames
        chosen = nearest_demonstration(self.demos, frames, scene)
        return plan_demonstration(
            self.demos[chosen], frames.demos[chosen], self.dmps[chosen], scene, frames,
            start=start, dt=dt, index=chosen,
        )  # fmt: skip

    def joint_trajectory(
        self, plan: Plan, robot: Any, rate: float = 100.0, slow_down: float = 1.0
    ) -> Any:
        """Joint commands the robot can run for ``plan``: inverse kinematics within the joint
        position and velocity limits, a spline at ``rate`` Hz
        (:func:`~demoskill.robot.trajectory.plan_to_joint_trajectory`).

        The IK starts from the chosen demonstration's first joint configuration when it was
        recorded (so the arm stays on the demonstrated branch) and commands the joints it
        recorded (:meth:`RobotModel.for_recording`). ``slow_down`` is the largest uniform
        time stretch allowed to respect the velocity limits.

        Raises
        ------
        KinematicsError
            A pose is unreachable or a joint too fast, naming the time.
        """
        from demoskill.robot.trajectory import plan_to_joint_trajectory

        demo = self.demos[plan.demo_index]
        q_init = None
        if demo.joint_names is not None and hasattr(robot, "for_recording"):
            robot = robot.for_recording(demo.joint_names)
            if demo.joints is not None and set(robot.joint_names) <= set(demo.joint_names):
                columns = [demo.joint_names.index(n) for n in robot.joint_names]
                q_init = np.asarray(demo.joints[0, columns], dtype=float)
        return plan_to_joint_trajectory(plan, robot, rate=rate, q_init=q_init, slow_down=slow_down)

    # -- text ----------------------------------------------------------------------------
    def summary(self) -> str:
        """What was learned and decided, in a few lines."""
        seg = self.segmentation
        lines = [
            f"task {self.name or '(unnamed)'}: {len(self.demos)} demonstrations, "
            f"{seg.n_skills} skills ({' '.join(map(str, seg.skills))})"
        ]
        lines += [f"  {key}: {text}" for key, text in self.decisions.items()]
        for i, demo in enumerate(self.demos):
            frames = ""
            if self.replay_frames is not None:
                names = [s.frame or "-" for s in self.replay_frames.demos[i].segments]
                frames = f"; frames {' '.join(names)}"
            segments = seg.segments(i)
            skills = " ".join(str(s.skill) for s in segments)
            lines.append(f"  {demo.name}: {len(segments)} segments (skills {skills}){frames}")
        return "\n".join(lines)

    # -- files ---------------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the task to folder ``path`` (``task.json`` + one array file), atomically.

        The array file is named by its checksum and written first; ``task.json`` is replaced
        last (the commit point), then array files it no longer names are removed. A process
        killed at any moment leaves the previous task or the new one.
        """
        root = Path(path)
        if root.exists() and not root.is_dir():
            raise DemoskillError(f"{root}: exists and is not a folder; a task is saved as a folder")
        document, arrays = task_to_document(self)
        entry = write_named_archive(root, "arrays", arrays)
        document["arrays"] = entry
        write_text_atomic(root / TASK_FILE, json.dumps(document, indent=1) + "\n")
        for old in root.glob("arrays-*.npz"):
            if old.name != entry["file"]:
                old.unlink(missing_ok=True)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Task:
        """Read a task saved with :meth:`save`; errors name the file and the field.

        Neither ``task.json`` nor the array file is read through a symbolic link.
        """
        root = Path(path)
        file = root / TASK_FILE
        document = _read_task_json(root, file)
        fields = Fields(file)
        if fields.get(document, "format", "string", "") != TASK_FORMAT:
            raise fields.error("format", f"is {document['format']!r}; expected {TASK_FORMAT!r}")
        version = fields.get(document, "schema_version", "integer", "")
        if version != TASK_SCHEMA_VERSION:
            raise DemoskillError(
                f"{file}: task schema_version {version!r}; this demoskill ({__version__}) reads "
                f"version {TASK_SCHEMA_VERSION}"
            )
        entry = fields.get(document, "arrays", "object", "")
        name = fields.get(entry, "file", "string", "arrays")
        if not _TASK_ARRAYS.fullmatch(name):
            raise fields.error("arrays.file", f"is {name!r}; expected arrays-<16 hex digits>.npz")
        digest = fields.get(entry, "sha256", "string", "arrays")
        arrays_path = root / name
        try:
            data = read_own_file(arrays_path)
            if sha256_hex(data) != digest:
                raise DemoskillError(f"{arrays_path}: array file is corrupted (checksum differs)")
            arrays = load_arrays(io.BytesIO(data))
        except FileNotFoundError:
            raise DemoskillError(f"{arrays_path}: array file is missing") from None
        except OSError as exc:
            raise DemoskillError(f"{arrays_path}: cannot read the array file ({exc})") from None
        except ArchiveError as exc:
            raise DemoskillError(f"{arrays_path}: {exc}") from None
        return task_from_document(document, arrays, fields, array_file=arrays_path)


def _read_task_json(root: Path, file: Path) -> dict[str, Any]:
    try:
        document = json.loads(read_own_file(file).decode("utf-8"))
    except FileNotFoundError:
        raise DemoskillError(f"{root}: not a saved task ({TASK_FILE} is missing)") from None
    except ArchiveError as exc:
        raise DemoskillError(f"{file}: {exc}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        what = f"{type(exc).__name__}: {exc}"
        raise DemoskillError(f"{file}: cannot read the task ({what})") from None
    if not isinstance(document, dict):
        raise DemoskillError(f"{file}: not a demoskill task (a JSON object of {TASK_FORMAT!r})")
    return document


# -- the pipeline --------------------------------------------------------------------------------
def learn(
    demos: Sequence[Demonstration],
    chains: int | None = None,
    iters: int | None = None,
    seed: SeedLike = None,
    jobs: int | None = None,
    progress: ProgressLike | None = None,
    library: SkillLibrary | KnownSkills | None = None,
    name: str | None = None,
    preprocess: str = "auto",
    equalize_speed: bool | str = "auto",
    segmentation: Segmentation | None = None,
    robot: Any = None,
    client: Any = None,
    segmenter: BPARHMM | None = None,
) -> Task:
    """Learn a task from demonstrations: the whole pipeline (see the module).

    Parameters
    ----------
    demos : sequence of Demonstration
        Continuous, unsegmented demonstrations with the same channels, e.g. from
        :func:`demoskill.load_demonstrations`; raw recordings are fine (``preprocess``).
    chains, iters : int, optional
        BP-AR-HMM chains and sweeps per chain; the best chain is kept. Default: the
        segmenter's (``BPARHMM()``: 10 x 1000, the paper's).
    seed : None, int, SeedSequence or Generator
        The same seed gives the same task for any ``jobs``. ``None``: the segmenter's
        ``random_state`` (``BPARHMM()``: ``None``, fresh entropy).
    jobs : int, optional
        Worker processes for the chains; default the segmenter's (``BPARHMM()``: all CPUs).
    progress : bool or callable(done, total), optional
        Sampler progress (see :mod:`demoskill._progress`); default the segmenter's
        (``BPARHMM()``: none).
    library : SkillLibrary or KnownSkills, optional
        Segment with these skills as known features, so known motion gets the library's
        skill (Niekum et al. 2012, V-B); add the task with ``library.add(task)``.
    name : str, optional
        The task's name.
    preprocess : {"auto", "paper", "none"}
        ``"auto"``: resample to 10 Hz when recorded faster, and smooth at every rate
        (:func:`~demoskill.preprocess.decide_preprocessing`); ``"paper"``: resample to 10 Hz
        and smooth whatever the rate; ``"none"``.
    equalize_speed : {"auto", True, False}
        ``"auto"``: resample the demonstrations to one speed when their speeds differ (never
        with a library's skills, which were learned at their recorded rate).
    segmentation : Segmentation, optional
        Use these labels (one per row of the *preprocessed* demonstrations, e.g. the true
        phases as an oracle) instead of sampling.
    robot : RobotModel, optional
        The robot the joint recordings come from
        (:class:`~demoskill.robot.model.RobotModel`, from its URDF or MJCF): demonstrations
        with a joint trajectory and no ``x y z`` channels are turned into end-effector poses
        (:func:`~demoskill.preprocess.cartesian_from_joints`; continuous joints unwrapped,
        the joints kept), in the frame the object poses use (the model's ``base``).
    client : distributed.Client or str, optional
        Run the chains on this dask cluster (a client or a scheduler address; see
        ``BPARHMM(client=...)`` and ``docs/cluster.md``); ``jobs`` is then ignored. Default
        the segmenter's (``BPARHMM()``: none, local processes).
    segmenter : BPARHMM, optional
        Segment with this estimator's settings (e.g. ``BPARHMM.paper()`` or
        ``BPARHMM(frames="none")``); default ``BPARHMM()``. It is not fitted nor changed:
        :func:`learn` fits a copy (``BPARHMM(**segmenter.get_params())``, as
        ``sklearn.base.clone`` makes one) on which, scikit-learn ``set_params`` style, the
        arguments of :func:`learn` that are given win: ``chains``, ``iters``, ``seed``,
        ``jobs``, ``progress`` and ``client`` set ``n_chains``, ``n_iter``,
        ``random_state``, ``n_jobs``, ``progress`` and ``client`` when they are not
        ``None``; ``equalize_speed`` and the ``library``'s skills (``known_skills``) are
        always :func:`learn`'s. ``Task.settings["segmenter"]`` records the settings used
        (:meth:`BPARHMM.model_settings`; ``None`` with a given ``segmentation``).

    Returns
    -------
    Task
    """
    demos = _check_demos(demos)
    if preprocess not in PREPROCESS_OPTIONS:
        raise DemoskillError(
            f"preprocess must be one of {', '.join(PREPROCESS_OPTIONS)}; got {preprocess!r}"
        )
    decisions: dict[str, str] = {}
    if robot is not None:
        demos = _cartesian(demos, robot)
        decisions["robot"] = f"joints to end-effector poses with {robot.describe()}"
    decision = decide_preprocessing(demos)
    if preprocess == "paper":
        demos = preprocess_paper(demos)
    elif preprocess == "auto":
        demos = preprocess_auto(demos, decision)
    decisions["preprocess"] = (
        decision["reason"] if preprocess == "auto" else f"preprocess={preprocess!r} (asked)"
    )
    known = _known_skills(library, demos)
    given = {"n_chains": chains, "n_iter": iters, "random_state": seed, "n_jobs": jobs,
             "progress": progress, "client": client}  # fmt: skip
    model = _segmenter_copy(segmenter, {k: v for k, v in given.items() if v is not None})
    model.set_params(known_skills=known, equalize_speed=equalize_speed)
    if segmentation is None:
        seg = model.fit_predict(demos)
        normalizer = model.normalizer_
        decisions["equalize_speed"] = _speed_reason(model, equalize_speed, known)
        decisions["view"] = (
            "the tabletop view (height, horizontal speed, vertical velocity, angular speed)"
            if model.view_ == "tabletop"
            else "the recorded channels"
        )
    else:
        seg = _given_segmentation(segmentation, demos)
        normalizer = known.normalizer if known is not None else model.normalizer_for(demos)
        decisions["segmentation"] = "given (not sampled)"
    min_rows = min_segment_rows()
    seg = merge_short_segments(seg, min_rows)
    merged = int(seg.settings.get("merged_short_segments", 0))
    decisions["short_segments"] = (
        f"{merged} segment(s) shorter than {min_rows} rows (too short for a DMP, "
        "docs/dmp.md) merged into a neighbour"
    )
    frames = _frames(seg, demos, decisions)
    replay_frames = None if frames is None else frames_for_replay(frames)
    dmps, kind = _fit_dmps(demos, seg, replay_frames)
    decisions["dmps"] = kind
    settings = {
        "robot": None if robot is None else _robot_settings(robot),
        "chains": model.n_chains,
        "iters": model.n_iter,
        "seed": _seed_repr(model.random_state),
        "preprocess": preprocess,
        "equalize_speed": equalize_speed,
        "segmenter": None if segmentation is not None else model.model_settings(),
        "decisions": decisions,
    }
    return Task(name, demos, seg, frames, dmps, settings, normalizer)


def _segmenter_copy(segmenter: Any, overrides: Mapping[str, Any]) -> BPARHMM:
    """A new :class:`~demoskill.segment.estimator.BPARHMM` with ``segmenter``'s settings
    (default ``BPARHMM()``'s) and ``overrides``; ``segmenter`` itself is left as it is."""
    from demoskill.segment.estimator import BPARHMM

    if segmenter is None:
        segmenter = BPARHMM()
    elif not isinstance(segmenter, BPARHMM):
        raise DemoskillError(
            "segmenter must be a BPARHMM (e.g. BPARHMM.paper()), whose settings learn uses; "
            f"got {type(segmenter).__name__}"
        )
    return type(segmenter)(**segmenter.get_params()).set_params(**overrides)


def _cartesian(demos: Sequence[Demonstration], robot: Any) -> list[Demonstration]:
    """Every joint recording as end-effector poses (demonstrations with x y z kept)."""
    from demoskill.preprocess import cartesian_from_joints

    out = []
    for demo in demos:
        if set(POSITION_CHANNELS) <= set(demo.channels):
            out.append(demo)
            continue
        if demo.joints is None and not set(robot.joint_names) <= set(demo.channels):
            raise DemoskillError(
                f"demonstration {demo.name!r} has no joint trajectory for the robot; give the "
                "bag mapping a 'joints' group (e.g. topic /joint_states, field position) or "
                f"record the joints {' '.join(robot.joint_names)} as channels"
            )
        gripper = "gripper" if "gripper" in demo.channels else None
        try:
            out.append(cartesian_from_joints(demo, robot, gripper_channel=gripper))
        except DemoskillError as exc:
            raise DemoskillError(f"demonstration {demo.name!r}: {exc}") from None
    return out


def _check_demos(demos: Sequence[Demonstration]) -> list[Demonstration]:
    if isinstance(demos, Demonstration):
        demos = [demos]
    demos = list(demos)
    if not demos:
        raise DemoskillError("no demonstrations to learn from")
    for i, demo in enumerate(demos):
        if not isinstance(demo, Demonstration):
            raise DemoskillError(
                f"demos[{i}] is a {type(demo).__name__}, not a Demonstration (read recordings "
                "with demoskill.load_demonstrations)"
            )
    check_same_channels(demos)
    for i, demo in enumerate(demos):
        if demo.n_steps < MIN_DEMO_ROWS:
            source = demo.metadata.get("source")
            where = f" ({source})" if source else ""
            raise DemoskillError(
                f"demos[{i}] {demo.name!r}{where} has {demo.n_steps} row; learning a task needs "
                f"at least {MIN_DEMO_ROWS} rows per demonstration (one step to move)"
            )
    return demos


def _known_skills(library: Any, demos: Sequence[Demonstration]) -> KnownSkills | None:
    from demoskill.segment.known import KnownSkills

    if library is None:
        return None
    if isinstance(library, KnownSkills):
        return library if library.n_skills else None
    if not hasattr(library, "known_skills"):
        raise LibraryError(
            f"library must be a SkillLibrary or KnownSkills; got {type(library).__name__}"
        )
    if len(library) == 0:
        return None
    if tuple(demos[0].channels) != tuple(library.channels):
        raise LibraryError(
            f"the demonstrations have channels ({' '.join(demos[0].channels)}); the library "
            f"has ({' '.join(library.channels)})"
        )
    return library.known_skills()


def _given_segmentation(segmentation: Segmentation, demos: Sequence[Demonstration]) -> Segmentation:
    if not isinstance(segmentation, Segmentation):
        raise DemoskillError(
            f"segmentation must be a Segmentation; got {type(segmentation).__name__}"
        )
    segmentation.check_matches(demos)
    return segmentation


def _speed_reason(model: Any, asked: bool | str, known: Any) -> str:
    ratio = f"fastest/slowest demonstration speed {model.speed_ratio_:.2f}"
    if asked != "auto":
        return f"equalize_speed={asked!r} (asked); {ratio}"
    if known is not None:
        return f"not equalised: a library's skills were learned at the recorded rate ({ratio})"
    from demoskill.segment.speed import SPEED_RATIO

    verdict = "equalised" if model.equalized_speed_ else "not equalised"
    return f"{verdict}: {ratio} (equalised from {SPEED_RATIO:g})"


def _frames(
    seg: Segmentation, demos: Sequence[Demonstration], decisions: dict[str, str]
) -> FrameAssignment | None:
    if not set(POSITION_CHANNELS) <= set(demos[0].channels):
        decisions["frames"] = "not detected: the demonstrations have no x y z channels"
        return None
    frames = detect_frames(seg, demos)
    complete = sum(frames.is_complete(i) for i in range(len(demos)))
    if complete:
        decisions["frames"] = (
            f"{complete} of {len(demos)} demonstrations have a frame for every segment"
        )
    else:
        decisions["frames"] = (
            "no demonstration has a frame for every segment: frameless segments are replayed "
            "as part of the next one"
        )
    return frames


def _fit_dmps(
    demos: Sequence[Demonstration], seg: Segmentation, frames: FrameAssignment | None
) -> tuple[list[list[Any]], str]:
    pose = set(POSE_CHANNELS) <= set(demos[0].channels) and frames is not None
    if pose:
        factory = default_dmp_factory()
        kind = "PoseDMP per segment (x y z, SO(3) orientation, gripper)"
    else:
        factory = DMP
        kind = f"DMP of all {demos[0].n_dims} channels per segment"
    out = []
    for i, demo in enumerate(demos):
        segments = frames.demos[i].segments if frames is not None else seg.segments(i)
        values = None if pose else np.asarray(demo.values, dtype=float)
        out.append(fit_segment_dmps(demo, segments, factory, values=values, index=i))
    return out, kind


def _robot_settings(robot: Any) -> dict[str, Any]:
    """What identifies the robot model (to rebuild it: ``RobotModel(**settings)``)."""
    return {
        "path": str(getattr(robot, "path", "")),
        "ee": getattr(robot, "ee", None),
        "base": getattr(robot, "base", None),
        "fixed": {str(k): float(v) for k, v in dict(getattr(robot, "held", {})).items()},
    }


def _seed_repr(seed: SeedLike) -> Any:
    if seed is None or isinstance(seed, int | np.integer):
        return None if seed is None else int(seed)
    return repr(seed)


# -- the document (task.json and a library manifest's task entries) ---------------------------
def task_to_document(task: Task) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """``task`` as a JSON-able document and its named arrays (see ``docs/library.md``)."""
    arrays: dict[str, np.ndarray] = {}
    demos, dmps = [], []
    for i, (demo, labels) in enumerate(zip(task.demos, task.segmentation.demos, strict=True)):
        arrays[f"times_{i}"] = demo.times
        arrays[f"values_{i}"] = demo.values
        if demo.joints is not None:
            arrays[f"joints_{i}"] = demo.joints
        arrays[f"labels_{i}"] = labels.labels
        demos.append(_demo_entry(task, demo))
        metas = []
        for k, dmp in enumerate(() if task.dmps is None else task.dmps[i]):
            meta, dmp_arrays = dmp_to_state(dmp)
            metas.append(meta)
            arrays.update({f"dmp_{i}_{k}/{key}": a for key, a in dmp_arrays.items()})
        dmps.append(metas)
    seg = task.segmentation.to_dict()
    document = {
        "format": TASK_FORMAT,
        "schema_version": TASK_SCHEMA_VERSION,
        "demoskill_version": __version__,
        "name": task.name,
        "channels": list(task.channels),
        "demos": demos,
        "segmentation": {k: seg[k] for k in ("chains", "best_chain", "settings")},
        "frames": None if task.frames is None else task.frames.to_dict(),
        "dmps": None if task.dmps is None else dmps,
        "settings": jsonable(dict(task.settings)),
        "normalizer": None if task.normalizer is None else task.normalizer.to_dict(),
        "skill_map": [[k, v] for k, v in task.skill_map.items()],
    }
    return document, arrays


def _demo_entry(task: Task, demo: Demonstration) -> dict[str, Any]:
    try:
        metadata = json.loads(json.dumps(dict(demo.metadata)))
    except (TypeError, ValueError) as exc:
        raise DemoskillError(
            f"task {task.name!r}, demonstration {demo.name!r}: metadata is not "
            f"JSON-serialisable ({exc})"
        ) from None
    return {
        "name": demo.name,
        "n_steps": demo.n_steps,
        "joint_names": None if demo.joint_names is None else list(demo.joint_names),
        "scene": demo.scene.to_dict(),
        "metadata": metadata,
    }


def task_from_document(
    document: Mapping[str, Any],
    arrays: Mapping[str, np.ndarray],
    fields: Fields,
    where: str = "",
    array_file: Any = "the array file",
) -> Task:
    """The :class:`Task` of :func:`task_to_document`'s output, every field checked.

    Parameters
    ----------
    document, arrays
        As :func:`task_to_document` returns them.
    fields : Fields
        Names the file in errors (and their class).
    where : str
        The document's path inside the file (``tasks[0]`` in a library manifest).
    array_file : str or path
        Names the arrays' file in errors.
    """
    from demoskill.segment.result import DemoSegmentation

    def array(key: str, kinds: str = "biuf") -> np.ndarray:
        if key not in arrays:
            raise fields.error_class(f"{array_file}: array {key!r} is missing")
        if arrays[key].dtype.kind not in kinds:
            raise fields.error_class(
                f"{array_file}: array {key!r} holds {arrays[key].dtype}; expected numbers"
            )
        return arrays[key]

    def part(parse: Any, path: str, *args: Any) -> Any:
        try:
            return parse(*args)
        except DemoskillError as exc:
            raise fields.error(path, f"is not valid ({exc})") from None
        except (KeyError, IndexError, TypeError, ValueError, AttributeError, OverflowError) as exc:
            raise fields.error(path, f"is malformed ({type(exc).__name__}: {exc})") from None

    name = fields.get(document, "name", "string", where, nullable=True)
    channels = tuple(fields.items(document, "channels", "string", where))
    demos, labels = [], []
    for i, entry in enumerate(fields.items(document, "demos", "object", where)):
        at = join(join(where, "demos"), i)
        joint_names = None
        if fields.get(entry, "joint_names", "list", at, nullable=True) is not None:
            joint_names = fields.items(entry, "joint_names", "string", at)
        scene = part(Scene.from_dict, join(at, "scene"), fields.get(entry, "scene", "object", at))
        demo_name = fields.get(entry, "name", "string", at)
        metadata = fields.get(entry, "metadata", "object", at)
        joints = array(f"joints_{i}") if f"joints_{i}" in arrays else None
        try:
            demo = Demonstration(
                array(f"times_{i}"), array(f"values_{i}"), channels, joints,
                None if joint_names is None else tuple(joint_names), scene, demo_name, metadata,
            )  # fmt: skip
            labels.append(DemoSegmentation(demo.name, array(f"labels_{i}", "iu")))
        except DemoskillError as exc:
            raise fields.error_class(f"{array_file} ({at}): {exc}") from None
        demos.append(demo)
    segmentation = _read_segmentation(document, fields, where, tuple(labels))
    frames = fields.get(document, "frames", "object", where, nullable=True)
    if frames is not None:
        frames = FrameAssignment.from_dict(frames, fields, join(where, "frames"))
        _check_frames_match(frames, segmentation, fields, join(where, "frames"))
    dmps = _read_dmps(document, arrays, fields, where, array_file)
    normalizer = fields.get(document, "normalizer", "object", where, nullable=True)
    if normalizer is not None:
        normalizer = part(normalizer_from_dict, join(where, "normalizer"), normalizer)
        part(check_reads, join(where, "normalizer"), normalizer, channels)
    skill_map = {}
    for j, pair in enumerate(fields.items(document, "skill_map", "list", where)):
        at = join(join(where, "skill_map"), j)
        if len(pair) != 2 or not all(isinstance(v, int) and not isinstance(v, bool) for v in pair):
            raise fields.error(at, "must be [label, library id]")
        label, skill = (fields.integer(pair, k, at) for k in range(2))
        skill_map[label] = skill
    settings = fields.get(document, "settings", "object", where)
    return part(
        Task, where or "task", name, tuple(demos), segmentation, frames, dmps, settings,
        normalizer, skill_map,
    )  # fmt: skip


def _read_segmentation(
    document: Mapping[str, Any], fields: Fields, where: str, labels: tuple[Any, ...]
) -> Segmentation:
    """The segmentation entry (its labels are in the array file), every field checked."""
    from demoskill.segment.result import ChainSummary

    at = join(where, "segmentation")
    seg = fields.get(document, "segmentation", "object", where)
    chains = tuple(
        ChainSummary.from_dict(c, fields, join(join(at, "chains"), j))
        for j, c in enumerate(fields.items(seg, "chains", "object", at))
    )
    best_chain = fields.integer(seg, "best_chain", at, -1, len(chains) - 1)
    settings = fields.get(seg, "settings", "object", at)
    settings_at = join(at, "settings")
    if "order" in settings:
        fields.integer(settings, "order", settings_at, 1, 2**31)
    if settings.get("known_skills") is not None:
        known = fields.mapping(settings, "known_skills", "integer", settings_at)
        for label, skill in known.items():
            path = join(join(settings_at, "known_skills"), label)
            if not label.lstrip("-").isdigit():
                raise fields.error(path, "must be keyed by an integer label")
            fields.in_range(int(label), path, INT64_MIN, INT64_MAX)
            fields.in_range(skill, path, 0, INT64_MAX)
    return Segmentation(labels, chains, best_chain, settings)


def _check_frames_match(
    frames: FrameAssignment, segmentation: Segmentation, fields: Fields, where: str
) -> None:
    """The frames' segments are the segmentation's (as :func:`learn` detects them)."""
    if len(frames.demos) != len(segmentation.demos):
        raise fields.error(
            join(where, "demos"),
            f"has {len(frames.demos)} entries for {len(segmentation.demos)} demonstrations",
        )
    for i, demo in enumerate(frames.demos):
        expected = [(s.start, s.end, s.skill) for s in segmentation.segments(i)]
        found = [(s.start, s.end, s.skill) for s in demo.segments]
        if found == expected:
            continue
        at = join(join(where, "demos"), i) + ".segments"
        if len(found) != len(expected):
            raise fields.error(at, f"lists {len(found)} segments; the labels make {len(expected)}")
        j = next(j for j, (a, b) in enumerate(zip(found, expected, strict=True)) if a != b)
        raise fields.error(
            f"{at}[{j}]", f"is (start, end, skill) {found[j]}; the labels make {expected[j]}"
        )


def _read_dmps(
    document: Mapping[str, Any],
    arrays: Mapping[str, np.ndarray],
    fields: Fields,
    where: str,
    array_file: Any,
) -> list[list[Any]] | None:
    """The stored DMPs, every field of their states checked (:func:`dmp_from_state`)."""
    entries = fields.get(document, "dmps", "list", where, nullable=True)
    if entries is None:
        return None
    out = []
    for i in range(len(entries)):
        at = join(join(where, "dmps"), i)
        row = fields.get(entries, i, "list", join(where, "dmps"))
        out.append(
            [
                dmp_from_state(meta, arrays, fields, join(at, k), array_file, f"dmp_{i}_{k}/")
                for k, meta in enumerate(row)
            ]
        )
    return out


def relabel_task(task: Task, mapping: Mapping[int, int], name: str) -> Task:
    """``task`` with its skills renamed by ``mapping`` (label -> library id), as a library
    keeps it; the DMPs and demonstrations are unchanged."""
    from demoskill.segment.result import DemoSegmentation

    labels = tuple(
        DemoSegmentation(d.name, np.vectorize(mapping.__getitem__, otypes=[np.int64])(d.labels))
        for d in task.segmentation.demos
    )
    seg = replace(task.segmentation, demos=labels)
    frames = task.frames
    if frames is not None:
        frames = FrameAssignment.from_dict(_relabel_frames(frames.to_dict(), mapping))
    return Task(name, task.demos, seg, frames, task.dmps, task.settings, task.normalizer, mapping)


def _relabel_frames(data: dict[str, Any], mapping: Mapping[int, int]) -> dict[str, Any]:
    for demo in data["demos"]:
        for segment in demo["segments"]:
            segment["skill"] = int(mapping[int(segment["skill"])])
    return data
