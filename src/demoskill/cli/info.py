"""``demoskill info``: a table of the demonstrations found in files and folders.

    demoskill info INPUT... [--rate HZ] [--channels a,b,c]
                   [--mapping FILE | --topic TOPIC:FIELD[=NAMES] ... [--joint-topic ...]
                   [--objects-topic TOPIC:FIELD]] [--msg FILE.msg] [--join]
                   [--robot ARM.urdf|ARM.xml --ee LINK [--base LINK]
                    [--fixed-joint NAME=VALUE ...]]

One row per demonstration: name, steps, duration, rate, channels and scene objects; then, for
joined recordings, their parts and gaps, and with ``--robot`` whether each demonstration's
joints turn into end-effector poses. Anything that cannot be read ends in one line naming the
file and the row or field (exit status 2). :func:`add_input_arguments`, :func:`load_inputs`,
:func:`robot_from_args` and :func:`cartesian_inputs` give other sub-commands the same options.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from demoskill.demo import POSITION_CHANNELS, Demonstration
from demoskill.exceptions import DemoskillError

if TYPE_CHECKING:
    from demoskill.robot.model import RobotModel


def add_input_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``INPUT...`` and the reading options ``--rate --mapping --channels --msg``."""
    parser.add_argument("inputs", nargs="+", metavar="INPUT", help="files or folders of demos")
    parser.add_argument(
        "--rate",
        type=float,
        default=None,
        metavar="HZ",
        help="rows per second of files without times (default 10); bags: uniform time base",
    )
    parser.add_argument(
        "--mapping", default=None, metavar="FILE", help="ROS bag topic mapping (JSON or YAML)"
    )
    parser.add_argument(
        "--channels",
        default=None,
        metavar="A,B,...",
        help="text files: column names; CSV: the columns to use",
    )
    parser.add_argument(
        "--topic",
        action="append",
        default=[],
        metavar="TOPIC:FIELD[=NAMES]",
        help="ROS bags without --mapping: a channel group (repeatable), e.g. "
        "/ee_pose:pose or /gripper:process_value=gripper",
    )
    parser.add_argument(
        "--joint-topic",
        default=None,
        metavar="TOPIC:FIELD[=JOINTS]",
        help="ROS bags: the joint trajectory, e.g. /joint_states:position=j1,j2 (by name)",
    )
    parser.add_argument(
        "--objects-topic",
        default=None,
        metavar="TOPIC:FIELD",
        help="ROS bags: array of objects with 'name' and 'pose' giving the scene",
    )
    parser.add_argument(
        "--msg",
        action="append",
        default=[],
        metavar="FILE",
        help="ROS 2 custom message definition <pkg>/msg/<Type>.msg (repeatable)",
    )
    parser.add_argument(
        "--join",
        action="store_true",
        help="one demonstration of the consecutive parts of a recording (names differing only "
        "by a trailing number: run_part1.bag run_part2.bag)",
    )
    add_robot_arguments(parser)


