"""Coordinate-frame detection: which frame each segment's goal lives in.

Niekum et al. (2012), section IV-C. A frame is centred on each known object of each
demonstration's :class:`~demoskill.demo.Scene` and one on the robot base (the "torso" frame the
data is recorded in). The final point of every segment is expressed in each frame. Within each
skill, over all of its segments in all demonstrations, the endpoints are clustered separately in
each frame by single linkage: two endpoints belong to the same cluster when a chain of endpoints
each within ``threshold`` of the next joins them (the connected components of the graph with an
edge wherever :math:`\\lVert p_a - p_b \\rVert \\le` ``threshold``). Singleton clusters are
discarded; a segment whose endpoint lies in a cluster in exactly one frame gets that frame; one in
clusters in several frames gets the frame of its largest cluster; one in none stays unassigned.

Tie rule (when a segment's largest clusters in several frames have the same size): the frame
whose cluster is tightest (smallest mean distance between its endpoints) wins; a tie of that
(spreads within :data:`SPREAD_TOLERANCE` times the threshold, i.e. equal up to rounding, as in
identical scenes) goes to the robot frame, then to the object frames in alphabetical order.

The default threshold is scaled from the data: :data:`DEFAULT_THRESHOLD_FRACTION` of the
workspace extent, the diagonal of the bounding box of every position (x y z) visited in all the
demonstrations. It therefore changes with the units and size of the task, not with one data set.
"""

from __future__ import annotations

import json
import numbers
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from scipy.sparse.csgraph import connected_components
from scipy.spatial.distance import pdist, squareform

from demoskill._atomic import write_text_atomic
from demoskill._fields import Fields, join, read_json
from demoskill.demo import POSITION_CHANNELS, Demonstration, Scene
from demoskill.exceptions import InvalidDemonstrationError, SegmentationError
from demoskill.rotations import rotation_matrix_from_quaternion
from demoskill.segment.result import Segmentation

#: Default clustering threshold as a fraction of the workspace extent (bounding-box diagonal of
#: all demonstrated positions). 5 % of a 0.8 m table workspace is 4 cm: wider than the scatter
#: of a goal reached repeatedly, narrower than the distance objects are moved between demos.
DEFAULT_THRESHOLD_FRACTION = 0.05

#: Cluster spreads closer than this fraction of the threshold are a tie (floating-point noise:
#: identical scenes make the same clusters in every frame, up to rounding).
SPREAD_TOLERANCE = 1e-6

#: Name of the robot base ("torso") frame unless another is given.
ROBOT_FRAME = "robot"

SCHEMA_VERSION = 1


@dataclass(frozen=True, eq=False)
class SegmentFrame:
    """The frame of one segment and the evidence for it.

    Attributes
    ----------
    start, end : int
        Rows ``start:end`` of the demonstration (end exclusive).
    skill : int
        The skill that performed the segment.
    frame : str or None
        The assigned frame (an object name or the robot frame), ``None`` if unassigned.
    evidence : mapping of str to int
        For every frame available in the demonstration, the size of the cluster that holds the
        segment's endpoint in that frame (1 = a singleton, discarded).
    """

    start: int
    end: int
    skill: int
    frame: str | None
    evidence: Mapping[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "evidence", MappingProxyType(dict(self.evidence)))

    def to_dict(self) -> dict[str, Any]:
        return {
            "start": int(self.start),
            "end": int(self.end),
            "skill": int(self.skill),
            "frame": self.frame,
            "evidence": {k: int(v) for k, v in self.evidence.items()},
        }

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], source: Any = "segment frame", where: str = ""
    ) -> SegmentFrame:
        """Inverse of :meth:`to_dict`, every field checked (errors name ``source`` and the
        field under ``where``)."""
        fields = source if isinstance(source, Fields) else Fields(source, SegmentationError)
        fields.check(data, "object", where or "segment")
        start = fields.integer(data, "start", where, 0)
        end = fields.integer(data, "end", where, start + 1)
        evidence = fields.optional(data, "evidence", "object", where, {})
        at = join(where, "evidence")
        return cls(
            start,
            end,
            fields.integer(data, "skill", where),
            fields.get(data, "frame", "string", where, nullable=True),
            {k: fields.integer(evidence, k, at, 0) for k in evidence},
        )


