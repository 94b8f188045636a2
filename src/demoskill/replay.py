"""Task replay in a new scene (Niekum et al. 2012, section IV-D).

Given the demonstrations of a task, their segmentation, the frame of every segment
(:func:`demoskill.frames.detect_frames`) and a new :class:`~demoskill.demo.Scene`:

1. choose the demonstration whose starting object configuration is nearest the new one,
   :math:`\\min_d \\sqrt{\\sum_o \\lVert p_o^{new} - p_o^{d} \\rVert^2}` over the objects ``o`` both
   scenes share, among the demonstrations with a frame for every segment (those sharing more
   objects first; ties: the first);
2. fit a DMP to every segment of it;
3. shift each segment's goal (its final point) by its frame: unchanged in the robot frame; in an
   object frame moved by the object's displacement :math:`g' = g + (p_o^{new} - p_o^{d})`, or, in
   full-pose mode, by its full transform
   :math:`g' = p_o^{new} + R_o^{new} R_o^{d\\top} (g - p_o^{d})`,
   :math:`q_g' = q_o^{new} \\otimes \\bar q_o^{d} \\otimes q_g`;
4. plan the DMPs in sequence, each starting where the previous one ended.

The result is a :class:`Plan`: a Cartesian end-effector trajectory with gripper state and the
segment and skill of every step, which :mod:`demoskill.robot` turns into joint commands.
"""

from __future__ import annotations

import itertools
import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from demoskill._archive import ArchiveError, load_arrays, npz_bytes
from demoskill._atomic import write_bytes_atomic
from demoskill.demo import CARTESIAN_CHANNELS, Demonstration, Scene
from demoskill.exceptions import InvalidDemonstrationError, ReplayError
from demoskill.frames import DemoFrames, FrameAssignment
from demoskill.rotations import (
    make_quaternions_continuous,
    normalize_quaternions,
    quaternion_conjugate,
    quaternion_multiply,
    rotation_matrix_from_quaternion,
)
from demoskill.segment.result import Segmentation

PLAN_SCHEMA_VERSION = 1
_POS = slice(0, 3)
_QUAT = slice(3, 7)
_GRIP = 7


class SegmentDMP(Protocol):
    """What replay needs of a DMP (:class:`demoskill.dmp.PoseDMP` satisfies it)."""

    def fit(self, times: np.ndarray, values: np.ndarray, name: str | None = None) -> Any: ...

    def plan(
        self, start: np.ndarray, goal: np.ndarray, tau: float | None = None, dt: float = ...
    ) -> Any: ...