def add_robot_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--robot --ee --base --fixed-joint`` (read back with :func:`robot_from_args`);
    part of :func:`add_input_arguments`, and on their own for commands that only plan."""
    robot = parser.add_argument_group("robot (joint recordings to end-effector poses)")
    robot.add_argument(
        "--robot", default=None, metavar="FILE", help="the robot's URDF (.urdf) or MJCF (.xml)"
    )
    robot.add_argument("--ee", default=None, metavar="LINK", help="end-effector link or site")
    robot.add_argument(
        "--base",
        default=None,
        metavar="LINK",
        help="frame of the poses, where the objects are seen (default: the model's root)",
    )
    robot.add_argument(
        "--fixed-joint",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="hold a joint the recording lacks at a value, rad or m (repeatable; default: "
        "the model's neutral)",
    )


def _names(text: str) -> list[str]:
    return [c.strip() for c in text.split(",") if c.strip()]


def _group(option: str, text: str, key: str) -> dict[str, Any]:
    spec, _, names = text.partition("=")
    topic, _, field = spec.partition(":")
    if not topic:
        raise DemoskillError(f"{option} {text!r}: expected TOPIC:FIELD[=NAME,...]")
    group: dict[str, Any] = {"topic": topic, "field": field}
    if names:
        group[key] = _names(names)
    return group


def mapping_from_args(args: argparse.Namespace) -> Any:
    """The bag mapping of ``--mapping`` or of ``--topic/--joint-topic/--objects-topic``."""
    topics = getattr(args, "topic", [])
    joint = getattr(args, "joint_topic", None)
    objects = getattr(args, "objects_topic", None)
    if not (topics or joint or objects):
        if args.mapping is None:
            return None
        from demoskill.io.mapping import load_mapping

        return load_mapping(args.mapping)  # read now: a bad file fails whatever the inputs
    if args.mapping:
        raise DemoskillError("give either --mapping or --topic/--joint-topic/--objects-topic")
    if not topics:
        raise DemoskillError("--joint-topic and --objects-topic need at least one --topic")
    mapping: dict[str, Any] = {"channels": [_group("--topic", t, "names") for t in topics]}
    if joint:
        mapping["joints"] = _group("--joint-topic", joint, "select")
    if objects:
        group = _group("--objects-topic", objects, "names")
        mapping["objects"] = {"topic": group["topic"], "field": group["field"]}
    return mapping


def load_inputs(args: argparse.Namespace) -> list[Demonstration]:
    """Read the demonstrations named by the options of :func:`add_input_arguments` (as
    recorded: joints are not turned into poses here, see :func:`cartesian_inputs`)."""
    from demoskill.io import load_demonstrations

    return load_demonstrations(
        args.inputs,
        rate=args.rate,
        channels=_names(args.channels) if args.channels else None,
        mapping=mapping_from_args(args),
        msg_files=args.msg,
        join=getattr(args, "join", False),
    )


def _fixed_joints(items: Sequence[str]) -> dict[str, float]:
    fixed: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = float("nan")
        if not sep or not name.strip() or not np.isfinite(number):
            raise DemoskillError(
                f"--fixed-joint {item!r}: expected NAME=VALUE, e.g. torso_lift_joint=0.1"
            )
        fixed[name.strip()] = number
    return fixed


def robot_from_args(args: argparse.Namespace) -> RobotModel | None:
    """The :class:`~demoskill.robot.model.RobotModel` of ``--robot --ee --base --fixed-joint``
    (None without ``--robot``)."""
    path = getattr(args, "robot", None)
    others = [
        f"--{name.replace('_', '-')}"
        for name in ("ee", "base", "fixed_joint")
        if getattr(args, name, None)
    ]
    if path is None:
        if others:
            raise DemoskillError(f"{others[0]} needs --robot (the robot's URDF or MJCF)")
        return None
    if not getattr(args, "ee", None):
        raise DemoskillError(
            "--robot needs --ee: the end-effector link (e.g. tool0, l_gripper_tool_frame)"
        )
    from demoskill.robot.model import RobotModel

    return RobotModel(path, ee=args.ee, base=args.base, fixed=_fixed_joints(args.fixed_joint))


def cartesian_inputs(
    demos: Sequence[Demonstration], robot: RobotModel | None
) -> list[Demonstration]:
    """``demos`` with their joint trajectories turned into end-effector poses by ``robot``
    (:func:`~demoskill.preprocess.cartesian_from_joints`; the gripper channel kept when there
    is one). Without a robot, the demos unchanged.

    Raises
    ------
    DemoskillError
        For a demonstration without a joint trajectory, naming it and the fix.
    """
    if robot is None:
        return list(demos)
    return [_cartesian(demo, robot) for demo in demos]


def _cartesian(demo: Demonstration, robot: RobotModel) -> Demonstration:
    from demoskill.preprocess import cartesian_from_joints

    if demo.joints is None and not all(n in demo.channels for n in robot.joint_names):
        raise DemoskillError(
            f"demonstration {demo.name!r} has no joint trajectory for --robot; give the bag "
            "mapping a 'joints' group (e.g. topic /joint_states, field position) or record the "
            f"joints {' '.join(robot.joint_names)} as channels"
        )
    gripper = "gripper" if "gripper" in demo.channels else None
    try:
        return cartesian_from_joints(demo, robot, gripper_channel=gripper)
    except DemoskillError as exc:
        raise DemoskillError(f"demonstration {demo.name!r}: {exc}") from None


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "info",
        help="list the demonstrations in files and folders",
        description="Print a table of the demonstrations found (name, steps, duration, rate, "
        "channels, objects).",
    )
    add_input_arguments(parser)
    parser.set_defaults(func=run)


def _shorten(names: Sequence[str], width: int = 48) -> str:
    text = " ".join(names)
    if len(text) <= width:
        return text
    return text[: width - 4].rsplit(" ", 1)[0] + " ..."


def info_rows(demos: Sequence[Demonstration]) -> list[list[str]]:
    """The table as text cells, header first."""
    rows = [["name", "steps", "duration_s", "rate_hz", "channels", "objects"]]
    for demo in demos:
        rate = "-" if demo.n_steps < 2 else f"{demo.rate:.4g}"
        rows.append(
            [
                demo.name or "-",
                str(demo.n_steps),
                f"{demo.duration:.3f}",
                rate,
                f"{demo.n_dims}: {_shorten(demo.channels)}",
                " ".join(demo.scene.names) or "-",
            ]
        )
    return rows


def format_table(rows: list[list[str]]) -> str:
    """Left-aligned text columns, numbers right-aligned."""
    widths = [max(len(row[j]) for row in rows) for j in range(len(rows[0]))]
    numeric = {1, 2, 3}
    lines = []
    for row in rows:
        cells = [
            cell.rjust(widths[j]) if j in numeric else cell.ljust(widths[j])
            for j, cell in enumerate(row)
        ]
        lines.append("  ".join(cells).rstrip())
    return "\n".join(lines)


def join_lines(demos: Sequence[Demonstration]) -> list[str]:
    """One line per joined demonstration: its parts and the gaps between them."""
    lines = []
    for demo in demos:
        parts = demo.metadata.get("parts")
        if parts:
            gaps = " ".join(f"{g:.3g}" for g in demo.metadata.get("join_gaps_s", []))
            lines.append(f"{demo.name}: joined {len(parts)} parts, gaps {gaps} s")
    return lines


def robot_lines(demos: Sequence[Demonstration], robot: RobotModel) -> list[str]:
    """One line per demonstration: does its joint trajectory turn into poses, and how."""
    lines = [f"robot: {robot.path.name}, {robot.describe()}"]
    for demo in demos:
        try:
            cartesian = _cartesian(demo, robot)
        except DemoskillError as exc:
            lines.append(f"{demo.name}: joints -> poses: no: {exc}")
            continue
        info = cartesian.metadata["robot"]
        xyz = cartesian.select(list(POSITION_CHANNELS))
        reach = float(np.max(np.linalg.norm(xyz, axis=1)))
        notes = [f"{len(info['joints'])} joints", f"reach up to {reach:.3g} m from {info['base']}"]
        for name in info["continuous"]:
            column = cartesian.joints[:, list(cartesian.joint_names).index(name)]
            notes.append(f"{name} unwrapped [{column.min():.3g}, {column.max():.3g}] rad")
        if info["held"]:
            held = ", ".join(f"{k}={v:g}" for k, v in info["held"].items())
            notes.append(f"not recorded, held at the neutral: {held}")
        lines.append(f"{demo.name}: joints -> poses: ok ({'; '.join(notes)})")
    return lines


def run(args: argparse.Namespace) -> int:
    robot = robot_from_args(args)  # a bad model fails before the inputs are read
    demos = load_inputs(args)
    print(format_table(info_rows(demos)))
    total = sum(d.n_steps for d in demos)
    print(f"{len(demos)} demonstration(s), {total} steps")
    for line in join_lines(demos):
        print(line)
    if robot is not None:
        for line in robot_lines(demos, robot):
            print(line)
    return 0