@dataclass(frozen=True, eq=False)
class DemoFrames:
    """Frames of the segments of one demonstration, in segment order."""

    name: str
    segments: tuple[SegmentFrame, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "segments", tuple(self.segments))

    @property
    def frames(self) -> tuple[str | None, ...]:
        return tuple(s.frame for s in self.segments)

    @property
    def unassigned(self) -> tuple[int, ...]:
        """Indices of the segments without a frame."""
        return tuple(j for j, s in enumerate(self.segments) if s.frame is None)


@dataclass(frozen=True, eq=False)
class FrameAssignment:
    """Result of :func:`detect_frames`: per demonstration, per segment, a frame or ``None``.

    Attributes
    ----------
    demos : tuple of DemoFrames
        One per demonstration, in the order of the segmentation.
    frame_names : tuple of str
        Every frame considered: the robot frame first, then the object names (sorted).
    threshold : float
        Clustering distance in metres.
    full_pose : bool
        Whether object frames carried orientation (endpoints expressed with the full transform).
    robot_frame : str
        Name of the robot base frame.
    """

    demos: tuple[DemoFrames, ...]
    frame_names: tuple[str, ...]
    threshold: float
    full_pose: bool = False
    robot_frame: str = ROBOT_FRAME

    def __post_init__(self) -> None:
        object.__setattr__(self, "demos", tuple(self.demos))
        object.__setattr__(self, "frame_names", tuple(self.frame_names))

    # -- queries -------------------------------------------------------------------------
    def demo_index(self, demo: int | str) -> int:
        """Index of demonstration ``demo`` (an index or a name)."""
        if isinstance(demo, str):
            for i, d in enumerate(self.demos):
                if d.name == demo:
                    return i
            names = ", ".join(d.name for d in self.demos)
            raise KeyError(f"no demonstration named {demo!r} (demonstrations: {names})")
        if not -len(self.demos) <= demo < len(self.demos):
            raise IndexError(f"demonstration {demo} out of range ({len(self.demos)} demos)")
        return int(demo) % len(self.demos)

    def frame(self, demo: int | str, segment_index: int) -> str | None:
        """Frame of segment ``segment_index`` of demonstration ``demo`` (index or name)."""
        return self.demos[self.demo_index(demo)].segments[segment_index].frame

    def frames_of(self, demo: int | str) -> tuple[str | None, ...]:
        """Frames of all segments of ``demo``, in order."""
        return self.demos[self.demo_index(demo)].frames

    def is_complete(self, demo: int | str) -> bool:
        """True if every segment of ``demo`` has a frame (the paper's condition for replay)."""
        return not self.demos[self.demo_index(demo)].unassigned

    # -- text and JSON -------------------------------------------------------------------
    def summary(self) -> str:
        """A readable table: one row per segment with its frame and cluster sizes per frame."""
        header = ["demo", "seg", "rows", "skill", "frame", *self.frame_names]
        rows = [header]
        for d in self.demos:
            for j, s in enumerate(d.segments):
                sizes = [str(s.evidence[f]) if f in s.evidence else "-" for f in self.frame_names]
                frame = s.frame if s.frame is not None else "(none)"
                rows.append([d.name, str(j), f"{s.start}:{s.end}", str(s.skill), frame, *sizes])
        widths = [max(len(r[c]) for r in rows) for c in range(len(header))]
        lines = ["  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)) for r in rows]
        mode = "full pose" if self.full_pose else "position"
        lines.insert(0, f"frames ({mode}), threshold {self.threshold:.4g} m; cells: cluster size")
        return "\n".join(line.rstrip() for line in lines)

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema_version": SCHEMA_VERSION,
            "threshold": float(self.threshold),
            "full_pose": bool(self.full_pose),
            "robot_frame": self.robot_frame,
            "frame_names": list(self.frame_names),
            "demos": [
                {"name": d.name, "segments": [s.to_dict() for s in d.segments]} for d in self.demos
            ],
        }

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], source: Any = "frames", where: str = ""
    ) -> FrameAssignment:
        """Inverse of :meth:`to_dict`, every field checked: errors name ``source`` (a file, or
        the :class:`~demoskill._fields.Fields` of the document holding it) and the field
        under ``where`` (``demos[0].segments[2].end``)."""
        fields = source if isinstance(source, Fields) else Fields(source, SegmentationError)
        if not isinstance(data, Mapping):
            raise fields.error(where or "frames", "must be a JSON object")
        version = fields.integer(data, "schema_version", where, default=SCHEMA_VERSION)
        if version > SCHEMA_VERSION:
            raise SegmentationError(
                f"{fields.file}: frames schema version {version} is newer than this demoskill "
                f"understands ({SCHEMA_VERSION})"
            )
        demos = []
        for i, entry in enumerate(fields.items(data, "demos", "object", where)):
            at = join(join(where, "demos"), i)
            segments = []
            for j, segment in enumerate(fields.items(entry, "segments", "object", at)):
                path = join(join(at, "segments"), j)
                segments.append(SegmentFrame.from_dict(segment, fields, path))
                if j and segments[j].start != segments[j - 1].end:
                    raise fields.error(
                        f"{path}.start", f"is {segments[j].start}; expected the previous end"
                    )
            demos.append(DemoFrames(fields.get(entry, "name", "string", at), tuple(segments)))
        threshold = fields.number(data, "threshold", where)
        if threshold < 0:
            raise fields.error(join(where, "threshold"), f"is {threshold}; expected >= 0")
        return cls(
            tuple(demos),
            tuple(fields.items(data, "frame_names", "string", where)),
            threshold,
            fields.optional(data, "full_pose", "boolean", where, False),
            fields.optional(data, "robot_frame", "string", where, ROBOT_FRAME),
        )

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> FrameAssignment:
        """Read the JSON form written by :meth:`save`; errors name the file and the field."""
        path = Path(path)
        return cls.from_dict(read_json(path, "frame assignment", SegmentationError), str(path))

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the JSON form to ``path`` atomically."""
        write_text_atomic(path, json.dumps(self.to_dict(), indent=1))


# -- the method -----------------------------------------------------------------------------
def default_threshold(demos: Sequence[Demonstration]) -> float:
    """The default clustering threshold in metres.

    .. math:: \\epsilon = c \\, \\lVert \\max_t p_t - \\min_t p_t \\rVert

    over every position :math:`p_t` (x y z) of all demonstrations, with
    :math:`c` = :data:`DEFAULT_THRESHOLD_FRACTION`.
    """
    return DEFAULT_THRESHOLD_FRACTION * workspace_extent(demos)


def absorb_unassigned(frames: FrameAssignment) -> FrameAssignment:
    """Join every segment without a frame to the next segment that has one.

    An extension of the paper's replay rule (which only replays demonstrations with a frame
    for every segment): a segment whose endpoint clusters nowhere is usually a piece of a
    movement cut by a spurious boundary, so it is replayed as the first part of the following
    segment, with that segment's frame, skill and goal. Trailing unassigned segments join the
    last assigned one. A demonstration without any assigned segment is left as it is.

    Parameters
    ----------
    frames : FrameAssignment
        The result of :func:`detect_frames`.

    Returns
    -------
    FrameAssignment
        The same assignment with coarser segments; every demonstration that had at least one
        assigned segment is now complete. Its segments are unions of consecutive segments of
        the original.
    """
    demos = []
    for demo in frames.demos:
        assigned = [s for s in demo.segments if s.frame is not None]
        if not assigned or len(assigned) == len(demo.segments):
            demos.append(demo)
            continue
        merged: list[SegmentFrame] = []
        pending_start: int | None = None
        for seg in demo.segments:
            if seg.frame is None:
                pending_start = seg.start if pending_start is None else pending_start
                continue
            start = seg.start if pending_start is None else pending_start
            merged.append(SegmentFrame(start, seg.end, seg.skill, seg.frame, seg.evidence))
            pending_start = None
        if pending_start is not None:  # unassigned tail: extend the last assigned segment
            last = merged[-1]
            end = demo.segments[-1].end
            merged[-1] = SegmentFrame(last.start, end, last.skill, last.frame, last.evidence)
        demos.append(DemoFrames(demo.name, tuple(merged)))
    return FrameAssignment(
        tuple(demos), frames.frame_names, frames.threshold, frames.full_pose, frames.robot_frame
    )


def frames_for_replay(frames: FrameAssignment) -> FrameAssignment:
    """The paper's rule when it applies; otherwise frameless segments are absorbed.

    The paper replays only demonstrations with a frame for every segment. When no
    demonstration qualifies, every segment without a frame is joined to the next one
    (:func:`absorb_unassigned`) so that the task can still be replayed.
    """
    if any(frames.is_complete(i) for i in range(len(frames.demos))):
        return frames
    return absorb_unassigned(frames)


def workspace_extent(demos: Sequence[Demonstration]) -> float:
    """Diagonal (metres) of the bounding box of every position (x y z) the demonstrations visit.

    The length scale the frame threshold and the replayed DMPs' goal thresholds are scaled by.
    """
    positions = np.concatenate([_positions(d, i) for i, d in enumerate(demos)])
    extent = float(np.linalg.norm(positions.max(axis=0) - positions.min(axis=0)))
    if extent <= 0.0:
        raise InvalidDemonstrationError(
            "cannot scale the frame threshold: the demonstrations never move (zero extent)"
        )
    return extent


def endpoint_in_frame(point: np.ndarray, scene: Scene, frame: str, full_pose: bool) -> np.ndarray:
    """A base-frame point (3,) expressed in the frame of object ``frame`` of ``scene``.

    .. math:: p^{o} = p - p_o \\quad\\text{or, full pose,}\\quad p^{o} = R_o^\\top (p - p_o)
    """
    pose = scene[frame]
    relative = np.asarray(point, dtype=float) - pose.position
    if not full_pose:
        return relative
    return rotation_matrix_from_quaternion(pose.orientation).T @ relative


def detect_frames(
    segmentation: Segmentation,
    demos: Sequence[Demonstration],
    threshold: float | None = None,
    full_pose: bool = False,
    robot_frame: str = ROBOT_FRAME,
) -> FrameAssignment:
    """Assign a coordinate frame to every segment (Niekum et al. 2012, section IV-C).

    Parameters
    ----------
    segmentation : Segmentation
        Segments and skills of ``demos`` (one label per row of each).
    demos : sequence of Demonstration
        The demonstrations, with x y z channels in the robot base frame and their start
        :class:`~demoskill.demo.Scene`.
    threshold : float, optional
        Single-linkage clustering distance in metres. Default :func:`default_threshold`
        (:data:`DEFAULT_THRESHOLD_FRACTION` of the workspace extent).
    full_pose : bool
        If True, object frames carry the object's orientation: endpoints are expressed as
        :math:`R_o^\\top (p - p_o)`, so a goal found this way rotates with its object. Every
        object then needs an orientation.
    robot_frame : str
        Name given to the robot base frame; must differ from every object name.

    Returns
    -------
    FrameAssignment
        The frame of every segment and, as evidence, its cluster size in every frame.
    """
    demos = list(demos)
    segmentation.check_matches(demos)
    if threshold is None:
        threshold = default_threshold(demos)
    elif not isinstance(threshold, numbers.Real) or not np.isfinite(threshold) or threshold <= 0:
        raise InvalidDemonstrationError(f"frame threshold must be positive; got {threshold!r}")
    objects = _object_names(demos, robot_frame, full_pose)
    frame_names = (robot_frame, *objects)
    endpoints = _endpoints(segmentation, demos, robot_frame, full_pose)
    evidence, spread = _cluster_evidence(endpoints, frame_names, threshold)
    result = []
    for i, demo in enumerate(demos):
        segments = []
        for j, seg in enumerate(segmentation.segments(i)):
            frame = _choose_frame(evidence[(i, j)], spread[(i, j)], robot_frame, threshold)
            ordered = {f: evidence[(i, j)][f] for f in frame_names if f in evidence[(i, j)]}
            segments.append(SegmentFrame(seg.start, seg.end, seg.skill, frame, ordered))
        result.append(DemoFrames(demo.name or segmentation.demos[i].name, tuple(segments)))
    return FrameAssignment(tuple(result), frame_names, float(threshold), full_pose, robot_frame)


_Endpoint = tuple[int, int, int, dict[str, np.ndarray]]  # demo, segment, skill, {frame: point}


def _endpoints(
    segmentation: Segmentation, demos: Sequence[Demonstration], robot_frame: str, full_pose: bool
) -> list[_Endpoint]:
    """Every segment's final position, expressed in every frame of its demonstration."""
    endpoints = []
    for i, demo in enumerate(demos):
        positions = _positions(demo, i)
        for j, seg in enumerate(segmentation.segments(i)):
            point = positions[seg.end - 1]
            in_frames = {robot_frame: point}
            for name in demo.scene.names:
                in_frames[name] = endpoint_in_frame(point, demo.scene, name, full_pose)
            endpoints.append((i, j, seg.skill, in_frames))
    return endpoints