@dataclass(frozen=True, eq=False)
class Plan:
    """A replayed task: Cartesian end-effector trajectory, gripper, and what each step is.

    Attributes
    ----------
    times : (n,) seconds from the start of the plan, strictly increasing.
    positions : (n, 3) end-effector positions in the robot base frame, metres.
    quaternions : (n, 4) unit end-effector orientations, x y z w.
    gripper : (n,) gripper state as demonstrated.
    segment : (n,) int, index of the segment each step belongs to.
    skill : (n,) int, skill id of that segment.
    goals : (k, 8) the shifted goal of each segment (x y z qx qy qz qw gripper).
    frames : tuple of str, the frame of each segment.
    segment_skills : tuple of int, the skill of each segment.
    demo_index, demo_name : the demonstration the DMPs were learned from.
    scene : the scene the plan was made for.
    full_pose : whether goals followed objects' full transforms.
    """

    times: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray
    gripper: np.ndarray
    segment: np.ndarray
    skill: np.ndarray
    goals: np.ndarray
    frames: tuple[str, ...]
    segment_skills: tuple[int, ...]
    demo_index: int
    demo_name: str
    scene: Scene = field(default_factory=Scene)
    full_pose: bool = False

    #: The array fields, in the order they are stored.
    _ARRAYS = ("times", "positions", "quaternions", "gripper", "segment", "skill", "goals")

    def __post_init__(self) -> None:
        for name, dtype in [
            ("times", float),
            ("positions", float),
            ("quaternions", float),
            ("gripper", float),
            ("segment", np.int64),
            ("skill", np.int64),
            ("goals", float),
        ]:
            array = np.array(getattr(self, name), dtype=dtype, copy=True)
            array.flags.writeable = False
            object.__setattr__(self, name, array)
        object.__setattr__(self, "frames", tuple(self.frames))
        object.__setattr__(self, "segment_skills", tuple(int(k) for k in self.segment_skills))
        n = self.times.shape[0]
        shapes = {
            "positions": (n, 3),
            "quaternions": (n, 4),
            "gripper": (n,),
            "segment": (n,),
            "skill": (n,),
            "goals": (len(self.frames), 8),
        }
        for name, shape in shapes.items():
            if getattr(self, name).shape != shape:
                raise ReplayError(
                    f"plan {name} has shape {getattr(self, name).shape}; expected {shape}"
                )

    @property
    def n_steps(self) -> int:
        return int(self.times.shape[0])

    @property
    def n_segments(self) -> int:
        return len(self.frames)

    @property
    def values(self) -> np.ndarray:
        """(n, 8) x y z qx qy qz qw gripper, the channels of a Cartesian demonstration."""
        return np.column_stack([self.positions, self.quaternions, self.gripper])

    def segment_end(self, k: int) -> int:
        """Row index of the last step of segment ``k``."""
        rows = np.flatnonzero(self.segment == k)
        if rows.size == 0:
            raise IndexError(f"plan has no segment {k} (segments 0..{self.n_segments - 1})")
        return int(rows[-1])

    # -- files ---------------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the plan as ``.npz`` atomically (temporary file, then rename)."""
        meta = {
            "schema_version": PLAN_SCHEMA_VERSION,
            "frames": list(self.frames),
            "segment_skills": list(self.segment_skills),
            "demo_index": int(self.demo_index),
            "demo_name": self.demo_name,
            "scene": self.scene.to_dict(),
            "full_pose": bool(self.full_pose),
            "channels": list(CARTESIAN_CHANNELS),
        }
        arrays = {
            "times": self.times,
            "positions": self.positions,
            "quaternions": self.quaternions,
            "gripper": self.gripper,
            "segment": self.segment,
            "skill": self.skill,
            "goals": self.goals,
            "meta": np.array(json.dumps(meta)),
        }
        write_bytes_atomic(path, npz_bytes(arrays))

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Plan:
        """Read a plan written by :meth:`save`; every array and field is checked, and an
        error names the file and the field (the archive's size is bounded,
        :func:`demoskill.limits.max_archive_bytes`)."""
        from demoskill._fields import Fields

        path = Path(path)
        try:
            with open(path, "rb") as handle:
                arrays = load_arrays(handle)
        except ArchiveError as exc:
            raise ReplayError(f"{path}: not a readable plan ({exc})") from None
        except OSError as exc:
            raise ReplayError(f"{path}: cannot read the plan ({exc.strerror or exc})") from None
        fields = Fields(f"{path} (meta)", ReplayError)
        meta = _plan_meta(path, arrays)
        version = fields.integer(meta, "schema_version", "", default=PLAN_SCHEMA_VERSION)
        if version > PLAN_SCHEMA_VERSION:
            raise ReplayError(
                f"{path}: plan schema version {version} is newer than this demoskill "
                f"understands ({PLAN_SCHEMA_VERSION})"
            )
        for key in cls._ARRAYS:
            if key not in arrays:
                raise ReplayError(f"{path}: array {key!r} is missing")
            if arrays[key].dtype.kind not in "biuf":
                raise ReplayError(f"{path}: array {key!r} holds {arrays[key].dtype}, not numbers")
        described = {
            "frames": tuple(fields.items(meta, "frames", "string", "")),
            "segment_skills": tuple(fields.integers(meta, "segment_skills", "").tolist()),
            "demo_index": fields.integer(meta, "demo_index", "", 0),
            "demo_name": fields.get(meta, "demo_name", "string", ""),
            "full_pose": fields.get(meta, "full_pose", "boolean", ""),
        }
        scene = fields.get(meta, "scene", "object", "")
        try:
            scene = Scene.from_dict(scene)
            return cls(**{k: arrays[k] for k in cls._ARRAYS}, scene=scene, **described)
        except (ReplayError, InvalidDemonstrationError) as exc:
            raise ReplayError(f"{path}: {exc}") from None


