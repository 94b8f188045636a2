"""``demoskill replay``: plan a learned task in a new arrangement of objects.

    demoskill replay --library DIR --scene SCENE.json [--task NAME] [--dt SECONDS]
                     [--out plan.npz] [--plot plan.png] [--quiet]

Loads the skill library, takes the task ``--task`` (default: the last one added), and replays it
in the scene of ``SCENE.json`` (``{"objects": {name: {"position": [x, y, z],
"orientation": [x, y, z, w]}}}``, robot base frame) as in Niekum et al. (2012), section IV-D:
nearest complete demonstration, one DMP per segment, goals shifted by their frames (full pose
when the task's frames were detected with full poses). Prints the
demonstration used and each segment's frame and goal; writes the plan (``.npz``, see
:class:`demoskill.replay.Plan`) and its figure.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from demoskill.demo import Scene
from demoskill.exceptions import DemoskillError, InvalidDemonstrationError, ReplayError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "replay",
        help="plan a learned task in a new scene",
        description="Replay a task of a skill library in a new arrangement of objects.",
    )
    parser.add_argument("--library", required=True, metavar="DIR", help="skill library folder")
    parser.add_argument("--scene", required=True, metavar="SCENE.json", help="the new scene")
    parser.add_argument("--task", default=None, help="task name (default: the last added)")
    parser.add_argument(
        "--dt", type=float, default=None, help="plan step in s (default: the demo's)"
    )
    parser.add_argument("--out", default=None, metavar="plan.npz", help="write the plan here")
    parser.add_argument("--plot", default=None, metavar="plan.png", help="write the figure here")
    parser.add_argument("--quiet", action="store_true", help="print nothing on success")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from demoskill.library import SkillLibrary
    from demoskill.replay import replay

    if args.dt is not None and not args.dt > 0:
        raise ReplayError(f"--dt must be a positive number of seconds; got {args.dt}")
    if args.plot:
        from demoskill.viz._save import figure_format

        figure_format(args.plot)  # a bad suffix fails before any work
    scene = read_scene(args.scene)
    library = SkillLibrary.load(args.library)
    task = _choose_task(library, args.task, args.library)
    from demoskill.frames import frames_for_replay

    frames = frames_for_replay(_task_frames(task))
    plan = replay(list(task.demos), task.segmentation, frames, scene, dt=args.dt)
    if args.out:
        plan.save(args.out)
    if args.plot:
        from demoskill.viz.plan import plot_plan

        plot_plan(plan, list(task.demos), path=args.plot)
    if not args.quiet:
        print(_describe(task.name, plan))
    return 0


def read_scene(path: str | Path) -> Scene:
    """The :class:`~demoskill.demo.Scene` in JSON file ``path``; errors name the file."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise InvalidDemonstrationError(f"{path}: cannot read the scene ({exc})") from None
    except json.JSONDecodeError as exc:
        raise InvalidDemonstrationError(f"{path}: not valid JSON ({exc})") from None
    try:
        return Scene.from_dict(data)
    except DemoskillError as exc:
        raise InvalidDemonstrationError(f"{path}: {exc}") from None


def _choose_task(library: Any, name: str | None, where: str) -> Any:
    if name is not None:
        return library.task(name)
    if not library.tasks:
        raise ReplayError(f"the library {where} has no tasks to replay")
    return library.tasks[-1]


def _task_frames(task: Any) -> Any:
    from demoskill.frames import FrameAssignment

    if task.frames is None:
        raise ReplayError(
            f"task {task.name!r} has no coordinate frames; learn it with frame detection first"
        )
    if isinstance(task.frames, FrameAssignment):
        return task.frames
    return FrameAssignment.from_dict(task.frames, source=f"task {task.name!r} frames")


def _describe(task: str, plan: Any) -> str:
    lines = [
        f"task {task!r}: replayed demonstration {plan.demo_name!r} "
        f"({plan.n_segments} segments, {plan.n_steps} steps, {plan.times[-1]:.2f} s)"
    ]
    for k in range(plan.n_segments):
        x, y, z = plan.goals[k, :3]
        lines.append(
            f"  segment {k}: skill {plan.segment_skills[k]}, frame {plan.frames[k]}, "
            f"goal ({x:.3f}, {y:.3f}, {z:.3f}) m, gripper {plan.goals[k, 7]:.2f}"
        )
    return "\n".join(lines)
