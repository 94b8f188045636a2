"""``demoskill replay``: plan a learned task in a new arrangement of objects.

    demoskill replay --library DIR --scene SCENE.json [--task NAME] [--dt SECONDS]
                     [--out plan.npz] [--plot plan.png] [--video replay.mp4] [--quiet]

Takes the task ``--task`` of the library (default: the last one added) and plans it in the
scene of ``SCENE.json`` (``{"objects": {name: {"position": [x, y, z],
"orientation": [x, y, z, w]}}}``, robot base frame) with :meth:`demoskill.Task.plan`: the
nearest complete demonstration, its stored DMPs, goals shifted by their frames (Niekum et al.
2012, section IV-D). Prints the demonstration used and each segment's frame and goal; writes
the plan (``.npz``, see :class:`demoskill.replay.Plan`) and its figure; with ``--video``,
executes it with physics in the simulated task the scene belongs to and writes the video
(:func:`demoskill.viz.video.replay_video`).
"""

from __future__ import annotations

import argparse
from typing import Any

from demoskill.exceptions import ReplayError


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
    parser.add_argument(
        "--video",
        default=None,
        metavar="replay.mp4",
        help="execute the plan with physics in the simulated task whose objects the scene holds "
        "and write its video (.mp4 or .gif; needs the [sim] extra)",
    )
    parser.add_argument("--quiet", action="store_true", help="print nothing on success")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from demoskill.demo import Scene
    from demoskill.library import SkillLibrary

    if args.dt is not None and not args.dt > 0:
        raise ReplayError(f"--dt must be a positive number of seconds; got {args.dt}")
    if args.plot:
        from demoskill.viz._save import figure_format

        figure_format(args.plot)  # a bad suffix fails before any work
    if args.video:
        from demoskill.viz.video import video_format

        video_format(args.video)
    scene = Scene.load(args.scene)
    library = SkillLibrary.load(args.library)
    task = library.task(args.task) if args.task is not None else library.last_task()
    plan = task.plan(scene, dt=args.dt)
    if args.out:
        plan.save(args.out)
    if args.plot:
        from demoskill.viz.plan import plot_plan

        plot_plan(plan, list(task.demos), path=args.plot)
    if args.video:
        from demoskill.viz.video import replay_video

        run = replay_video(plan, args.video)
        if not args.quiet:
            print(f"simulated: {'success' if run.success else 'failure'} ({run.check.reason})")
    if not args.quiet:
        print(describe(task.name, plan))
    return 0


def describe(task: str, plan: Any) -> str:
    """The demonstration replayed and every segment's skill, frame and goal."""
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
