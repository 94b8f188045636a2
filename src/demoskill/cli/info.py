"""``demoskill info``: a table of the demonstrations found in files and folders.

    demoskill info INPUT... [--rate HZ] [--channels a,b,c]
                   [--mapping FILE | --topic TOPIC:FIELD[=NAMES] ... [--joint-topic ...]
                   [--objects-topic TOPIC:FIELD]] [--msg FILE.msg]

One row per demonstration: name, steps, duration, rate, channels and scene objects. Anything
that cannot be read ends in one line naming the file and the row or field (exit status 2).
:func:`add_input_arguments` and :func:`load_inputs` give other sub-commands the same options.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

from demoskill.demo import Demonstration
from demoskill.exceptions import DemoskillError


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
    """Read the demonstrations named by the options of :func:`add_input_arguments`."""
    from demoskill.io import load_demonstrations

    return load_demonstrations(
        args.inputs,
        rate=args.rate,
        channels=_names(args.channels) if args.channels else None,
        mapping=mapping_from_args(args),
        msg_files=args.msg,
    )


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


def run(args: argparse.Namespace) -> int:
    demos = load_inputs(args)
    print(format_table(info_rows(demos)))
    total = sum(d.n_steps for d in demos)
    print(f"{len(demos)} demonstration(s), {total} steps")
    return 0
