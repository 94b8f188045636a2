"""``demoskill replay``: plan a learned task in a new arrangement of objects.

    demoskill replay --library DIR --scene SCENE.json [--task NAME] [--dt SECONDS]
                     [--out plan.npz] [--plot plan.png] [--video replay.mp4] [--quiet]
    demoskill replay ... --robot ARM.urdf --ee LINK [--base LINK] [--fixed-joint N=V]
                     --out plan.bag|plan-ros2/|plan.csv|plan.npz [--cartesian plan.npz]
                     [--rate 100] [--slow-down 1]

Takes the task ``--task`` of the library (default: the last one added) and plans it in the
scene of ``SCENE.json`` (``{"objects": {name: {"position": [x, y, z],
"orientation": [x, y, z, w]}}}``, robot base frame) with :meth:`demoskill.Task.plan`: the
nearest complete demonstration, its stored DMPs, goals shifted by their frames (Niekum et al.
2012, section IV-D). Prints the demonstration used and each segment's frame and goal; writes
the plan (``.npz``, see :class:`demoskill.replay.Plan`) and its figure; with ``--video``,
executes it with physics in the simulated task the scene belongs to and writes the video
(:func:`demoskill.viz.video.replay_video`).

With ``--robot``, the plan is turned into joint commands the robot can run
(:meth:`demoskill.Task.joint_trajectory`: IK within the joint position and velocity limits,
a spline at ``--rate`` Hz) and ``--out`` writes them as a ``trajectory_msgs/JointTrajectory``:
a ROS 1 bag (``.bag``), a ROS 2 bag (a folder, no suffix), ``.csv`` or ``.npz``
(:func:`demoskill.io.save_joint_trajectory`); ``--cartesian`` writes the Cartesian plan.
An unreachable pose or a joint too fast is one error naming its time.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from demoskill.cli.info import add_robot_arguments, robot_from_args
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
    parser.add_argument(
        "--out",
        default=None,
        metavar="FILE",
        help="write the plan here (.npz); with --robot the joint trajectory (.bag ROS 1, "
        "folder ROS 2, .csv, .npz)",
    )
    parser.add_argument(
        "--cartesian", default=None, metavar="plan.npz", help="write the Cartesian plan here"
    )
    parser.add_argument("--plot", default=None, metavar="plan.png", help="write the figure here")
    parser.add_argument(
        "--video",
        default=None,
        metavar="replay.mp4",
        help="execute the plan with physics in the simulated task whose objects the scene holds "
        "and write its video (.mp4 or .gif; needs the [sim] extra)",
    )
    parser.add_argument("--quiet", action="store_true", help="print nothing on success")
    add_robot_arguments(parser)
    parser.add_argument(
        "--rate", type=float, default=100.0, help="joint command rate in Hz (with --robot)"
    )
    parser.add_argument(
        "--slow-down",
        type=float,
        default=1.0,
        help="largest time stretch allowed to respect the joints' velocity limits (1: none)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from demoskill.demo import Scene
    from demoskill.library import SkillLibrary

    if args.dt is not None and not args.dt > 0:
        raise ReplayError(f"--dt must be a positive number of seconds; got {args.dt}")
    if args.plot:
        from demoskill.viz._save import figure_format

        figure_format(args.plot)  # a bad suffix fails before any work
    if not (args.rate > 0 and args.slow_down >= 1):
        raise ReplayError("--rate must be > 0 and --slow-down >= 1")
    robot = robot_from_args(args)
    if args.out and robot is None and Path(args.out).suffix != ".npz":
        raise ReplayError(
            f"--out {args.out}: a Cartesian plan is written as .npz; a joint trajectory "
            "(.bag, ROS 2 folder, .csv) needs --robot ARM.urdf --ee LINK"
        )
    if args.video:
        from demoskill.viz.video import video_format

        video_format(args.video)
    scene = Scene.load(args.scene)
    library = SkillLibrary.load(args.library)
    task = library.task(args.task) if args.task is not None else library.last_task()
    plan = task.plan(scene, dt=args.dt)
    trajectory = None
    if robot is not None:
        trajectory = task.joint_trajectory(plan, robot, rate=args.rate, slow_down=args.slow_down)
    if args.cartesian:
        plan.save(args.cartesian)
    if args.out and trajectory is not None:
        from demoskill.io.joint_trajectory import save_joint_trajectory

        save_joint_trajectory(trajectory, args.out)
    elif args.out:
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
        if trajectory is not None:
            print(
                f"  joint trajectory: {trajectory.n_joints} joints "
                f"({' '.join(trajectory.joint_names)}), {trajectory.n_steps} commands at "
                f"{args.rate:g} Hz, {trajectory.duration:.2f} s"
            )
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
