"""Scoring a learned task against the scripted demonstrator's truth (never seen by the learner).

The demonstrator records in each demonstration's metadata its phases (name, start, end, and the
frame each acts in: the object its target is fixed to) and the task's steps, each a run of
phases. A segmentation should recover the boundaries between the steps within
:data:`BOUNDARY_TOLERANCE_S`; each phase's majority skill should be the same in every
demonstration; and each segment's detected frame should be the frame of the phase it completes
(:func:`expected_frame`). :func:`score_task` gathers these for an experiment's results.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np

from demoskill.demo import POSITION_CHANNELS, Demonstration
from demoskill.exceptions import SimulationError
from demoskill.frames import ROBOT_FRAME, FrameAssignment, frames_for_replay
from demoskill.segment.result import Segmentation

#: An estimated boundary this close (seconds) to a true one recovers it (the issue's 1 s).
BOUNDARY_TOLERANCE_S = 1.0


# -- the true phases (scoring only) -----------------------------------------------------------
def true_phases(demo: Demonstration) -> list[tuple[str, float, float]]:
    """The demonstrator's phases ``(name, start s, end s)`` from ``demo.metadata["phases"]``.

    Raises
    ------
    SimulationError
        If the demonstration was not made by the scripted demonstrator (no phases recorded).
    """
    phases = demo.metadata.get("phases")
    if not phases:
        raise SimulationError(
            f"demonstration {demo.name!r} has no true phases in its metadata; only the "
            "scripted demonstrator's recordings can be scored"
        )
    return [(str(p["name"]), float(p["start"]), float(p["end"])) for p in phases]


def phase_frames(demo: Demonstration) -> dict[str, str]:
    """Phase name -> the frame it acts in, from ``demo.metadata["phases"]``."""
    return {str(p["name"]): str(p.get("frame", ROBOT_FRAME)) for p in demo.metadata["phases"]}


def step_boundaries(demo: Demonstration) -> list[float]:
    """Times (s) where one of the task's steps (``demo.metadata["task_steps"]``) ends and the
    next begins."""
    return [float(s["end"]) for s in demo.metadata["task_steps"][:-1]]


def task_boundaries(
    phases: Sequence[tuple[str, float, float]], steps: Sequence[tuple[str, Sequence[str]]]
) -> list[float]:
    """Times (s) where one step of ``steps`` ends and the next begins; phases no step names
    count as steps of their own."""
    step_of = {phase: step for step, (_, members) in enumerate(steps) for phase in members}
    boundaries = []
    for (name, _, end), (next_name, _, _) in itertools.pairwise(phases):
        if step_of.get(name, name) != step_of.get(next_name, next_name):
            boundaries.append(end)
    return boundaries


def phase_index_of_rows(
    times: np.ndarray, phases: Sequence[tuple[str, float, float]]
) -> np.ndarray:
    """Index into ``phases`` of the phase each time belongs to (``start <= t < end``).

    Times before the first phase get phase 0, times at or after the last end the last phase.
    """
    ends = np.array([end for _, _, end in phases])
    return np.minimum(np.searchsorted(ends, times, side="right"), len(phases) - 1)


def truth_labels(demo: Demonstration, steps: Sequence[tuple[str, Sequence[str]]]) -> np.ndarray:
    """The oracle labels of ``demo``: one skill per step of ``steps``.

    Steps with the same name (two returns home) share a skill; skill ids are the order of
    first appearance in ``steps``.
    """
    phases = true_phases(demo)
    names = list(dict.fromkeys(name for name, _ in steps))
    skill_of_phase = {phase: names.index(step) for step, members in steps for phase in members}
    missing = [name for name, _, _ in phases if name not in skill_of_phase]
    if missing:
        raise SimulationError(
            f"demonstration {demo.name!r} has phases {missing} that the steps do not name "
            f"(known: {sorted(skill_of_phase)})"
        )
    rows = phase_index_of_rows(demo.times, phases)
    return np.array([skill_of_phase[phases[i][0]] for i in rows], dtype=np.int64)


def truth_segmentation(
    demos: Sequence[Demonstration], steps: Sequence[tuple[str, Sequence[str]]]
) -> Segmentation:
    """The demonstrator's true steps as a :class:`Segmentation` (an oracle ablation)."""
    return Segmentation.from_labels(
        [truth_labels(d, steps) for d in demos],
        names=[d.name for d in demos],
        settings={"method": "truth", "steps": [name for name, _ in steps]},
    )