def _cluster_evidence(
    endpoints: list[_Endpoint], frame_names: Sequence[str], threshold: float
) -> tuple[dict[tuple[int, int], dict[str, int]], dict[tuple[int, int], dict[str, float]]]:
    """Per segment ``(demo, index)`` and frame: its cluster's size and spread, skill by skill."""
    evidence: dict[tuple[int, int], dict[str, int]] = {(e[0], e[1]): {} for e in endpoints}
    spread: dict[tuple[int, int], dict[str, float]] = {key: {} for key in evidence}
    for skill in sorted({e[2] for e in endpoints}):
        members = [e for e in endpoints if e[2] == skill]
        for frame in frame_names:
            have = [e for e in members if frame in e[3]]
            if not have:
                continue
            sizes, spreads = _single_linkage(np.array([e[3][frame] for e in have]), threshold)
            for (i, j, _, _), size, r in zip(have, sizes, spreads, strict=True):
                evidence[(i, j)][frame] = int(size)
                spread[(i, j)][frame] = float(r)
    return evidence, spread


def _single_linkage(points: np.ndarray, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """Cluster size and spread (mean pairwise distance) of the cluster of each point.

    Clusters are the connected components of the graph joining points at most ``threshold``
    apart, i.e. single-linkage clusters cut at ``threshold``.
    """
    if len(points) == 1:
        return np.ones(1, dtype=int), np.zeros(1)
    distances = squareform(pdist(points))
    _, labels = connected_components(distances <= threshold, directed=False)
    sizes = np.bincount(labels)
    spread = np.zeros(len(sizes))
    for c in np.flatnonzero(sizes > 1):
        inside = labels == c
        spread[c] = distances[np.ix_(inside, inside)].sum() / (sizes[c] * (sizes[c] - 1))
    return sizes[labels], spread[labels]


def _choose_frame(
    sizes: Mapping[str, int], spread: Mapping[str, float], robot_frame: str, threshold: float
) -> str | None:
    """Largest cluster; ties: tightest cluster, then the robot frame, then by name.

    Spreads within :data:`SPREAD_TOLERANCE` ``· threshold`` of the tightest count as equal:
    the same endpoints expressed in two frames have spreads that differ only by rounding.
    """
    clustered = [f for f, n in sizes.items() if n >= 2]
    if not clustered:
        return None
    largest = max(sizes[f] for f in clustered)
    tied = [f for f in clustered if sizes[f] == largest]
    tightest = min(spread[f] for f in tied)
    tied = [f for f in tied if spread[f] <= tightest + SPREAD_TOLERANCE * threshold]
    return min(tied, key=lambda f: (f != robot_frame, f))


def _positions(demo: Demonstration, index: int) -> np.ndarray:
    missing = [c for c in POSITION_CHANNELS if c not in demo.channels]
    if missing:
        raise InvalidDemonstrationError(
            f"demos[{index}] ({demo.name!r}) has no {' '.join(missing)} channel(s) for frame "
            f"detection (channels: {' '.join(demo.channels)})"
        )
    return demo.select(POSITION_CHANNELS)


def _object_names(demos: Sequence[Demonstration], robot_frame: str, full_pose: bool) -> list[str]:
    names: set[str] = set()
    for i, demo in enumerate(demos):
        for name in demo.scene.names:
            if name == robot_frame:
                raise InvalidDemonstrationError(
                    f"demos[{i}] ({demo.name!r}) has an object named {name!r}, the name of the "
                    "robot frame; pass another robot_frame="
                )
            if full_pose and demo.scene[name].orientation is None:
                raise InvalidDemonstrationError(
                    f"demos[{i}] ({demo.name!r}): object {name!r} has no orientation, which "
                    "full_pose=True needs"
                )
            names.add(name)
    return sorted(names)