def _plan_meta(path: Path, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    if "meta" not in arrays or arrays["meta"].dtype.kind != "U" or arrays["meta"].ndim:
        raise ReplayError(f"{path}: array 'meta' (the plan's JSON description) is missing")
    try:
        meta = json.loads(str(arrays.pop("meta")))
    except (json.JSONDecodeError, RecursionError) as exc:
        raise ReplayError(f"{path}: array 'meta' is not valid JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise ReplayError(f"{path}: array 'meta' must hold a JSON object")
    return meta


# -- choosing the demonstration ------------------------------------------------------------
def scene_distance(a: Scene, b: Scene) -> float:
    """Euclidean distance between two object configurations, over the objects both share.

    .. math:: d(a, b) = \\sqrt{\\textstyle\\sum_{o \\in a \\cap b} \\lVert p^a_o - p^b_o \\rVert^2}
    """
    shared = [name for name in a.names if name in b]
    return float(np.sqrt(sum(np.sum((a.position(o) - b.position(o)) ** 2) for o in shared)))


def nearest_demonstration(
    demos: Sequence[Demonstration], frames: FrameAssignment, scene: Scene
) -> int:
    """Index of the demonstration to replay in ``scene`` (step 1 of :func:`replay`).

    Among the demonstrations with a frame for every segment whose frames' objects are all in
    ``scene``: the one sharing the most objects with ``scene``, then the nearest by
    :func:`scene_distance`, then the first.

    Raises
    ------
    ReplayError
        If no demonstration has a frame for every segment (naming the segments without one), or
        if every such demonstration needs an object the scene lacks (naming it and the objects
        present).
    """
    if len(frames.demos) != len(demos):
        raise ReplayError(
            f"frame assignment covers {len(frames.demos)} demonstrations; {len(demos)} were given"
        )
    incomplete: list[str] = []
    missing: list[str] = []
    best, best_key = -1, (1, np.inf)
    for i, (demo, demo_frames) in enumerate(zip(demos, frames.demos, strict=True)):
        if demo_frames.unassigned:
            segs = ", ".join(
                f"{j} (skill {demo_frames.segments[j].skill})" for j in demo_frames.unassigned
            )
            incomplete.append(f"demos[{i}] ({demo.name!r}): segment(s) {segs}")
            continue
        needed = [f for f in demo_frames.frames if f != frames.robot_frame]
        absent = sorted({f for f in needed if f not in scene})
        if absent:
            missing.append(f"demos[{i}] ({demo.name!r}) needs {', '.join(map(repr, absent))}")
            continue
        # more shared objects first: a demonstration sharing none is not "at distance 0"
        key = (-sum(name in scene for name in demo.scene.names), scene_distance(scene, demo.scene))
        if key < best_key:
            best, best_key = i, key
    if best >= 0:
        return best
    present = ", ".join(scene.names) or "none"
    if missing:
        raise ReplayError(
            f"the scene lacks an object a frame needs: {'; '.join(missing)} "
            f"(objects in the scene: {present})"
        )
    raise ReplayError(
        "no demonstration has a frame for every segment; segments without a frame: "
        + "; ".join(incomplete)
    )


# -- goals -----------------------------------------------------------------------------------
def shift_goal(
    goal: np.ndarray,
    frame: str,
    demo_scene: Scene,
    new_scene: Scene,
    full_pose: bool = False,
    robot_frame: str = "robot",
) -> np.ndarray:
    """Move a demonstrated goal ``(8,)`` (x y z qx qy qz qw gripper) into ``new_scene``.

    Robot frame: unchanged. Object frame: translated by the object's displacement, or (full
    pose) transformed by :math:`T_o^{new} (T_o^{d})^{-1}`, which also rotates the orientation.
    """
    goal = np.array(goal, dtype=float, copy=True)
    if frame == robot_frame:
        return goal
    for scene, which in [(demo_scene, "demonstration"), (new_scene, "new")]:
        if frame not in scene:
            raise ReplayError(
                f"the {which} scene has no object {frame!r} that a goal's frame needs "
                f"(objects: {', '.join(scene.names) or 'none'})"
            )
    old, new = demo_scene[frame], new_scene[frame]
    if not full_pose:
        goal[_POS] += new.position - old.position
        return goal
    for pose, which in [(old, "demonstration"), (new, "new")]:
        if pose.orientation is None:
            raise ReplayError(
                f"object {frame!r} has no orientation in the {which} scene; full-pose replay "
                "needs one"
            )
    r_old = rotation_matrix_from_quaternion(old.orientation)
    r_new = rotation_matrix_from_quaternion(new.orientation)
    goal[_POS] = new.position + r_new @ r_old.T @ (goal[_POS] - old.position)
    relative = quaternion_multiply(new.orientation, quaternion_conjugate(old.orientation))
    goal[_QUAT] = quaternion_multiply(relative, goal[_QUAT])
    return goal


# -- replay ----------------------------------------------------------------------------------


def fit_segment_dmps(
    demo: Demonstration,
    segments: Sequence[Any],
    dmp_factory: Callable[[], SegmentDMP],
    values: np.ndarray | None = None,
    index: int = 0,
) -> list[SegmentDMP]:
    """One DMP per segment of ``demo`` (step 2 of :func:`replay`).

    Parameters
    ----------
    demo : Demonstration
    segments : sequence of objects with ``start`` and ``end``
        Rows ``start:end`` of ``demo`` (the segments of a frame assignment or a segmentation).
    dmp_factory : callable
        Returns a fresh, unfitted DMP with ``fit(times, values, name=...)`` (``name``: the
        segment, for its warnings).
    values : (T, D) array, optional
        The rows to fit; default the Cartesian channels (:func:`cartesian_values`).
    index : int
        The demonstration's index, for error messages.
    """
    values = cartesian_values(demo, index) if values is None else values
    dmps = []
    for k, seg in enumerate(segments):
        if seg.end - seg.start < 2:
            raise ReplayError(
                f"demos[{index}] ({demo.name!r}) segment {k} has {seg.end - seg.start} row(s); "
                "a DMP needs at least 2"
            )
        times = demo.times[seg.start : seg.end]
        dmp = dmp_factory()
        name = f"{demo.name or f'demos[{index}]'} segment {k}"
        dmp.fit(times - times[0], values[seg.start : seg.end], name=name)
        dmps.append(dmp)
    return dmps


def plan_demonstration(
    demo: Demonstration,
    demo_frames: DemoFrames,
    dmps: Sequence[SegmentDMP],
    scene: Scene,
    frames: FrameAssignment,
    start: np.ndarray | None = None,
    dt: float | None = None,
    index: int = 0,
) -> Plan:
    """Steps 3 and 4 of :func:`replay`: shift the goals of ``demo``'s segments into ``scene``
    and plan their fitted ``dmps`` in sequence.

    Parameters
    ----------
    demo : Demonstration
        The chosen demonstration (x y z qx qy qz qw gripper channels).
    demo_frames : DemoFrames
        Its segments and their frames; ``dmps[k]`` was fitted on segment ``k``.
    dmps : sequence of fitted DMPs
    scene : Scene
    frames : FrameAssignment
        The task's assignment (full-pose mode and the robot frame's name).
    start : array-like (8,), optional
        Where the robot is now; default the demonstration's first row.
    dt : float, optional
        Planning step (s); default the demonstration's median sampling period.
    index : int
        The demonstration's index in the task (kept in the plan).
    """
    if len(dmps) != len(demo_frames.segments):
        raise ReplayError(
            f"demos[{index}] ({demo.name!r}) has {len(demo_frames.segments)} segments but "
            f"{len(dmps)} DMPs"
        )
    if dt is not None and not (np.isfinite(dt) and dt > 0):
        raise ReplayError(f"replay dt must be a positive number of seconds; got {dt!r}")
    values = cartesian_values(demo, index)
    dt = float(np.median(np.diff(demo.times))) if dt is None else float(dt)
    state = values[0].copy() if start is None else _as_state(start)
    pieces: list[tuple[np.ndarray, np.ndarray]] = []
    goals = []
    for k, (seg_frame, dmp) in enumerate(zip(demo_frames.segments, dmps, strict=True)):
        goal = shift_goal(
            values[seg_frame.end - 1],
            seg_frame.frame,
            demo.scene,
            scene,
            full_pose=frames.full_pose,
            robot_frame=frames.robot_frame,
        )
        # the same rotation as the start's hemisphere, so no DMP turns the long way round
        goal[_QUAT] *= np.sign(np.dot(goal[_QUAT], state[_QUAT])) or 1.0
        t, x = _planned(dmp, state, goal, dt, k)
        if k > 0 and len(t) > 1 and np.isclose(t[0], 0.0):
            t, x = t[1:], x[1:]  # the first sample repeats the previous segment's end
        pieces.append((t, x))
        goals.append(goal)
        state = x[-1].copy()
        state[_QUAT] = normalize_quaternions(state[_QUAT])
    return _assemble(pieces, goals, demo_frames, index, demo.name, scene, frames)


def check_frames_match(
    demos: Sequence[Demonstration], segmentation: Segmentation, frames: FrameAssignment
) -> None:
    """Raise :class:`ReplayError` unless ``frames`` tiles ``demos`` with unions of the
    segmentation's segments (what :func:`demoskill.frames.absorb_unassigned` may make)."""
    segmentation.check_matches(demos)
    if len(frames.demos) != len(demos):
        raise ReplayError(
            f"frame assignment covers {len(frames.demos)} demonstrations; {len(demos)} were given"
        )
    for i, demo in enumerate(demos):
        ours = {s.start for s in segmentation.segments(i)}
        theirs = [(s.start, s.end) for s in frames.demos[i].segments]
        tiles = all(a[1] == b[0] for a, b in itertools.pairwise(theirs))
        if (
            not theirs
            or theirs[0][0] != 0
            or theirs[-1][1] != demo.n_steps
            or not tiles
            or not {a for a, _ in theirs} <= ours
        ):
            raise ReplayError(
                f"demos[{i}] ({demo.name!r}): the frame assignment was made for other "
                "segments than the segmentation's; run detect_frames again"
            )


def replay(
    demos: Sequence[Demonstration],
    segmentation: Segmentation,
    frames: FrameAssignment,
    scene: Scene,
    dmp_factory: Callable[[], SegmentDMP] | None = None,
    dt: float | None = None,
    start: np.ndarray | None = None,
) -> Plan:
    """Plan the task in ``scene`` from a segmentation and frames made elsewhere (section IV-D).

    :func:`demoskill.learn` and :meth:`demoskill.Task.plan` do this with the DMPs fitted once
    at learning time; this function fits the chosen demonstration's DMPs on every call.

    Parameters
    ----------
    demos : sequence of Demonstration
        The task's demonstrations, with channels x y z qx qy qz qw gripper (any order).
    segmentation : Segmentation
        Their segments and skills.
    frames : FrameAssignment
        The frame of every segment, from :func:`demoskill.frames.detect_frames`.
    scene : Scene
        The new object configuration, in the robot base frame.
    dmp_factory : callable, optional
        Returns a fresh, unfitted DMP. Default :func:`default_dmp_factory`.
    dt : float, optional
        Planning step in seconds. Default: the chosen demonstration's sampling period.
    start : array-like (8,), optional
        Where the robot is now. Default: the first row of the chosen demonstration.

    Returns
    -------
    Plan

    Raises
    ------
    ReplayError
        No demonstration has a frame for every segment, or the scene lacks an object a frame
        needs (see :func:`nearest_demonstration`).
    """
    demos = list(demos)
    check_frames_match(demos, segmentation, frames)
    chosen = nearest_demonstration(demos, frames, scene)
    factory = dmp_factory or default_dmp_factory()
    segments = frames.demos[chosen].segments
    dmps = fit_segment_dmps(demos[chosen], segments, factory, index=chosen)
    return plan_demonstration(
        demos[chosen], frames.demos[chosen], dmps, scene, frames, start, dt, chosen
    )


def _planned(
    dmp: SegmentDMP, start: np.ndarray, goal: np.ndarray, dt: float, segment: int
) -> tuple[np.ndarray, np.ndarray]:
    """Times (m,) and states (m, 8) of ``dmp`` planned from ``start`` to ``goal``.

    A plan that overflows (weights or settings far out of range: a stored DMP is checked
    field by field, not by planning it) is a :class:`ReplayError`, not a plan of NaN.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        trajectory = dmp.plan(start=start, goal=goal, dt=dt)
    t = np.asarray(trajectory.times, dtype=float)
    x = np.asarray(trajectory.positions, dtype=float)
    if t.ndim != 1 or t.shape[0] == 0 or x.shape != (t.shape[0], 8):
        raise ReplayError(
            f"the DMP returned a trajectory of shape {x.shape} for {t.shape} times; expected "
            "(m, 8) for (m,)"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
        raise ReplayError(
            f"the DMP of segment {segment} planned a movement that is not finite (its weights "
            "or settings are out of range)"
        )
    return t, x


def _assemble(
    pieces: list[tuple[np.ndarray, np.ndarray]],
    goals: list[np.ndarray],
    demo_frames: Any,
    chosen: int,
    name: str,
    scene: Scene,
    frames: FrameAssignment,
) -> Plan:
    times, rows, segment, skill = [], [], [], []
    offset = 0.0
    for k, (t, x) in enumerate(pieces):
        times.append(t + offset)
        offset = float(times[-1][-1])
        rows.append(x)
        segment.append(np.full(len(t), k))
        skill.append(np.full(len(t), demo_frames.segments[k].skill))
    values = np.concatenate(rows)
    quaternions = make_quaternions_continuous(normalize_quaternions(values[:, _QUAT]))
    return Plan(
        times=np.concatenate(times),
        positions=values[:, _POS],
        quaternions=quaternions,
        gripper=values[:, _GRIP],
        segment=np.concatenate(segment),
        skill=np.concatenate(skill),
        goals=np.array(goals),
        frames=tuple(s.frame for s in demo_frames.segments),
        segment_skills=tuple(s.skill for s in demo_frames.segments),
        demo_index=chosen,
        demo_name=name,
        scene=scene,
        full_pose=frames.full_pose,
    )


def cartesian_values(demo: Demonstration, index: int = 0) -> np.ndarray:
    """``demo``'s x y z qx qy qz qw gripper rows ``(T, 8)``, quaternions sign-continuous."""
    missing = [c for c in CARTESIAN_CHANNELS if c not in demo.channels]
    if missing:
        raise ReplayError(
            f"demos[{index}] ({demo.name!r}) lacks channel(s) {' '.join(missing)} needed for "
            f"replay (channels: {' '.join(demo.channels)})"
        )
    values = np.array(demo.select(CARTESIAN_CHANNELS), dtype=float)
    values[:, _QUAT] = make_quaternions_continuous(values[:, _QUAT])
    return values


def _as_state(start: Any) -> np.ndarray:
    state = np.array(start, dtype=float, copy=True)
    if state.shape != (8,) or not np.all(np.isfinite(state)):
        raise InvalidDemonstrationError(
            f"replay start must be 8 finite numbers ({' '.join(CARTESIAN_CHANNELS)}); "
            f"got shape {state.shape}"
        )
    state[_QUAT] = normalize_quaternions(state[_QUAT])
    return state


def default_dmp_factory(extent: float | None = None) -> Callable[[], SegmentDMP]:
    """The DMP every replayed segment gets: :class:`~demoskill.dmp.PoseDMP` with its defaults.

    Its plans end at rest exactly at their (shifted) goal (``docs/dmp.md``: the goal-reaching
    phase), so no goal threshold depends on the task's size; ``extent`` is accepted for
    callers that scale one and ignored.
    """
    from demoskill.dmp import PoseDMP  # imported late: replay does not need it for planning

    return PoseDMP