# -- scoring the segmentation -----------------------------------------------------------------
def estimated_boundaries(labels: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Times (s) of the estimated boundaries: midway between the last row of a segment and the
    first row of the next."""
    cuts = np.flatnonzero(np.diff(np.asarray(labels))) + 1
    return 0.5 * (times[cuts - 1] + times[cuts])


def score_boundaries(
    labels: np.ndarray,
    times: np.ndarray,
    true: Sequence[float],
    phase_ends: Sequence[float] | None = None,
    tolerance: float = BOUNDARY_TOLERANCE_S,
) -> dict[str, Any]:
    """Which true boundaries have an estimated boundary within ``tolerance`` seconds.

    Parameters
    ----------
    labels : (n_steps,) int
        Estimated labels of one demonstration.
    times : (n_steps,) s
    true : sequence of float
        The true boundaries to recover (s).
    phase_ends : sequence of float, optional
        Every boundary between the demonstrator's phases (s), a superset of ``true``; an
        estimated boundary within ``tolerance`` of one of these is a real change of motion,
        any other is *extra*. Default ``true``.
    tolerance : float
        Seconds (default :data:`BOUNDARY_TOLERANCE_S`).

    Returns
    -------
    dict
        ``true_s``, ``estimated_s``, ``nearest_error_s`` (signed time from each true boundary
        to the nearest estimated one, ``None`` if there is none), ``recovered`` (per true
        boundary), ``all_recovered``, ``extra`` (the number of estimated boundaries away from
        every phase boundary).
    """
    estimated = estimated_boundaries(labels, times)
    errors: list[float | None] = []
    for t in true:
        nearest = None if estimated.size == 0 else estimated[np.argmin(np.abs(estimated - t))]
        errors.append(None if nearest is None else float(nearest - t))
    recovered = [e is not None and abs(e) <= tolerance for e in errors]
    reference = np.asarray(true if phase_ends is None else phase_ends, dtype=float)
    extra = sum(
        1 for e in estimated if reference.size == 0 or np.min(np.abs(reference - e)) > tolerance
    )
    return {
        "true_s": [round(float(t), 3) for t in true],
        "estimated_s": [round(float(e), 3) for e in estimated],
        "nearest_error_s": [None if e is None else round(e, 3) for e in errors],
        "recovered": recovered,
        "all_recovered": bool(all(recovered)),
        "extra": int(extra),
    }


def phase_skills(
    segmentation: Segmentation, demos: Sequence[Demonstration]
) -> dict[str, dict[str, Any]]:
    """Per demonstrator phase, the skill covering most of its rows in each demonstration.

    Returns ``{phase: {"skills": [skill per demo, None if the demo lacks the phase],
    "shared": bool}}``; ``shared`` means every demonstration has the same majority skill there.
    """
    table: dict[str, list[int | None]] = {}
    for i, demo in enumerate(demos):
        phases = true_phases(demo)
        rows = phase_index_of_rows(demo.times, phases)
        labels = segmentation.demos[i].labels
        for p, (name, _, _) in enumerate(phases):
            values = labels[rows == p]
            skill = (
                None
                if values.size == 0
                else int(np.bincount(values - values.min()).argmax() + values.min())
            )
            table.setdefault(name, [None] * len(demos))[i] = skill
    return {
        name: {"skills": skills, "shared": None not in skills and len(set(skills)) == 1}
        for name, skills in table.items()
    }


#: The pseudo-phase of a segment that ends where the demonstration began (the home pose).
START = "start"


def phase_waypoints(demo: Demonstration) -> list[tuple[str, np.ndarray]]:
    """``(phase, position)``: where the demonstration is at the start (:data:`START`) and at
    the end of each true phase (the row nearest the phase's end time); scoring only."""
    positions = demo.select(POSITION_CHANNELS)
    out = [(START, positions[0])]
    for name, _, end in true_phases(demo):
        row = int(np.argmin(np.abs(demo.times - end)))
        out.append((name, positions[row]))
    return out


def expected_frame(
    end_time: float,
    end_position: np.ndarray,
    phases: Sequence[tuple[str, float, float]],
    waypoints: Sequence[tuple[str, np.ndarray]],
    frames: dict[str, str],
) -> tuple[str, str | None]:
    """The true phase a segment ending at ``end_time`` and ``end_position`` completes, and
    that phase's frame.

    A segment's goal is where it ends. It stops inside some phase; it completes that phase
    when its end point is nearer to the phase's end point than to the phase's start point,
    and the phase before otherwise (:data:`START`, in the robot frame, before the first).
    So an estimated boundary a little early or late names the phase it is next to, a fragment
    that ends before the arm has left home ends at home, and a segment that stops
    mid-movement is judged by the nearer of the two goals it is between. ``waypoints`` are
    :func:`phase_waypoints` (the start, then one end point per phase); ``frames`` the frame
    of each phase (:func:`phase_frames`).
    """
    point = np.asarray(end_position, dtype=float)
    k = int(phase_index_of_rows(np.array([end_time]), phases)[0])
    before, after = waypoints[k], waypoints[k + 1]
    nearer_end = np.linalg.norm(point - after[1]) <= np.linalg.norm(point - before[1])
    name = after[0] if nearer_end else before[0]
    return name, ROBOT_FRAME if name == START else frames.get(name)


def frame_report(
    segmentation: Segmentation, frames: FrameAssignment, demos: Sequence[Demonstration]
) -> list[dict[str, Any]]:
    """One record per segment: its skill, frame, evidence and the frame its true phase needs.

    ``meaningful`` is True when the detected frame is the true phase's frame; ``needs_frame``
    when the segment's skill occurs in more than one demonstration (the paper's condition under
    which a frame can be inferred at all).
    """
    demos_of_skill: dict[int, set[int]] = {}
    for i in range(len(demos)):
        for seg in segmentation.segments(i):
            demos_of_skill.setdefault(seg.skill, set()).add(i)
    records = []
    for i, demo in enumerate(demos):
        phases, waypoints, frame_of = true_phases(demo), phase_waypoints(demo), phase_frames(demo)
        positions = demo.select(POSITION_CHANNELS)
        for j, seg_frame in enumerate(frames.demos[i].segments):
            end_time = float(demo.times[seg_frame.end - 1])
            end = positions[seg_frame.end - 1]
            phase, wanted = expected_frame(end_time, end, phases, waypoints, frame_of)
            records.append(
                {
                    "demo": demo.name,
                    "segment": j,
                    "start_s": round(float(demo.times[seg_frame.start]), 3),
                    "end_s": round(end_time, 3),
                    "skill": int(seg_frame.skill),
                    "frame": seg_frame.frame,
                    "evidence": dict(seg_frame.evidence),
                    "true_phase": phase,
                    "expected_frame": wanted,
                    "meaningful": seg_frame.frame == wanted,
                    "needs_frame": len(demos_of_skill[seg_frame.skill]) > 1,
                }
            )
    return records


def score_task(
    demos: Sequence[Demonstration], seg: Segmentation, frames: FrameAssignment
) -> dict[str, Any]:
    """The segmentation and frames of a learned task scored against the true phases."""
    boundaries = [
        score_boundaries(
            seg.demos[i].labels,
            d.times,
            step_boundaries(d),
            phase_ends=[end for _, _, end in true_phases(d)[:-1]],
        )
        for i, d in enumerate(demos)
    ]
    sharing = phase_skills(seg, demos)
    records = frame_report(seg, frames, demos)
    needs = [r for r in records if r["needs_frame"]]
    assigned = [r for r in needs if r["frame"] is not None]
    replay = frames_for_replay(frames)
    return {
        "boundaries": [{"demo": d.name, **b} for d, b in zip(demos, boundaries, strict=True)],
        "demos_with_boundaries_within_1s": int(sum(b["all_recovered"] for b in boundaries)),
        "phase_skills": sharing,
        "phases_with_a_shared_skill": int(sum(v["shared"] for v in sharing.values())),
        "frames": records,
        "frames_needed": len(needs),
        "frames_missing": int(sum(r["frame"] is None for r in needs)),
        "frames_wrong": int(sum(not r["meaningful"] for r in assigned)),
        "replay_absorbed_segments": sum(
            len(a.segments) - len(b.segments)
            for a, b in zip(frames.demos, replay.demos, strict=True)
        ),
        "usable_demos": [
            d.name for d, f in zip(demos, frames.demos, strict=True) if not f.unassigned
        ],
    }
